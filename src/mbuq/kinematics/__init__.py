"""mbuq.kinematics"""

"""mbuq.model"""

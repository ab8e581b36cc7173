"""mbuq.uq"""

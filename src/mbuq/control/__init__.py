"""mbuq.control"""

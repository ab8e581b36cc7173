"""mbuq.io"""

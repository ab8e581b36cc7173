"""mbuq.report"""

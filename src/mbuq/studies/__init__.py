"""mbuq.studies"""

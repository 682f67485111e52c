"""spread"""

"""Seeing runs: recorded episodes, plots, videos.
"""

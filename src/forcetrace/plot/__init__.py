"""Plots (matplotlib): data first, plot second; every function returns the figure."""

"""Matplotlib figures: functions that return a Figure."""

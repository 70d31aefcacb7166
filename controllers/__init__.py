"""Lateral controllers that steer a bicycle model along a planned path."""

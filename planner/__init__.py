"""Path planners: the Linear Driver Model, its extensions and baselines.

This package never imports :mod:`sim`; the world reaches it only through the
types defined here.
"""

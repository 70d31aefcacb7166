"""Generators for the sbft tests: imported by ldmsim sbft generate, not collected."""

collect_ignore = ["further.py", "misbehaving.py"]

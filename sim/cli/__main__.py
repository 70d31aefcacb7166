"""``python -m sim.cli``: the ``ldmsim`` command."""

import sys

try:
    from sim.cli import main

    code = main()
except KeyboardInterrupt:  # Ctrl-C before main's own handling starts (while importing)
    print("ldmsim: interrupted", file=sys.stderr)
    code = 130
sys.exit(code)

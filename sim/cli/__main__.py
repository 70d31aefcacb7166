"""``python -m sim.cli``: the ``ldmsim`` command."""

import os
import sys

try:
    from sim.cli import run

    run()
except KeyboardInterrupt:  # Ctrl-C before main's own handling starts (while importing)
    print("ldmsim: interrupted", file=sys.stderr)
    sys.stderr.flush()
    os._exit(130)  # handled: as sim.cli.exit_interrupted, not through the interpreter's exit

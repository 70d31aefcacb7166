"""``python -m sim.cli``: the ``ldmsim`` command."""

import sys

from sim.cli import main

sys.exit(main())

"""``python -m sim`` = ``usv-colav-sim``."""

import sys

from sim.cli import main

sys.exit(main())

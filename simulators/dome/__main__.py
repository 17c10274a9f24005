"""``python -m simulators.dome NAME --pty | --tcp PORT``."""

import sys

from simulators.dome.server import main

sys.exit(main())

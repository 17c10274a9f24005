"""``python -m rtiacq`` runs the console script."""

import sys

from rtiacq.cli import main

sys.exit(main())

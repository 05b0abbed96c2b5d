"""``python -m swarmpc``."""

import sys

from swarmpc.cli import main

sys.exit(main())

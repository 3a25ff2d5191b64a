"""``python -m uavloc`` is the same as the ``uavloc`` command."""

import sys

from uavloc.cli import main

sys.exit(main())

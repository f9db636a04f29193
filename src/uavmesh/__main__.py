"""``python -m uavmesh``: the ``uavmesh`` command (as a mission starts its child processes)."""

import sys

from uavmesh.cli import main

sys.exit(main())

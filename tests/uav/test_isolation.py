"""The on-board runtime loads without the planner, the world or the simulation."""

from __future__ import annotations

import json
import subprocess
import sys

NOT_ON_BOARD = ("gymnasium", "uavmesh.plan", "uavmesh.world", "uavmesh.sim")


def test_importing_the_runtime_loads_no_simulation() -> None:
    probe = (
        "import json, sys\n"
        "import uavmesh.uav, uavmesh.uav.node\n"
        f"print(json.dumps(sorted(m for m in sys.modules if m.startswith({NOT_ON_BOARD!r}))))\n"
        "print(json.dumps('uavmesh.uav.node' in sys.modules))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=120
    )
    loaded, has_node = (json.loads(line) for line in done.stdout.splitlines())
    assert has_node  # the probe did load the runtime
    assert loaded == []

"""Importing ``uavmesh.plan`` registers the env with Gymnasium without loading Gymnasium."""

from __future__ import annotations

import subprocess
import sys

import gymnasium

from uavmesh.plan import ENV_ID
from uavmesh.plan.env_id import register_env

LATE_IMPORT = """
import sys
import uavmesh.plan
assert "gymnasium" not in sys.modules and "numpy" not in sys.modules, "loaded too early"
import gymnasium
assert "uavmesh/Exploration-v0" in gymnasium.registry, "not registered"
env = gymnasium.make("uavmesh/Exploration-v0", preset="thesis-2022")
print(type(env.unwrapped).__name__)
"""


def test_gymnasium_imported_after_the_package_has_the_env() -> None:
    done = subprocess.run([sys.executable, "-c", LATE_IMPORT], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ExplorationEnv"


def test_registering_again_keeps_the_one_entry() -> None:
    assert ENV_ID in gymnasium.registry  # this process loaded gymnasium first
    spec = gymnasium.registry[ENV_ID]
    register_env()
    assert gymnasium.registry[ENV_ID] is spec
    assert spec.entry_point == "uavmesh.plan.env:ExplorationEnv"

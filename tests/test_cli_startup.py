"""``uavmesh --help`` (and every ``uavmesh COMMAND --help``) starts without the heavy machinery:
the parsers are built from argparse and the standard library, the handlers load the rest."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("numpy", "scipy", "torch", "gymnasium", "rosbags", "digi.xbee", "matplotlib", "numba")
"""Each costs tenths of a second of CPU to import (numpy alone about a quarter)."""

BUILD_PARSER = f"""
import json, sys
import uavmesh.cli
uavmesh.cli.build_parser()
print(json.dumps([name for name in {HEAVY!r} if name in sys.modules]))
"""


def test_building_every_parser_imports_nothing_heavy() -> None:
    done = subprocess.run([sys.executable, "-c", BUILD_PARSER], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == []


@pytest.mark.parametrize("command", [[], ["mission"], ["evaluate"], ["train"], ["ground"]])
def test_help_of_a_command_imports_nothing_heavy(command: list[str]) -> None:
    script = (
        "import sys\nfrom uavmesh.cli import main\n"
        f"try:\n    main({[*command, '--help']!r})\nexcept SystemExit:\n    pass\n"
        f"print([name for name in {HEAVY!r} if name in sys.modules], file=sys.stderr)\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60)
    assert done.stdout.startswith("usage: uavmesh"), done.stderr
    assert done.stderr.strip() == "[]"

"""The fleet as processes (``uavmesh mission --processes``): a short mission, a child killed
mid-mission and Ctrl-C each end the mission with its report, and leave no process behind."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
pytest.importorskip("digi.xbee")

START_S = 240.0
"""Wall seconds a loaded 2-core host may take to start the mesh and the aircraft."""


def _children(pid: int) -> dict[int, str]:
    """The child processes of ``pid`` and their command lines (Linux /proc)."""
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
            out[int(entry.name)] = cmdline
    return out


@pytest.fixture
def missions() -> Iterator[list[subprocess.Popen[bytes]]]:
    """Missions started by a test; killed if the test left them running (its children die
    with it: PR_SET_PDEATHSIG)."""
    started: list[subprocess.Popen[bytes]] = []
    yield started
    for mission in started:
        if mission.poll() is None:
            mission.kill()
            mission.communicate()


def _default_sigint() -> None:
    """Ctrl-C as in a terminal: a test run in the background of a non-interactive shell
    inherits SIGINT ignored, and Python then never raises KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(out: Path, missions: list[subprocess.Popen[bytes]],
           duration: float = 600.0) -> subprocess.Popen[bytes]:
    argv = [sys.executable, "-m", "uavmesh", "mission", "--processes", "--uavs", "2",
            "--duration", str(duration), "--speed", "5", "--seed", "3", "--policy", "lawnmower",
            "--out", str(out), "--quiet"]
    mission = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               preexec_fn=_default_sigint)
    missions.append(mission)
    started = out / "config" / "ground.toml"  # written once every aircraft runs
    deadline = time.monotonic() + START_S
    while not started.exists():
        assert mission.poll() is None, mission.communicate()
        assert time.monotonic() < deadline, "the mission did not start"
        time.sleep(0.2)
    time.sleep(12.0)  # fly a few rounds
    return mission


def _finish(mission: subprocess.Popen[bytes]) -> tuple[int, str]:
    _, err = mission.communicate(timeout=180)
    return mission.returncode, err.decode(errors="replace")


def _gone(pids: list[int]) -> bool:
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        if not any(Path(f"/proc/{pid}").exists() and "Z" not in _state(pid) for pid in pids):
            return True
        time.sleep(0.1)
    return False


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "Z"


def test_a_mission_of_processes_runs_the_programs_of_hardware(
    tmp_path: Path, missions: list[subprocess.Popen[bytes]]
) -> None:
    out = tmp_path / "run"
    mission = _start(out, missions)
    kids = _children(mission.pid)  # the programs, the planner's worker, multiprocessing's
    commands = sorted(" ".join(c.split()[3:5]) for c in kids.values() if " -m uavmesh " in c)
    assert commands == ["mesh --dir", "uav --config", "uav --config"], kids
    mission.send_signal(signal.SIGINT)  # Ctrl-C
    code, err = _finish(mission)
    assert code == 130, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and summary["processes"] and summary["fleet_error"] is None
    assert 0 < summary["mission_s"] < 600.0 and summary["plans"]["sent"] > 0
    assert all(u["packets"] > 0 for u in summary["per_uav"].values())
    assert (out / "report.md").exists() and _gone(list(kids))


def test_a_mission_killed_outright_leaves_no_process_behind(
    tmp_path: Path, missions: list[subprocess.Popen[bytes]]
) -> None:
    """SIGKILL gives the mission no time to stop its children: they die with it (the
    planner's worker too, which would otherwise hold the mission's pipes open)."""
    mission = _start(tmp_path / "run", missions)
    kids = _children(mission.pid)
    assert any("spawn_main" in cmd for cmd in kids.values()), kids  # the planner's worker
    mission.kill()
    mission.communicate(timeout=60)  # EOF on its pipes: no child holds them
    assert _gone(list(kids))


def test_a_killed_aircraft_ends_the_mission_with_its_report(
    tmp_path: Path, missions: list[subprocess.Popen[bytes]]
) -> None:
    out = tmp_path / "run"
    mission = _start(out, missions)
    kids = _children(mission.pid)
    [uav1] = [pid for pid, cmd in kids.items() if "uav1.toml" in cmd]
    os.kill(uav1, signal.SIGKILL)
    code, err = _finish(mission)
    assert code == 1 and "the fleet failed: uav1 exited" in err, err
    summary = json.loads((out / "summary.json").read_text())
    assert "uav1" in summary["fleet_error"] and not summary["interrupted"]
    assert summary["mission_s"] < 600.0
    assert summary["per_uav"]["uav2"]["packets"] > 0
    assert (out / "report.md").exists() and _gone(list(kids))

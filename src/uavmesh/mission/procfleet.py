"""The fleet as processes (``uavmesh mission --processes``): the same programs as on hardware.

The mesh emulator runs as ``uavmesh mesh`` and each aircraft as ``uavmesh uav --config
<out>/config/<uav>.toml``, each its own interpreter (``sys.executable -m uavmesh``), so the
radio threads of one aircraft no longer share a GIL with the planner. They share the mission's
simulated clock through a clock file (:mod:`uavmesh.clockshare`: start, monotonic origin and
rate, rewritten when the pacer changes the rate); the aircraft write their status (position,
oldest sample waiting for the radio, at exit the flight flown) to status files
(:mod:`uavmesh.uav.status`), from which the mission moves the emulated radios
(``uavmesh mesh --positions``), paces itself (the on-board backlog, as in process) and writes
its report. A child that exits early is a failure (:meth:`ProcessFleet.failure`): the mission
then ends and reports what was flown.
"""

from __future__ import annotations

import contextlib
import json
import logging
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any
from urllib.parse import quote

from uavmesh.clockshare import PublishedClock
from uavmesh.mission.config import MissionConfig
from uavmesh.mission.errors import MissionError
from uavmesh.mission.fleet import (
    GROUND,
    RELAY,
    FlightRecord,
    ReceivedPlan,
    ground_position,
    relay_position,
    write_node_configs,
)
from uavmesh.mission.lifetime import die_with_parent
from uavmesh.mission.world import MissionWorld
from uavmesh.sim import FlightState, Plan
from uavmesh.sim.guard import GuardCounts
from uavmesh.timescale import unix_to_gps
from uavmesh.uav.status import write_status
from uavmesh.world.sensors import CELL_M

__all__ = ["ProcessFleet"]

log = logging.getLogger(__name__)

START_TIMEOUT_S = 90.0
"""Wall seconds the children may take to start (imports, opening radios) on a loaded host."""
STOP_TIMEOUT_S = 15.0


@dataclass(frozen=True)
class _Port:
    name: str
    address: int
    port: str

    @property
    def url(self) -> str:
        return f"emulator://{quote(self.port, safe='/')}"


class ProcessFleet:
    """Mesh emulator and UAV nodes as child processes (see the module docstring)."""

    def __init__(self, config: MissionConfig, world: MissionWorld, typestore: Any,
                 run_dir: Path) -> None:
        self.config = config
        self.world = world
        self._dir = run_dir
        self._clock_file = run_dir / "clock.json"
        self._positions = run_dir / "positions.json"
        self._logs = config.out_dir / "processes"
        self._logs.mkdir(parents=True, exist_ok=True)
        self._children: dict[str, subprocess.Popen[bytes]] = {}
        self._status: dict[str, dict[str, Any]] = {}
        self._states: dict[str, FlightState] = {}
        self._stopping = False
        try:
            self.ports = self._start_mesh()
        except BaseException:
            self.close()
            raise
        self.ground = self.ports[GROUND]

    # -- processes -------------------------------------------------------------------------------

    def _spawn(self, name: str, args: list[str],
               stdout: int | IO[bytes]) -> subprocess.Popen[bytes]:
        stderr = (self._logs / f"{name}.log").open("wb")
        try:
            child = subprocess.Popen(
                [sys.executable, "-m", "uavmesh", *args], stdout=stdout, stderr=stderr,
                stdin=subprocess.DEVNULL, start_new_session=True,  # Ctrl-C reaches the mission only
                preexec_fn=die_with_parent,
            )
        except OSError as exc:
            raise MissionError(f"cannot start {name}: {exc}") from exc
        finally:
            stderr.close()
        self._children[name] = child
        return child

    def _metres(self, cell: tuple[float, ...]) -> tuple[float, float, float]:
        return cell[0] * CELL_M, cell[1] * CELL_M, self.config.altitude_m

    def _start_mesh(self) -> dict[str, _Port]:
        c = self.config
        nodes = [(GROUND, ground_position(c, self.world))]
        if c.relay:
            nodes.append((RELAY, relay_position(c, self.world)))
        nodes += [(h, self._metres(self.world.starts[i][:2])) for i, h in enumerate(c.hostnames)]
        args = ["mesh", "--dir", str(self._dir / "ports"), "--seed", str(c.seed),
                "--range", str(c.max_range_m), "--time-scale", str(c.speed),
                "--clock", str(self._clock_file), "--positions", str(self._positions)]
        for name, (x, y, z) in nodes:
            args += ["--node", f"{name}:{x},{y},{z}"]
        mesh = self._spawn("mesh", args, subprocess.PIPE)
        assert mesh.stdout is not None
        ports = {}
        for _ in nodes:
            line = mesh.stdout.readline()
            if not line:
                raise MissionError(f"the mesh emulator exited: {self._tail('mesh')}")
            doc = json.loads(line)
            ports[doc["name"]] = _Port(doc["name"], int(doc["address"], 16), doc["port"])
        return ports

    def _tail(self, name: str, lines: int = 5) -> str:
        try:
            text = (self._logs / f"{name}.log").read_text(errors="replace")
        except OSError:
            return "(no log)"
        return " | ".join(text.strip().splitlines()[-lines:]) or "(no output)"

    @property
    def ground_port(self) -> str:
        return self.ground.port

    # -- set-up ----------------------------------------------------------------------------------

    def open_radios(self) -> None:
        """Start every aircraft's ``uavmesh uav`` (each opens its radio, then waits for the
        clock); return once all are ready."""
        directory = self.config.out_dir / "config"
        ports = {h: self.ports[h].port for h in self.config.hostnames}
        paths = write_node_configs(self.config, self.world, ports, self.ground.address, directory)
        (self._dir / "status").mkdir(exist_ok=True)
        for hostname, path in zip(self.config.hostnames, paths, strict=True):
            self._spawn(hostname, ["uav", "--config", str(path), "--clock", str(self._clock_file),
                                   "--status", str(self._status_file(hostname))],
                        subprocess.DEVNULL)
        self._wait_for_phase({"ready"})

    def _status_file(self, hostname: str) -> Path:
        return self._dir / "status" / f"{hostname}.json"

    def _wait_for_phase(self, phases: set[str]) -> None:
        deadline = time.monotonic() + START_TIMEOUT_S
        waiting = set(self.config.hostnames)
        while waiting:
            failure = self.failure()
            if failure is not None:
                raise MissionError(failure)
            waiting = {h for h in waiting if self._read_status(h).get("phase") not in phases}
            if time.monotonic() > deadline:
                raise MissionError(f"aircraft not started after {START_TIMEOUT_S:g} s: "
                                   f"{', '.join(sorted(waiting))}")
            time.sleep(0.05)

    def _read_status(self, hostname: str) -> dict[str, Any]:
        # Not written yet, or the child is gone: keep the last one read.
        with contextlib.suppress(OSError, ValueError):
            self._status[hostname] = json.loads(self._status_file(hostname).read_text())
        return self._status.get(hostname, {})

    def begin(self, clock: Any) -> float:
        """Share ``clock`` with the children, wait until every aircraft runs; the clock's
        time then, when the mission starts.

        The children build their nodes once they see the clock (a second or more of wall
        time on a loaded host): meanwhile it runs at real time, so restarting it when they
        all run moves no clock back; the aircraft have flown those seconds by then.
        """
        if not isinstance(clock, PublishedClock):
            raise MissionError("a fleet of processes needs a PublishedClock")
        rate = clock.rate
        clock.set_rate(1.0)
        clock.restart()
        clock.publish(self._clock_file)
        self._wait_for_phase({"running", "done"})
        clock.restart()
        clock.set_rate(rate)
        return clock.now()

    def write_configs(self, directory: Path) -> list[Path]:
        ports = {h: self.ports[h].port for h in self.config.hostnames}
        return write_node_configs(self.config, self.world, ports, self.ground.address, directory)

    # -- running ---------------------------------------------------------------------------------

    def start(self) -> None:
        """Nothing to do: the aircraft started with the clock (:meth:`begin`)."""

    def failure(self) -> str | None:
        """Why the fleet cannot go on (a child exited), or None."""
        if self._stopping:
            return None
        for name, child in self._children.items():
            code = child.poll()
            if code is not None:
                return f"{name} exited with status {code}: {self._tail(name)}"
        return None

    def follow(self) -> dict[str, FlightState]:
        """The aircraft as their status files say; moves their radios there."""
        for hostname in self.config.hostnames:
            doc = self._read_status(hostname)
            sim = doc.get("sim")
            if sim is not None:
                self._states[hostname] = FlightState(doc["time"], sim["x"], sim["y"],
                                                     sim["psi"], 0.0)
        positions = {h: self._metres((s.x, s.y)) for h, s in self._states.items()}
        write_status(self._positions, positions)
        return dict(self._states)

    def backlog_ages(self, now: float) -> list[float]:
        return [float(self._status.get(h, {}).get("backlog_age", 0.0))
                for h in self.config.hostnames]

    def plan_progress(self, hostname: str) -> tuple[int, int | None]:
        doc = self._status.get(hostname, {})
        return int(doc.get("plans_received", 0)), doc.get("last_round")

    def stop(self) -> None:
        """Stop the aircraft (SIGTERM: each writes its final status) and read what they flew."""
        if self._stopping:
            return
        self._stopping = True
        aircraft = [self._children[h] for h in self.config.hostnames if h in self._children]
        for child in aircraft:
            if child.poll() is None:
                child.send_signal(signal.SIGTERM)
        _wait_all(aircraft, STOP_TIMEOUT_S)
        for hostname in self.config.hostnames:
            self._read_status(hostname)

    def close(self) -> None:
        """Stop everything still running (the mesh last)."""
        self.stop()
        children = list(self._children.values())
        for child in children:
            if child.poll() is None:
                child.send_signal(signal.SIGTERM)
        _wait_all(children, STOP_TIMEOUT_S)
        for child in children:
            if child.stdout is not None:
                child.stdout.close()

    # -- what was flown --------------------------------------------------------------------------

    def record(self, hostname: str) -> FlightRecord:
        doc = self._status.get(hostname, {})
        flown = doc.get("record") or {}
        trajectory = [FlightState(*row) for row in flown.get("trajectory", [])]
        plans = [ReceivedPlan(p["arrived"], Plan(p["start"], p["dt"], tuple(p["rolls"]),
                                                 p["round_id"]))
                 for p in doc.get("plans", [])]
        guard = flown.get("guard")
        return FlightRecord(trajectory, plans, unix_to_gps,
                            GuardCounts(**guard) if guard else GuardCounts(),
                            flown.get("left_map_at"))

    def trajectories(self) -> dict[str, list[FlightState]]:
        return {h: self.record(h).trajectory for h in self.config.hostnames}


def _wait_all(children: list[subprocess.Popen[bytes]], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    for child in children:
        try:
            child.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            log.warning("process %d did not stop: killing it", child.pid)
            child.kill()
            child.wait()


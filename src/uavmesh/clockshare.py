"""A simulated clock shared by processes on one host, through a small file.

The mission writes its :class:`~uavmesh.clock.ScaledClock`'s anchor (simulated start, the
``time.monotonic()`` reading it was taken at, rate) to a JSON file whenever the rate changes
(:func:`write_clock`); each child process (``uavmesh mesh --clock FILE``, ``uavmesh uav --clock
FILE``) runs a :class:`ClockFollower` that polls the file and re-anchors its own clock. The
monotonic clock is the same for every process of a host, so all of them read one simulated
time; a follower lags a rate change by at most its polling period.
"""

from __future__ import annotations

import json
import logging
import os
import threading
import time
from pathlib import Path

from uavmesh.clock import ScaledClock
from uavmesh.errors import UavmeshError

__all__ = ["ClockFileError", "ClockFollower", "PublishedClock", "read_clock", "write_clock"]

log = logging.getLogger(__name__)

POLL_S = 0.05
"""Wall seconds between two looks at the file."""


class ClockFileError(UavmeshError):
    """The shared clock file is missing or unreadable."""


def write_clock(path: Path, clock: ScaledClock) -> None:
    """Write ``clock``'s anchor to ``path`` atomically (readers never see half a file)."""
    start, origin, rate = clock.anchor
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps({"start": start, "origin": origin, "rate": rate}))
    os.replace(tmp, path)


def read_clock(path: Path) -> tuple[float, float, float]:
    """The anchor in ``path``: ``(start, origin, rate)``."""
    try:
        doc = json.loads(path.read_text())
        return float(doc["start"]), float(doc["origin"]), float(doc["rate"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ClockFileError(f"cannot read the shared clock {path}: {exc}") from exc


class ClockFollower:
    """Keeps a :class:`ScaledClock` on the anchor of a clock file (a daemon thread)."""

    def __init__(self, path: Path, poll_s: float = POLL_S) -> None:
        self.path = path
        self.clock = ScaledClock(1.0)
        self.clock.set_anchor(*read_clock(path))
        self._poll_s = poll_s
        self._mtime = self._stat()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="clock-follower", daemon=True)

    def _stat(self) -> int:
        try:
            return self.path.stat().st_mtime_ns
        except OSError:
            return -1

    def start(self) -> ScaledClock:
        self._thread.start()
        return self.clock

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)

    def _run(self) -> None:
        while not self._stop.wait(self._poll_s):
            mtime = self._stat()
            if mtime == self._mtime:
                continue
            self._mtime = mtime
            try:
                self._apply(*read_clock(self.path))
            except ClockFileError as exc:  # the writer is gone: keep the last rate
                log.warning("%s", exc)

    def _apply(self, start: float, origin: float, rate: float) -> None:
        # A slow-down seen one poll late would step this clock back (by poll x the rate cut):
        # then carry on from the time already read instead; the next speed-up catches up.
        before = self.clock.now()
        self.clock.set_anchor(start, origin, rate)
        if self.clock.now() < before:
            self.clock.set_anchor(before, time.monotonic(), rate)


class PublishedClock(ScaledClock):
    """A :class:`ScaledClock` that, once :meth:`publish`\\ ed, rewrites its clock file at every
    restart and rate change (what the mission's pacer changes)."""

    def __init__(self, rate: float = 1.0, start: float | None = None) -> None:
        self._path: Path | None = None
        super().__init__(rate, start)

    def publish(self, path: Path) -> None:
        self._path = path
        write_clock(path, self)

    def restart(self, start: float | None = None) -> None:
        super().restart(start)
        if self._path is not None:
            write_clock(self._path, self)

    def set_rate(self, rate: float) -> None:
        super().set_rate(rate)
        if self._path is not None:
            write_clock(self._path, self)

"""Per (source, code) receive accounting: drops, duplicates, late frames and the replay window.

``seq`` is one byte per code and wraps; the tracker unwraps it against the highest sequence
seen (a step of 1-127 ahead is new, 0-128 behind is old), so runs of up to 126 lost frames are
counted exactly across wraps (a longer run reads as a sender restart: a resync, no drops).
The GPS time disambiguates what ``seq`` alone cannot:

- a frame whose ``(seq, GPS time)`` was seen is a **duplicate** (mesh retries, or a replay
  inside the window) and is dropped;
- a gap in ``seq`` counts as **drops**; a frame that later fills a gap (reordering) is **late**:
  it is delivered and the drop is taken back. A frame from before the first one seen extends
  the counted range downwards, so drops are always "frames missing between the lowest and
  highest frame received";
- a frame whose ``seq`` went back while its GPS time moved on means the sender restarted: the
  tracker **resyncs** to it without counting drops;
- in strict mode (signing on) a frame older than the window (``replay_window`` seconds behind
  the newest, or older than anything still remembered) is **replayed** and refused.

The receiver assumes GPS time does not decrease along ``seq`` for one code (samples are sent
in order of their stamps).
"""

from __future__ import annotations

from collections import deque
from enum import StrEnum

from uavmesh.link.errors import SessionError

REORDER_WINDOW = 128
"""How far behind the highest sequence a late frame still fills its gap (how long a gap is
kept open)."""


class Verdict(StrEnum):
    FRESH = "fresh"
    LATE = "late"
    DUPLICATE = "duplicate"
    REPLAYED = "replayed"


class SeqTracker:
    """Classifies the data frames of one code from one source; counts what it saw."""

    def __init__(
        self, *, replay_window: float = 60.0, strict: bool = False, memory: int = 1024
    ) -> None:
        if not replay_window > 0 or memory < 1:  # not > 0: NaN too
            raise SessionError("replay_window and memory must be positive")
        self.replay_window = replay_window
        self.strict = strict
        self.memory = memory
        self.drops = 0
        self.duplicates = 0
        self.late = 0
        self.resyncs = 0
        self.forgotten = 0  # remembered frames dropped because ``memory`` was full
        self._started = False
        self._rebase = False
        self._top = 0  # unwrapped index of the highest sequence seen
        self._base = 0  # unwrapped index of the lowest sequence counted
        self._top_time = 0.0
        self._missing: set[int] = set()
        self._seen: set[tuple[int, float]] = set()
        self._order: deque[tuple[float, int]] = deque()
        self._evicted = float("-inf")  # newest GPS time forgotten because memory was full

    def expect_restart(self) -> None:
        """The sender may have restarted: the next new frame re-bases the count (no drops)."""
        if self._started:
            self._rebase = True

    def check(self, seq: int, gps_time: float) -> Verdict:
        """Classify one frame and update the counters; FRESH and LATE frames are to be delivered."""
        if self.strict and self._started and self._too_old(gps_time):
            return Verdict.REPLAYED
        key = (seq, gps_time)
        if key in self._seen:
            self.duplicates += 1
            return Verdict.DUPLICATE
        verdict = self._place(seq, gps_time)
        self._remember(key)
        return verdict

    def _too_old(self, gps_time: float) -> bool:
        return gps_time < self._top_time - self.replay_window or gps_time <= self._evicted

    def _place(self, seq: int, gps_time: float) -> Verdict:
        if not self._started or self._rebase:
            self.resyncs += self._rebase
            self._start(seq, gps_time)
            return Verdict.FRESH
        delta = (seq - self._top + 128) % 256 - 128
        index = self._top + delta
        if delta > 0:
            self._advance(index, gps_time)
            return Verdict.FRESH
        if gps_time > self._top_time:  # seq went back while time moved on: sender restarted
            self.resyncs += 1
            self._start(seq, gps_time)
            return Verdict.FRESH
        if index in self._missing and index >= self._top - REORDER_WINDOW:
            self._missing.discard(index)
            self.drops -= 1
        elif index < self._base and index >= self._top - REORDER_WINDOW:
            self._missing.update(range(index + 1, self._base))
            self.drops += self._base - index - 1
            self._base = index
        self.late += 1
        return Verdict.LATE

    def _start(self, seq: int, gps_time: float) -> None:
        self._started, self._rebase = True, False
        self._top = self._base = seq
        self._top_time = gps_time
        self._missing.clear()

    def _advance(self, index: int, gps_time: float) -> None:
        self.drops += index - self._top - 1
        self._missing.update(range(self._top + 1, index))
        self._top, self._top_time = index, gps_time
        if len(self._missing) > 2 * REORDER_WINDOW:
            floor = index - REORDER_WINDOW
            self._missing = {i for i in self._missing if i >= floor}

    def _remember(self, key: tuple[int, float]) -> None:
        self._seen.add(key)
        self._order.append((key[1], key[0]))
        horizon = self._top_time - self.replay_window
        while self._order and (len(self._order) > self.memory or self._order[0][0] < horizon):
            gps_time, seq = self._order.popleft()
            self._seen.discard((seq, gps_time))
            if gps_time >= horizon:
                self._evicted = max(self._evicted, gps_time)
                self.forgotten += 1

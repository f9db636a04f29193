"""Replay a capture into a store at full speed, exactly as if it were arriving live.

Every frame runs through a fresh receiver session whose clock reads the frame's receive time,
so registrations, rate-limited replies, restart detection and the replay window behave as
they did live; the replies are computed and discarded. Bad capture lines are counted,
logged with their line number and skipped. :class:`ReplayResult` says, while the replay runs,
through which capture line every sample is committed (``committed_line``), so a progress
report can tell an operator what survived a kill.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uavmesh.clock import Clock, ManualClock
from uavmesh.ground.capture import CapturedFrame, CaptureReader
from uavmesh.ground.ingest import Ingestor
from uavmesh.ground.store import Store
from uavmesh.ground.writer import MAX_DELAY_S, MAX_ROWS, BatchWriter, Commit
from uavmesh.link.endpoint import LinkEndpoint
from uavmesh.link.limits import SessionLimits
from uavmesh.link.receiver import ReceiverSession
from uavmesh.link.signing import Signer

log = logging.getLogger(__name__)

REPLAY_ADDRESS = 0
"""The station's own address during a replay (it only tags replies, which are discarded)."""


@dataclass
class ReplayResult:
    """What a replay did (updated while it runs).

    ``line``: the capture line being ingested; ``ingested_line``: the last line fully
    ingested; ``committed_line``: every sample of the lines up to it is committed;
    ``committed_samples``: how many samples are committed.
    """

    frames: int = 0
    bad_lines: int = 0
    samples: int = 0
    commits: int = 0
    seconds: float = 0.0
    outcomes: Counter[str] = field(default_factory=Counter)
    line: int = 0
    ingested_line: int = 0
    committed_line: int = 0
    committed_samples: int = 0

    @property
    def frames_per_second(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else 0.0


class _CommittedLines:
    """Pairs each batch handed to the committer with the capture line it ends at.

    Batches are committed in hand-off order, but the committer thread may report a commit
    before the ingest thread has noted its hand-off; ``owed`` settles that race.
    """

    def __init__(self, result: ReplayResult) -> None:
        self.result = result
        self._lines: deque[int] = deque()
        self._owed = 0
        self._lock = threading.Lock()

    def handed_off(self) -> None:
        with self._lock:
            if self._owed:
                self._owed -= 1
                self.result.committed_line = self.result.line
            else:
                self._lines.append(self.result.line)

    def committed(self, commit: Commit) -> None:
        with self._lock:
            if self._lines:
                self.result.committed_line = self._lines.popleft()
            else:
                self._owed += 1
            self.result.commits = commit.number
            self.result.committed_samples = commit.total_samples


def make_ingestor(
    store: Store, typestore: Any, clock: Clock, *, signer: Signer | None = None,
    address: int | None = None, max_payload: int = 256, max_rows: int = MAX_ROWS,
    max_delay: float = MAX_DELAY_S, on_commit: Callable[[Commit], None] | None = None,
    limits: SessionLimits | None = None,
) -> Ingestor:
    """A receiver session, endpoint and batch writer on ``store``, wired into one ingestor."""
    session = ReceiverSession(typestore, clock, max_payload=max_payload, signer=signer,
                            address=address, limits=limits)
    writer = BatchWriter(store, max_rows=max_rows, max_delay=max_delay, on_commit=on_commit)
    return Ingestor(LinkEndpoint(session, signer=signer), writer)


def replay_frames(frames: Iterable[CapturedFrame], ingestor: Ingestor, clock: ManualClock,
                  result: ReplayResult) -> None:
    """Feed ``frames`` through ``ingestor`` with ``clock`` following their receive times."""
    for item in frames:
        result.line = item.line
        if item.t > clock.now():
            clock.set(item.t)
        results = ingestor.receive(item.src, item.frame, item.t)
        result.frames += 1
        result.samples += sum(r.sample is not None for r in results)
        result.ingested_line = item.line


def replay_capture(
    path: Path, store: Store, typestore: Any, *, signer: Signer | None = None,
    max_payload: int = 256, max_rows: int = MAX_ROWS, max_delay: float = MAX_DELAY_S,
    on_commit: Callable[[Commit], None] | None = None, limits: SessionLimits | None = None,
    result: ReplayResult | None = None,
) -> ReplayResult:
    """Ingest the capture at ``path`` into ``store``; the last batch is committed on return.

    ``limits`` bound the session as live (the age checks judge each frame against its
    recorded receive time); the store's replay marks are not applied: a replay re-ingests.
    ``result`` (a fresh one if None) is updated as the replay goes, so a caller that is
    interrupted still knows what was committed.
    """
    result = result if result is not None else ReplayResult()
    clock = ManualClock(float("-inf"))
    lines = _CommittedLines(result)

    def committed(commit: Commit) -> None:
        lines.committed(commit)
        if on_commit is not None:
            on_commit(commit)

    ingestor = make_ingestor(
        store, typestore, clock, signer=signer, address=REPLAY_ADDRESS if signer else None,
        max_payload=max_payload, max_rows=max_rows, max_delay=max_delay, on_commit=committed,
        limits=limits,
    )
    ingestor.writer.on_handoff = lines.handed_off
    reader = CaptureReader(path)
    started = time.perf_counter()
    try:
        replay_frames(reader, ingestor, clock, result)
    finally:
        result.line = result.ingested_line  # an interrupted frame's sample may be missing
        ingestor.close()
        result.seconds = time.perf_counter() - started
        result.bad_lines = reader.bad_lines
        result.outcomes = ingestor.outcomes
        if ingestor.writer.lost == 0:  # the closing commit covered every line read
            result.committed_line = max(result.committed_line, result.ingested_line)
    log.info("replayed %s: %d frames, %d samples, %d bad lines in %.2f s", path, result.frames,
             result.samples, result.bad_lines, result.seconds)
    return result

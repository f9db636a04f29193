"""Replay a capture into a store at full speed, exactly as if it were arriving live.

Every frame runs through a fresh receiver session whose clock reads the frame's receive time,
so registrations, rate-limited replies, restart detection and the replay window behave as
they did live; the replies are computed and discarded. Bad capture lines are counted,
logged with their line number and skipped.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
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
    """What a replay did."""

    frames: int = 0
    bad_lines: int = 0
    samples: int = 0
    commits: int = 0
    seconds: float = 0.0
    outcomes: Counter[str] = field(default_factory=Counter)

    @property
    def frames_per_second(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else 0.0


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
        if item.t > clock.now():
            clock.set(item.t)
        results = ingestor.receive(item.src, item.frame, item.t)
        result.frames += 1
        result.samples += sum(r.sample is not None for r in results)


def replay_capture(
    path: Path, store: Store, typestore: Any, *, signer: Signer | None = None,
    max_payload: int = 256, max_rows: int = MAX_ROWS, max_delay: float = MAX_DELAY_S,
    on_commit: Callable[[Commit], None] | None = None, limits: SessionLimits | None = None,
) -> ReplayResult:
    """Ingest the capture at ``path`` into ``store``; the last batch is committed on return.

    ``limits`` bound the session as live (the age checks judge each frame against its
    recorded receive time); the store's replay marks are not applied: a replay re-ingests.
    """
    result = ReplayResult()
    clock = ManualClock(float("-inf"))

    def committed(commit: Commit) -> None:
        result.commits = commit.number
        if on_commit is not None:
            on_commit(commit)

    ingestor = make_ingestor(
        store, typestore, clock, signer=signer, address=REPLAY_ADDRESS if signer else None,
        max_payload=max_payload, max_rows=max_rows, max_delay=max_delay, on_commit=committed,
        limits=limits,
    )
    reader = CaptureReader(path)
    started = time.perf_counter()
    try:
        replay_frames(reader, ingestor, clock, result)
    finally:
        ingestor.close()
        result.seconds = time.perf_counter() - started
        result.bad_lines = reader.bad_lines
        result.outcomes = ingestor.outcomes
    log.info("replayed %s: %d frames, %d samples, %d bad lines in %.2f s", path, result.frames,
             result.samples, result.bad_lines, result.seconds)
    return result

"""The receiver session's per-source state: bounded, idlest evicted first, counters kept.

:class:`SourceTable` holds a :class:`SourceState` for each source whose hostname was accepted,
at most ``max_sources`` of them, in order of last activity. Sources without a registered
sensor expire after ``unregistered_ttl`` idle seconds and are evicted first; a full table
then evicts its idlest source. Nothing is lost from the counters: an evicted source's frames
fold into the :attr:`SourceTable.strangers` bucket (which also counts every frame from a
source without state), its codes' counters into that bucket's ``retired`` totals.

Per code, :class:`CodeState` carries its counters across re-registrations: a code that
re-registers, a topic that moves to another code and a hostname change keep what was counted.
"""

from __future__ import annotations

from collections import Counter, OrderedDict
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

from uavmesh.codec import Layout
from uavmesh.link.frames import format_address
from uavmesh.link.limits import SessionLimits, TokenBucket
from uavmesh.link.tracker import SeqTracker

STRANGERS = -1
"""The address of the bucket that counts frames from sources without state."""


@dataclass(frozen=True)
class Registration:
    """One registered sensor of one source."""

    code: int
    topic: str
    type_name: str
    layout: Layout = field(repr=False, compare=False)

    @property
    def digest_hex(self) -> str:
        return self.layout.digest_hex


@dataclass(frozen=True)
class CodeStats:
    code: int
    topic: str
    type_name: str
    frames: int  # data frames received for this code, all of them
    samples: int  # delivered (fresh + late)
    drops: int
    duplicates: int
    late: int
    resyncs: int
    bad: Mapping[str, int]  # per-code rejections: bad length, replayed, stale, ahead


@dataclass(frozen=True)
class SourceStats:
    address: int
    hostname: str | None
    frames: int  # every payload received from this address
    bad: Mapping[str, int]  # every bad frame from this address, by reason
    unknown_source: int  # frames answered (or answerable) with '3'
    unknown_code: Mapping[int, int]  # data frames for unregistered codes, by code
    codes: Mapping[int, CodeStats]
    retired: CodeStats | None = None  # codes forgotten (evicted, hostname changed): totals


@dataclass
class Tally:
    """Data-frame counters, summed over registrations."""

    frames: int = 0
    samples: int = 0
    drops: int = 0
    duplicates: int = 0
    late: int = 0
    resyncs: int = 0
    bad: Counter[str] = field(default_factory=Counter)
    forgotten: int = 0  # duplicate-memory entries dropped (a guard counter, not a CodeStats one)

    def add(self, other: Tally) -> None:
        self.frames += other.frames
        self.samples += other.samples
        self.drops += other.drops
        self.duplicates += other.duplicates
        self.late += other.late
        self.resyncs += other.resyncs
        self.bad.update(other.bad)
        self.forgotten += other.forgotten

    def stats(self, code: int, topic: str, type_name: str) -> CodeStats:
        return CodeStats(code, topic, type_name, self.frames, self.samples, self.drops,
                         self.duplicates, self.late, self.resyncs, dict(self.bad))


@dataclass
class CodeState:
    """One registered code; ``base`` holds what earlier registrations of it counted."""

    registration: Registration
    tracker: SeqTracker
    frames: int = 0
    samples: int = 0
    bad: Counter[str] = field(default_factory=Counter)
    last_rx: float = float("-inf")
    base: Tally = field(default_factory=Tally)

    def tally(self) -> Tally:
        t = self.tracker
        own = Tally(self.frames, self.samples, t.drops, t.duplicates, t.late, t.resyncs,
                    Counter(self.bad), t.forgotten)
        own.add(self.base)
        return own

    def stats(self) -> CodeStats:
        reg = self.registration
        return self.tally().stats(reg.code, reg.topic, reg.type_name)


@dataclass
class SourceState:
    address: int
    hostname: str | None = None
    codes: dict[int, CodeState] = field(default_factory=dict)
    frames: int = 0
    bad: Counter[str] = field(default_factory=Counter)
    unknown_source: int = 0
    unknown_code: Counter[int] = field(default_factory=Counter)
    logged: set[str] = field(default_factory=set)
    history: dict[int, Tally] = field(default_factory=dict)  # codes no longer registered
    retired: Tally = field(default_factory=Tally)  # counters of sources absorbed (strangers)
    last_seen: float = float("-inf")
    refusals: TokenBucket | None = None

    def name(self) -> str:
        if self.address == STRANGERS:
            return "unregistered sources"
        address = format_address(self.address)
        return f"{self.hostname} [{address}]" if self.hostname else f"[{address}]"

    def retire(self, code: CodeState) -> None:
        """Forget ``code`` but keep its counters, for the code's next registration."""
        self.history[code.registration.code] = code.tally()

    def revive(self, code: int) -> Tally:
        """What code ``code`` counted before (its new registration goes on from there)."""
        return self.history.pop(code, None) or Tally()

    def totals(self) -> Tally:
        """Every data-frame counter of this source, registered codes or not."""
        total = self._unregistered_totals()
        for code in self.codes.values():
            total.add(code.tally())
        return total

    def _unregistered_totals(self) -> Tally:
        total = Tally()
        total.add(self.retired)
        for tally in self.history.values():
            total.add(tally)
        return total

    def absorb(self, other: SourceState) -> None:
        """Take over an evicted source's counters (the strangers bucket does)."""
        self.frames += other.frames
        self.unknown_source += other.unknown_source
        if other.bad:  # most evicted sources sent a hostname only: keep eviction cheap
            self.bad.update(other.bad)
        if other.unknown_code:
            self.unknown_code.update(other.unknown_code)
        if other.codes or other.history or other.retired.frames:
            self.retired.add(other.totals())

    def stats(self) -> SourceStats:
        old = self._unregistered_totals()
        retired = old.stats(0, "*", "") if old.frames else None
        return SourceStats(
            self.address, self.hostname, self.frames, dict(self.bad), self.unknown_source,
            dict(self.unknown_code), {c: e.stats() for c, e in self.codes.items()}, retired,
        )


class SourceTable:
    """Sources with state, in order of last activity; see the module docstring."""

    def __init__(self, limits: SessionLimits) -> None:
        self.limits = limits
        self.strangers = SourceState(STRANGERS)
        self.evicted = 0
        self.expired = 0
        self._unregistered: OrderedDict[int, SourceState] = OrderedDict()
        self._registered: OrderedDict[int, SourceState] = OrderedDict()
        self._by_hostname: dict[str, dict[int, None]] = {}

    def __len__(self) -> int:
        return len(self._unregistered) + len(self._registered)

    def __iter__(self) -> Iterator[SourceState]:
        yield from self._unregistered.values()
        yield from self._registered.values()

    def get(self, address: int) -> SourceState | None:
        found = self._registered.get(address)
        return found if found is not None else self._unregistered.get(address)

    def add(self, address: int, now: float) -> SourceState:
        """A new source (its hostname was accepted), making room first."""
        self._expire(now)
        while len(self) >= self.limits.max_sources:
            table = self._unregistered or self._registered
            _address, idlest = table.popitem(last=False)
            self._drop(idlest)
            self.evicted += 1
        source = self._unregistered[address] = SourceState(address, last_seen=now)
        return source

    def touch(self, source: SourceState, now: float) -> None:
        """``source`` was active: it becomes the least idle."""
        source.last_seen = now
        table = self._registered if source.codes else self._unregistered
        if source.address in table:
            table.move_to_end(source.address)
        else:  # it gained its first code or lost its last one
            other = self._unregistered if source.codes else self._registered
            other.pop(source.address, None)
            table[source.address] = source

    def set_hostname(self, source: SourceState, hostname: str) -> None:
        if source.hostname is not None:
            self._unindex(source)
        source.hostname = hostname
        self._by_hostname.setdefault(hostname, {})[source.address] = None

    def addresses_of(self, hostname: str) -> list[int]:
        """The addresses that registered ``hostname``, oldest registration first."""
        return list(self._by_hostname.get(hostname, ()))

    def _expire(self, now: float) -> None:
        horizon = now - self.limits.unregistered_ttl
        while self._unregistered:
            source = next(iter(self._unregistered.values()))
            if source.last_seen > horizon:
                return
            self._unregistered.popitem(last=False)
            self._drop(source)
            self.expired += 1

    def _drop(self, source: SourceState) -> None:
        self._unindex(source)
        self.strangers.absorb(source)

    def _unindex(self, source: SourceState) -> None:
        if source.hostname is None:
            return
        addresses = self._by_hostname.get(source.hostname)
        if addresses is not None:
            addresses.pop(source.address, None)
            if not addresses:
                del self._by_hostname[source.hostname]

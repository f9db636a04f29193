"""The receiver role (docs/wire-format.md, session rules): what a ground station does with frames.

Pure and clock-injected: feed it every received payload with :meth:`ReceiverSession.receive`
(or decoded frames with :meth:`~ReceiverSession.handle`); each call returns a :class:`Received`
with at most one :class:`Sample` to store and the reply frames to send back to the source.

Per source address it keeps the hostname and the table ``code -> Registration(type, topic,
layout)``. A spec is acknowledged only when the ground compiles the same layout (same digest,
same ``max_payload`` and signing trailer); a mismatch is refused with a warning naming both
digests. Data from an unknown address is answered with ``3``, data for an unknown code with
``1,<code>`` (each at most once per ``reply_interval`` per source and code), so after a
restart of either side the pair re-registers by itself.

A hostile neighbour cannot lock the table (:mod:`uavmesh.link.limits`): a source gets state
only with an accepted hostname frame (verified, when signing is on), every table is bounded
and evicts its idlest entry, refused specs are rate-limited per source, and an unknown type
name costs a lookup (:mod:`uavmesh.link.refusals`). With signing on, data whose GPS time is
too far from its receive time (``max_age`` / ``max_ahead``) or not newer than a restored mark
(:meth:`ReceiverSession.restore_marks`: what the store accepted before a restart) is refused.

Counters per source and code: frames, samples, drops (seq gaps, wrap-aware), duplicates
(dropped), late (reordered) frames, resyncs (sender restarts) and bad frames by reason; they
survive re-registrations (:mod:`uavmesh.link.sources`).

A UAV runs this same class for its downlink (plans from the ground); see
:mod:`uavmesh.link.endpoint`.
"""

from __future__ import annotations

import dataclasses
import logging
from collections import OrderedDict
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any

from uavmesh.clock import Clock
from uavmesh.codec import SIGNATURE_SIZE, Layout
from uavmesh.link.errors import SessionError
from uavmesh.link.frames import (
    AckFrame,
    BadFrame,
    DataFrame,
    Frame,
    HostnameFrame,
    Reason,
    SpecFrame,
    UnknownHostnameFrame,
    UnknownSensorFrame,
    decode,
    encode,
    format_address,
)
from uavmesh.link.limits import GuardStats, SessionLimits, TokenBucket
from uavmesh.link.marks import ReplayGuard
from uavmesh.link.packing import Unpacker
from uavmesh.link.refusals import TypeResolver
from uavmesh.link.signing import Signer
from uavmesh.link.sources import (
    CodeState,
    CodeStats,
    Registration,
    SourceState,
    SourceStats,
    SourceTable,
)
from uavmesh.link.tracker import SeqTracker, Verdict

if TYPE_CHECKING:
    from collections.abc import Mapping

    from rosbags.typesys.store import Typestore

__all__ = ["CodeStats", "Outcome", "Received", "ReceiverSession", "Registration", "Sample",
           "SourceStats"]

log = logging.getLogger(__name__)


class Outcome(StrEnum):
    """What a received frame did."""

    SAMPLE = "sample"  # a data frame to store: Received.sample is set
    DUPLICATE = "duplicate"  # a data frame seen before: dropped, counted
    BAD = "bad"  # not a valid frame, or invalid for its code: dropped, counted
    REGISTERED = "registered"  # a spec accepted: an ack is in the replies
    REFUSED = "refused"  # a spec or hostname refused (digest mismatch, unknown type, allow-list)
    HOSTNAME = "hostname"  # a hostname frame recorded
    UNKNOWN_SOURCE = "unknown source"  # spec/data from an address without hostname: '3' replied
    UNKNOWN_CODE = "unknown code"  # data for an unregistered code: '1,<code>' replied
    CONTROL = "control"  # ack / unknown-sensor / unknown-hostname: for the sender role
    IGNORED = "ignored"  # dropped unhandled, counted: outside the allow-list, rate-limited


@dataclass(frozen=True)
class Sample:
    """One received, decoded-on-demand sample: everything the ground station stores a row from.

    ``rx_time`` is the session clock's reading (or what the caller passed) at reception;
    :attr:`delay` is ``rx_time - gps_time``, meaningful when that clock runs on GPS time.
    """

    source: int
    hostname: str
    code: int
    topic: str
    type_name: str
    layout: Layout = field(repr=False, compare=False)
    seq: int
    gps_time: float
    rx_time: float
    payload: bytes = field(repr=False)
    late: bool = False

    @property
    def delay(self) -> float:
        return self.rx_time - self.gps_time

    def fields(self) -> dict[str, Any]:
        """``{dotted field name: value}``, e.g. ``{"pressure": 1013.25, ...}``."""
        return self.layout.unpack_dict(self.payload)

    def message(self) -> Any:
        """The rebuilt message object (``header.stamp`` from the GPS time)."""
        return self.layout.unpack(self.payload, self.gps_time)


@dataclass(frozen=True)
class Received:
    """The result of one received payload: what it was, what to store, what to send back."""

    frame: Frame | BadFrame
    outcome: Outcome
    sample: Sample | None = None
    replies: tuple[bytes, ...] = ()


@dataclass
class _Counts:
    rate_limited: int = 0
    not_allowed: int = 0
    evicted_codes: int = 0
    evicted_replies: int = 0
    logged: OrderedDict[Any, None] = field(default_factory=OrderedDict)


class ReceiverSession:
    """The receiver state machine for every source that sends to us.

    ``typestore`` resolves and compiles message types (:func:`uavmesh.msgs.load_typestore`);
    ``address`` is our own radio address (needed with ``signer``: replies are signed);
    ``limits`` bounds every table (``max_sources``, when given, overrides its field).
    """

    def __init__(
        self,
        typestore: Typestore,
        clock: Clock,
        *,
        max_payload: int = 256,
        signer: Signer | None = None,
        address: int | None = None,
        replay_window: float = 60.0,
        reply_interval: float = 0.5,
        restart_silence: float = 2.0,
        max_sources: int | None = None,
        limits: SessionLimits | None = None,
    ) -> None:
        if signer is not None and address is None:
            raise SessionError("a signed session needs its own radio address")
        if not replay_window > 0:  # here, not from the tracker of the first spec frame
            raise SessionError(f"replay_window must be positive, got {replay_window}")
        limits = limits if limits is not None else SessionLimits()
        if max_sources is not None:
            limits = dataclasses.replace(limits, max_sources=max_sources)
        self._clock = clock
        self.max_payload = max_payload
        self.signer = signer
        self.address = address
        self.replay_window = replay_window
        self.reply_interval = reply_interval
        self.restart_silence = restart_silence
        self.limits = limits
        self._table = SourceTable(limits)
        self._types = TypeResolver(typestore, max_payload, self.trailer, limits.max_refused_names)
        self._last_reply: OrderedDict[tuple[int, int], float] = OrderedDict()
        self._replay = ReplayGuard(limits)
        self._counts = _Counts()
        self.unpacker = Unpacker()

    @property
    def max_sources(self) -> int:
        return self.limits.max_sources

    @property
    def trailer(self) -> int:
        return SIGNATURE_SIZE if self.signer is not None else 0

    # -- queries -------------------------------------------------------------------------

    def hostname(self, address: int) -> str | None:
        source = self._table.get(address)
        return source.hostname if source else None

    def address_of(self, hostname: str) -> int | None:
        """The address that registered ``hostname`` (the most recent one if several did)."""
        found = self._table.addresses_of(hostname)
        return found[-1] if found else None

    def registrations(self, address: int) -> dict[int, Registration]:
        source = self._table.get(address)
        return {c: e.registration for c, e in source.codes.items()} if source else {}

    def stats(self) -> dict[int, SourceStats]:
        """Counters per source address with state (see :meth:`stranger_stats` for the rest)."""
        return {s.address: s.stats() for s in self._table}

    def stranger_stats(self) -> SourceStats:
        """Frames from sources without state (no accepted hostname yet, or evicted since)."""
        return self._table.strangers.stats()

    def guard_stats(self) -> GuardStats:
        """What the bounds and checks evicted or refused (:class:`~uavmesh.link.GuardStats`)."""
        c, table = self._counts, self._table
        forgotten = sum(s.totals().forgotten for s in (*table, table.strangers))
        return GuardStats(table.evicted, table.expired, c.evicted_codes, forgotten,
                          self._types.evicted, c.evicted_replies, c.rate_limited,
                          c.not_allowed, self._replay.restored)

    def restore_marks(self, marks: Mapping[tuple[int, int], tuple[float, int]]) -> None:
        """The newest accepted ``(GPS time, seq)`` per ``(address, code)`` before a restart:
        with signing on, data not newer than its mark is refused as replayed."""
        self._replay.restore(marks)

    # -- receiving -----------------------------------------------------------------------

    def receive(self, source: int, raw: bytes, rx_time: float | None = None) -> Received:
        """Decode (and verify) one frame from ``source`` and act on it (a packed payload is
        one bad frame here: radio payloads go to :meth:`receive_payload`)."""
        return self.handle(source, decode(raw, source=source, signer=self.signer), rx_time)

    def receive_payload(
        self, source: int, raw: bytes, rx_time: float | None = None
    ) -> list[Received]:
        """Decode (and verify) one radio payload from ``source``, a lone frame or several
        packed data frames (:mod:`uavmesh.link.packing`); one :class:`Received` per frame."""
        frame = decode(raw, source=source, signer=self.signer)
        return self.handle_payload(source, frame, rx_time)

    def handle_payload(
        self, source: int, frame: Frame | BadFrame, rx_time: float | None = None
    ) -> list[Received]:
        """:meth:`handle` for every frame packed in a decoded payload."""
        sizes = self.registrations(source)

        def payload_size(code: int) -> int | None:
            reg = sizes.get(code)
            return None if reg is None else reg.layout.size

        parts = self.unpacker.split(source, frame, payload_size)
        return [self.handle(source, part, rx_time) for part in parts]

    def handle(
        self, source: int, frame: Frame | BadFrame, rx_time: float | None = None
    ) -> Received:
        """Act on one decoded frame from ``source``; ``rx_time`` defaults to the clock."""
        if not self.limits.allows_address(source):
            self._counts.not_allowed += 1
            return Received(frame, Outcome.IGNORED)
        entry = self._table.get(source)
        if entry is None:
            return self._from_stranger(source, frame)
        entry.frames += 1
        if isinstance(frame, BadFrame):
            return self._bad(entry, None, frame, source)
        now = self._clock.now()
        if isinstance(frame, DataFrame):
            result = self._on_data(entry, frame, now if rx_time is None else rx_time, now)
        elif isinstance(frame, SpecFrame):
            result = self._on_spec(entry, frame, now)
        elif isinstance(frame, HostnameFrame):
            result = self._on_hostname(entry, frame)
        else:
            result = Received(frame, Outcome.CONTROL)
        self._table.touch(entry, now)
        return result

    def _from_stranger(self, address: int, frame: Frame | BadFrame) -> Received:
        """A frame from a source without state: only an accepted hostname creates some."""
        strangers = self._table.strangers
        if isinstance(frame, HostnameFrame):
            if not self.limits.allows_hostname(frame.hostname):
                strangers.frames += 1
                return self._not_allowed(address, frame)
            entry = self._table.add(address, self._clock.now())
            entry.frames += 1
            return self._accept_hostname(entry, frame)
        strangers.frames += 1
        if isinstance(frame, BadFrame):
            return self._bad(strangers, None, frame, address)
        if isinstance(frame, (DataFrame, SpecFrame)):
            strangers.unknown_source += 1
            reply = self._reply_once(address, UnknownHostnameFrame())
            return Received(frame, Outcome.UNKNOWN_SOURCE, replies=reply)
        return Received(frame, Outcome.CONTROL)

    def _not_allowed(self, address: int, frame: HostnameFrame) -> Received:
        """A hostname outside the allow-list: refused (logged once per name), then ignored."""
        self._counts.not_allowed += 1
        if not self._first_time(("hostname", frame.hostname)):
            return Received(frame, Outcome.IGNORED)
        log.warning("refusing hostname %r from [%s]: not in the fleet allow-list",
                    frame.hostname, format_address(address))
        return Received(frame, Outcome.REFUSED)

    def _first_time(self, key: Any) -> bool:
        """Whether ``key`` is new to the bounded memory of what was logged (and remember it)."""
        logged = self._counts.logged
        if key in logged:
            logged.move_to_end(key)
            return False
        if len(logged) >= self.limits.max_reply_memory:
            logged.popitem(last=False)
        logged[key] = None
        return True

    def _bad(self, source: SourceState, code: CodeState | None, bad: BadFrame,
             address: int) -> Received:
        source.bad[bad.reason] += 1
        if code is not None:
            code.bad[bad.reason] += 1
        name = source.name() if source.address == address else (
            f"[{format_address(address)}] (no accepted hostname)")
        if bad.reason not in source.logged:
            source.logged.add(bad.reason)
            log.warning("bad frame from %s: %s (further ones logged at debug level)", name, bad)
        else:
            log.debug("bad frame from %s: %s", name, bad)
        return Received(bad, Outcome.BAD)

    # -- data ----------------------------------------------------------------------------

    def _on_data(self, source: SourceState, frame: DataFrame, rx_time: float,
                 now: float) -> Received:
        if source.hostname is None:
            source.unknown_source += 1
            return Received(frame, Outcome.UNKNOWN_SOURCE,
                            replies=self._reply_once(source.address, UnknownHostnameFrame()))
        code = source.codes.get(frame.code)
        if code is None:
            source.unknown_code[frame.code] += 1
            reply = self._reply_once(source.address, UnknownSensorFrame(frame.code))
            return Received(frame, Outcome.UNKNOWN_CODE, replies=reply)
        code.frames += 1
        code.last_rx = now
        reg = code.registration
        if len(frame.payload) != reg.layout.size:
            bad = BadFrame(Reason.BAD_LENGTH, f"code {frame.code} ({reg.topic}): payload of"
                           f" {len(frame.payload)} bytes, layout has {reg.layout.size}")
            return self._bad(source, code, bad, source.address)
        if self.signer is not None:
            refused = self._replay.check(source.address, frame, rx_time)
            if refused is not None:
                return self._bad(source, code, refused, source.address)
        verdict = code.tracker.check(frame.seq, frame.gps_time)
        if verdict is Verdict.REPLAYED:
            bad = BadFrame(Reason.REPLAYED, f"code {frame.code} seq {frame.seq} GPS time"
                           f" {frame.gps_time} is outside the replay window")
            return self._bad(source, code, bad, source.address)
        if verdict is Verdict.DUPLICATE:
            return Received(frame, Outcome.DUPLICATE)
        code.samples += 1
        sample = Sample(
            source.address, source.hostname, frame.code, reg.topic, reg.type_name, reg.layout,
            frame.seq, frame.gps_time, rx_time, frame.payload, late=verdict is Verdict.LATE,
        )
        return Received(frame, Outcome.SAMPLE, sample=sample)

    def _reply_once(
        self, address: int, frame: UnknownSensorFrame | UnknownHostnameFrame
    ) -> tuple[bytes, ...]:
        """``frame`` unless the same one went to ``address`` less than ``reply_interval`` ago
        (a burst of in-flight data frames gets one answer)."""
        now = self._clock.now()
        key = (address, frame.code if isinstance(frame, UnknownSensorFrame) else -1)
        memory = self._last_reply
        if now - memory.get(key, float("-inf")) < self.reply_interval:
            return ()
        memory.pop(key, None)
        if len(memory) >= self.limits.max_reply_memory:
            memory.popitem(last=False)
            self._counts.evicted_replies += 1
        memory[key] = now
        return (self._wire(frame),)

    # -- registration --------------------------------------------------------------------

    def _on_hostname(self, source: SourceState, frame: HostnameFrame) -> Received:
        old = source.hostname
        if old == frame.hostname:
            self._maybe_restarted(source)
            return Received(frame, Outcome.HOSTNAME)
        if not self.limits.allows_hostname(frame.hostname):
            return self._not_allowed(source.address, frame)
        if old is not None:
            log.warning("%s now calls itself %r; forgetting its %d sensors", source.name(),
                        frame.hostname, len(source.codes))
            for code in source.codes.values():
                source.retire(code)
            source.codes.clear()
        return self._accept_hostname(source, frame)

    def _accept_hostname(self, source: SourceState, frame: HostnameFrame) -> Received:
        others = [format_address(a) for a in self._table.addresses_of(frame.hostname)
                  if a != source.address]
        if others:
            log.warning("hostname %r of [%s] is also used by %s", frame.hostname,
                        format_address(source.address), ", ".join(others[:5]))
        self._table.set_hostname(source, frame.hostname)
        log.info("registered hostname %s", source.name())
        return Received(frame, Outcome.HOSTNAME)

    def _maybe_restarted(self, source: SourceState) -> None:
        """A known hostname again: if its codes have been silent, the sender likely restarted
        (its seq starts over), so each code's count re-bases instead of counting a gap."""
        now = self._clock.now()
        for code in source.codes.values():
            if now - code.last_rx >= self.restart_silence:
                code.tracker.expect_restart()

    def _on_spec(self, source: SourceState, frame: SpecFrame, now: float) -> Received:
        if source.hostname is None:
            source.unknown_source += 1
            return Received(frame, Outcome.UNKNOWN_SOURCE,
                            replies=self._reply_once(source.address, UnknownHostnameFrame()))
        layout = self._layout_for(frame, now)
        if isinstance(layout, str):
            return self._refuse(source, frame, layout, now)
        current = source.codes.get(frame.code)
        if current is None or not _same(current.registration, frame, layout):
            self._register(source, frame, layout)
        return Received(frame, Outcome.REGISTERED, replies=(self._wire(AckFrame(frame.code)),))

    def _register(self, source: SourceState, frame: SpecFrame, layout: Layout) -> None:
        for code, entry in list(source.codes.items()):
            if entry.registration.topic == frame.topic and code != frame.code:
                log.info("%s: topic %r moves from code %d to %d", source.name(), frame.topic,
                         code, frame.code)
                source.retire(source.codes.pop(code))
        old = source.codes.pop(frame.code, None)
        if old is not None:
            log.info("%s: code %d re-registered: %s on %r -> %s on %r", source.name(),
                     frame.code, old.registration.type_name, old.registration.topic,
                     layout.type, frame.topic)
            source.retire(old)
        else:
            log.info("%s: code %d registered: %s on %r (digest %s)", source.name(), frame.code,
                     layout.type, frame.topic, layout.digest_hex)
        if len(source.codes) >= self.limits.max_codes:
            self._evict_code(source)
        tracker = SeqTracker(replay_window=self.replay_window, strict=self.signer is not None,
                             memory=self.limits.duplicate_memory)
        reg = Registration(frame.code, frame.topic, layout.type, layout)
        source.codes[frame.code] = CodeState(reg, tracker, base=source.revive(frame.code))

    def _evict_code(self, source: SourceState) -> None:
        idlest = min(source.codes.values(), key=lambda c: c.last_rx)
        log.warning("%s: %d sensors registered; forgetting the idlest, code %d (%s)",
                    source.name(), len(source.codes), idlest.registration.code,
                    idlest.registration.topic)
        source.retire(source.codes.pop(idlest.registration.code))
        self._counts.evicted_codes += 1

    def _layout_for(self, frame: SpecFrame, now: float) -> Layout | str:
        """The ground's layout for the spec's type if its digest matches, else why not."""
        layout = self._types.layout(frame.type_name, now)
        if isinstance(layout, str):
            return layout
        if not layout.transmit:
            return f"{layout.type} is never transmitted here (DONT_TRANSMIT or empty layout)"
        if layout.digest != frame.digest:
            signing = "signed" if self.signer else "unsigned"
            return (
                f"digest mismatch: sender {frame.digest_hex}, ground {layout.digest_hex} for"
                f" max payload {self.max_payload} ({signing}); the two sides disagree on the"
                " message definition, or on max payload or signing"
            )
        return layout

    def _refuse(self, source: SourceState, frame: SpecFrame, why: str, now: float) -> Received:
        """Refuse a spec: logged and answered as REFUSED within the source's refusal budget,
        else dropped and counted (a spec flood costs a lookup per spec)."""
        if source.refusals is None:
            source.refusals = TokenBucket(self.limits.refusal_rate, self.limits.refusal_burst, now)
        if not source.refusals.take(now):
            self._counts.rate_limited += 1
            return Received(frame, Outcome.IGNORED)
        old = source.codes.pop(frame.code, None)
        if old is not None:
            source.retire(old)
        first = self._first_time((source.address, frame.code, frame.type_name, frame.digest))
        log.log(
            logging.WARNING if first or old else logging.DEBUG,
            "refusing sensor code %d (%s on %r) from %s: %s",
            frame.code, frame.type_name, frame.topic, source.name(), why,
        )
        return Received(frame, Outcome.REFUSED)

    def _wire(self, frame: Frame) -> bytes:
        return encode(frame, source=self.address, signer=self.signer)


def _same(reg: Registration, frame: SpecFrame, layout: Layout) -> bool:
    return (reg.topic, reg.type_name, reg.layout.digest) == (frame.topic, layout.type,
                                                            layout.digest)

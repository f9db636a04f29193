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

Counters per source and code: frames, samples, drops (seq gaps, wrap-aware), duplicates
(dropped), late (reordered) frames, resyncs (sender restarts) and bad frames by reason.

A UAV runs this same class for its downlink (plans from the ground); see
:mod:`uavmesh.link.endpoint`.
"""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any

from uavmesh.clock import Clock
from uavmesh.codec import SIGNATURE_SIZE, Layout, compile_layout
from uavmesh.errors import UavmeshError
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
from uavmesh.link.signing import Signer
from uavmesh.link.tracker import SeqTracker, Verdict

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

log = logging.getLogger(__name__)

_MAX_TYPE_CACHE = 256
_MAX_REPLY_MEMORY = 4096


class Outcome(StrEnum):
    """What a received frame did."""

    SAMPLE = "sample"  # a data frame to store: Received.sample is set
    DUPLICATE = "duplicate"  # a data frame seen before: dropped, counted
    BAD = "bad"  # not a valid frame, or invalid for its code: dropped, counted
    REGISTERED = "registered"  # a spec accepted: an ack is in the replies
    REFUSED = "refused"  # a spec refused (digest mismatch, unknown type, too many sources)
    HOSTNAME = "hostname"  # a hostname frame recorded
    UNKNOWN_SOURCE = "unknown source"  # spec/data from an address without hostname: '3' replied
    UNKNOWN_CODE = "unknown code"  # data for an unregistered code: '1,<code>' replied
    CONTROL = "control"  # ack / unknown-sensor / unknown-hostname: for the sender role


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
    bad: Mapping[str, int]  # per-code rejections: bad length, replayed


@dataclass(frozen=True)
class SourceStats:
    address: int
    hostname: str | None
    frames: int  # every payload received from this address
    bad: Mapping[str, int]  # every bad frame from this address, by reason
    unknown_source: int  # frames answered (or answerable) with '3'
    unknown_code: Mapping[int, int]  # data frames for unregistered codes, by code
    codes: Mapping[int, CodeStats]


@dataclass
class _Code:
    registration: Registration
    tracker: SeqTracker
    frames: int = 0
    samples: int = 0
    bad: Counter[str] = field(default_factory=Counter)
    last_rx: float = float("-inf")


@dataclass
class _Source:
    address: int
    hostname: str | None = None
    codes: dict[int, _Code] = field(default_factory=dict)
    frames: int = 0
    bad: Counter[str] = field(default_factory=Counter)
    unknown_source: int = 0
    unknown_code: Counter[int] = field(default_factory=Counter)
    logged: set[str] = field(default_factory=set)

    def name(self) -> str:
        address = format_address(self.address)
        return f"{self.hostname} [{address}]" if self.hostname else f"[{address}]"


class ReceiverSession:
    """The receiver state machine for every source that sends to us.

    ``typestore`` resolves and compiles message types (:func:`uavmesh.msgs.load_typestore`);
    ``address`` is our own radio address (needed with ``signer``: replies are signed).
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
        max_sources: int = 1024,
    ) -> None:
        if signer is not None and address is None:
            raise SessionError("a signed session needs its own radio address")
        self._typestore = typestore
        self._clock = clock
        self.max_payload = max_payload
        self.signer = signer
        self.address = address
        self.replay_window = replay_window
        self.reply_interval = reply_interval
        self.restart_silence = restart_silence
        self.max_sources = max_sources
        self._sources: dict[int, _Source] = {}
        self._overflow = _Source(address=-1)
        self._layouts: dict[str, Layout | str] = {}
        self._last_reply: dict[tuple[int, int], float] = {}
        self._refusals_logged: set[tuple[int, int, str, bytes]] = set()

    @property
    def trailer(self) -> int:
        return SIGNATURE_SIZE if self.signer is not None else 0

    # -- queries -------------------------------------------------------------------------

    def hostname(self, address: int) -> str | None:
        source = self._sources.get(address)
        return source.hostname if source else None

    def address_of(self, hostname: str) -> int | None:
        """The address that registered ``hostname`` (the most recent one if several did)."""
        found = [s.address for s in self._sources.values() if s.hostname == hostname]
        return found[-1] if found else None

    def registrations(self, address: int) -> dict[int, Registration]:
        source = self._sources.get(address)
        return {c: e.registration for c, e in source.codes.items()} if source else {}

    def stats(self) -> dict[int, SourceStats]:
        """Counters per source address (sources beyond ``max_sources`` are not listed)."""
        return {a: _source_stats(s) for a, s in self._sources.items()}

    def overflow_stats(self) -> SourceStats:
        """Frames from sources that arrived once ``max_sources`` addresses were tracked."""
        return _source_stats(self._overflow)

    # -- receiving -----------------------------------------------------------------------

    def receive(self, source: int, raw: bytes, rx_time: float | None = None) -> Received:
        """Decode (and verify) one payload from ``source`` and act on it."""
        return self.handle(source, decode(raw, source=source, signer=self.signer), rx_time)

    def handle(
        self, source: int, frame: Frame | BadFrame, rx_time: float | None = None
    ) -> Received:
        """Act on one decoded frame from ``source``; ``rx_time`` defaults to the clock."""
        entry = self._source(source)
        entry.frames += 1
        if isinstance(frame, BadFrame):
            return self._bad(entry, None, frame)
        if isinstance(frame, DataFrame):
            return self._on_data(entry, frame, self._clock.now() if rx_time is None else rx_time)
        if isinstance(frame, SpecFrame):
            return self._on_spec(entry, frame)
        if isinstance(frame, HostnameFrame):
            return self._on_hostname(source, entry, frame)
        return Received(frame, Outcome.CONTROL)

    def _source(self, address: int) -> _Source:
        entry = self._sources.get(address)
        if entry is None:
            if len(self._sources) >= self.max_sources:
                return self._overflow
            entry = self._sources[address] = _Source(address)
        return entry

    def _bad(self, source: _Source, code: _Code | None, bad: BadFrame) -> Received:
        source.bad[bad.reason] += 1
        if code is not None:
            code.bad[bad.reason] += 1
        if bad.reason not in source.logged and source is not self._overflow:
            source.logged.add(bad.reason)
            log.warning("bad frame from %s: %s (further ones logged at debug level)",
                        source.name(), bad)
        else:
            log.debug("bad frame from %s: %s", source.name(), bad)
        return Received(bad, Outcome.BAD)

    # -- data ----------------------------------------------------------------------------

    def _on_data(self, source: _Source, frame: DataFrame, rx_time: float) -> Received:
        if source.hostname is None:
            return self._unknown_source(source, frame)
        code = source.codes.get(frame.code)
        if code is None:
            source.unknown_code[frame.code] += 1
            reply = self._reply_once(source.address, UnknownSensorFrame(frame.code))
            return Received(frame, Outcome.UNKNOWN_CODE, replies=reply)
        code.frames += 1
        code.last_rx = self._clock.now()
        reg = code.registration
        if len(frame.payload) != reg.layout.size:
            bad = BadFrame(Reason.BAD_LENGTH, f"code {frame.code} ({reg.topic}): payload of"
                           f" {len(frame.payload)} bytes, layout has {reg.layout.size}")
            return self._bad(source, code, bad)
        verdict = code.tracker.check(frame.seq, frame.gps_time)
        if verdict is Verdict.REPLAYED:
            bad = BadFrame(Reason.REPLAYED, f"code {frame.code} seq {frame.seq} GPS time"
                           f" {frame.gps_time} is outside the replay window")
            return self._bad(source, code, bad)
        if verdict is Verdict.DUPLICATE:
            return Received(frame, Outcome.DUPLICATE)
        code.samples += 1
        sample = Sample(
            source.address, source.hostname, frame.code, reg.topic, reg.type_name, reg.layout,
            frame.seq, frame.gps_time, rx_time, frame.payload, late=verdict is Verdict.LATE,
        )
        return Received(frame, Outcome.SAMPLE, sample=sample)

    def _unknown_source(self, source: _Source, frame: Frame) -> Received:
        source.unknown_source += 1
        if source is self._overflow:
            return Received(frame, Outcome.UNKNOWN_SOURCE)  # its hostname would be refused
        reply = self._reply_once(source.address, UnknownHostnameFrame())
        return Received(frame, Outcome.UNKNOWN_SOURCE, replies=reply)

    def _reply_once(
        self, address: int, frame: UnknownSensorFrame | UnknownHostnameFrame
    ) -> tuple[bytes, ...]:
        """``frame`` unless the same one went to ``address`` less than ``reply_interval`` ago
        (a burst of in-flight data frames gets one answer)."""
        now = self._clock.now()
        key = (address, frame.code if isinstance(frame, UnknownSensorFrame) else -1)
        if now - self._last_reply.get(key, float("-inf")) < self.reply_interval:
            return ()
        if len(self._last_reply) >= _MAX_REPLY_MEMORY:
            self._last_reply.clear()
        self._last_reply[key] = now
        return (self._wire(frame),)

    # -- registration --------------------------------------------------------------------

    def _on_hostname(self, address: int, source: _Source, frame: HostnameFrame) -> Received:
        if source is self._overflow:
            log.warning("refusing hostname %r from [%s]: already tracking %d sources",
                        frame.hostname, format_address(address), self.max_sources)
            return Received(frame, Outcome.REFUSED)
        old = source.hostname
        if old == frame.hostname:
            self._maybe_restarted(source)
            return Received(frame, Outcome.HOSTNAME)
        if old is not None:
            log.warning("%s now calls itself %r; forgetting its %d sensors", source.name(),
                        frame.hostname, len(source.codes))
            source.codes.clear()
        others = [s.name() for s in self._sources.values()
                  if s.hostname == frame.hostname and s is not source]
        if others:
            log.warning("hostname %r of [%s] is also used by %s", frame.hostname,
                        format_address(source.address), ", ".join(others))
        source.hostname = frame.hostname
        log.info("registered hostname %s", source.name())
        return Received(frame, Outcome.HOSTNAME)

    def _maybe_restarted(self, source: _Source) -> None:
        """A known hostname again: if its codes have been silent, the sender likely restarted
        (its seq starts over), so each code's count re-bases instead of counting a gap."""
        now = self._clock.now()
        for code in source.codes.values():
            if now - code.last_rx >= self.restart_silence:
                code.tracker.expect_restart()

    def _on_spec(self, source: _Source, frame: SpecFrame) -> Received:
        if source.hostname is None:
            return self._unknown_source(source, frame)
        layout = self._layout_for(frame)
        if isinstance(layout, str):
            self._refuse(source, frame, layout)
            return Received(frame, Outcome.REFUSED)
        current = source.codes.get(frame.code)
        if current is None or not _same(current.registration, frame, layout):
            self._register(source, frame, layout)
        return Received(frame, Outcome.REGISTERED, replies=(self._wire(AckFrame(frame.code)),))

    def _register(self, source: _Source, frame: SpecFrame, layout: Layout) -> None:
        for code, entry in list(source.codes.items()):
            if entry.registration.topic == frame.topic and code != frame.code:
                log.info("%s: topic %r moves from code %d to %d", source.name(), frame.topic,
                         code, frame.code)
                del source.codes[code]
        old = source.codes.get(frame.code)
        if old is not None:
            log.info("%s: code %d re-registered: %s on %r -> %s on %r", source.name(),
                     frame.code, old.registration.type_name, old.registration.topic,
                     layout.type, frame.topic)
        else:
            log.info("%s: code %d registered: %s on %r (digest %s)", source.name(), frame.code,
                     layout.type, frame.topic, layout.digest_hex)
        tracker = SeqTracker(replay_window=self.replay_window, strict=self.signer is not None)
        reg = Registration(frame.code, frame.topic, layout.type, layout)
        source.codes[frame.code] = _Code(reg, tracker)

    def _layout_for(self, frame: SpecFrame) -> Layout | str:
        """The ground's layout for the spec's type if its digest matches, else why not."""
        layout = self._compiled(frame.type_name)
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

    def _compiled(self, type_name: str) -> Layout | str:
        cached = self._layouts.get(type_name)
        if cached is not None:
            return cached
        try:
            result: Layout | str = compile_layout(
                self._typestore, type_name, self.max_payload, self.trailer
            )
        except (UavmeshError, KeyError, ValueError) as exc:
            result = f"cannot compile {type_name}: {exc}"
        if len(self._layouts) >= _MAX_TYPE_CACHE:
            self._layouts = {k: v for k, v in self._layouts.items() if not isinstance(v, str)}
        self._layouts[type_name] = result
        return result

    def _refuse(self, source: _Source, frame: SpecFrame, why: str) -> None:
        old = source.codes.pop(frame.code, None)
        key = (source.address, frame.code, frame.type_name, frame.digest)
        first = key not in self._refusals_logged
        if first and len(self._refusals_logged) >= _MAX_REPLY_MEMORY:
            self._refusals_logged.clear()
        self._refusals_logged.add(key)
        log.log(
            logging.WARNING if first or old else logging.DEBUG,
            "refusing sensor code %d (%s on %r) from %s: %s",
            frame.code, frame.type_name, frame.topic, source.name(), why,
        )

    def _wire(self, frame: Frame) -> bytes:
        return encode(frame, source=self.address, signer=self.signer)


def _same(reg: Registration, frame: SpecFrame, layout: Layout) -> bool:
    return (reg.topic, reg.type_name, reg.layout.digest) == (frame.topic, layout.type,
                                                            layout.digest)


def _code_stats(entry: _Code) -> CodeStats:
    reg, tracker = entry.registration, entry.tracker
    return CodeStats(
        reg.code, reg.topic, reg.type_name, entry.frames, entry.samples, tracker.drops,
        tracker.duplicates, tracker.late, tracker.resyncs, dict(entry.bad),
    )


def _source_stats(source: _Source) -> SourceStats:
    return SourceStats(
        source.address, source.hostname, source.frames, dict(source.bad), source.unknown_source,
        dict(source.unknown_code), {c: _code_stats(e) for c, e in source.codes.items()},
    )

"""The sender role (docs/wire-format.md, session rules): what a UAV sends its ground station.

Pure and clock-injected: no I/O, no threads. The owner

- calls :meth:`SenderSession.poll` now and then (every few tens of ms, or at
  :meth:`~SenderSession.next_due`) and sends what it returns: the hostname first, then one
  spec per sensor, then re-sends of whatever is still unanswered, with exponential back-off;
- feeds it every frame the peer sends (:meth:`~SenderSession.receive` for bytes,
  :meth:`~SenderSession.handle` for frames an endpoint already decoded) and sends what those
  return;
- calls :meth:`~SenderSession.data` (or :meth:`~SenderSession.pack`) per sample, which returns
  the data frame to send or ``None`` while the code is not acknowledged.

The hostname has no acknowledgement of its own. The ground acknowledges a spec (``0,<code>``)
or asks for one (``1,<code>``) only for an address whose hostname it knows, so either of those
confirms the hostname; ``3`` means the ground knows nothing of us (it restarted, or our
hostname was lost): the hostname and every spec are sent again and data pauses until re-acked.

The ground station runs this same class, named e.g. ``"ground"``, once per UAV for its
downlink topics (plans); see :mod:`uavmesh.link.endpoint`.
"""

from __future__ import annotations

import logging
import math
import random
import zlib
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from uavmesh.clock import Clock
from uavmesh.codec import HEADER_SIZE, SIGNATURE_SIZE, Layout
from uavmesh.link.errors import SessionError
from uavmesh.link.frames import (
    SENSOR_CODES,
    AckFrame,
    BadFrame,
    DataFrame,
    Frame,
    HostnameFrame,
    SpecFrame,
    UnknownHostnameFrame,
    UnknownSensorFrame,
    decode,
    encode,
    format_address,
    is_sensor_code,
)
from uavmesh.link.signing import Signer

log = logging.getLogger(__name__)

_NEVER = float("inf")
_NOW = float("-inf")
WARN_AFTER_ATTEMPTS = 6
"""A spec still unacknowledged after this many sends is logged as a warning (once)."""


@dataclass(frozen=True)
class Backoff:
    """Re-send delays: ``base`` doubling (``factor``) up to ``cap`` seconds, each scaled by a
    uniform factor in ``[1 - jitter, 1 + jitter]`` so a fleet does not re-send in step."""

    base: float = 0.5
    factor: float = 2.0
    cap: float = 8.0
    jitter: float = 0.2

    def __post_init__(self) -> None:
        if not (0 < self.base <= self.cap and self.factor >= 1 and 0 <= self.jitter < 1):
            raise SessionError(f"invalid back-off {self}")

    def nominal(self, attempt: int) -> float:
        """The un-jittered delay after send number ``attempt`` (0 = the first send)."""
        # Past the attempt that reaches the cap, the cap: factor ** attempt is not computed
        # there (with a factor over ~1e154 it overflows a float from the second attempt on).
        if self.factor > 1 and attempt > math.ceil(math.log(self.cap / self.base, self.factor)):
            return self.cap
        return min(self.cap, self.base * self.factor**attempt)

    def delay(self, attempt: int, rng: random.Random) -> float:
        return self.nominal(attempt) * (1 + self.jitter * (2 * rng.random() - 1))


@dataclass
class _Retry:
    """One thing that is re-sent until answered: the hostname, or a spec."""

    due: float = _NOW  # next send time; _NEVER when nothing is to be sent
    attempts: int = 0
    last_sent: float = _NOW

    def fire(self, now: float, backoff: Backoff, rng: random.Random) -> None:
        self.last_sent = now
        self.due = now + backoff.delay(self.attempts, rng)
        self.attempts += 1

    def restart(self, now: float, min_interval: float) -> None:
        """Send again soon (but not twice within ``min_interval``), back-off from the start."""
        self.attempts = 0
        self.due = max(now, self.last_sent + min_interval)


@dataclass
class _Sensor:
    code: int
    topic: str
    layout: Layout
    spec: bytes
    retry: _Retry = field(default_factory=_Retry)
    acked: bool = False
    warned: bool = False
    seq: int = 0
    sent: int = 0
    gated: int = 0


@dataclass(frozen=True)
class SensorState:
    """What a session knows of one of its sensors."""

    code: int
    topic: str
    type_name: str
    acked: bool
    spec_sends: int
    next_seq: int
    sent: int
    gated: int


@dataclass(frozen=True)
class SenderStats:
    """Counters of a :class:`SenderSession`."""

    hostname_sends: int
    spec_sends: int
    data_sent: int
    gated: int
    received: Mapping[str, int]
    bad: Mapping[str, int]
    ignored: int


class SenderSession:
    """The sender state machine for one peer (a UAV's ground station, or the ground's UAV).

    ``address`` is our own 64-bit radio address (needed when ``signer`` is set: tags cover
    the sender's address); ``peer``, when given, is the only source whose frames are obeyed.
    Layouts must be compiled with ``max_payload`` and ``trailer=session.trailer``.
    """

    def __init__(
        self,
        hostname: str,
        clock: Clock,
        *,
        max_payload: int = 256,
        signer: Signer | None = None,
        address: int | None = None,
        peer: int | None = None,
        backoff: Backoff | None = None,
        seed: int | None = None,
    ) -> None:
        self.hostname = hostname
        self._hostname_frame = HostnameFrame(hostname)  # validates the name
        if signer is not None and address is None:
            raise SessionError("a signed session needs its own radio address")
        self._clock = clock
        self.max_payload = max_payload
        self.signer = signer
        self.address = address
        self.peer = peer
        self.backoff = backoff or Backoff()
        self._rng = random.Random(zlib.crc32(hostname.encode()) if seed is None else seed)
        self._host_retry = _Retry()
        self._hostname_bytes = self._wire(self._hostname_frame)
        self.hostname_confirmed = False
        self._sensors: dict[int, _Sensor] = {}
        self._topics: dict[str, int] = {}
        self._hostname_sends = 0
        self._spec_sends = 0
        self._received: Counter[str] = Counter()
        self._bad: Counter[str] = Counter()
        self._ignored = 0

    # -- configuration -------------------------------------------------------------------

    @property
    def trailer(self) -> int:
        """Bytes of signature trailer per frame: compile layouts with ``trailer=this``."""
        return SIGNATURE_SIZE if self.signer is not None else 0

    def add_sensor(self, topic: str, layout: Layout, code: int | None = None) -> int:
        """Register a transmitted sensor; returns its code (the lowest free one if not given).

        Its spec goes out at the next :meth:`poll`. Raises :class:`SessionError` for a layout
        that is never transmitted or too large for ``max_payload``, a topic or code taken twice.
        """
        if not layout.transmit:
            raise SessionError(f"{layout.type} on {topic!r} is never transmitted (local log only)")
        frame_size = HEADER_SIZE + layout.size + self.trailer
        if frame_size > self.max_payload:
            raise SessionError(
                f"{layout.type}: {frame_size}-byte frames exceed max payload {self.max_payload};"
                f" compile it with max_payload={self.max_payload}, trailer={self.trailer}"
            )
        if topic in self._topics:
            raise SessionError(f"topic {topic!r} already has code {self._topics[topic]}")
        code = self._free_code() if code is None else code
        if not is_sensor_code(code) or code in self._sensors:
            raise SessionError(f"code {code} is not a free sensor code")
        spec = self._wire(SpecFrame.for_layout(code, topic, layout))
        self._sensors[code] = _Sensor(code, topic, layout, spec)
        self._topics[topic] = code
        return code

    def _free_code(self) -> int:
        for code in SENSOR_CODES:
            if code not in self._sensors:
                return code
        raise SessionError(f"all {len(SENSOR_CODES)} sensor codes are taken")

    def code_for(self, topic: str) -> int | None:
        return self._topics.get(topic)

    def layout(self, code: int) -> Layout:
        return self._sensor(code).layout

    def _sensor(self, code: int) -> _Sensor:
        try:
            return self._sensors[code]
        except KeyError:
            raise SessionError(f"no sensor has code {code}") from None

    # -- state ---------------------------------------------------------------------------

    def acked(self, code: int) -> bool:
        return self._sensor(code).acked

    @property
    def all_acked(self) -> bool:
        """Every sensor is acknowledged (true for a session without sensors)."""
        return all(s.acked for s in self._sensors.values())

    def sensors(self) -> tuple[SensorState, ...]:
        return tuple(
            SensorState(s.code, s.topic, s.layout.type, s.acked, s.retry.attempts, s.seq,
                        s.sent, s.gated)
            for s in self._sensors.values()
        )

    def stats(self) -> SenderStats:
        sensors = self._sensors.values()
        return SenderStats(
            hostname_sends=self._hostname_sends,
            spec_sends=self._spec_sends,
            data_sent=sum(s.sent for s in sensors),
            gated=sum(s.gated for s in sensors),
            received=dict(self._received),
            bad=dict(self._bad),
            ignored=self._ignored,
        )

    def next_due(self) -> float | None:
        """The earliest time :meth:`poll` will have something to send; ``None`` if never."""
        dues = [s.retry.due for s in self._sensors.values() if not s.acked]
        if self._hostname_pending():
            dues.append(self._host_retry.due)
        due = min(dues, default=_NEVER)
        return None if due == _NEVER else due

    # -- sending -------------------------------------------------------------------------

    def poll(self) -> list[bytes]:
        """Frames due now: the hostname (while unconfirmed), then unacknowledged specs."""
        now = self._clock.now()
        out: list[bytes] = []
        if self._hostname_pending() and self._host_retry.due <= now:
            self._host_retry.fire(now, self.backoff, self._rng)
            self._hostname_sends += 1
            out.append(self._hostname_bytes)
        for sensor in self._sensors.values():
            if not sensor.acked and sensor.retry.due <= now:
                out.append(self._send_spec(sensor, now))
        return out

    def _hostname_pending(self) -> bool:
        # Re-sent only while some spec still waits: an answer to a spec confirms the hostname.
        retry = self._host_retry
        if self.hostname_confirmed:
            return False
        return retry.attempts == 0 or any(not s.acked for s in self._sensors.values())

    def _send_spec(self, sensor: _Sensor, now: float) -> bytes:
        sensor.retry.fire(now, self.backoff, self._rng)
        self._spec_sends += 1
        if sensor.retry.attempts == WARN_AFTER_ATTEMPTS and not sensor.warned:
            sensor.warned = True
            log.warning(
                "%s: spec of code %d (%s on %r, digest %s) still unacknowledged after %d sends;"
                " is the peer reachable, and does its log refuse the sensor?",
                self.hostname, sensor.code, sensor.layout.type, sensor.topic,
                sensor.layout.digest_hex, sensor.retry.attempts,
            )
        return sensor.spec

    def data(self, code: int, gps_time: float, payload: bytes) -> bytes | None:
        """The data frame for one sample, or ``None`` while ``code`` is not acknowledged."""
        frame = self.data_frame(code, gps_time, payload)
        return None if frame is None else self.seal(frame)

    def data_frame(self, code: int, gps_time: float, payload: bytes) -> bytes | None:
        """:meth:`data` unsigned, for packing (:mod:`uavmesh.link.packing`): several of these
        back to back, then :meth:`seal` once, make one payload."""
        sensor = self._sensor(code)
        if len(payload) != sensor.layout.size:
            raise SessionError(
                f"code {code}: payload of {len(payload)} bytes, layout has {sensor.layout.size}"
            )
        if not sensor.acked:
            sensor.gated += 1
            return None
        frame = DataFrame(code, sensor.seq, gps_time, payload)
        sensor.seq = (sensor.seq + 1) % 256
        sensor.sent += 1
        return frame.encode()

    def seal(self, frames: bytes) -> bytes:
        """What goes on the air for ``frames`` (one or more encoded data frames): with
        signing, one trailer over all of them."""
        if self.signer is None:
            return frames
        assert self.address is not None  # checked at construction
        return self.signer.sign(self.address, frames)

    def pack(self, code: int, gps_time: float, msg: Any) -> bytes | None:
        """:meth:`data` for a message object (packed with the sensor's layout)."""
        return self.data(code, gps_time, self._sensor(code).layout.pack(msg))

    def _wire(self, frame: Frame) -> bytes:
        return encode(frame, source=self.address, signer=self.signer)

    # -- receiving -----------------------------------------------------------------------

    def receive(self, source: int, raw: bytes) -> list[bytes]:
        """Decode (and verify) bytes from ``source``, act on them; returns frames to send now."""
        return self.handle(source, decode(raw, source=source, signer=self.signer))

    def handle(self, source: int, frame: Frame | BadFrame) -> list[bytes]:
        """Act on a decoded frame from ``source``; returns frames to send now."""
        if self.peer is not None and source != self.peer:
            self._ignored += 1
            log.debug("%s: ignoring %s from %s, not our peer", self.hostname, frame.kind,
                      format_address(source))
            return []
        self._received[frame.kind] += 1
        now = self._clock.now()
        if isinstance(frame, BadFrame):
            self._bad[frame.reason] += 1
            log.debug("%s: bad frame from %s: %s", self.hostname, format_address(source), frame)
        elif isinstance(frame, AckFrame):
            self._on_ack(frame.code)
        elif isinstance(frame, UnknownSensorFrame):
            self._on_unknown_sensor(frame.code, now)
        elif isinstance(frame, UnknownHostnameFrame):
            self._on_unknown_hostname(now)
        else:
            self._ignored += 1  # spec, hostname, data: for the receiver role
        return self.poll()

    def _on_ack(self, code: int) -> None:
        sensor = self._sensors.get(code)
        if sensor is None:
            log.debug("%s: ack for code %d, which is not ours", self.hostname, code)
            return
        self.hostname_confirmed = True
        if not sensor.acked:
            sensor.acked = True
            sensor.retry.due = _NEVER
            log.info("%s: code %d (%s) acknowledged after %d spec sends", self.hostname, code,
                     sensor.topic, sensor.retry.attempts)

    def _on_unknown_sensor(self, code: int, now: float) -> None:
        sensor = self._sensors.get(code)
        self.hostname_confirmed = True  # the peer answers '1,<code>' only to known addresses
        if sensor is None:
            log.debug("%s: peer does not know code %d, which is not ours", self.hostname, code)
        elif sensor.acked:
            log.info("%s: peer forgot code %d (%s); re-sending its spec", self.hostname, code,
                     sensor.topic)
            sensor.acked = False
            sensor.retry.restart(now, self.backoff.base)

    def _on_unknown_hostname(self, now: float) -> None:
        if not self.hostname_confirmed and self._host_retry.attempts:
            return  # already re-sending with back-off; a burst of '3' must not reset it
        log.info("%s: peer does not know our address; re-sending hostname and specs",
                 self.hostname)
        self.hostname_confirmed = False
        self._host_retry.restart(now, self.backoff.base)
        for sensor in self._sensors.values():
            if sensor.acked:
                sensor.acked = False
                sensor.retry.restart(now, self.backoff.base)

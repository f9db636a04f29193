"""What the store holds and hands out: samples in, rows out, link events and streams."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

from uavmesh.codec import Layout

ROW_KEYS: tuple[str, ...] = ("uav", "topic", "type", "t", "t_rx", "delay", "seq")
"""Keys of a row's flat form (:meth:`Row.as_dict`), before the message fields."""

FIELD_KEY_PREFIX = "msg."
"""Prefix of a field's key in :meth:`Row.as_dict` when its name collides with a fixed key."""


class EventKind:
    """Kinds of :class:`LinkEvent` (plain strings in the database)."""

    DUPLICATE = "duplicate"
    DROP = "drop"
    BAD_FRAME = "bad_frame"
    UNKNOWN_CODE = "unknown_code"
    UNKNOWN_HOST = "unknown_host"
    REFUSED = "refused"


class Sample(NamedTuple):
    """One decoded sample on its way into the store: ``values`` in ``layout.fields`` order.

    ``src`` is the radio source address (16 hex digits, :func:`~uavmesh.link.frames.
    format_address`; empty when unknown) and ``code`` the sensor code it came under: the store
    keeps the newest ``(t, seq)`` per (src, code) as the replay mark of a restarted station.
    A named tuple: the ingest path builds one per frame, so it must be cheap.
    """

    layout: Layout
    uav: str
    topic: str
    t: float
    t_rx: float
    seq: int
    values: tuple[Any, ...]
    src: str = ""
    code: int = 0

    @property
    def delay(self) -> float:
        """Receive time minus sample time, never clamped (a negative delay is a clock problem)."""
        return self.t_rx - self.t


@dataclass(frozen=True, slots=True)
class Row:
    """One stored sample as read back: the fixed columns and ``fields`` by dotted name.

    ``src`` is the radio address the sample came from ("" for rows stored before it was kept);
    it is not part of :meth:`as_dict` (the query and export formats).
    """

    uav: str
    topic: str
    type: str
    t: float
    t_rx: float
    delay: float
    seq: int
    fields: Mapping[str, Any]
    src: str = ""

    def as_dict(self) -> dict[str, Any]:
        """The flat form: :data:`ROW_KEYS` then one key per dotted field."""
        out: dict[str, Any] = {
            "uav": self.uav, "topic": self.topic, "type": self.type, "t": self.t,
            "t_rx": self.t_rx, "delay": self.delay, "seq": self.seq,
        }
        for name, value in self.fields.items():
            out[FIELD_KEY_PREFIX + name if name in out else name] = value
        return out

    @classmethod
    def from_sample(cls, sample: Sample) -> Row:
        layout = sample.layout
        return cls(
            sample.uav, sample.topic, layout.type, sample.t, sample.t_rx, sample.delay,
            sample.seq, dict(zip(layout.fields, sample.values, strict=True)), sample.src,
        )


@dataclass(frozen=True, slots=True)
class LinkEvent:
    """Something the link layer counted that is not a row: a duplicate, a bad frame, ...

    ``uav`` is the hostname when the source is known, else its 16-hex address. Events are
    idempotent on all their fields, so replaying the same capture twice counts them once.
    """

    kind: str
    t_rx: float
    uav: str
    topic: str = "*"
    seq: int = -1
    t: float = 0.0
    detail: str = ""
    count: int = 1


@dataclass(frozen=True, slots=True, order=True)
class StreamInfo:
    """One (uav, topic) stream and the table its rows are in."""

    uav: str
    topic: str
    type: str
    digest: str
    table: str

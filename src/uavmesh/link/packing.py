"""Packed payloads (DESIGN §2, "packing"): several data frames back to back in one radio payload.

Every radio payload costs a fixed overhead on the air (PHY/MAC/mesh headers, the MAC and
network acknowledgements), which for small sensor frames is most of the air time. A sender
therefore puts several data frames in one payload, within a latency budget and the payload
size; the receiver splits them by each code's layout size (a data frame is always
``HEADER_SIZE`` + its layout size bytes).

Wire format: the frames' bytes, concatenated; with signing, **one** trailer after the last
frame, the tag of ``source || all the frames`` (:meth:`~uavmesh.link.signing.Signer.sign` of
the concatenation). A payload of one frame is therefore byte-identical to an unpacked frame,
signed or not: a node that does not pack talks to a ground that unpacks, unchanged. Control
frames are never packed: byte 0 of a payload is ``0x30``-``0x33`` only for a lone control frame.

Splitting a malformed payload (the rule): frames are split front to back, and each boundary
follows from the registered layout size of the frame's own code, a size both ends agreed on
by digest; with signing, the one tag has verified every byte before splitting. So every
frame before the first unparsable byte is exactly a frame the sender packed, and is **kept**.
At the first unparsable point (an unknown code, a control or reserved byte, fewer bytes than
the code's frame, a non-finite GPS time) there is no next boundary: the rest of the payload
is **dropped**, as one item the receiver session counts once (``1,<code>`` answers an
unknown code) and logs. A payload whose tag does not verify keeps nothing.

:class:`Packer` is the sending half (pure, clock-free: the caller passes times);
:func:`split_packed` and :class:`Unpacker` are the receiving half.
"""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Generic, TypeVar

from uavmesh.codec import HEADER_SIZE
from uavmesh.link.errors import SessionError
from uavmesh.link.frames import (
    CONTROL_CODES,
    BadFrame,
    DataFrame,
    Frame,
    Reason,
    decode,
    format_address,
)

log = logging.getLogger(__name__)

T = TypeVar("T")

DEFAULT_PACK_BUDGET_S = 0.1
"""How long a sender may hold a sample to pack more frames with it (DESIGN §2)."""
_MAX_LOGGED = 4096

PayloadSize = Callable[[int], int | None]
"""``code -> layout size`` of the source's registered code, ``None`` for an unknown code."""


@dataclass(frozen=True)
class Batch(Generic[T]):
    """One payload ready for the radio: its bytes (sealed) and the tags of its frames."""

    payload: bytes
    tags: tuple[T, ...]
    oldest: float
    """The sample time of its oldest frame (the caller's clock)."""


class Packer(Generic[T]):
    """Collects encoded (unsigned) data frames for one destination into payloads.

    A payload holds at most ``capacity`` bytes of frames (``max_payload`` minus the signing
    trailer); it is due ``budget`` seconds after its oldest sample was taken (or after it
    was added, if that is sooner), or as soon as no frame seen so far would fit beside it.
    ``seal`` turns the frames' bytes into what goes on the air (adds the one signature).
    ``budget <= 0`` turns packing off: every frame is its own payload, as before packing.
    Not thread-safe: its owner serialises calls.
    """

    def __init__(
        self, capacity: int, budget: float = DEFAULT_PACK_BUDGET_S,
        seal: Callable[[bytes], bytes] | None = None,
    ) -> None:
        if capacity < HEADER_SIZE:
            raise SessionError(f"a payload of {capacity} bytes cannot hold a data frame")
        self.capacity = capacity
        self.budget = budget
        self._seal = seal if seal is not None else bytes
        self._frames: list[bytes] = []
        self._tags: list[T] = []
        self._size = 0
        self._oldest = 0.0
        self._due = 0.0
        self._smallest = capacity

    @property
    def enabled(self) -> bool:
        return self.budget > 0

    def __len__(self) -> int:
        """Frames waiting in the open payload."""
        return len(self._frames)

    @property
    def oldest(self) -> float | None:
        """Sample time of the oldest waiting frame; ``None`` when none waits."""
        return self._oldest if self._frames else None

    def due(self) -> float | None:
        """When the open payload must go out; ``None`` when none is open."""
        return self._due if self._frames else None

    def add(self, frame: bytes, tag: T, sample_time: float, now: float) -> list[Batch[T]]:
        """Add one encoded data frame; returns the payloads that must go out now (0-2):
        the open one when ``frame`` does not fit beside it, and the new one when it is full."""
        if len(frame) > self.capacity:
            raise SessionError(f"a {len(frame)}-byte frame exceeds the payload of {self.capacity}")
        self._smallest = min(self._smallest, len(frame))
        out: list[Batch[T]] = []
        if self._frames and self._size + len(frame) > self.capacity:
            out.append(self._close())
        if not self._frames:
            self._oldest = sample_time
            self._due = min(sample_time, now) + max(self.budget, 0.0)
        self._frames.append(frame)
        self._tags.append(tag)
        self._size += len(frame)
        if not self.enabled or self.capacity - self._size < self._smallest:
            out.append(self._close())
        return out

    def take(self, now: float, *, force: bool = False) -> Batch[T] | None:
        """The open payload if it is due at ``now`` (or ``force``), else ``None``."""
        if not self._frames or (now < self._due and not force):
            return None
        return self._close()

    def _close(self) -> Batch[T]:
        batch = Batch(self._seal(b"".join(self._frames)), tuple(self._tags), self._oldest)
        self._frames, self._tags, self._size = [], [], 0
        return batch


def split_packed(first: DataFrame, payload_size: PayloadSize) -> list[DataFrame | BadFrame]:
    """The frames of a payload that decoded as ``first`` (a data frame whose payload runs to the
    end of the radio payload): ``[first]`` when it is not longer than its code's layout (a lone
    frame, or one the session rejects as it always did), else ``first`` cut to its layout and
    every frame packed after it; the last item is the unparsable rest, if any (module rule)."""
    size = payload_size(first.code)
    if size is None or len(first.payload) <= size:
        return [first]
    out: list[DataFrame | BadFrame] = [DataFrame(first.code, first.seq, first.gps_time,
                                                 first.payload[:size])]
    body = first.payload
    offset = size
    while offset < len(body):
        item = _next_frame(body, offset, payload_size)
        out.append(item)
        if isinstance(item, BadFrame):
            break
        size = payload_size(item.code)
        if size is None or len(item.payload) != size:
            break  # the session answers an unknown code, or counts the short tail
        offset += HEADER_SIZE + size
    return out


def _next_frame(body: bytes, offset: int, payload_size: PayloadSize) -> DataFrame | BadFrame:
    where = f"at byte {HEADER_SIZE + offset} of a packed payload"
    code = body[offset]
    if code in CONTROL_CODES or code < 4:
        return BadFrame(Reason.RESERVED_CODE, f"byte {code:#04x} {where}, not a sensor code")
    size = payload_size(code)
    end = len(body) if size is None else min(len(body), offset + HEADER_SIZE + size)
    frame: Frame | BadFrame = decode(body[offset:end])
    if isinstance(frame, BadFrame):
        return BadFrame(frame.reason, f"{frame.detail} {where}")
    assert isinstance(frame, DataFrame)  # not a control code: data or bad
    return frame


@dataclass(frozen=True)
class UnpackStats:
    """Counters of an :class:`Unpacker`."""

    payloads: int  # data payloads looked at
    packed: int  # of them, holding more than one frame
    frames: int  # frames split out of packed payloads (the cut tail included)
    malformed: Mapping[str, int]  # packed payloads with an unparsable rest, by reason


class Unpacker:
    """Splits received payloads (:func:`split_packed`), counting and logging the malformed ones."""

    def __init__(self) -> None:
        self._payloads = 0
        self._packed = 0
        self._frames = 0
        self._malformed: Counter[str] = Counter()
        self._logged: set[tuple[int, str]] = set()

    def split(
        self, source: int, frame: Frame | BadFrame, payload_size: PayloadSize
    ) -> list[Frame | BadFrame]:
        """The frames of ``frame`` (a decoded payload from ``source``): see :func:`split_packed`."""
        if not isinstance(frame, DataFrame):
            return [frame]
        self._payloads += 1
        parts = split_packed(frame, payload_size)
        if len(parts) > 1:
            self._packed += 1
            self._frames += len(parts)
            self._check_tail(source, parts, payload_size)
        return list(parts)

    def _check_tail(
        self, source: int, parts: list[DataFrame | BadFrame], payload_size: PayloadSize
    ) -> None:
        last = parts[-1]
        if isinstance(last, BadFrame):
            reason = str(last.reason)
        else:
            size = payload_size(last.code)
            if size is not None and len(last.payload) == size:
                return
            reason = "unknown code" if size is None else str(Reason.BAD_LENGTH)
        self._malformed[reason] += 1
        self._log(source, reason, len(parts) - 1, last)

    def _log(self, source: int, reason: str, kept: int, last: DataFrame | BadFrame) -> None:
        key = (source, reason)
        first = key not in self._logged
        if first:
            if len(self._logged) >= _MAX_LOGGED:
                self._logged.clear()
            self._logged.add(key)
        what = last.detail if isinstance(last, BadFrame) else f"code {last.code}"
        log.log(
            logging.WARNING if first else logging.DEBUG,
            "packed payload from [%s]: %d frame(s) kept, the rest dropped (%s: %s)%s",
            format_address(source), kept, reason, what,
            "; further ones logged at debug level" if first else "",
        )

    def stats(self) -> UnpackStats:
        return UnpackStats(self._payloads, self._packed, self._frames, dict(self._malformed))

"""When one virtual module's radio is on the air: the stretches its packets hold, and where
the next packet fits.

The emulator models a packet's whole trip when its Transmit Request arrives, so a relay's
hop for that packet is booked ahead, at the modelled time the packet will reach the relay.
A packet the relay's own host hands it meanwhile takes the first free stretch long enough
for it: the radio does not sit idle before a booked hop while packets wait (a first-come
queue of bookings would leave that gap unused). The host's own packets stay in the order the
host gave them (``host_until``), as a module sends one Transmit Request after the other.

A reply (a network ACK, a remote AT response) goes out as soon as the packet on air at its
time ends, ahead of the packets queued behind that one: the sender waits for a network ACK
only about "the time it takes for a packet to traverse the network twice" (Digi's DigiMesh
guides), so the firmware cannot hold it behind its queue. A reply is a few bytes; it is
booked, but the stretches booked behind it are not moved.
"""

from __future__ import annotations

import bisect

__all__ = ["AirSchedule"]

KEPT_S = 10.0
"""How many modelled seconds before its newest booking a schedule keeps stretches: far more
than any packet is booked ahead (transmit queue, discoveries, mesh retries)."""


class AirSchedule:
    """The booked stretches of one radio, in modelled seconds (not thread-safe: the
    emulator's lock serialises every call)."""

    def __init__(self) -> None:
        self._stretches: list[tuple[float, float]] = []  # (start, end), sorted by start
        self.busy_until = 0.0
        """The end of the last booked stretch: the radio is free from then on."""
        self.host_until = 0.0
        """The end of the host's last packet's stretch: its next one starts no earlier."""

    def __len__(self) -> int:
        return len(self._stretches)

    @property
    def stretches(self) -> tuple[tuple[float, float], ...]:
        """The booked (start, end) stretches still kept, by start."""
        return tuple(self._stretches)

    def backlog(self, t: float) -> float:
        """Seconds of air booked after ``t`` (what a packet handed in at ``t`` may wait for)."""
        index = bisect.bisect_left(self._stretches, (t,))
        booked = sum(end - start for start, end in self._stretches[index:])
        return booked + self._on_air_until(t, index) - t

    def queued_more_than(self, t: float, seconds: float) -> bool:
        """More than ``seconds`` of air is booked after ``t`` (a full transmit queue)."""
        return self.busy_until - t > seconds and self.backlog(t) > seconds  # cheap test first

    def free_at(self, t: float, duration: float) -> float:
        """The earliest start at or after ``t`` of a free stretch of ``duration`` seconds."""
        index = bisect.bisect_right(self._stretches, (t, float("inf")))
        start = self._on_air_until(t, index)
        for begin, end in self._stretches[index:]:
            if begin >= start + duration:
                break
            start = max(start, end)
        return start

    def reply_at(self, t: float) -> float:
        """When a reply ready at ``t`` goes on air: once the stretch on air at ``t`` ends."""
        return self._on_air_until(t, bisect.bisect_right(self._stretches, (t, float("inf"))))

    def _on_air_until(self, t: float, index: int) -> float:
        """The end of the stretch on air at ``t`` (``t`` if none); ``index``: the first
        stretch starting after ``t`` (or at it)."""
        if index and self._stretches[index - 1][1] > t:
            return self._stretches[index - 1][1]
        return t

    def book(self, start: float, end: float, *, host: bool = False) -> None:
        """Hold the air from ``start`` to ``end``; ``host``: the host's own packet."""
        bisect.insort(self._stretches, (start, end))
        self.busy_until = max(self.busy_until, end)
        if host:
            self.host_until = max(self.host_until, end)
        if self._stretches[0][1] < start - 2 * KEPT_S:
            del self._stretches[: bisect.bisect_left(self._stretches, (start - KEPT_S,))]

    def clear(self) -> None:
        """A power cycle: nothing is booked."""
        self._stretches.clear()
        self.busy_until = self.host_until = 0.0

"""What a receiver session may keep, and what it refuses, when its neighbours are hostile.

Every table a :class:`~uavmesh.link.receiver.ReceiverSession` keeps has a bound here; when one
is full the idlest entry is evicted and counted (:class:`GuardStats`). A source gets state only
once a frame from it verifies (signing on) and its hostname is accepted (the fleet allow-list,
when set); until then its frames are counted together, as "unregistered sources".
"""

from __future__ import annotations

from dataclasses import dataclass

from uavmesh.link.errors import SessionError


@dataclass(frozen=True)
class SessionLimits:
    """Bounds and checks of a receiver session (the ground's ``[link]`` and ``[fleet]``).

    - ``max_sources``: sources with state (a hostname accepted); the idlest is evicted.
    - ``unregistered_ttl``: seconds a source with a hostname but no sensor stays idle before
      it expires.
    - ``max_codes``: registered sensor codes per source; the idlest is evicted.
    - ``duplicate_memory``: frames remembered per code for duplicate detection.
    - ``max_refused_names``: refused type names (and hostnames) remembered, so a flood of
      unknown names costs a lookup each.
    - ``max_reply_memory``: (address, code) pairs whose last '3' / '1,<code>' is remembered for
      rate-limiting the replies.
    - ``refusal_rate`` / ``refusal_burst``: refused specs fully handled (logged, stored as an
      event) per source and second, after a burst; the rest are dropped and counted.
    - ``max_age`` / ``max_ahead``: with signing on, data whose GPS time is more than
      ``max_age`` seconds older, or ``max_ahead`` seconds newer, than its receive time is
      refused (``None``: not checked).
    - ``fleet_hostnames`` / ``fleet_addresses``: the optional allow-list; with it, no other
      hostname or radio address gets state.
    """

    max_sources: int = 1024
    unregistered_ttl: float = 60.0
    max_codes: int = 64
    duplicate_memory: int = 1024
    max_refused_names: int = 256
    max_reply_memory: int = 4096
    refusal_rate: float = 1.0
    refusal_burst: int = 20
    max_age: float | None = None
    max_ahead: float | None = None
    fleet_hostnames: frozenset[str] | None = None
    fleet_addresses: frozenset[int] | None = None

    def __post_init__(self) -> None:
        counts = (self.max_sources, self.max_codes, self.duplicate_memory,
                  self.max_refused_names, self.max_reply_memory, self.refusal_burst)
        if min(counts) < 1:
            raise SessionError("session limits must be at least 1")
        if not self.unregistered_ttl > 0 or self.refusal_rate < 0:
            raise SessionError("unregistered_ttl must be > 0 and refusal_rate >= 0")
        for age in (self.max_age, self.max_ahead):
            if age is not None and not age >= 0:
                raise SessionError("max_age and max_ahead must be >= 0 (or None)")

    def allows_address(self, address: int) -> bool:
        return self.fleet_addresses is None or address in self.fleet_addresses

    def allows_hostname(self, hostname: str) -> bool:
        return self.fleet_hostnames is None or hostname in self.fleet_hostnames


@dataclass(frozen=True)
class GuardStats:
    """What a session's bounds and checks evicted or refused since it started."""

    evicted_sources: int  # the idlest source forgotten: the table was full
    expired_sources: int  # a source without sensors forgotten after unregistered_ttl
    evicted_codes: int  # the idlest code of a source forgotten: max_codes reached
    forgotten_frames: int  # duplicate memory entries dropped: duplicate_memory reached
    evicted_names: int  # refused names forgotten: max_refused_names reached
    evicted_replies: int  # reply rate-limit entries forgotten: max_reply_memory reached
    rate_limited: int  # refused specs dropped unhandled: refusal_rate exceeded
    not_allowed: int  # frames from addresses or hostnames outside the fleet allow-list
    restored_marks: int  # newest accepted (GPS time, seq) per (address, code) restored


class TokenBucket:
    """``rate`` tokens per second up to ``burst``; :meth:`take` spends one if there is one."""

    __slots__ = ("_at", "_tokens", "burst", "rate")

    def __init__(self, rate: float, burst: int, now: float) -> None:
        self.rate, self.burst = rate, burst
        self._tokens, self._at = float(burst), now

    def take(self, now: float) -> bool:
        if now > self._at:
            self._tokens = min(float(self.burst), self._tokens + (now - self._at) * self.rate)
            self._at = now
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return True
        return False

"""The link model: how a transmission over one hop fares at a given distance.

A unicast crosses each hop of its route as follows. The hop's *slow fade* (shadowing that
lasts longer than the retry burst of one packet) is drawn once per mesh attempt: with
probability ``fade_probability(d)`` every MAC attempt of that packet fails. Otherwise each
MAC attempt fails independently with ``attempt_error(d)`` (fast fading) and the sender
retries up to ``RR`` times. A route attempt succeeds when every hop does; DigiMesh then
returns a network ACK over the reverse route, and when data or ACK are lost the source
rediscovers the route and tries again (``MR`` mesh retries) — which is why a mesh can
deliver a payload twice.

``fade_probability`` is log-normal in distance (log-distance path loss with Gaussian
shadowing in dB): ``Phi(ln(d / (fade_median * max_range)) / fade_spread)``. Nothing is
received beyond ``max_range_m``. The defaults are calibrated (see ``tests/radio``) so that,
with the XBee defaults RR=10 and MR=1, a 3 km point-to-point link loses 7.3 % of unicasts
and the same distance over one relay half-way loses 0.8 % (the thesis measurements); within
1 km loss is about 1e-4.

Timings are modelled seconds (the emulator divides them by its ``time_scale``): a hop costs
``hop_delay_s`` plus up to ``hop_jitter_s`` plus the air time of each attempt at
``data_rate_bps`` (payload plus ``frame_overhead_bytes`` of PHY/MAC/mesh headers).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["LinkModel", "Position", "distance"]

Position = tuple[float, float, float]


def distance(a: Position, b: Position) -> float:
    return math.dist(a, b)


def _phi(x: float) -> float:
    return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))


@dataclass(frozen=True)
class LinkModel:
    """Radio physics, defaults like a sub-GHz XBee-PRO (900HP, 200 kbit/s, 4 km)."""

    max_range_m: float = 4000.0
    #: Distance, as a multiple of ``max_range_m``, at which a packet fades with probability 1/2.
    fade_median: float = 1.1130
    #: Spread of the log-normal fade curve (natural-log units).
    fade_spread: float = 0.64473
    #: Per-MAC-attempt error probability at ``max_range_m``; grows as (d / max_range)^2.
    attempt_error_at_max: float = 0.30
    data_rate_bps: float = 200_000.0
    frame_overhead_bytes: int = 30
    mac_ack_bytes: int = 12
    hop_delay_s: float = 0.003
    hop_jitter_s: float = 0.002
    mac_ack_timeout_s: float = 0.002
    retry_backoff_s: float = 0.003
    route_discovery_s: float = 0.020
    route_discovery_timeout_s: float = 0.5
    broadcast_slot_s: float = 0.005
    #: Routing cost of each extra hop (about a 5 % loss): relays are used when they help.
    hop_penalty: float = 0.05
    sensitivity_dbm: float = -101.0
    path_loss_exponent: float = 2.5

    def __post_init__(self) -> None:
        positive = (
            "max_range_m",
            "fade_median",
            "fade_spread",
            "data_rate_bps",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"LinkModel.{name} must be > 0")
        if not 0.0 <= self.attempt_error_at_max < 1.0:
            raise ValueError("LinkModel.attempt_error_at_max must be in [0, 1)")
        non_negative = (
            "frame_overhead_bytes",
            "mac_ack_bytes",
            "hop_delay_s",
            "hop_jitter_s",
            "mac_ack_timeout_s",
            "retry_backoff_s",
            "route_discovery_s",
            "route_discovery_timeout_s",
            "broadcast_slot_s",
            "hop_penalty",
        )
        for name in non_negative:
            if getattr(self, name) < 0:
                raise ValueError(f"LinkModel.{name} must be >= 0")

    # -- probabilities ----------------------------------------------------------------------
    def in_range(self, d: float) -> bool:
        return d <= self.max_range_m

    def fade_probability(self, d: float) -> float:
        """Probability that a packet (all its MAC attempts) is lost to slow fading."""
        if d > self.max_range_m:
            return 1.0
        if d <= 0.0:
            return 0.0
        return _phi(math.log(d / (self.fade_median * self.max_range_m)) / self.fade_spread)

    def attempt_error(self, d: float) -> float:
        """Probability that one MAC attempt fails when the packet is not faded."""
        if d > self.max_range_m:
            return 1.0
        return self.attempt_error_at_max * (d / self.max_range_m) ** 2

    def hop_delivery(self, d: float, mac_retries: int) -> float:
        """Probability that one packet crosses a hop of length ``d`` (after MAC retries)."""
        if d > self.max_range_m:
            return 0.0
        exhausted = self.attempt_error(d) ** (mac_retries + 1)
        return (1.0 - self.fade_probability(d)) * (1.0 - exhausted)

    def route_delivery(self, hops: Sequence[float], mac_retries: int) -> float:
        """Probability that one route attempt delivers the data (every hop succeeds)."""
        p = 1.0
        for d in hops:
            p *= self.hop_delivery(d, mac_retries)
        return p

    def unicast_loss(
        self, hops: Sequence[float], mac_retries: int = 10, mesh_retries: int = 1
    ) -> float:
        """Probability that a unicast over ``hops`` never reaches its destination."""
        if not hops:
            return 1.0
        return (1.0 - self.route_delivery(hops, mac_retries)) ** (mesh_retries + 1)

    def link_cost(self, d: float, mac_retries: int) -> float:
        """Routing metric of one hop (smaller is better): -ln(delivery) plus a hop penalty.

        Minimising the sum maximises the route's delivery probability, like DigiMesh's
        link-quality based route selection, while ``hop_penalty`` keeps good direct links
        direct (with the defaults a relay half-way is used beyond about 1.6 km).
        """
        p = self.hop_delivery(d, mac_retries)
        if p <= 0.0:
            return math.inf
        return -math.log(p) + self.hop_penalty

    # -- timings ----------------------------------------------------------------------------
    def airtime(self, payload_bytes: int) -> float:
        """Seconds on air for a frame carrying ``payload_bytes`` (headers included)."""
        return (payload_bytes + self.frame_overhead_bytes) * 8.0 / self.data_rate_bps

    def mac_ack_time(self) -> float:
        return self.mac_ack_bytes * 8.0 / self.data_rate_bps

    def rssi_dbm(self, d: float) -> float:
        """Received signal strength: sensitivity at max range, log-distance path loss."""
        d = max(d, 1.0)
        rssi = self.sensitivity_dbm + 10.0 * self.path_loss_exponent * math.log10(
            self.max_range_m / d
        )
        return min(rssi, -20.0)

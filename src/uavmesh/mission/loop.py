"""The planner's thread: rows in, roll plans out, one round every H steps of mission time.

Round ``k`` covers GPS times ``[T_k, T_k + H dt)`` with ``T_{k+1} = T_k + H dt``. The thread
wakes ``uplink_lead_s`` plus its own (measured) planning time before ``T_k``, folds the rows
received since the last round into the :class:`~uavmesh.mission.picture.GroundPicture`,
estimates each aircraft's pose at ``T_k`` from its fixes and the rolls it was sent
(:mod:`uavmesh.mission.predict`), has the planner
(:class:`~uavmesh.mission.planner.RoundPlanner`, in its worker process) refit the wind
estimate to the located winds and plan the round, and sends each aircraft its ``RollPlan``
(``header.stamp`` = ``T_k``) through the ground station. When it wakes too late for ``T_k``
(a slow machine) it moves the round to the next start it can still make; in between, the
aircraft loiter (:mod:`uavmesh.sim.failsafe`).

The loop knows the ground station only as an :class:`Uplink` (rows in, messages out) and its
settings as :class:`LoopSettings`: ``uavmesh mission`` runs it on the emulated fleet's
station and mission clock, ``uavmesh ground --plan`` on the live station and the system clock
(:mod:`uavmesh.mission.groundplan`).
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from uavmesh.clock import Clock
from uavmesh.errors import UavmeshError
from uavmesh.ground.feed import RowCallback, Subscription
from uavmesh.ground.schema import Row
from uavmesh.mission.config import MissionConfig
from uavmesh.mission.picture import GroundPicture, WindSamples
from uavmesh.mission.planner import RoundInput, RoundPlanning
from uavmesh.mission.predict import CommandLog, Pose, estimate_pose, extrapolate
from uavmesh.msgs import ROLL_PLAN_TYPE
from uavmesh.radio.transport import DeliveryStatus
from uavmesh.sim import Plan
from uavmesh.sim.failsafe import SafeLoiter
from uavmesh.timescale import gps_to_unix, unix_to_gps
from uavmesh.uav.messages import stamped

if TYPE_CHECKING:
    from uavmesh.ground.station import StatusCallback

__all__ = ["PLAN_TOPIC", "HistoryPoint", "LoopSettings", "PlannerLoop", "RoundRecord", "Sender",
           "Uplink"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
PLAN_TOPIC = "plan"
FIRST_PLAN_S = 1.0
"""Simulated seconds after the mission start at which the first round is due."""
MAX_LATENCY_S = 4.0
PLAN_TIME_PRIOR_S = 0.05
"""Wall seconds a round is assumed to take before one has been timed."""
RESEND_WITHIN_ROUND = 0.5
"""A plan the radio reports undelivered is sent again until this share of its round has
passed: arriving then, it still steers most of the round; later, the next round's plan is
about to go out."""
PLAN_HEADROOM = 1.5
"""A round's planning should fit its round this many times over (its time varies round to
round): beyond that the pacer slows the clock (:meth:`PlannerLoop.overrun`)."""


class Sender(Protocol):
    """What the loop sends through (:class:`~uavmesh.ground.GroundStation`)."""

    def send(self, uav_hostname: str, topic: str, type_name: str, msg: Any, *,
             on_status: StatusCallback | None = None) -> bool: ...


class Uplink(Sender, Protocol):
    """A ground station as the loop uses it: sends plans, and feeds it the rows it stored."""

    def subscribe(self, callback: RowCallback) -> Subscription: ...


@dataclass(frozen=True)
class LoopSettings:
    """The numbers the loop runs by (simulated seconds; see :class:`MissionConfig`)."""

    round_s: float
    uplink_lead_s: float = 0.6
    plan_copies: int = 2
    loiter_roll_deg: float = 30.0
    wind_points: int = 150
    final_wind_points: int = 300
    wind_noise: float = 0.02
    cut_uplink_at_s: float | None = None
    speed: float = 1.0
    """The clock's rate, where the clock does not say (a paced clock has ``rate``)."""

    @classmethod
    def of(cls, config: MissionConfig) -> LoopSettings:
        """A mission's settings."""
        return cls(round_s=config.round_s, uplink_lead_s=config.uplink_lead_s,
                   plan_copies=config.plan_copies, loiter_roll_deg=config.loiter_roll_deg,
                   wind_points=config.wind_points, final_wind_points=config.final_wind_points,
                   wind_noise=config.wind_noise, cut_uplink_at_s=config.cut_uplink_at_s,
                   speed=config.speed)


@dataclass(frozen=True)
class RoundRecord:
    """One planned round."""

    round_id: int
    start: float
    """Mission time (s) at which the plans start."""
    planned_at: float
    wall_s: float
    sent: tuple[str, ...]
    late: bool
    poses: tuple[Pose | None, ...] = ()
    """Each aircraft's estimated pose at the start (what the round was planned from)."""
    fitted: tuple[Pose | None, ...] = ()
    """Each aircraft's pose fitted at its latest fix (before extrapolation to the start)."""


@dataclass(frozen=True)
class HistoryPoint:
    """The ground's picture at one mission time."""

    t: float
    entropy_removed: float
    entropy_measured: float
    wind_rmse: float
    measurements: int
    information_gain: float = 0.0


@dataclass
class LoopStats:
    rounds: int = 0
    late_rounds: int = 0
    plans_sent: dict[str, int] = field(default_factory=dict)
    send_errors: int = 0
    plan_resends: int = 0
    """Plans sent again after the radio reported them undelivered."""
    last_round: dict[str, int] = field(default_factory=dict)


class PlannerLoop:
    """Runs the rounds on its own thread (:meth:`start`), or one at a time (:meth:`run_round`)."""

    def __init__(self, config: LoopSettings, picture: GroundPicture, planner: RoundPlanning,
                 sender: Sender, typestore: Any, clock: Clock, *,
                 truth_wind: FloatArray | None = None,
                 latency: Callable[[], float] | None = None) -> None:
        self.config = config
        self.picture = picture
        self.planner = planner
        self.sender = sender
        self.typestore = typestore
        self.clock = clock
        self.truth_wind = truth_wind
        self.latency = latency
        self.hostnames: tuple[str, ...] = tuple(picture.uavs)
        self.dt = picture.preset.dt
        loiter = SafeLoiter.for_preset(picture.preset, config.loiter_roll_deg)
        self.logs = {h: CommandLog(loiter, self.dt) for h in self.hostnames}
        self.rows: queue.SimpleQueue[Row] = queue.SimpleQueue()
        self.rounds: list[RoundRecord] = []
        self.history: list[HistoryPoint] = []
        self.stats = LoopStats(plans_sent=dict.fromkeys(self.hostnames, 0))
        self._plan_wall = PLAN_TIME_PRIOR_S
        self._round_began: float | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._resend_lock = threading.Lock()  # resends run on the radio's thread
        self.error: BaseException | None = None

    # -- time ------------------------------------------------------------------------------------

    def gps_now(self) -> float:
        return unix_to_gps(self.clock.now())

    def mission_time(self, gps: float) -> float:
        return gps - self.picture.gps0

    def _align_up(self, gps: float) -> float:
        steps = math.ceil((gps - self.picture.gps0) / self.dt - 1e-9)
        return self.picture.gps0 + steps * self.dt

    # -- feed side -------------------------------------------------------------------------------

    def on_row(self, row: Row) -> None:
        """The store feed's callback (commit thread): queue the row and return."""
        self.rows.put(row)

    def listen(self, uplink: Uplink) -> Subscription:
        """Take every row ``uplink`` stores from now on (close the subscription to stop)."""
        return uplink.subscribe(self.on_row)

    def _drain(self, until: float = math.inf) -> int:
        n = 0
        while True:
            try:
                row = self.rows.get_nowait()
            except queue.Empty:
                return n
            if row.t <= until:
                self.picture.add_row(row)
                n += 1

    # -- the thread ------------------------------------------------------------------------------

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="mission-planner", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 10.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            if self._thread.is_alive():
                log.error("the planner thread did not stop within %.1f s", timeout)
            self._thread = None

    def _run(self) -> None:
        try:
            self._rounds()
        except Exception as exc:  # reported by the mission; the fleet loiters meanwhile
            self.error = exc
            log.exception("the planner failed; no more plans are sent")

    def _need(self) -> float:
        """Simulated seconds a plan needs before it starts: planning time and the radio's
        latency (a low quantile of the uplink's delays, capped)."""
        return self._plan_wall * self._rate() + self._latency()

    def _latency(self) -> float:
        """The radio's latency (simulated s): a low quantile of the uplink's delays, capped."""
        return min(self.latency(), MAX_LATENCY_S) if self.latency is not None else 0.0

    def _rate(self) -> float:
        """Simulated seconds per wall second now (a paced clock's current rate)."""
        return float(getattr(self.clock, "rate", self.config.speed))

    def _lead(self) -> float:
        """When to wake before a round starts: what it needs plus the uplink margin."""
        return self.config.uplink_lead_s + self._need()

    def overrun(self) -> float:
        """Simulated seconds by which planning outgrows its round at the clock's rate now, with
        headroom (0 while it fits); the round in progress counts with its time so far. A lag
        signal for the pacer, which then slows the clock before rounds start late.

        The uplink's lead and latency count too, though they only move the wake-up earlier:
        measured without them (planning alone against the round), 300-s missions ran ~15 %
        faster but had 6-13 late rounds instead of 0-2 and lost up to 8 % of their
        information gain."""
        wall = self._plan_wall
        began = self._round_began
        if began is not None:
            wall = max(wall, time.perf_counter() - began)
        need = PLAN_HEADROOM * wall * self._rate() + self._latency() + self.config.uplink_lead_s
        return max(0.0, need - self.config.round_s)

    def rate_ceiling(self, lag: float = 0.0) -> float:
        """The highest clock rate at which :meth:`overrun`, from the rounds timed so far, stays
        at or under ``lag``: the pacer holds the clock there rather than growing it into
        the overrun and then cutting it."""
        room = self.config.round_s + lag - self._latency() - self.config.uplink_lead_s
        return max(0.0, room) / (PLAN_HEADROOM * self._plan_wall)

    def _rounds(self) -> None:
        start = self._align_up(self.picture.gps0 + FIRST_PLAN_S)
        round_id = 0
        while not self._stop.is_set():
            self.clock.sleep_until(gps_to_unix(start - self._lead()), self._stop)
            if self._stop.is_set():
                return
            now = self.gps_now()
            late = now + self._need() > start
            if late:
                start = self._align_up(now + self._lead())
            self.run_round(now, start, round_id, late=late)
            start += self.config.round_s
            round_id += 1

    # -- one round -------------------------------------------------------------------------------

    def run_round(self, now: float, start: float, round_id: int, *,
                  late: bool = False) -> RoundRecord:
        """Fold in the received rows, plan the round that starts at GPS ``start``, send it."""
        t0 = self._round_began = time.perf_counter()
        try:
            with self._lock:
                samples = self._refresh(now)
                fitted, poses, predicted = self._poses(start)
                rin = RoundInput(self.picture.step_of(start), poses, predicted)
                rolls = self.planner.plan(self.picture.belief, samples, rin)
                sent = self._send(start, round_id, rolls) if self._uplink_on(now) else ()
                self.picture.adopt_wind(self.planner.wind, int(samples.measurements.shape[0]))
                self._record(now)
        finally:
            self._round_began = None
        wall = time.perf_counter() - t0
        self._plan_wall = 0.8 * self._plan_wall + 0.2 * wall
        record = RoundRecord(round_id, self.mission_time(start), self.mission_time(now),
                             wall, sent, late, tuple(poses), tuple(fitted))
        self.rounds.append(record)
        self.stats.rounds += 1
        self.stats.late_rounds += int(late)
        return record

    def _uplink_on(self, now: float) -> bool:
        cut = self.config.cut_uplink_at_s
        return cut is None or self.mission_time(now) < cut

    def _refresh(self, now: float) -> WindSamples:
        """Fold in the rows received; the located winds for the planner to fit the round's
        wind estimate to (in its worker process, off this interpreter)."""
        self._drain()
        self.picture.update(now)
        return self.picture.wind_samples(self.config.wind_points, self.config.wind_noise)

    def _record(self, now: float) -> None:
        rmse = math.nan
        if self.truth_wind is not None:
            from uavmesh.plan.wind_estimate import wind_rmse

            rmse = wind_rmse(self.picture.estimate, self.truth_wind)
        p = self.picture
        self.history.append(HistoryPoint(self.mission_time(now), p.entropy_removed(),
                                         p.entropy_measured(), rmse, len(p.winds),
                                         p.information_gain()))

    def pose_at(self, hostname: str,
                gps: float) -> tuple[Pose | None, Pose | None, list[tuple[int, int]]]:
        """``hostname``'s pose fitted at its latest fix, extrapolated to GPS ``gps``, and the
        cells it flies on the way after its last located wind."""
        track = self.picture.track(hostname)
        fixes = track.fixes[-16:]
        log_ = self.logs[hostname]
        if fixes:
            log_.phase = fixes[-1].t  # fixes are stamped on the aircraft's step grid
        pose = estimate_pose(fixes, log_)
        if pose is None:
            return None, None, []
        at, steps = extrapolate(pose, gps, log_)
        last_wind = self.picture.last_wind_time(hostname)
        cells = [(round(s.x), round(s.y)) for s in steps if s.t > last_wind]
        return pose, at, cells

    def _poses(self, start: float) -> tuple[list[Pose | None], list[Pose | None],
                                            list[list[tuple[int, int]]]]:
        fitted, poses, predicted = [], [], []
        for h in self.hostnames:
            fit, pose, cells = self.pose_at(h, start)
            fitted.append(fit)
            poses.append(pose)
            predicted.append(cells)
        return fitted, poses, predicted

    def _send(self, start: float, round_id: int,
              rolls: Sequence[tuple[float, ...] | None]) -> tuple[str, ...]:
        sent = []
        for hostname, plan in zip(self.hostnames, rolls, strict=True):
            if plan is None:
                continue
            msg = stamped(self.typestore, ROLL_PLAN_TYPE, start, round_id=round_id,
                          dt=self.dt, roll=list(plan))
            try:
                self._uplink(hostname, msg, start, self.config.plan_copies - 1)
            except UavmeshError as exc:
                self.stats.send_errors += 1
                log.debug("round %d: no plan for %s: %s", round_id, hostname, exc)
                continue
            self.logs[hostname].add(Plan(start, self.dt, plan, round_id))
            self.stats.plans_sent[hostname] += 1
            self.stats.last_round[hostname] = round_id
            sent.append(hostname)
        return tuple(sent)

    def _uplink(self, hostname: str, msg: Any, start: float, resends: int) -> None:
        """Send a plan; while ``resends`` are left, again each time the radio reports it
        undelivered and it is still worth flying (a plan is sent once, not as copies in a
        row: copies double the ground radio's queue, behind which the aircraft's network ACKs
        and the other aircraft's plans wait)."""
        def again(status: DeliveryStatus | None) -> None:
            if status is DeliveryStatus.SUCCESS or not self._worth_resending(start):
                return
            with self._resend_lock:
                self.stats.plan_resends += 1
            try:
                self._uplink(hostname, msg, start, resends - 1)
            except UavmeshError as exc:
                log.debug("no resend of the plan for %s: %s", hostname, exc)

        self.sender.send(hostname, PLAN_TOPIC, ROLL_PLAN_TYPE, msg,
                         on_status=again if resends > 0 else None)

    def _worth_resending(self, start: float) -> bool:
        now = self.gps_now()
        return (not self._stop.is_set() and self._uplink_on(now)
                and now < start + RESEND_WITHIN_ROUND * self.config.round_s)

    # -- the end ---------------------------------------------------------------------------------

    def finish(self, end: float) -> None:
        """After the fleet stopped: fold in every row sampled up to GPS ``end``, locate what
        is left and fit the final wind estimate."""
        with self._lock:
            self._drain(until=end)
            self.picture.update(end)
            self.picture.locate_all()
            self.picture.refit_wind(self.config.final_wind_points, self.config.wind_noise)
            self._record(end)

    def snapshot(self) -> tuple[HistoryPoint | None, int]:
        """The latest history point and the number of rounds planned (for the live view)."""
        return (self.history[-1] if self.history else None), self.stats.rounds

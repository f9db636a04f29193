"""The planner on the live ground station: ``uavmesh ground --plan POLICY`` on real radios.

The ground station (:class:`~uavmesh.ground.GroundStation`) receives, stores and answers the
fleet; :class:`StationPlanner` closes the loop on it with the mission's own planner thread
(:class:`~uavmesh.mission.loop.PlannerLoop`): the belief map, the wind estimate and every
aircraft's pose come from the rows the station stores, the plans go up as ``RollPlan``
messages through the station, each checked against the geofence first, and when the planner
stops (the station stops, or the planner fails) the aircraft fly their on-board loiter.

It lives here, above ``ground``, because it composes the station with ``plan`` and ``sim``
(which ``ground`` may not import); ``uavmesh ground``'s wiring (``ground/cli.py``) builds it
from ``ground.toml``'s ``[plan]`` and ``[map]`` (:func:`plan_setup`) and hands it to the
station's runner. :func:`ground_document` writes those sections for a mission, so a mission's
``config/ground.toml`` runs the same loop on hardware.

Time is the station's system clock, read as GPS time: on hardware the aircraft stamp their
samples with GPS time, which is real time; the belief's decay and the rounds count from the
moment the planner starts.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from uavmesh.clock import Clock, SystemClock
from uavmesh.ground.config import GroundConfig, MapConfig, PlanConfig
from uavmesh.ground.errors import GroundConfigError
from uavmesh.ground.feed import Subscription
from uavmesh.mission.config import ROUND_STEPS, MissionConfig
from uavmesh.mission.live import LivePublisher
from uavmesh.mission.loop import LoopSettings, PlannerLoop, Uplink
from uavmesh.mission.monitor import LinkMonitor
from uavmesh.mission.picture import GroundPicture
from uavmesh.mission.planner import RoundPlanner
from uavmesh.mission.planworker import PlannerWorker, open_round_planner
from uavmesh.mission.tracks import GeoFrame
from uavmesh.plan.presets import Preset
from uavmesh.sim.failsafe import SafeLoiter
from uavmesh.timescale import unix_to_gps
from uavmesh.world.sensors import CELL_M, GeoOrigin

__all__ = ["PlanSetup", "StationPlanner", "ground_document", "plan_sections", "plan_setup"]

log = logging.getLogger(__name__)

PUBLISH_INTERVAL_S = 0.5  # how often the live views get the belief, plans and rounds


@dataclass(frozen=True)
class PlanSetup:
    """What the station plans with, resolved and checked from ``[plan]`` and ``[map]``."""

    policy: str
    hostnames: tuple[str, ...]
    preset: Preset
    """The planner's numbers on the configured map (its shape and, in cells, its speed)."""
    frame: GeoFrame
    settings: LoopSettings
    seed: int = 0
    process: bool = True
    """Plan in a :class:`~uavmesh.mission.planworker.PlannerWorker` (``plan.process``)."""


def _map_preset(preset: Preset, area: MapConfig) -> Preset:
    """``preset`` on ``area``: its shape, and the aircraft's speed and turn in cells of
    ``area.cell_m`` (the preset's are in cells of :data:`CELL_M`)."""
    scale = CELL_M / area.cell_m
    return preset.replace(map_x=area.width, map_y=area.height, speed=preset.speed * scale,
                          gravity=preset.gravity * scale)


def plan_setup(config: GroundConfig, policy: str | None = None) -> PlanSetup | None:
    """The plan ``config`` asks for (``policy`` overrides ``plan.policy``); None: no plan.

    Raises :class:`GroundConfigError` naming the key that is missing or bad.
    """
    from uavmesh.plan.errors import PolicyError, PresetError
    from uavmesh.plan.presets import get_preset
    from uavmesh.plan.registry import resolve_policy

    plan = config.plan
    chosen = policy if policy is not None else plan.policy
    if chosen is None:
        return None
    key = "--plan" if policy is not None else "plan.policy"
    try:
        resolve_policy(chosen, mission=True)
    except PolicyError as exc:
        raise GroundConfigError(key, str(exc)) from exc
    if config.map is None:
        raise GroundConfigError("map", "required section is missing: the planned area "
                                "(origin_latitude, origin_longitude, cell_m, width, height)")
    if not plan.uavs:
        raise GroundConfigError("plan.uavs", "required key is missing: the aircraft to plan for")
    try:
        preset = _map_preset(get_preset(plan.preset), config.map)
    except PresetError as exc:
        raise GroundConfigError("plan.preset", str(exc)) from exc
    area = config.map
    origin = GeoOrigin(area.origin_latitude, area.origin_longitude, area.origin_altitude_m)
    settings = LoopSettings(
        round_s=ROUND_STEPS * preset.dt, uplink_lead_s=plan.uplink_lead_s,
        plan_copies=plan.plan_copies, loiter_roll_deg=plan.loiter_roll_deg,
        wind_points=plan.wind_points, wind_noise=plan.wind_noise)
    return PlanSetup(chosen, tuple(plan.uavs), preset, GeoFrame(origin, area.cell_m), settings,
                     plan.seed, plan.process)


class StationPlanner:
    """The planner loop on a running ground station (``uavmesh ground --plan``).

    :meth:`start` it once the station runs, :meth:`stop` it before the station closes. The
    prior belief is uniform at the preset's lowest confidence: the ground knows nothing yet.
    """

    def __init__(self, setup: PlanSetup, typestore: Any, clock: Clock | None = None) -> None:
        self.setup = setup
        self.typestore = typestore
        self.clock = clock if clock is not None else SystemClock()
        preset = setup.preset
        self.prior = np.full(preset.shape, preset.confidence_low, dtype=np.float64)
        self.planner = self._round_planner()
        self.monitor = LinkMonitor(setup.hostnames)
        self.loop: PlannerLoop | None = None
        self._subscriptions: list[Subscription] = []
        self._stopped = threading.Event()
        self._publishing: threading.Thread | None = None

    def _round_planner(self) -> RoundPlanner | PlannerWorker:
        """In a worker process unless ``plan.process`` is off (the XBee drivers' threads
        would otherwise wait behind each round's search)."""
        s = self.setup
        return open_round_planner(
            s.preset, len(s.hostnames), s.policy, self.prior, process=s.process, seed=s.seed,
            loiter=SafeLoiter.for_preset(s.preset, s.settings.loiter_roll_deg))

    def start(self, station: Uplink, live: Any = None) -> None:
        """Plan for the fleet on ``station`` from now on (the first round is a second away);
        with ``live`` (a :class:`~uavmesh.dashboard.LiveSink`), show the belief and plans."""
        s = self.setup
        picture = GroundPicture(s.preset, self.prior, s.frame, s.hostnames,
                                unix_to_gps(self.clock.now()))
        self.loop = PlannerLoop(s.settings, picture, self.planner, station, self.typestore,
                                self.clock, latency=self.monitor.latency)
        self._subscriptions = [station.subscribe(self.monitor.on_row), self.loop.listen(station)]
        self.loop.start()
        if live is not None:
            self._publish_to(LivePublisher(live, picture, self.loop, self.clock, picture.gps0))
        log.info("planning for %s with %s on a %dx%d map of %g m cells", ", ".join(s.hostnames),
                 s.policy, *s.preset.shape, s.frame.cell_m)

    def _publish_to(self, publisher: LivePublisher) -> None:
        publisher.announce()

        def run() -> None:
            while not self._stopped.wait(PUBLISH_INTERVAL_S):
                loop = self.loop
                rounds = loop.stats.rounds if loop is not None else 0
                statuses = {} if loop is None or loop.error is None else \
                    {uav: "plan failed" for uav in self.setup.hostnames}
                publisher.tick(statuses, {"rounds": rounds})

        self._publishing = threading.Thread(target=run, name="plan-live", daemon=True)
        self._publishing.start()

    def stop(self) -> None:
        """No more plans: the aircraft loiter once their last plan ends."""
        self._stopped.set()
        if self._publishing is not None:
            self._publishing.join(timeout=2.0)
        if self.loop is not None:
            self.loop.stop()
        for sub in self._subscriptions:
            sub.close()
        self._subscriptions = []
        if isinstance(self.planner, PlannerWorker):
            self.planner.close()

    def status_line(self) -> str:
        if self.loop is None:
            return "plan: not started"
        stats = self.loop.stats
        if self.loop.error is not None:
            return f"plan FAILED after {stats.rounds} rounds (aircraft loiter)"
        return f"plan round {stats.rounds} (late {stats.late_rounds})"

    def summary(self) -> dict[str, Any]:
        """Rounds, plans sent and geofence cuts per aircraft (JSON-friendly)."""
        loop = self.loop
        stats = loop.stats if loop is not None else None
        return {
            "policy": self.setup.policy,
            "rounds": stats.rounds if stats else 0,
            "late_rounds": stats.late_rounds if stats else 0,
            "send_errors": stats.send_errors if stats else 0,
            "plan_resends": stats.plan_resends if stats else 0,
            "plans_sent": dict(stats.plans_sent) if stats else {},
            "geofence_cuts": dict(zip(self.setup.hostnames, self.planner.geofence_cuts,
                                      strict=True)),
            "error": None if loop is None or loop.error is None else str(loop.error),
        }


def plan_sections(config: MissionConfig, shape: tuple[int, int]) -> dict[str, Any]:
    """``[plan]`` and ``[map]`` of a mission's ``ground.toml`` (as parsed TOML)."""
    policy = config.policy
    if policy == "sac" and config.sac_policy_dir is not None:
        policy = str(config.sac_policy_dir)  # the trained policy the mission flew
    plan = PlanConfig(policy=policy, uavs=list(config.hostnames), preset=config.preset,
                      seed=config.seed, loiter_roll_deg=config.loiter_roll_deg,
                      uplink_lead_s=config.uplink_lead_s, plan_copies=config.plan_copies,
                      wind_noise=config.wind_noise, wind_points=config.wind_points)
    lat, lon, alt = config.origin
    area = MapConfig(origin_latitude=lat, origin_longitude=lon, origin_altitude_m=alt,
                     cell_m=CELL_M, width=shape[0], height=shape[1])
    return {"plan": plan.model_dump(), "map": area.model_dump()}


def ground_document(config: MissionConfig, shape: tuple[int, int], port: str,
                    baud: int) -> dict[str, Any]:
    """A mission's ``ground.toml``: its station's radio and store, and the plan it flew."""
    return {"radio": {"port": port, "baud": baud}, "store": {"db": config.db},
            **plan_sections(config, shape)}

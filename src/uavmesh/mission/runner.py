"""The mission: the emulated fleet, the ground station and the planner, closed in one loop.

:func:`run_mission` (or :class:`Mission`) runs, in this process:

1. the mesh emulator and one ``uavmesh uav`` node per aircraft (:mod:`.fleet`), all on one
   :class:`~uavmesh.clock.ScaledClock` running ``speed`` times faster than real time;
2. the ground station (:class:`~uavmesh.ground.GroundStation`) on the ground's emulated XBee,
   storing every sample in the store (``<out>/mission.sqlite`` by default);
3. the planner (:mod:`.loop`), fed by the store's live feed only: it builds its belief map
   and wind estimate from the rows that arrived and uplinks each aircraft's next
   ``RollPlan`` through the station, over the same mesh;
4. the live view (:mod:`.view`) and, at the end, the report (:mod:`.report`) and
   ``summary.json``.

BLAS runs single-threaded during a mission: a multi-threaded OpenBLAS fighting the radio
threads for two cores makes the GP wind fit 40x slower.
"""

from __future__ import annotations

import logging
import math
import statistics
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from uavmesh.clockshare import PublishedClock
from uavmesh.dashboard import LiveSink
from uavmesh.mission.config import MissionConfig
from uavmesh.mission.errors import MissionConfigError, MissionError
from uavmesh.mission.fleet import BAUD, EmulatedFleet
from uavmesh.mission.groundplan import ground_document
from uavmesh.mission.live import LivePublisher
from uavmesh.mission.loop import LoopSettings, PlannerLoop
from uavmesh.mission.monitor import LinkMonitor, UavLink
from uavmesh.mission.pace import LagSignals, PaceConfig, Pacer, planner_lag
from uavmesh.mission.picture import GroundPicture
from uavmesh.mission.planner import RoundPlanning
from uavmesh.mission.planworker import PlannerWorker, open_round_planner
from uavmesh.mission.plume_fit import PlumeEstimate, fit_plume
from uavmesh.mission.procfleet import ProcessFleet
from uavmesh.mission.report import ReportData, write_report
from uavmesh.mission.result import MissionResult, UavSummary, keep_up_warnings, plan_following
from uavmesh.mission.tomlout import dumps
from uavmesh.mission.tracks import GeoFrame
from uavmesh.mission.view import FleetLine, LiveView, ViewState
from uavmesh.mission.world import METHANE_G_MOL, MissionWorld, build_world
from uavmesh.sim.failsafe import SafeLoiter
from uavmesh.timescale import gps_to_unix, unix_to_gps
from uavmesh.world.sensors import GeoOrigin

__all__ = ["Mission", "run_mission"]

log = logging.getLogger(__name__)

PLUME_THRESHOLD_PPM = 1.0
"""The plume's area is where it exceeds this (the report compares true and estimated areas)."""
SILENT_S = 5.0
"""An aircraft not heard from for this long (simulated) shows as silent."""
MIN_RATE = 0.5
"""The slowest a paced mission runs (x0.5: the pipeline is then far behind anyway)."""
START_RATE = 1.0
"""A paced mission starts at real time and speeds up while the machine keeps up (slow start:
the start-up, with every radio registering at once, is the busiest moment)."""
VIEW_INTERVAL_S = 0.25
"""Wall seconds between two looks of the views at the mission (the terminal's redraw rate):
the fleet table's delay quantiles, computed every flight step, held the GIL 4 % of a 10-UAV
mission."""


@contextmanager
def _single_threaded_blas() -> Iterator[None]:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        yield


def _median_max(values: list[float]) -> tuple[float, float] | None:
    return (statistics.median(values), max(values)) if values else None


Fleet = EmulatedFleet | ProcessFleet
"""The aircraft and their mesh: threads of this process, or processes (``--processes``)."""


@dataclass
class _Live:
    """The running parts of a mission (between start and stop)."""

    fleet: Fleet
    store: Any
    station: Any
    loop: PlannerLoop
    monitor: LinkMonitor
    picture: GroundPicture
    clock: PublishedClock
    gps0: float
    wall0: float
    pacer: Pacer
    subscriptions: list[Any] = field(default_factory=list)
    states: dict[str, Any] = field(default_factory=dict)
    """The aircraft as last seen by the mission loop (the flights are not read after)."""


class Mission:
    """One mission (see the module docstring); :meth:`run` returns its result."""

    def __init__(self, config: MissionConfig, *, stream: TextIO | None = None,
                 live: LiveSink | None = None) -> None:
        self.config = config
        self.view = LiveView(stream, config.view)
        self.live_sink = live
        """Where the dashboard / Foxglove get the mission's picture (None: nowhere)."""
        self._publisher: LivePublisher | None = None
        self._stop = threading.Event()
        self._fleet_error: str | None = None
        self.live: _Live | None = None
        """The running parts, kept after the run for inspection (tests, notebooks)."""

    def stop(self) -> None:
        """End the mission early (from another thread); the report is still written."""
        self._stop.set()

    # -- the whole mission -----------------------------------------------------------------------

    def run(self) -> MissionResult:
        from uavmesh.mission.outdir import check_out_dir
        from uavmesh.msgs import load_typestore
        from uavmesh.plan.presets import get_preset

        c = self.config
        problem = check_out_dir(c.out_dir)
        if problem:
            raise MissionConfigError(problem)
        c.out_dir.mkdir(parents=True, exist_ok=True)
        world = build_world(get_preset(c.preset), c.uavs, c.seed)
        typestore = load_typestore()
        with ExitStack() as stack:
            planner = self._planner(world, stack)
            stack.enter_context(_single_threaded_blas())
            links = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="uavmesh-mesh-")))
            fleet: Fleet = (ProcessFleet if c.processes else EmulatedFleet)(c, world, typestore,
                                                                            links)
            stack.callback(fleet.close)
            return self._with_fleet(fleet, world, typestore, planner, stack)

    def _planner(self, world: MissionWorld, stack: ExitStack) -> RoundPlanning:
        """The round planner, warmed up: in a worker process unless ``plan_process`` is off."""
        c = self.config
        planner = open_round_planner(
            world.preset, c.uavs, c.policy, world.prior, process=c.plan_process, seed=c.seed,
            sac_dir=c.sac_policy_dir, loiter=SafeLoiter.for_preset(world.preset,
                                                                   c.loiter_roll_deg))
        if isinstance(planner, PlannerWorker):
            stack.callback(planner.close)
        return planner

    def _with_fleet(self, fleet: Fleet, world: MissionWorld, typestore: Any,
                    planner: RoundPlanning, stack: ExitStack) -> MissionResult:
        from uavmesh.ground import open_store
        from uavmesh.radio import open_transport

        fleet.open_radios()
        # restarted when the mission starts, at the pace's first rate: at --speed (x100 for
        # max), building the nodes let the mission's first seconds pass before the pacer ran
        clock = PublishedClock(self._pace_config().start_rate)
        try:
            ground_radio = open_transport(fleet.ground.url + f"?baud={BAUD}", clock=clock)
        except Exception as exc:
            raise MissionError(f"cannot open the ground station's emulated radio: {exc}") from exc
        stack.callback(ground_radio.close)
        store = stack.enter_context(open_store(self.config.db))
        live = self._start(fleet, world, typestore, planner, store, ground_radio, clock)
        interrupted = False
        try:
            self._fly(live)
        except KeyboardInterrupt:
            interrupted = True
            log.warning("interrupted: stopping the mission and writing the report")
        finally:
            end = self._shutdown(live)
        return self._finish(live, world, end, interrupted)

    # -- start, fly, stop ------------------------------------------------------------------------

    def _start(self, fleet: Fleet, world: MissionWorld, typestore: Any,
               planner: RoundPlanning, store: Any, radio: Any, clock: PublishedClock) -> _Live:
        from uavmesh.ground import GroundStation

        c = self.config
        clock.restart()
        gps0 = unix_to_gps(fleet.begin(clock))
        station = GroundStation(radio, store, typestore, clock=clock, to_gps=unix_to_gps)
        frame = GeoFrame(GeoOrigin(*c.origin))
        picture = GroundPicture(world.preset, world.prior, frame, c.hostnames, gps0)
        monitor = LinkMonitor(c.hostnames)
        loop = PlannerLoop(LoopSettings.of(c), picture, planner, station, typestore, clock,
                           truth_wind=world.true_wind(), latency=monitor.latency)
        pacer = Pacer(clock, self._pace_config(), self._lag_of(fleet, loop, monitor, clock),
                      ceilings={"planning time": loop.rate_ceiling})
        live = _Live(fleet, store, station, loop, monitor, picture, clock, gps0,
                     time.monotonic(), pacer)
        self.live = live
        live.subscriptions = [store.feed.subscribe(monitor.on_row),
                              loop.listen(station)]
        if self.live_sink is not None:
            self._publisher = LivePublisher(self.live_sink, picture, loop, clock, gps0)
            live.subscriptions.append(self._publisher.start(store))
        self._write_configs(fleet)
        station.start()
        fleet.start()
        loop.start()
        log.info("mission started: %d UAVs, %s, %.0f s at x%g", c.uavs, c.policy,
                 c.duration_s, c.speed)
        return live

    def _pace_config(self) -> PaceConfig:
        c = self.config
        if c.realtime or not c.paced:
            return PaceConfig(max_rate=c.speed, min_rate=c.speed)
        return PaceConfig(max_rate=c.speed, min_rate=min(c.speed, MIN_RATE),
                          initial_rate=min(c.speed, START_RATE))

    def _lag_of(self, fleet: Fleet, loop: PlannerLoop, monitor: LinkMonitor,
                clock: Any) -> LagSignals:
        """Simulated seconds the mission is behind: the oldest sample still waiting on board
        for its radio, a round the planner started late or planning that outgrows its round
        at this rate, or rows that reached the store later than the radio explains (the
        emulator's and the ground's backlog)."""
        return LagSignals({
            "late rounds": planner_lag(lambda: loop.stats.late_rounds, self.config.round_s),
            "planning time": loop.overrun,
            "ground queueing": monitor.queueing,
            "on-board backlog": lambda: max(fleet.backlog_ages(clock.now()), default=0.0),
        })

    def _write_configs(self, fleet: Fleet) -> None:
        directory = self.config.out_dir / "config"
        fleet.write_configs(directory)
        doc = ground_document(self.config, fleet.world.shape, fleet.ground_port, BAUD)
        header = ("uavmesh ground --config ground.toml: the ground station of this mission"
                  " (port: its emulated XBee),\nplanning as it did ([plan], [map]). On hardware"
                  " set radio.port and radio.baud to the ground XBee's;\nsee docs/mission.md.")
        (directory / "ground.toml").write_text(dumps(doc, header))

    def _fly(self, live: _Live) -> None:
        dt = self.config.dt
        viewed = -math.inf
        while not self._stop.is_set():
            now = live.clock.now()
            if unix_to_gps(now) - live.gps0 >= self.config.duration_s:
                return
            states = live.states = live.fleet.follow()
            if live.loop.error is not None:
                log.error("the planner failed (%s): ending the mission", live.loop.error)
                return
            self._fleet_error = live.fleet.failure()
            if self._fleet_error is not None:
                log.error("the fleet failed (%s): ending the mission", self._fleet_error)
                return
            if time.monotonic() - viewed >= VIEW_INTERVAL_S:
                viewed = time.monotonic()
                view_state = self._view_state(live, states)
                self.view.show(view_state)
                self._publish(view_state)
            live.pacer.update()
            live.clock.sleep_until(now + dt, self._stop)

    def _shutdown(self, live: _Live) -> float:
        """Stop planner, fleet and station; the GPS time the mission ended."""
        end = min(unix_to_gps(live.clock.now()), live.gps0 + self.config.duration_s)
        live.states = live.fleet.follow()
        live.loop.stop()
        live.fleet.stop()
        if not live.station.flush(10.0):
            log.warning("the ground station did not commit everything within 10 s")
        live.station.close()
        for sub in live.subscriptions:
            sub.close()
        return end

    # -- the result ------------------------------------------------------------------------------

    def _finish(self, live: _Live, world: MissionWorld, end: float,
                interrupted: bool) -> MissionResult:
        from uavmesh.ground.stats import link_stats
        from uavmesh.ground.store import store_file
        from uavmesh.plan.wind_estimate import wind_rmse

        live.loop.finish(end)
        wall = time.monotonic() - live.wall0
        picture = live.picture
        rmse = wind_rmse(picture.estimate, world.true_wind())
        links = link_stats(live.store)
        plume = fit_plume(picture.gas_array(), _mean(picture.estimate), world.shape,
                          molar_mass_g_mol=METHANE_G_MOL)
        result = MissionResult(
            config=self.config, out_dir=self.config.out_dir, wall_s=wall,
            mission_s=end - live.gps0, entropy_removed=picture.entropy_removed(),
            entropy_measured=picture.entropy_measured(),
            information_gain=picture.information_gain(),
            wind_rmse=rmse, wind_measurements=len(picture.winds),
            rounds=live.loop.stats.rounds, late_rounds=live.loop.stats.late_rounds,
            round_wall_s=_median_max([r.wall_s for r in live.loop.rounds]),
            uavs=self._uav_summaries(live, end, links), plume=_plume_summary(plume, world),
            counters=dict(vars(picture.counters)), interrupted=interrupted,
            planner_error=None if live.loop.error is None else str(live.loop.error),
            speed_achieved=live.pacer.achieved(), pace_slowdowns=live.pacer.slowed,
            pace_causes=dict(live.pacer.slowed_by),
            fleet_error=self._fleet_error, plan_resends=live.loop.stats.plan_resends,
        )
        result.warnings = keep_up_warnings(result.uavs, self.config.speed)
        for warning in result.warnings:
            log.warning("%s", warning)
        final = self._view_state(live, live.states)
        self.view.final(final)
        self._publish(final, plume=plume)
        data = self._report_data(live, world, end, plume, links)
        result.files = write_report(result, data, live.store)
        result.files["summary"] = self.config.out_dir / "summary.json"
        database = store_file(self.config.db)
        if database is not None:
            result.files["database"] = database
        result.files["flights"] = self.config.flights_dir
        result.write_summary(self.config.out_dir / "summary.json")
        return result

    def _uav_summaries(self, live: _Live, end: float, links: list[Any]) -> list[UavSummary]:
        lines = {s.uav: s for s in links if s.topic == "*"}
        out = []
        for i, h in enumerate(self.config.hostnames):
            flown = live.fleet.record(h)
            states = flown.trajectory
            since, until = _system(live.gps0), _system(end)
            follow = plan_following(states, flown.received, self.config.dt, flown.gps_of,
                                    since, until)
            off = sum(1 for s in states if since <= s.time <= until
                      and not _on_map(s.x, s.y, live.picture.preset.shape))
            left = flown.left_map_at
            guard = flown.guard
            s = lines.get(h)
            out.append(UavSummary(
                uav=h, packets=s.packets if s else 0, drops=s.drops if s else 0,
                drop_rate=s.drop_rate if s else 0.0, delay_mean=s.delay_mean if s else None,
                delay_q1=s.delay_q1 if s else None, delay_median=s.delay_median if s else None,
                delay_q3=s.delay_q3 if s else None, delay_p95=s.delay_p95 if s else None,
                plans_sent=live.loop.stats.plans_sent[h], plans_received=len(flown.received),
                plans_late=flown.late(), geofence_cuts=live.loop.planner.geofence_cuts[i],
                onboard_cuts=guard.cut + guard.refused, onboard_stale=guard.stale,
                onboard_refused=guard.refused, onboard_backstop=guard.in_flight,
                plan_covered=follow.covered,
                plan_followed=follow.followed, off_map_steps=off,
                left_map_at=None if left is None else unix_to_gps(left) - live.gps0,
            ))
        return out

    def _report_data(self, live: _Live, world: MissionWorld, end: float,
                     plume: PlumeEstimate | None, links: list[Any]) -> ReportData:
        since, until = _system(live.gps0), _system(end)
        tracks = {}
        for h, states in live.fleet.trajectories().items():
            pts = [(s.x, s.y) for s in states if since <= s.time <= until]
            tracks[h] = np.array(pts).reshape(-1, 2)
        fixes = {h: np.array([(f.x, f.y) for f in live.picture.track(h).fixes]).reshape(-1, 2)
                 for h in self.config.hostnames}
        winds = np.array([(x, y) for _t, x, y, _u, _v in live.picture.winds]).reshape(-1, 2)
        return ReportData(world, np.array(live.picture.belief.confidence),
                          live.picture.estimate, tracks, fixes, winds,
                          live.picture.gas_array(), plume, live.loop.history, links)

    # -- the live view ---------------------------------------------------------------------------

    def _publish(self, s: ViewState, plume: PlumeEstimate | None = None) -> None:
        if self._publisher is None:
            return
        progress = {"t": s.t, "duration": s.duration, "rounds": s.rounds, "speed": s.speed,
                    "information_gain": s.information_gain, "wind_rmse": s.wind_rmse,
                    "entropy_removed": s.entropy_removed}
        self._publisher.tick({line.uav: line.status for line in s.fleet}, progress,
                             force=plume is not None)
        if plume is not None:
            self._publisher.sink.set_plume({"source": [float(v) for v in plume.source],
                                            "rate_g_s": plume.rate_g_s})

    def _view_state(self, live: _Live, states: dict[str, Any]) -> ViewState:
        gps = unix_to_gps(live.clock.now())
        point, rounds = live.loop.snapshot()
        lines = [self._fleet_line(link, live, states.get(link.uav), gps)
                 for link in live.monitor.snapshot()]
        return ViewState(
            t=min(gps - live.gps0, self.config.duration_s), duration=self.config.duration_s,
            wall_s=time.monotonic() - live.wall0, policy=self.config.policy, rounds=rounds,
            speed=live.clock.rate,
            entropy_removed=None if point is None else point.entropy_removed,
            information_gain=None if point is None else point.information_gain,
            wind_rmse=None if point is None else point.wind_rmse, fleet=lines,
        )

    def _fleet_line(self, link: UavLink, live: _Live, state: Any, gps: float) -> FleetLine:
        plans, last_round = live.fleet.plan_progress(link.uav)
        seen = None if link.last_rx is None else max(0.0, gps - link.last_rx)
        status = "ok"
        if state is not None and not _on_map(state.x, state.y, live.picture.preset.shape):
            status = "OFF MAP"
        elif seen is None or seen > SILENT_S:
            status = "silent"
        return FleetLine(
            uav=link.uav, last_seen_s=seen, packets=link.packets, drops=link.drops,
            delay_p50=link.delay_p50, delay_p95=link.delay_p95,
            plan_round=last_round, plans=plans,
            x=None if state is None else state.x, y=None if state is None else state.y,
            status=status,
        )


def _system(gps: float) -> float:
    """The mission clock's system time at GPS time ``gps``."""
    return gps_to_unix(gps)


def _on_map(x: float, y: float, shape: tuple[int, int]) -> bool:
    return 0 <= round(x) < shape[0] and 0 <= round(y) < shape[1]


def _mean(estimate: Any) -> tuple[float, float]:
    return float(np.mean(estimate[0])), float(np.mean(estimate[1]))


def _plume_summary(plume: PlumeEstimate | None, world: MissionWorld) -> dict[str, Any]:
    if plume is None:
        return {}
    truth = world.true_plume_ppm()
    sx, sy = world.plume.source
    err = math.hypot(plume.source[0] - sx, plume.source[1] - sy) * 10.0
    above, found = truth > PLUME_THRESHOLD_PPM, plume.field_ppm > PLUME_THRESHOLD_PPM
    union = int(np.sum(above | found))
    return {
        "source": [float(v) for v in plume.source], "true_source": [sx, sy],
        "source_error_m": err, "rate_g_s": plume.rate_g_s, "true_rate_g_s": world.plume.rate_g_s,
        "threshold_ppm": PLUME_THRESHOLD_PPM,
        "area_iou": float(np.sum(above & found)) / union if union else 0.0,
        "true_peak_ppm": float(truth.max()), "samples": plume.samples,
        "fit_rms_ppm": plume.rms_ppm,
    }


def run_mission(config: MissionConfig, *, stream: TextIO | None = None,
                live: LiveSink | None = None) -> MissionResult:
    """Run one mission (see :class:`Mission`); ``live`` gets its picture as it flies."""
    return Mission(config, stream=stream, live=live).run()


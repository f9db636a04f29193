"""The mission report: ``report.md`` and its figures, from the finished mission.

Figures (PNG, matplotlib's Agg backend): the aircraft tracks over the final confidence map,
the wind estimate against the truth, the plume estimate against the true plume, the delay
map (:func:`uavmesh.ground.plot_delay_map`), and entropy removed and wind RMSE over mission
time. Tables: the link statistics of the thesis (Table 2.3: drop rate, mean delay, Q1,
median, Q3) per aircraft and topic, and the plans each aircraft was sent and flew.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavmesh.ground.stats import LinkStats
from uavmesh.mission.config import speed_label
from uavmesh.mission.loop import HistoryPoint
from uavmesh.mission.plume_fit import PlumeEstimate
from uavmesh.mission.result import MissionResult
from uavmesh.mission.world import MissionWorld

__all__ = ["ReportData", "write_report"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
DPI = 110
QUIVER_STEP = 5
PLUME_RANGE = 1e-4
"""The plume figures show four decades below the true peak."""


@dataclass(frozen=True)
class ReportData:
    """What the report draws, besides the :class:`MissionResult`."""

    world: MissionWorld
    confidence: FloatArray
    estimate: FloatArray
    tracks: Mapping[str, FloatArray]
    """True flown positions per aircraft, ``(n, 2)`` cells."""
    fixes: Mapping[str, FloatArray]
    """Received positions per aircraft, ``(n, 2)`` cells."""
    winds: FloatArray
    """Located wind samples ``(n, 2)`` cells."""
    gas: FloatArray
    """Located gas samples ``(n, 3)``: x, y, ppm."""
    plume: PlumeEstimate | None
    history: Sequence[HistoryPoint]
    link: Sequence[LinkStats]


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _extent(shape: tuple[int, int]) -> tuple[float, float, float, float]:
    return -0.5, shape[0] - 0.5, -0.5, shape[1] - 0.5


def _map(ax: Any, values: FloatArray, shape: tuple[int, int], **kw: Any) -> Any:
    image = ax.imshow(values.T, origin="lower", extent=_extent(shape), **kw)
    ax.set_xlabel("x (cells of 10 m)")
    ax.set_ylabel("y (cells)")
    ax.set_aspect("equal")
    return image


def plot_tracks(data: ReportData, path: Path) -> Path:
    plt = _plt()
    shape = data.world.shape
    fig, ax = plt.subplots(figsize=(10, 5.6))
    image = _map(ax, data.confidence, shape, cmap="viridis", vmin=0.5, vmax=1.0)
    fig.colorbar(image, ax=ax, label="confidence (ground belief)", shrink=0.8)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (name, track) in enumerate(sorted(data.tracks.items())):
        color = colors[(k + 1) % len(colors)]
        if len(track):
            ax.plot(track[:, 0], track[:, 1], "-", color=color, lw=1.2, label=f"{name} flown")
            ax.plot(track[0, 0], track[0, 1], "o", color=color, ms=7, mec="white")
        fixes = data.fixes.get(name)
        if fixes is not None and len(fixes):
            ax.plot(fixes[:, 0], fixes[:, 1], ".", color=color, ms=2.5, alpha=0.8)
    sx, sy = data.world.plume.source
    ax.plot(sx, sy, "*", color="red", ms=14, mec="white", label="gas source")
    ax.set_xlim(-0.5, shape[0] - 0.5)
    ax.set_ylim(-0.5, shape[1] - 0.5)
    ax.set_title("Tracks over the final confidence map (dots: positions received)")
    ax.legend(loc="upper right", fontsize="small", framealpha=0.8)
    return _save(fig, path, plt)


def _quiver(ax: Any, wind: FloatArray, shape: tuple[int, int], title: str) -> Any:
    speed = np.hypot(wind[0], wind[1])
    image = _map(ax, speed, shape, cmap="Blues", vmin=0.0,
                 vmax=max(float(speed.max()), 1e-6))
    gx, gy = np.meshgrid(np.arange(0, shape[0], QUIVER_STEP),
                         np.arange(0, shape[1], QUIVER_STEP), indexing="ij")
    ax.quiver(gx, gy, wind[0][gx, gy], wind[1][gx, gy], angles="xy", scale_units="xy",
              scale=0.08, width=0.003)
    ax.set_title(title)
    return image


def plot_wind(data: ReportData, rmse: float | None, path: Path) -> Path:
    plt = _plt()
    shape = data.world.shape
    truth = data.world.true_wind()
    fig, axes = plt.subplots(3, 1, figsize=(8.5, 12))
    _quiver(axes[0], truth, shape, "True wind (cells/s)")
    _quiver(axes[1], data.estimate, shape, "Estimated from the received winds (GP)")
    error = np.hypot(*(data.estimate - truth))
    image = _map(axes[2], error, shape, cmap="magma")
    if len(data.winds):
        axes[2].plot(data.winds[:, 0], data.winds[:, 1], ".", color="cyan", ms=1.5)
    fig.colorbar(image, ax=axes[2], label="|estimate - truth| (cells/s)", shrink=0.8)
    title = "Error" + ("" if rmse is None else f" (RMSE {rmse:.3f} cells/s)")
    axes[2].set_title(title + "; dots: measurements")
    return _save(fig, path, plt)


def _log_norm(vmax: float) -> Any:
    from matplotlib.colors import LogNorm

    return LogNorm(vmin=vmax * PLUME_RANGE, vmax=vmax, clip=True)


def plot_plume(data: ReportData, path: Path) -> Path:
    plt = _plt()
    shape = data.world.shape
    truth = data.world.true_plume_ppm()
    vmax = max(float(truth.max()), 1e-9)
    floor = vmax * PLUME_RANGE
    fig, axes = plt.subplots(2, 1, figsize=(8.5, 8.5))
    image = _map(axes[0], np.maximum(truth, floor), shape, cmap="inferno", norm=_log_norm(vmax))
    sx, sy = data.world.plume.source
    axes[0].plot(sx, sy, "*", color="cyan", ms=12, label="true source")
    if len(data.gas):
        axes[0].scatter(data.gas[:, 0], data.gas[:, 1], c=np.maximum(data.gas[:, 2], floor),
                        s=5, cmap="inferno", norm=_log_norm(vmax), edgecolors="white",
                        linewidths=0.2)
    axes[0].set_title("True plume (ppm, log scale) and the gas samples received")
    axes[0].legend(loc="upper right", fontsize="small")
    fig.colorbar(image, ax=axes[0], label="ppm", shrink=0.8)
    if data.plume is not None:
        est = data.plume
        image = _map(axes[1], np.maximum(est.field_ppm, floor), shape, cmap="inferno",
                     norm=_log_norm(vmax))
        axes[1].plot(sx, sy, "*", color="cyan", ms=12, label="true source")
        axes[1].plot(*est.source, "X", color="lime", ms=10, label="estimated source")
        axes[1].legend(loc="upper right", fontsize="small")
        axes[1].set_title(f"Plume fitted to the samples (rate {est.rate_g_s:.2f} g/s)")
        fig.colorbar(image, ax=axes[1], label="ppm", shrink=0.8)
    else:
        axes[1].set_title("No gas samples with a concentration: no plume estimate")
        axes[1].axis("off")
    return _save(fig, path, plt)


def plot_progress(history: Sequence[HistoryPoint], path: Path) -> Path:
    plt = _plt()
    t = np.array([p.t for p in history])
    removed = np.array([p.entropy_removed for p in history]) * 100.0
    gain = np.array([p.information_gain for p in history]) * 100.0
    measured = np.array([p.entropy_measured for p in history]) * 100.0
    rmse = np.array([p.wind_rmse for p in history])
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    axes[0].plot(t, measured, "--", color="tab:olive", label="by the measurements (no decay)")
    axes[0].plot(t, removed, "-", color="tab:green", label="net of the decay")
    axes[0].plot(t, gain, "-", color="tab:red", lw=2,
                 label="information gain (against the map left unmeasured)")
    axes[0].axhline(0.0, color="grey", lw=0.8)
    axes[0].set_ylabel("entropy removed (%)")
    axes[0].legend(loc="best", fontsize="small")
    axes[0].grid(alpha=0.3)
    axes[0].set_title("The ground's map over mission time")
    axes[1].plot(t, rmse, "-", color="tab:blue")
    axes[1].set_ylabel("wind RMSE (cells/s)")
    axes[1].set_xlabel("mission time (s)")
    axes[1].grid(alpha=0.3)
    return _save(fig, path, plt)


def plot_delays(store: Any, path: Path) -> Path | None:
    from uavmesh.ground.errors import GroundError
    from uavmesh.ground.stats import plot_delay_map

    try:
        plot_delay_map(store, str(path))
    except GroundError as exc:
        log.warning("no delay map: %s", exc)
        return None
    return path


def _save(fig: Any, path: Path, plt: Any) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


# -- markdown -------------------------------------------------------------------------------------


def _ms(value: float | None) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value * 1e3:.1f}"


def link_table(lines: Sequence[LinkStats]) -> list[str]:
    out = ["| UAV | topic | packets | drops | drop rate (%) | mean delay (ms) | Q1 (ms) |"
           " median (ms) | Q3 (ms) |", "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for s in lines:
        topic = "**all**" if s.topic == "*" else s.topic
        out.append(f"| {s.uav} | {topic} | {s.packets} | {s.drops} | {s.drop_rate:.2f} |"
                   f" {_ms(s.delay_mean)} | {_ms(s.delay_q1)} | {_ms(s.delay_median)} |"
                   f" {_ms(s.delay_q3)} |")
    return out


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.1f}"


def plans_table(result: MissionResult) -> list[str]:
    out = ["| UAV | plans sent | received on board | late | cut by the ground's geofence |"
           " cut on board (refused whole) | stale, dropped on board | backstop steps on board |"
           " steps under a plan (%) | flown as planned (%) | left the map |",
           "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for u in result.uavs:
        left = "never" if u.left_map_at is None else f"at {u.left_map_at:.1f} s"
        out.append(f"| {u.uav} | {u.plans_sent} | {u.plans_received} | {u.plans_late} |"
                   f" {u.geofence_cuts} | {u.onboard_cuts} ({u.onboard_refused}) |"
                   f" {u.onboard_stale} | {u.onboard_backstop} |"
                   f" {_pct(u.plan_covered)} | {_pct(u.plan_followed)} |"
                   f" {left} |")
    return out


def _speed(value: float | None) -> str:
    return "-" if value is None else f"{value:.2g}"


def _round_walls(walls: tuple[float, float] | None) -> str:
    if walls is None:
        return ""
    median, most = (1e3 * w for w in walls)
    return f"; each took {median:.0f} ms of wall time (median), at most {most:.0f} ms"


def _cap(speed: float) -> str:
    label = speed_label(speed)
    return f"at most {label}" if label.startswith("x") else f"as fast as it keeps up ({label})"


def _causes(causes: dict[str, int]) -> str:
    """``; by ground queueing 5, late rounds 1`` (most first), or nothing without any."""
    ranked = sorted(causes.items(), key=lambda item: (-item[1], item[0]))
    return "; by " + ", ".join(f"{name} {n}" for name, n in ranked) if ranked else ""


def _headline(result: MissionResult) -> list[str]:
    c = result.config
    rmse = "-" if result.wind_rmse is None else f"{result.wind_rmse:.3f} cells/s"
    lines = [
        f"# Mission report: {c.uavs} UAVs, {c.policy}, {c.duration_s:.0f} s", "",
        f"- preset `{c.preset}`, seed {c.seed}, speed {_cap(c.speed)}, achieved"
        f" x{_speed(result.speed_achieved)} ({result.pace_slowdowns} slow-downs: the clock"
        f" slows when the machine falls behind{_causes(result.pace_causes)})"
        f" ({'with' if c.relay else 'no'} relay, ground station {c.ground_distance_m:.0f} m"
        " south of the map)",
        f"- mission time flown: {result.mission_s:.1f} s in {result.wall_s:.1f} s of wall time"
        + (" (interrupted)" if result.interrupted else ""),
        f"- **information gain: {100 * result.information_gain:.1f} %** of the prior map's"
        " entropy removed by the received measurements, against the same map left unmeasured"
        f" (entropy removed net of the decay: {100 * result.entropy_removed:.1f} %; by the"
        f" measurements alone: {100 * result.entropy_measured:.1f} %)",
        f"- **wind RMSE: {rmse}** (GP estimate from {result.wind_measurements} received winds"
        " against the true field)",
        f"- planning rounds: {result.rounds} ({result.late_rounds} started late: the planner"
        f" woke too late for them){_round_walls(result.round_wall_s)}",
    ]
    if result.plume:
        p = result.plume
        lines.append(f"- plume: source found {p['source_error_m']:.0f} m from the true one,"
                     f" rate {p['rate_g_s']:.2f} g/s (true {p['true_rate_g_s']:.2f}); the"
                     f" area above {p['threshold_ppm']:g} ppm overlaps the true one by"
                     f" {100 * p['area_iou']:.0f} % (IoU), from {p['samples']} gas samples")
    if result.planner_error:
        lines.append(f"- **planner failed**: {result.planner_error}")
    lines += [f"- **warning**: {w}" for w in result.warnings]
    return lines


def _figure(title: str, path: Path | None, out_dir: Path) -> list[str]:
    if path is None:
        return []
    return [f"## {title}", "", f"![{title}]({path.relative_to(out_dir).as_posix()})", ""]


def write_report(result: MissionResult, data: ReportData, store: Any) -> dict[str, Path]:
    """Draw the figures and write ``report.md`` into ``result.out_dir``; the files."""
    out = result.out_dir
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    files: dict[str, Path | None] = {
        "tracks": plot_tracks(data, figures / "tracks.png"),
        "wind": plot_wind(data, result.wind_rmse, figures / "wind.png"),
        "plume": plot_plume(data, figures / "plume.png"),
        "delay_map": plot_delays(store, figures / "delay_map.png"),
        "progress": plot_progress(data.history, figures / "progress.png"),
    }
    text = [*_headline(result), ""]
    text += _figure("Tracks over the final confidence map", files["tracks"], out)
    text += _figure("Entropy removed and wind RMSE over mission time", files["progress"], out)
    text += _figure("Wind estimate against the truth", files["wind"], out)
    text += _figure("Plume estimate from the gas samples", files["plume"], out)
    text += _figure("Delay map", files["delay_map"], out)
    text += ["## Link (uplink rows, thesis Table 2.3)", "", *link_table(data.link), ""]
    text += ["## Plans (downlink)", "", *plans_table(result), "",
             f"Each plan was sent once, and again while the radio reported it undelivered:"
             f" {result.plan_resends} plans were sent again.", ""]
    text += ["## Files", "", f"- database: `{result.config.db}`",
             f"- flight logs: `{result.config.flights_dir}/<uav>/*.mcap`",
             "- node configurations: `config/<uav>.toml`, `config/ground.toml`",
             "- summary: `summary.json`", ""]
    report = out / "report.md"
    report.write_text("\n".join(text))
    done = {k: v for k, v in files.items() if v is not None}
    done["report"] = report
    return done

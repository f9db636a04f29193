"""Every ``bench/`` script still runs, at its smallest size, and prints what the README's
tables are made of: one JSON object per line, each a result beside its baseline.

The numbers are not checked (no timed assertions: docs/CONVENTIONS.md), only that the scripts
have not rotted -- several reach into the code they measure (``bench/uplink_delay.py`` wraps
private methods), so a refactoring can break them silently.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

BENCH = Path(__file__).resolve().parents[2] / "bench"
RESULT_FIELDS = ("name", "value", "unit", "baseline", "baseline_value", "ratio")
"""The common row (README, Benchmarks): a result and its baseline from the same run."""

QUICK_RUNS = {
    "codec.py": ["--quick"],
    "env_step.py": ["--quick"],
    "fuzz_link.py": ["--quick"],
    "ingest.py": ["--quick"],
    "link_stats.py": ["--quick"],
    "mesh.py": ["--quick", "--nodes", "2"],
    "planner.py": ["--quick"],
    "spec_flood.py": ["--quick"],
}
"""The scripts printing the common row, and their smallest run (1-10 s of CPU each)."""


def run_bench(script: str, *args: str, timeout: float = 240) -> str:
    done = subprocess.run([sys.executable, str(BENCH / script), *args], capture_output=True,
                          text=True, timeout=timeout, cwd=BENCH.parent)
    assert done.returncode == 0, f"{script} exited {done.returncode}: {done.stderr[-3000:]}"
    return done.stdout


def json_lines(stdout: str) -> list[dict[str, Any]]:
    rows = [json.loads(line) for line in stdout.splitlines() if line.strip()]
    assert rows, "no output"
    assert all(isinstance(row, dict) for row in rows)
    return rows


def check_result_row(row: dict[str, Any]) -> None:
    assert [f for f in RESULT_FIELDS if f not in row] == [], row
    assert isinstance(row["name"], str) and isinstance(row["baseline"], str), row
    assert isinstance(row["value"], int | float) and math.isfinite(row["value"]), row
    assert isinstance(row["baseline_value"], int | float), row
    ratio = row["ratio"]
    if ratio is not None and row["baseline_value"]:  # of the unrounded numbers
        assert ratio == pytest.approx(row["value"] / row["baseline_value"], rel=0.03,
                                      abs=0.01), row


def test_every_script_has_a_smoke_run() -> None:
    covered = {*QUICK_RUNS, "predict.py", "dashboard.py", "uplink_delay.py", "mission.py"}
    assert {p.name for p in BENCH.glob("*.py")} == covered


@pytest.mark.parametrize("script", sorted(QUICK_RUNS))
def test_a_script_prints_results_beside_baselines(script: str) -> None:
    rows = json_lines(run_bench(script, *QUICK_RUNS[script]))
    for row in rows:
        check_result_row(row)
    assert len({(row["name"], row["baseline"]) for row in rows}) == len(rows), "a repeated row"


def test_predict_prints_lookups_beside_the_ten_plan_baseline() -> None:
    rows = json_lines(run_bench("predict.py", "--quick"))
    assert {(row["plans"], row["where"]) for row in rows} == {
        (150, "in_plan"), (150, "loiter_gap"), (1500, "in_plan"), (1500, "loiter_gap")}
    for row in rows:
        assert row["bench"] == "command_log.planned_roll" and isinstance(row["baseline"], str)
        assert row["ratio"] == pytest.approx(
            row["us_per_call"] / row["baseline_us_per_call"], rel=0.03, abs=0.01)


@pytest.mark.skipif(not Path("/usr/bin/chromium").is_file(), reason="needs /usr/bin/chromium")
def test_dashboard_latency_sees_every_sample() -> None:
    """Only the latency part: the CPU part flies three missions per repeat (no smaller size)."""
    (row,) = json_lines(run_bench("dashboard.py", "--only", "latency", "--samples", "10"))
    assert (row["bench"], row["result"], row["samples"], row["seen"]) == (
        "dashboard", "latency", 10, 10)
    assert 0 < row["median_ms"] <= row["p95_ms"] <= row["max_ms"]


@pytest.mark.slow
def test_uplink_delay_matches_payloads_through_every_probe() -> None:
    """A 15-s real-time mission (40 s of wall, 18 s of CPU here): one indented JSON object."""
    report = json.loads(run_bench("uplink_delay.py", "--quick"))
    assert report["samples"] > 0, report  # 0: a probe no longer sees its payloads
    for stage in ("delay", "on_board", "host_to_module", "radio_model", "emulator_late",
                  "module_to_host", "status_wait"):
        assert report[stage]["p50"] <= report[stage]["p95"], stage
    assert report["mission"]["plans"]["sent"] > 0


FLY_ONCE = """
import importlib.util, json, sys
spec = importlib.util.spec_from_file_location("bench_mission", sys.argv[1])
bench = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench)
print(json.dumps(bench.fly(1, 10.0, 10.0, True, 5)))
"""


@pytest.mark.slow
def test_mission_bench_flies_one_mission_and_reports_its_row() -> None:
    """``bench/mission.py`` has no cheap size: ``--quick`` flies four 3-UAV missions, two of
    them beside two busy loops (130 s of CPU here). So its ``fly`` runs once, 1 UAV for 10 s:
    the part that speaks to the mission's API."""
    done = subprocess.run([sys.executable, "-c", FLY_ONCE, str(BENCH / "mission.py")],
                          capture_output=True, text=True, timeout=240, cwd=BENCH.parent)
    assert done.returncode == 0, done.stderr[-3000:]
    (row,) = json_lines(done.stdout)
    assert row["speed_achieved"] > 0 and row["plans_sent"] > 0 and row["left_map"] == 0, row
    assert {"wall_s", "delay_p50_s", "delay_p95_s", "plans_applied", "plans_resent", "load_avg",
            "cpu_steal_pct"} <= set(row)
    assert row["cpu_steal_pct"] is None or 0 <= row["cpu_steal_pct"] <= 100, row

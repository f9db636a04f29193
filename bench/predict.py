"""The ground's aircraft prediction: cost of a commanded-roll lookup as a mission grows.

``CommandLog.planned_roll`` runs on every step that the planner flies an aircraft from its
last fix to a round's start. Prints one JSON object per result: the lookup's cost with a
log of ``plans`` plans, inside a plan and in a loiter gap (no plan flies: the worst case),
against the same lookup on a 10-plan log (the baseline, measured in this run). A flat ratio
means a long mission plans as fast as a short one.
"""

from __future__ import annotations

import argparse
import json
import time

from uavmesh.mission.predict import CommandLog
from uavmesh.sim.failsafe import SafeLoiter
from uavmesh.sim.flight import Plan

ROUND_S = 2.0
DT = 0.2


def log_of(plans: int) -> CommandLog:
    log = CommandLog(SafeLoiter((100, 50)), DT)
    for k in range(plans):
        log.add(Plan(ROUND_S * k, DT, (0.1,) * 10, k))
    return log


def per_call_us(log: CommandLog, t: float, calls: int) -> float:
    start = time.perf_counter()
    for _ in range(calls):
        log.planned_roll(t)
    return (time.perf_counter() - start) / calls * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer calls (a few seconds)")
    args = parser.parse_args()
    calls = 2_000 if args.quick else 20_000
    base = log_of(10)
    for plans in (150, 1500):  # a 300-s mission sends ~150 plans per aircraft
        log = log_of(plans)
        last = ROUND_S * (plans - 1)
        for where, t in (("in_plan", last + 0.5), ("loiter_gap", last + 100.0)):
            base_t = t - ROUND_S * (plans - 10)
            us = per_call_us(log, t, calls)
            ref = per_call_us(base, base_t, calls)
            print(json.dumps({"bench": "command_log.planned_roll", "plans": plans,
                              "where": where, "us_per_call": round(us, 2),
                              "baseline": "same lookup, 10 plans",
                              "baseline_us_per_call": round(ref, 2),
                              "ratio": round(us / ref, 2)}))


if __name__ == "__main__":
    main()

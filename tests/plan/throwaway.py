"""A throwaway policy to register in tests (shared by the plan and mission registry tests)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from uavmesh.plan.policies import Policy, PolicyContext
from uavmesh.plan.registry import PolicySpec, register_policy, unregister_policy
from uavmesh.plan.sim import Observation

STEADY_ROLL = 0.25


class SteadyPolicy:
    """Flies a constant roll."""

    name = "steady"
    needs_observation = False

    def __init__(self, spec: PolicySpec) -> None:
        self.spec = spec

    def reset(self, ctx: PolicyContext) -> None:
        pass

    def act(self, observation: Observation | None, ctx: PolicyContext) -> float:
        return STEADY_ROLL


@contextmanager
def steady_registered() -> Iterator[list[PolicySpec]]:
    """``steady`` registered while inside; yields the specs its factory was called with."""
    specs: list[PolicySpec] = []

    def factory(spec: PolicySpec) -> Policy:
        specs.append(spec)
        return SteadyPolicy(spec)

    register_policy("steady", factory, "a constant roll")
    try:
        yield specs
    finally:
        unregister_policy("steady")

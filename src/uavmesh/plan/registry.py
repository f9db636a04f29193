"""The one list of policies by name: every ``--policy``, the mission's check and its planner.

Modelled on Stable-Baselines3's ``policy_aliases``: a name maps to a factory. Each entry says
how to build one UAV's policy from a :class:`PolicySpec` (what a policy may need to be built:
preset, fleet size, seed, window, a trained-policy directory, whether the true wind is known).
``uavmesh evaluate`` and ``uavmesh mission`` list their choices from here, the mission's
configuration validates against it and both build their policies through
:func:`build_policy`. Adding a policy is one class (anywhere in ``uavmesh.plan``) and one
entry in :data:`POLICY_REGISTRY` below -- or :func:`register_policy` from outside.

A ``--policy`` value resolves (:func:`resolve_policy`) to a registered name, else to a
directory holding a trained policy (``policy.json``; a file in it names its directory), else
to a :class:`~uavmesh.plan.errors.PolicyError` that lists the names.

Only the standard library loads here (``uavmesh --help`` lists the names): each factory
imports its policy (numpy, onnxruntime for the trained ones) when it builds one.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from uavmesh.plan.errors import PolicyError

if TYPE_CHECKING:
    from uavmesh.plan.policies import Policy
    from uavmesh.plan.presets import Preset

__all__ = [
    "DEFAULT_MISSION_POLICY",
    "POLICY_REGISTRY",
    "PolicyEntry",
    "PolicyFactory",
    "PolicySpec",
    "build_policy",
    "make_policy",
    "policy_names",
    "register_policy",
    "resolve_policy",
    "unregister_policy",
]

DEFAULT_MISSION_POLICY = "lookahead"
"""The policy ``uavmesh mission`` flies unless told otherwise (the one that maps best in the
closed loop, docs/mission.md)."""
TRAINED_POLICY_FILE = "policy.json"
"""What marks a directory as a trained (exported) policy."""


@dataclass(frozen=True)
class PolicySpec:
    """What a factory may use to build the policy of UAV ``uav`` in a fleet of ``n_uavs``."""

    preset: Preset
    n_uavs: int = 1
    uav: int = 0
    seed: int = 0
    window: bool = True
    """Windowed observations (else the full map): picks the shipped SAC policy."""
    directory: Path | None = None
    """A trained-policy directory for ``sac`` (default: the one shipped for the preset)."""
    round_steps: int | None = None
    """Steps the caller flies before it plans again from a fresh world (a mission's round);
    a planner that looks further ahead need not replan within one. None: every step."""
    wind_known: bool = True
    """Whether the world the policy flies has the true wind. The mission's planning world has
    only an estimate, so a policy must not tune itself to it (the lawnmower's lane spacing
    then comes from the preset's prior wind)."""


PolicyFactory = Callable[[PolicySpec], "Policy"]


@dataclass(frozen=True)
class PolicyEntry:
    """One registered policy."""

    name: str
    factory: PolicyFactory
    summary: str
    """A few words for ``--help``."""
    mission: bool = True
    """Offered by ``uavmesh mission`` too (not just ``uavmesh evaluate``)."""


def _greedy(spec: PolicySpec) -> Policy:
    from uavmesh.plan.policies import GreedyPolicy

    return GreedyPolicy()


def _random(spec: PolicySpec) -> Policy:
    from uavmesh.plan.policies import RandomPolicy

    return RandomPolicy()


def _lawnmower(spec: PolicySpec) -> Policy:
    from uavmesh.plan.policies import LawnmowerPolicy, lawnmower_spacing

    return LawnmowerPolicy(spacing=None if spec.wind_known else lawnmower_spacing(spec.preset))


def _shipped_sac(spec: PolicySpec) -> Policy:
    from uavmesh.plan.shipped import shipped_policy_dir

    directory = spec.directory or shipped_policy_dir(spec.preset.name, spec.window)
    return _trained_policy(str(directory), "sac")


def _lookahead(spec: PolicySpec, *, shared_belief: bool = True) -> Policy:
    from uavmesh.plan.lookahead import LookaheadConfig, LookaheadPolicy

    config = LookaheadConfig(shared_belief=shared_belief)
    if spec.round_steps is not None:  # one search per round: the round's world is fresh
        config = config.for_rounds(spec.round_steps)
    return LookaheadPolicy(config)


def _entries(*entries: PolicyEntry) -> dict[str, PolicyEntry]:
    return {entry.name: entry for entry in entries}


POLICY_REGISTRY: dict[str, PolicyEntry] = _entries(
    PolicyEntry("sac", _shipped_sac, "the shipped SAC policy of the preset (turn-taking)"),
    PolicyEntry("lookahead", _lookahead,
                "receding-horizon search on the belief; several UAVs plan in turns"),
    PolicyEntry("greedy", _greedy, "best immediate reward of 17 rolls"),
    PolicyEntry("lawnmower", _lawnmower, "boustrophedon lanes along the long axis"),
    PolicyEntry("random", _random, "uniform random rolls", mission=False),
    PolicyEntry("lookahead-alone", functools.partial(_lookahead, shared_belief=False),
                "lookahead with each UAV planning alone on the belief (no turns)",
                mission=False),
)
"""Every policy by name, in the order ``--help`` lists them."""


def register_policy(
    name: str, factory: PolicyFactory, summary: str, *, mission: bool = True
) -> PolicyEntry:
    """Add a policy under ``name`` (a name already taken is an error)."""
    if not name or name in POLICY_REGISTRY:
        raise PolicyError(f"cannot register policy {name!r}: empty or already registered")
    entry = PolicyEntry(name, factory, summary, mission)
    POLICY_REGISTRY[name] = entry
    return entry


def unregister_policy(name: str) -> None:
    """Remove a registered policy."""
    if POLICY_REGISTRY.pop(name, None) is None:
        raise PolicyError(f"no policy {name!r} is registered")


def policy_names(*, mission: bool = False) -> tuple[str, ...]:
    """The registered names (with ``mission``: only those a mission can fly)."""
    return tuple(n for n, e in POLICY_REGISTRY.items() if e.mission or not mission)


def resolve_policy(text: str, *, mission: bool = False) -> str | Path:
    """A registered name, else the directory of a trained policy, else a :class:`PolicyError`."""
    names = policy_names(mission=mission)
    if text in names:
        return text
    choices = f"choose one of {', '.join(names)} or a trained policy directory"
    path = Path(text)
    if not path.exists():
        raise PolicyError(f"unknown policy {text!r}; {choices}")
    directory = path.parent if path.is_file() else path
    if not (directory / TRAINED_POLICY_FILE).is_file():
        raise PolicyError(
            f"{directory} is not a trained policy directory: {TRAINED_POLICY_FILE} is missing; "
            f"{choices}"
        )
    return directory


def build_policy(text: str, spec: PolicySpec, *, mission: bool = False) -> Policy:
    """The policy ``text`` names (see :func:`resolve_policy`) for the UAV ``spec`` describes.

    Baselines are fresh per call (they keep per-UAV state); trained policies are stateless
    and shared between calls.
    """
    resolved = resolve_policy(text, mission=mission)
    if isinstance(resolved, Path):
        return _trained_policy(str(resolved), None)
    return POLICY_REGISTRY[resolved].factory(spec)


def make_policy(name: str, preset: str | None = None, window: bool = True) -> Policy:
    """A policy from a registered name or a trained-policy path, for ``preset``'s first UAV."""
    from uavmesh.plan.presets import get_preset

    return build_policy(name, PolicySpec(get_preset(preset or "uavmesh"), window=window))


@functools.lru_cache(maxsize=16)
def _trained_policy(directory: str, name: str | None) -> Policy:
    from uavmesh.plan.onnx_policy import OnnxPolicy

    policy: Policy = OnnxPolicy(Path(directory), name=name)
    return policy

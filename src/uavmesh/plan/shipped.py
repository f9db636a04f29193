"""The SAC policies shipped in package data, one per preset (``--policy sac``)."""

from __future__ import annotations

from pathlib import Path

from uavmesh.plan.errors import PolicyError

POLICY_DIR = Path(__file__).parent / "models"


def shipped_policy_dir(preset: str, window: bool = True) -> Path:
    """Directory of the shipped SAC policy for ``preset`` (windowed or full-map)."""
    name = f"sac-{preset}-{'window' if window else 'full'}"
    path = POLICY_DIR / name
    if not (path / "policy.json").is_file():
        available = sorted(
            p.name for p in POLICY_DIR.glob("sac-*") if (p / "policy.json").is_file()
        )
        raise PolicyError(
            f"no shipped SAC policy {name!r}; available: {', '.join(available) or 'none'} "
            "(train one with `uavmesh train` and pass --policy PATH)"
        )
    return path

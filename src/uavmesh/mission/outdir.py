"""The output directory and store of a mission: always fresh, never overwritten."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

__all__ = ["check_db", "check_out_dir", "default_out_dir"]


def default_out_dir(now: datetime | None = None, base: Path = Path(".")) -> Path:
    """A fresh ``mission-<UTC time>`` directory name under ``base`` (never an existing one)."""
    stamp = (now or datetime.now(UTC)).strftime("%Y%m%d-%H%M%S")
    candidate = base / f"mission-{stamp}"
    k = 2
    while candidate.exists():
        candidate = base / f"mission-{stamp}-{k}"
        k += 1
    return candidate


def check_out_dir(out: Path) -> str | None:
    """Why ``out`` cannot be used (an existing non-empty directory, a file), else None."""
    if out.exists() and not out.is_dir():
        return f"{out} exists and is not a directory"
    above = next((p for p in out.parents if p.exists()), None)
    if above is not None and not above.is_dir():
        return f"cannot create {out}: {above} is a file, not a directory"
    if out.is_dir() and any(out.iterdir()):
        return f"{out} exists and is not empty: refusing to overwrite it (choose another --out)"
    return None


def check_db(url: str | None) -> str | None:
    """Why ``url`` cannot be used: an existing, non-empty SQLite file would mix two missions."""
    if url is None:
        return None
    from uavmesh.ground.errors import StoreUrlError
    from uavmesh.ground.store import store_file

    try:
        path = store_file(url)
    except StoreUrlError as exc:
        return str(exc)
    if path is not None and path.exists() and path.stat().st_size > 0:
        return f"{path} exists: refusing to add this mission to it (choose another --db)"
    return None

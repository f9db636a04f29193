"""Run evaluation episodes as Ray tasks (``uavmesh evaluate --ray [ADDRESS]``).

Ray is an optional extra (``pip install -e '.[cluster]'``); it is imported only here, when
asked for. Without an address a local Ray starts (or the one this process already
initialised is reused, as a test does with ``ray.init(num_cpus=2)``); with an address
(``ray://head:10001`` or ``auto``) the episodes go to that cluster, whose workers must have
uavmesh installed. Results come back in the order of the tasks (and an episode does not
depend on the host's thread count), so a summary is identical to the one of ``--workers``.
"""

from __future__ import annotations

import logging
import socket
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from uavmesh.plan.errors import ClusterError

__all__ = ["LOCAL_RAY", "check_reachable", "ray_map", "require_ray"]

logger = logging.getLogger(__name__)

LOCAL_RAY = "local"
"""The address that means: start (or reuse) a Ray on this machine."""

PROBE_TIMEOUT_S = 5.0
"""How long a cluster's head may take to accept a TCP connection before we give up (Ray
itself retries an unreachable address for a minute or more)."""

MISSING_RAY = "Ray is not installed; install the cluster extra: pip install -e '.[cluster]'"

T = TypeVar("T")
R = TypeVar("R")


def require_ray() -> None:
    """Raise :class:`ClusterError` with the install hint when Ray is not installed."""
    _import_ray()


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as exc:
        raise ClusterError(MISSING_RAY) from exc
    return ray


def check_reachable(address: str, timeout_s: float = PROBE_TIMEOUT_S) -> None:
    """Raise :class:`ClusterError` at once when nothing accepts a connection at a
    ``[ray://]HOST:PORT`` address; other forms (``auto``, local) are left to Ray."""
    host, sep, port_text = address.removeprefix("ray://").rpartition(":")
    if not sep or not port_text.isdigit():
        return
    try:
        with socket.create_connection((host.strip("[]"), int(port_text)), timeout=timeout_s):
            pass
    except OSError as exc:
        raise ClusterError(f"cannot reach Ray at {address!r}: {exc}") from exc


def _connect(ray: Any, address: str) -> bool:
    """Connect (or start a local Ray); True when this call did, so it also shuts it down."""
    if ray.is_initialized():
        return False
    try:
        if address == LOCAL_RAY:
            ray.init(include_dashboard=False, log_to_driver=False)
        else:
            check_reachable(address)
            ray.init(address=address, log_to_driver=False)
    except ClusterError:
        raise
    except Exception as exc:  # ray raises ConnectionError, RuntimeError, ValueError...
        raise ClusterError(f"cannot connect to Ray at {address!r}: {exc}") from exc
    logger.info("ray: %s", ray.cluster_resources())
    return True


def ray_map(
    fn: Callable[[T], R],
    tasks: Sequence[T],
    address: str = LOCAL_RAY,
    progress: Callable[[int], None] | None = None,
) -> list[R]:
    """``fn`` over ``tasks`` as Ray tasks; results in the order of ``tasks``.

    ``progress(n)`` is called as tasks finish (in whatever order they finish).
    """
    ray = _import_ray()
    started = _connect(ray, address)
    try:
        return _gather(ray, fn, tasks, progress)
    finally:
        if started:
            ray.shutdown()


def _gather(
    ray: Any, fn: Callable[[T], R], tasks: Sequence[T], progress: Callable[[int], None] | None
) -> list[R]:
    remote = ray.remote(fn)
    refs = [remote.remote(task) for task in tasks]
    index = {ref: i for i, ref in enumerate(refs)}
    results: list[Any] = [None] * len(refs)
    pending = list(refs)
    try:
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                results[index[ref]] = ray.get(ref)
                if progress is not None:
                    progress(1)
    except ray.exceptions.RayError as exc:
        for ref in pending:
            ray.cancel(ref)
        raise ClusterError(f"a Ray task failed: {exc}") from exc
    return results

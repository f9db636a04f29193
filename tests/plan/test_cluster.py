"""Episodes as Ray tasks (``uavmesh evaluate --ray``): same results as in-process."""

from __future__ import annotations

import socket
import sys
from collections.abc import Iterator

import pytest

from uavmesh.cli import main
from uavmesh.plan import ClusterError, evaluate
from uavmesh.plan.cluster import check_reachable, ray_map


@pytest.fixture
def no_ray(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError


def test_missing_ray_is_a_clear_error(no_ray: None) -> None:
    with pytest.raises(ClusterError, match=r"pip install -e '\.\[cluster\]'"):
        ray_map(_absolute, [1, -2])


def test_cli_without_ray_says_how_to_install(
    no_ray: None, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["evaluate", "--no-progress", "--ray", "--episodes", "1"]) == 2
    assert "cluster" in capsys.readouterr().err


def test_ray_and_workers_together_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", "--no-progress", "--ray", "--workers", "2"]) == 2
    assert "--ray or --workers" in capsys.readouterr().err


def free_loopback_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@pytest.mark.parametrize("form", ["127.0.0.1:{port}", "ray://127.0.0.1:{port}"])
def test_an_address_where_nothing_listens_fails_at_once(form: str) -> None:
    address = form.format(port=free_loopback_port())
    with pytest.raises(ClusterError, match="cannot reach Ray"):
        check_reachable(address, timeout_s=2.0)


def test_a_listening_head_passes_the_probe() -> None:
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        check_reachable(f"127.0.0.1:{server.getsockname()[1]}")


@pytest.mark.parametrize("address", ["auto", "local", "ray-head"])
def test_addresses_without_a_port_are_left_to_ray(address: str) -> None:
    check_reachable(address)  # no probe: returns without connecting anywhere


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    ray = pytest.importorskip("ray", reason="ray is not installed (the cluster extra)")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        yield
    finally:
        ray.shutdown()


def _fail(x: int) -> int:
    raise RuntimeError(f"episode {x} broke")


def _absolute(x: int) -> int:
    return abs(x)


def test_ray_map_keeps_task_order(local_ray: None) -> None:
    done: list[int] = []
    assert ray_map(_absolute, [3, -1, -4, 1], progress=done.append) == [3, 1, 4, 1]
    assert done == [1, 1, 1, 1]


def test_a_failing_task_is_a_cluster_error(local_ray: None) -> None:
    with pytest.raises(ClusterError, match="episode 2 broke"):
        ray_map(_fail, [2])


def test_ray_results_equal_in_process_results(local_ray: None) -> None:
    kwargs = dict(episodes=2, seed=1, preset="thesis-2022", keep_trajectories=False)
    local = evaluate(["lawnmower", "random"], [1, 2], **kwargs)  # type: ignore[arg-type]
    on_ray = evaluate(["lawnmower", "random"], [1, 2], ray_address="local", **kwargs)  # type: ignore[arg-type]
    assert [r.to_json() for r in on_ray] == [r.to_json() for r in local]

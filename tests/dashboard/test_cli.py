"""``uavmesh dashboard`` on a finished store, and the live-view options' refusals."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from uavmesh.cli import main
from uavmesh.dashboard.cli import TOKEN_ENV
from uavmesh.ground.store import Store

from .conftest import T0, Samples
from .test_api import get


def test_dashboard_browses_a_finished_store(store: Store, samples: Samples,
                                            tmp_path: Path) -> None:
    store.write([samples.pth_sample("uav1", T0 + i) for i in range(5)])
    env = {**os.environ, TOKEN_ENV: ""}
    child = subprocess.Popen(
        [sys.executable, "-m", "uavmesh.cli", "dashboard", "--db", store.url,
         "--listen", "127.0.0.1:0"], stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert child.stdout is not None
        line = child.stdout.readline()
        url = re.search(r"(http://\S+)", line)
        assert url is not None and "(5 rows)" in line, line
        status, fleet = get(url.group(1) + "api/fleet")
        assert status == 200 and fleet[0]["uav"] == "uav1" and fleet[0]["packets"] == 5
        assert fleet[0]["last_seen_s"] == 0.0  # counted from the store's newest row
    finally:
        child.send_signal(signal.SIGTERM)
        assert child.wait(15) == 0


@pytest.mark.parametrize("argv", [
    ["ground", "--config", "ground.toml", "--dashboard", "0.0.0.0:8080"],
    ["mission", "--dashboard", "192.168.1.2:8080"],
    ["dashboard", "--listen", "0.0.0.0:8080"],
    ["ground", "--config", "ground.toml", "--foxglove", "0.0.0.0:8765"],
    ["ground", "--config", "ground.toml", "--dashboard", "port"],
])
def test_beyond_loopback_without_a_token_is_a_usage_error(
        argv: list[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.delenv(TOKEN_ENV, raising=False)
    monkeypatch.chdir(tmp_path)
    if argv[0] == "mission":
        argv = [*argv, "--out", str(tmp_path / "m")]
    assert main(argv) == 2
    message = capsys.readouterr().err
    assert "error" in message and ("token" in message or "loopback" in message
                                   or "PORT" in message)
    assert not (tmp_path / "m").exists()


def test_an_empty_token_file_is_refused(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    empty = tmp_path / "token"
    empty.write_text("\n")
    assert main(["dashboard", "--listen", "0.0.0.0:0", "--dashboard-token-file",
                 str(empty)]) == 2
    assert "empty" in capsys.readouterr().err

"""``uavmesh mesh`` as a user runs it (a subprocess, stopped with a signal)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from uavmesh.radio import Address


def start(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "uavmesh.radio.cli", "mesh", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_mesh_command_lifecycle(tmp_path: Path, sig: signal.Signals) -> None:
    from digi.xbee.devices import DigiMeshDevice

    directory = tmp_path / "ports"
    proc = start(
        "--node",
        "ground:0,0",
        "--node",
        "uav1:3000,0,120",
        "--dir",
        str(directory),
        "--seed",
        "3",
        "--api-mode",
        "2",
        "--np",
        "73",
    )
    try:
        assert proc.stdout is not None
        lines = [json.loads(proc.stdout.readline()) for _ in range(2)]
        assert [line["name"] for line in lines] == ["ground", "uav1"]
        for line in lines:
            assert line["address"] == str(Address.from_name(line["name"]))
            assert line["port"] == str(directory / line["name"])
            assert os.path.realpath(line["port"]).startswith("/dev/pts/")
        device = DigiMeshDevice(lines[1]["port"], 115200)
        device.open()
        try:
            assert str(device.get_64bit_addr()) == lines[1]["address"]
            assert device.get_parameter("NP") == bytearray(b"\x00\x49")
        finally:
            device.close()
    finally:
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert not directory.exists()  # created by the command, removed again


def test_existing_file_is_not_overwritten(tmp_path: Path) -> None:
    (tmp_path / "ground").write_text("keep me")
    proc = start("--node", "ground:0,0", "--dir", str(tmp_path))
    out, err = proc.communicate(timeout=10)
    assert proc.returncode == 2
    assert "refusing to overwrite" in err and out == ""
    assert (tmp_path / "ground").read_text() == "keep me"


@pytest.mark.parametrize(
    "args",
    [
        ["--node", "bad name:0,0"],
        ["--node", "a:1"],
        ["--node", "a:0,0", "--node", "a:1,1"],
        ["--node", "a:0,0", "--api-mode", "3"],
        ["--node", "a:0,0", "--np", "0"],
    ],
)
def test_bad_usage_exits_2(tmp_path: Path, args: list[str]) -> None:
    proc = start(*args, "--dir", str(tmp_path / "d"))
    proc.communicate(timeout=10)
    assert proc.returncode == 2
    assert not (tmp_path / "d").exists()

import json
import subprocess
import sys
from pathlib import Path

import pytest

from uavmesh.cli import main
from uavmesh.sim import SIM_SENSOR_KINDS, SimGps
from uavmesh.uav import UavConfigError, load_config, parse_config, resolve_sensors

from .helpers import node_config

ISSUE_EXAMPLE = """\
hostname = "plane1"
[radio]
port = "mesh/plane1"          # serial device or an emulator port
baud = 115200
ground = "0013A20000000001"   # the ground station radio's 64-bit address
signing_key_file = ""         # optional
[log]
dir = "flights"
[sim]                         # only for simulated sensors
seed = 1
start = [20.0, 20.0, 0.0]     # x, y (cells), heading (rad)
[[sensor]]
kind = "sim.gps"              # sim.gps | sim.pth | sim.wind | sim.gas | "package.module:Class"
rate_hz = 1.0
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "plane.toml"
    path.write_text(text)
    return path


def test_the_issue_example_loads(tmp_path: Path) -> None:
    config = load_config(write(tmp_path, ISSUE_EXAMPLE), SIM_SENSOR_KINDS)
    assert config.hostname == "plane1"
    assert config.radio is not None and config.radio.baud == 115200
    assert config.sim is not None and config.sim.start == (20.0, 20.0, 0.0)
    [spec] = resolve_sensors(config, SIM_SENSOR_KINDS)
    assert spec.cls is SimGps and spec.name == "gps" and spec.config.rate_hz == 1.0


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        (("[log]", "[log]\ncolour = 1"), "log.colour"),
        (("baud = 115200", "baud = -3"), "radio.baud"),
        (('ground = "0013A20000000001"', 'ground = "xyz"'), "radio.ground"),
        (('hostname = "plane1"', 'hostname = "plane,1"'), "hostname"),
        (("rate_hz = 1.0", "rate_hz = 0"), "sensor[0].rate_hz"),
        (("rate_hz = 1.0", "rate_hz = 1.0\nnoise_mm = 2"), "sensor[0].noise_mm"),
        (('kind = "sim.gps"', 'kind = "sim.radar"'), "sensor[0].kind"),
        (('kind = "sim.gps"', 'kind = "nosuchpkg.mod:Cls"'), "sensor[0].kind"),
        (("seed = 1", "seed = 1\nwind = 3"), "sim.wind"),
        (("start = [20.0, 20.0, 0.0]", "start = [20.0]"), "sim.start[1]"),
    ],
)
def test_bad_keys_are_named(tmp_path: Path, edit: tuple[str, str], key: str) -> None:
    path = write(tmp_path, ISSUE_EXAMPLE.replace(*edit))
    with pytest.raises(UavConfigError) as info:
        load_config(path, SIM_SENSOR_KINDS)
    assert info.value.key == key


def test_unknown_top_level_key(tmp_path: Path) -> None:
    with pytest.raises(UavConfigError, match="unknown key") as info:
        parse_config({**node_config(tmp_path), "radios": {}})
    assert info.value.key == "radios"


def test_missing_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(UavConfigError, match="cannot read"):
        load_config(tmp_path / "nope.toml")
    with pytest.raises(UavConfigError, match="not valid TOML"):
        load_config(write(tmp_path, "hostname = \n"))


def test_duplicate_sensor_names(tmp_path: Path) -> None:
    doc = node_config(tmp_path, sensor=[{"kind": "sim.gps"}, {"kind": "sim.gps"}])
    names = [s.name for s in resolve_sensors(parse_config(doc), SIM_SENSOR_KINDS)]
    assert names == ["gps", "gps2"]
    doc = node_config(
        tmp_path, sensor=[{"kind": "sim.pth", "name": "a"}, {"kind": "sim.gas", "name": "a"}]
    )
    with pytest.raises(UavConfigError) as info:
        resolve_sensors(parse_config(doc), SIM_SENSOR_KINDS)
    assert info.value.key == "sensor[1].name"


def test_cli_exits_2_naming_the_key(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, ISSUE_EXAMPLE.replace("rate_hz = 1.0", "rate_hz = 1.0\nbogus = 1"))
    assert main(["uav", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert "sensor[0].bogus" in err and "unknown key" in err


def test_cli_check(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["uav", "--config", str(write(tmp_path, ISSUE_EXAMPLE)), "--check"]) == 0
    assert json.loads(capsys.readouterr().out)["hostname"] == "plane1"


def test_cli_subprocess_bad_value(tmp_path: Path) -> None:
    path = write(tmp_path, ISSUE_EXAMPLE.replace("baud = 115200", 'baud = "fast"'))
    proc = subprocess.run(
        [sys.executable, "-m", "uavmesh.cli", "uav", "--config", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 2
    assert "radio.baud" in proc.stderr

"""``uavmesh new-sensor`` writes a sensor that runs: generate one and run its own test."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from rosbags.typesys.store import Typestore

from uavmesh.cli import main
from uavmesh.uav import NewSensorError
from uavmesh.uav.newsensor import generate_sensor, names_for


@pytest.mark.parametrize(
    ("name", "module", "cls"),
    [
        ("pth_probe", "pth_probe", "PthProbe"),
        ("PthProbe", "pth_probe", "PthProbe"),
        ("gas-sniffer2", "gas_sniffer2", "GasSniffer2"),
        ("CO2Probe", "co2_probe", "CO2Probe"),
        ("anemometer", "anemometer", "Anemometer"),
    ],
)
def test_names(name: str, module: str, cls: str) -> None:
    assert names_for(name) == (module, cls)


@pytest.mark.parametrize("name", ["", "1probe", "pr obe", "class"])
def test_bad_names(name: str) -> None:
    with pytest.raises(NewSensorError):
        names_for(name)


def run_generated_tests(directory: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(directory)],
        cwd=directory,
        capture_output=True,
        text=True,
        timeout=240,
        check=False,
    )


@pytest.mark.slow
def test_generated_sensor_passes_its_own_test(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sensors"
    code = main(
        [
            "new-sensor",
            "pth_probe",
            "--type",
            "environ_msgs/msg/Pth",
            "--topic",
            "pth",
            "--dir",
            str(out),
        ]
    )
    assert code == 0
    assert 'kind = "pth_probe:PthProbe"' in capsys.readouterr().out
    module = (out / "pth_probe.py").read_text()
    assert '"pressure": 0.0,  # float32' in module and "header.stamp" in module
    proc = run_generated_tests(out)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "3 passed" in proc.stdout


@pytest.mark.slow
def test_generated_sensor_for_a_type_with_arrays_and_nested_fields(
    tmp_path: Path, typestore: Typestore
) -> None:
    made = generate_sensor(typestore, "gps_rx", "sensor_msgs/NavSatFix", "gps/fix", tmp_path)
    text = made.module.read_text()
    assert '"position_covariance": [0.0] * 9,  # float64[9]' in text
    assert '# "status": a sensor_msgs/msg/NavSatStatus (left at its defaults)' in text
    proc = run_generated_tests(tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_never_overwrites(
    tmp_path: Path, typestore: Typestore, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "test_wind_vane.py").write_text("# mine\n")
    with pytest.raises(NewSensorError, match="refusing to overwrite"):
        generate_sensor(typestore, "wind_vane", "environ_msgs/msg/Wind", "wind", tmp_path)
    assert not (tmp_path / "wind_vane.py").exists()
    assert (tmp_path / "test_wind_vane.py").read_text() == "# mine\n"
    code = main(
        [
            "new-sensor",
            "wind_vane",
            "--type",
            "environ_msgs/msg/Wind",
            "--topic",
            "wind",
            "--dir",
            str(tmp_path),
        ]
    )
    assert code == 2 and "refusing to overwrite" in capsys.readouterr().err


def test_rejects_unknown_types_topics_and_shadowing(tmp_path: Path, typestore: Typestore) -> None:
    from uavmesh.msgs import UnknownTypeError

    with pytest.raises(UnknownTypeError):
        generate_sensor(typestore, "probe", "environ_msgs/msg/Nope", "x", tmp_path)
    with pytest.raises(NewSensorError, match="topic"):
        generate_sensor(typestore, "probe", "environ_msgs/msg/Pth", "a,b", tmp_path)
    with pytest.raises(NewSensorError, match="shadow"):
        generate_sensor(typestore, "json", "environ_msgs/msg/Pth", "pth", tmp_path)
    assert list(tmp_path.iterdir()) == []

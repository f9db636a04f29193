"""MissionConfig validation and the command line's edge checks (exit 2 on bad usage)."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import pytest

from uavmesh.cli import main
from uavmesh.mission.config import MissionConfig
from uavmesh.mission.errors import MissionConfigError
from uavmesh.mission.outdir import check_db, check_out_dir, default_out_dir


def test_defaults_and_derived_values(tmp_path: Path) -> None:
    c = MissionConfig(out_dir=tmp_path)
    assert (c.uavs, c.duration_s, c.speed, c.policy, c.preset) == (3, 300.0, 5.0, "lookahead",
                                                                   "uavmesh")
    assert c.hostnames == ("uav1", "uav2", "uav3")
    assert c.db == f"sqlite:///{tmp_path / 'mission.sqlite'}"
    assert c.flights_dir == tmp_path / "flights"
    assert c.round_s == pytest.approx(2.0)
    assert c.replace(db_url="sqlite:///x.sqlite").db == "sqlite:///x.sqlite"


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"uavs": 0}, "uavs"),
        ({"uavs": 99}, "uavs"),
        ({"duration_s": -1.0}, "duration"),
        ({"duration_s": 2.0}, "at least 5"),
        ({"speed": 0.0}, "speed"),
        ({"speed": float("nan")}, "speed"),
        ({"speed": 500.0}, "at most"),
        ({"realtime": True}, "realtime"),
        ({"policy": "random"}, "policy"),
        ({"preset": "nope"}, "preset"),
        ({"wind_hz": 0.0}, "wind_hz"),
        ({"cut_uplink_at_s": -3.0}, "cut_uplink_at"),
        ({"loiter_roll_deg": 60.0}, "loiter roll"),
        ({"view": "fancy"}, "view"),
    ],
)
def test_bad_settings_are_refused_with_their_name(changes: dict[str, object],
                                                  message: str) -> None:
    with pytest.raises(MissionConfigError, match=message):
        MissionConfig(**changes)  # type: ignore[arg-type]


def test_realtime_is_speed_one() -> None:
    assert MissionConfig(realtime=True, speed=1.0).speed == 1.0


def test_default_out_dir_is_fresh(tmp_path: Path) -> None:
    now = datetime(2026, 5, 4, 3, 2, 1, tzinfo=UTC)
    first = default_out_dir(now, tmp_path)
    assert first.name == "mission-20260504-030201"
    first.mkdir()
    second = default_out_dir(now, tmp_path)
    assert second.name == "mission-20260504-030201-2" and not second.exists()


def test_out_dir_and_db_checks(tmp_path: Path) -> None:
    assert check_out_dir(tmp_path / "new") is None
    assert check_out_dir(tmp_path) is None  # exists but empty
    (tmp_path / "old.txt").write_text("x")
    assert "not empty" in str(check_out_dir(tmp_path))
    assert "not a directory" in str(check_out_dir(tmp_path / "old.txt"))
    db = tmp_path / "old.sqlite"
    assert check_db(f"sqlite:///{db}") is None
    db.write_bytes(b"data")
    assert "exists" in str(check_db(f"sqlite:///{db}"))
    assert check_db("mysql://nope") is not None
    assert check_db(None) is None


def test_the_command_refuses_a_non_empty_out_dir(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "report.md").write_text("an earlier mission")
    assert main(["mission", "--out", str(tmp_path), "--duration", "10"]) == 2
    assert "refusing to overwrite" in capsys.readouterr().err
    assert (tmp_path / "report.md").read_text() == "an earlier mission"


@pytest.mark.parametrize(
    "argv",
    [
        ["--uavs", "0"],
        ["--realtime", "--speed", "5"],
        ["--preset", "nope"],
        ["--duration", "1"],
    ],
)
def test_bad_usage_exits_2(argv: list[str], tmp_path: Path,
                           capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["mission", "--out", str(tmp_path / "out"), *argv]) == 2
    assert "uavmesh mission: error:" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_help_lists_the_options(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["mission", "--help"])
    text = capsys.readouterr().out
    for option in ("--uavs", "--duration", "--speed", "--policy", "--preset", "--relay",
                   "--seed", "--db", "--out", "--realtime"):
        assert option in text


def test_the_api_refuses_a_non_empty_out_dir(tmp_path: Path) -> None:
    from uavmesh.mission.runner import Mission

    (tmp_path / "summary.json").write_text("{}")
    with pytest.raises(MissionConfigError, match="refusing to overwrite"):
        Mission(MissionConfig(out_dir=tmp_path, view="off")).run()
    assert (tmp_path / "summary.json").read_text() == "{}"


def test_speed_max_and_fixed_speed_reach_the_config(tmp_path: Path) -> None:
    import argparse

    from uavmesh.mission.cli import build_config, register
    from uavmesh.mission.config import MAX_SPEED

    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    args = parser.parse_args(["mission", "--speed", "max", "--fixed-speed"])
    config = build_config(args, tmp_path / "out")
    assert config.speed == MAX_SPEED and not config.paced
    assert build_config(parser.parse_args(["mission"]), tmp_path / "o2").paced
    with pytest.raises(SystemExit):
        parser.parse_args(["mission", "--speed", "fast"])


def test_the_speed_cap_is_named_as_the_operator_gave_it() -> None:
    from uavmesh.mission.config import MAX_SPEED, speed_label

    assert speed_label(5.0) == "x5" and speed_label(1.0) == "x1"
    assert speed_label(MAX_SPEED) == "--speed max"  # not "x100", a number nobody typed

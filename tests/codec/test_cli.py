import json

import pytest

from uavmesh.cli import main

KEYS = ["type", "fmt", "size", "fields", "dropped", "truncated", "transmit", "digest"]


def test_layout_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["layout", "environ_msgs/msg/Pth", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert list(info) == KEYS
    assert info["fmt"] == "<Hfff" and info["size"] == 14 and len(info["digest"]) == 8


def test_layout_text_and_short_name(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["layout", "sensor_msgs/Imu", "--max-payload", "73"]) == 0
    out = capsys.readouterr().out
    assert "sensor_msgs/msg/Imu" in out and "truncated" in out


def test_unknown_type_exits_2_with_suggestion(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["layout", "sensor_msgs/msg/NavSatFx"]) == 2
    assert "sensor_msgs/msg/NavSatFix" in capsys.readouterr().err


def test_bad_msg_path_is_an_error(capsys: pytest.CaptureFixture[str], tmp_path: object) -> None:
    assert main(["layout", "environ_msgs/msg/Pth", "--msg-path", "/nonexistent/dir"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_bad_max_payload_usage_exits_2() -> None:
    with pytest.raises(SystemExit) as info:
        main(["layout", "environ_msgs/msg/Pth", "--max-payload", "lots"])
    assert info.value.code == 2

"""ground.toml validation: unknown keys and bad values name the key; secrets stay outside."""

from __future__ import annotations

from pathlib import Path

import pytest

from uavmesh.ground.config import SIGNING_KEY_ENV, load_config, load_signing_key
from uavmesh.ground.errors import GroundConfigError

MAP = """[radio]
port = "x"
[map]
origin_latitude = 46.5
origin_longitude = 6.5
cell_m = 10.0
width = 100
height = 50
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "ground.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_full_config(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(SIGNING_KEY_ENV, raising=False)
    (tmp_path / "pw").write_text("s3cret\n")
    (tmp_path / "key").write_text("00 11 22 33 44 55 66 77 88 99 aa bb cc dd ee ff\n")
    config = load_config(write(tmp_path, f"""
[radio]
port = "/dev/ttyUSB0"
baud = 230400
[store]
db = "postgresql://ground@db.local/uavmesh"
password_file = "{tmp_path / 'pw'}"
[capture]
path = "cap.jsonl"
[signing]
key_file = "{tmp_path / 'key'}"
[messages]
paths = ["msgs"]
"""))
    assert config.radio is not None and config.radio.baud == 230400
    assert config.db_password() == "s3cret"
    assert config.signing_key() == bytes.fromhex("00112233445566778899aabbccddeeff")
    assert config.capture.path == Path("cap.jsonl") and config.messages.paths == [Path("msgs")]


def test_defaults(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(SIGNING_KEY_ENV, raising=False)
    config = load_config(write(tmp_path, '[radio]\nport = "/dev/ttyS0"\n'))
    assert config.store.db == "sqlite:///uavmesh.sqlite" and config.store.synchronous == "NORMAL"
    assert config.signing_key() is None and config.db_password() is None


@pytest.mark.parametrize(("text", "key"), [
    ('[radio]\nport = "x"\nbaudrate = 9600\n', "radio.baudrate"),
    ('[radio]\nport = "x"\n[store]\nsynchronous = "OFF"\n', "store.synchronous"),
    ('[radio]\nport = "x"\n[store]\ndb = "mysql://x"\n', "store.db"),
    ('[radio]\nport = "x"\n[store]\ndb = "postgresql://u:pw@h/d"\n', "store.db"),
    ('[radio]\nport = "x"\nbaud = -1\n', "radio.baud"),
    ('[radio]\nport = "x"\n[extra]\na = 1\n', "extra"),
    ('[radio]\nport = 5\n', "radio.port"),
    (f'{MAP.replace("origin_latitude = 46.5", "origin_latitude = 95.0")}', "map.origin_latitude"),
    (f'{MAP.replace("width = 100", "width = 0")}', "map.width"),
    (f'{MAP.replace("width = 100", "width = 10.5")}', "map.width"),
    (f'{MAP.replace("cell_m = 10.0", "cell_m = 0.0")}', "map.cell_m"),
    (f'{MAP.replace("height = 50", "")}', "map.height"),
    (f'{MAP}[plan]\nuavs = ["uav1", "uav1"]\n', "plan.uavs"),
    (f'{MAP}[plan]\nuavs = ["uav 1"]\n', "plan.uavs"),
    (f'{MAP}[plan]\nplan_copies = 9\n', "plan.plan_copies"),
    (f'{MAP}[plan]\nloiter_roll_deg = 60.0\n', "plan.loiter_roll_deg"),
    (f'{MAP}[plan]\npolicy = ""\n', "plan.policy"),
    (f'{MAP}[plan]\nhorizon = 3\n', "plan.horizon"),
])
def test_bad_configs_name_the_key(tmp_path: Path, text: str, key: str) -> None:
    with pytest.raises(GroundConfigError) as info:
        load_config(write(tmp_path, text))
    assert info.value.key == key and str(info.value).startswith(key)


def test_plan_and_map(tmp_path: Path) -> None:
    config = load_config(write(tmp_path, MAP + '[plan]\npolicy = "lawnmower"\nuavs = ["a", "b"]\n'))
    assert config.plan.policy == "lawnmower" and config.plan.uavs == ["a", "b"]
    assert config.map is not None and (config.map.width, config.map.height) == (100, 50)
    assert config.map.origin_altitude_m == 0.0 and config.plan.plan_copies == 2
    bare = load_config(write(tmp_path, '[radio]\nport = "x"\n'))
    assert bare.map is None and bare.plan.policy is None  # no plan unless asked for


def test_not_toml(tmp_path: Path) -> None:
    with pytest.raises(GroundConfigError, match="not valid TOML"):
        load_config(write(tmp_path, "radio = [\n"))


def test_signing_key_from_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(SIGNING_KEY_ENV, "a1" * 16)
    assert load_signing_key(None) == bytes.fromhex("a1" * 16)
    monkeypatch.setenv(SIGNING_KEY_ENV, "not hex")
    with pytest.raises(GroundConfigError, match=SIGNING_KEY_ENV):
        load_signing_key(None)


def test_bad_or_missing_key_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(SIGNING_KEY_ENV, raising=False)
    (tmp_path / "short").write_text("abcd")
    for path in (tmp_path / "short", tmp_path / "missing"):
        with pytest.raises(GroundConfigError) as info:
            load_signing_key(path)
        assert info.value.key == "signing.key_file"

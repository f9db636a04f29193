"""``uavmesh frame decode | encode | keygen``."""

from __future__ import annotations

import json
import struct

import pytest

from uavmesh.cli import main

SPEC_HEX = b"0,4,environ_msgs/msg/Pth,pth,1a2b3c4d".hex()


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse errors
        code = int(exc.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


def decode_json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict[str, object]:
    code, out, _err = run(capsys, "frame", "decode", *argv, "--json")
    result: dict[str, object] = json.loads(out)
    assert code == (1 if result["kind"] == "bad" else 0)
    return result


def test_decode_control_frames(capsys: pytest.CaptureFixture[str]) -> None:
    assert decode_json(capsys, SPEC_HEX) == {
        "kind": "spec", "code": 4, "type": "environ_msgs/msg/Pth", "topic": "pth",
        "digest": "1a2b3c4d"}
    assert decode_json(capsys, "30 2c 04") == {"kind": "ack", "code": 4}
    assert decode_json(capsys, "0x312c05") == {"kind": "unknown_sensor", "code": 5}
    assert decode_json(capsys, b"2,uav1".hex()) == {"kind": "hostname", "hostname": "uav1"}
    assert decode_json(capsys, "33") == {"kind": "unknown_hostname"}


def test_decode_data_with_type(capsys: pytest.CaptureFixture[str]) -> None:
    raw = bytes([4, 7]) + struct.pack("<d", 1234.5) + struct.pack("<Hfff", 3, 1013.25, 20.5, 40)
    info = decode_json(capsys, raw.hex(), "--type", "environ_msgs/Pth")
    assert info["kind"] == "data" and info["seq"] == 7 and info["gps_time"] == 1234.5
    assert info["fields"] == {"serial": 3, "pressure": 1013.25, "temperature": 20.5,
                              "humidity": 40.0}
    assert "fields" not in decode_json(capsys, raw.hex())
    short = decode_json(capsys, raw[:-1].hex(), "--type", "environ_msgs/msg/Pth")
    assert short["kind"] == "bad" and short["reason"] == "bad length"
    code, out, _ = run(capsys, "frame", "decode", raw.hex(), "--type", "environ_msgs/msg/Pth")
    assert code == 0 and "data code=4 seq=7" in out and "  pressure = 1013.25" in out


@pytest.mark.parametrize(("hex_", "reason"), [("", "empty"), ("0400", "short"),
                                               (b"2,\xff".hex(), "bad text")])
def test_decode_bad_frames_exit_1(capsys: pytest.CaptureFixture[str], hex_: str,
                                  reason: str) -> None:
    info = decode_json(capsys, hex_)
    assert info["kind"] == "bad" and info["reason"] == reason
    code, out, _ = run(capsys, "frame", "decode", hex_)
    assert code == 1 and out.startswith(f"bad: {reason}")


@pytest.mark.parametrize(
    "argv",
    [["frame", "decode", "zz"], ["frame", "decode"], ["frame", "decode", "33", "--bogus"],
     ["frame", "decode", "33", "--type", "nope/msg/Nothing"],
     ["frame", "decode", "33", "--type", "x=environ_msgs/msg/Pth"],
     ["frame", "decode", "33", "--type", "4=environ_msgs/msg/Pth", "--type",
      "4=environ_msgs/msg/Gas"],
     ["frame", "decode", "33", "--key-env", "UAVMESH_TEST_KEY"],
     ["frame", "encode", "ack", "--code", "48"], ["frame", "encode", "data", "--code", "4",
      "--gps-time", "1", "--type", "environ_msgs/msg/Pth", "--field", "nope=1"]],
)
def test_malformed_command_lines_exit_2(capsys: pytest.CaptureFixture[str], argv: list[str],
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("UAVMESH_TEST_KEY", "00" * 16)
    code, _out, err = run(capsys, *argv)
    assert code == 2 and err


def test_encode_decode_round_trip(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "frame", "encode", "data", "--code", "9", "--seq", "255",
                       "--gps-time", "1400000000.25", "--type", "environ_msgs/msg/Gas",
                       "--field", "sensor_id=0x10", "--field", "ppm=4.5")
    assert code == 0
    info = decode_json(capsys, out.strip(), "--type", "environ_msgs/msg/Gas")
    assert info["fields"] == {"sensor_id": 16, "ppm": 4.5} and info["seq"] == 255
    for argv, expected in [
        (["spec", "--code", "4", "--type", "environ_msgs/msg/Pth", "--topic", "pth",
          "--digest", "1a2b3c4d"], SPEC_HEX),
        (["ack", "--code", "4"], "302c04"),
        (["unknown_sensor", "--code", "4"], "312c04"),
        (["hostname", "uav1"], b"2,uav1".hex()),
        (["unknown_hostname"], "33"),
    ]:
        code, out, _ = run(capsys, "frame", "encode", *argv)
        assert (code, out.strip()) == (0, expected)
    code, out, _ = run(capsys, "frame", "encode", "spec", "--code", "4", "--type",
                       "environ_msgs/msg/Pth", "--topic", "pth")
    assert decode_json(capsys, out.strip())["digest"] == "ac45f535"


def test_signed_round_trip(capsys: pytest.CaptureFixture[str],
                           monkeypatch: pytest.MonkeyPatch) -> None:
    code, key, _ = run(capsys, "frame", "keygen")
    assert code == 0 and len(bytes.fromhex(key.strip())) == 32
    monkeypatch.setenv("UAVMESH_TEST_KEY", key.strip())
    signing = ["--key-env", "UAVMESH_TEST_KEY", "--source", "0013A20040A1B2C3"]
    code, out, _ = run(capsys, "frame", "encode", "data", "--code", "4", "--gps-time", "2",
                       "--type", "environ_msgs/msg/Gas", *signing)
    assert code == 0 and len(bytes.fromhex(out.strip())) == 10 + 5 + 8
    info = decode_json(capsys, out.strip(), "--type", "environ_msgs/msg/Gas", *signing)
    assert info["kind"] == "data" and info["fields"] == {"sensor_id": 0, "ppm": 0.0}
    other = ["--key-env", "UAVMESH_TEST_KEY", "--source", "0013A20040A1B2C4"]
    assert decode_json(capsys, out.strip(), *other)["reason"] == "bad signature"


def encode_data(capsys: pytest.CaptureFixture[str], code: int, type_name: str, *extra: str
                ) -> bytes:
    rc, out, _ = run(capsys, "frame", "encode", "data", "--code", str(code), "--gps-time",
                     "1400000000.5", "--type", type_name, *extra)
    assert rc == 0
    return bytes.fromhex(out.strip())


def decode_lines(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, list[dict]]:
    rc, out, _err = run(capsys, "frame", "decode", *argv, "--json")
    return rc, [json.loads(line) for line in out.splitlines()]


def test_decode_splits_a_packed_payload_by_the_given_types(
        capsys: pytest.CaptureFixture[str]) -> None:
    pth = encode_data(capsys, 4, "environ_msgs/msg/Pth", "--field", "pressure=1013.25")
    gas = encode_data(capsys, 6, "environ_msgs/msg/Gas", "--field", "ppm=2.5")
    rc, infos = decode_lines(capsys, (pth + gas + pth).hex(), "--type", "environ_msgs/msg/Pth",
                             "--type", "6=environ_msgs/msg/Gas")
    assert rc == 0
    assert [(i["code"], i["type"]) for i in infos] == [
        (4, "environ_msgs/msg/Pth"), (6, "environ_msgs/msg/Gas"), (4, "environ_msgs/msg/Pth")]
    assert infos[0]["fields"]["pressure"] == 1013.25 and infos[1]["fields"]["ppm"] == 2.5


def test_a_packed_payload_cut_short_keeps_its_whole_frames_and_exits_1(
        capsys: pytest.CaptureFixture[str]) -> None:
    pth = encode_data(capsys, 4, "environ_msgs/msg/Pth")
    rc, infos = decode_lines(capsys, (pth + pth[:12]).hex(), "--type", "environ_msgs/msg/Pth")
    assert rc == 1
    assert [i["kind"] for i in infos] == ["data", "bad"]
    assert "payload of 2 bytes" in infos[1]["detail"]  # a header and 2 of 14 bytes


def test_without_the_second_codes_type_its_bytes_stay_undecoded(
        capsys: pytest.CaptureFixture[str]) -> None:
    pth = encode_data(capsys, 4, "environ_msgs/msg/Pth")
    gas = encode_data(capsys, 6, "environ_msgs/msg/Gas")
    rc, infos = decode_lines(capsys, (pth + gas).hex(), "--type", "environ_msgs/msg/Pth")
    assert rc == 0
    assert infos[1]["code"] == 6 and "fields" not in infos[1]
    assert bytes.fromhex(infos[1]["payload"]) == gas[10:]

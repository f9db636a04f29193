"""AT command handling of one virtual module (no pty, no mesh)."""

from __future__ import annotations

from uavmesh.radio import Address
from uavmesh.radio.emulator.module import (
    AT_ERROR,
    AT_INVALID_COMMAND,
    AT_INVALID_PARAMETER,
    AT_OK,
    VirtualModule,
)


def module() -> VirtualModule:
    return VirtualModule(
        Address(0x0013A20012345678),
        "node1",
        max_payload=73,
        api_mode=1,
        hardware_version=0x2341,
        firmware_version=0x8075,
    )


def at(m: VirtualModule, cmd: str, value: bytes = b"", frame_type: int = 0x08, fid: int = 1):
    return m.handle_frame(bytes((frame_type, fid)) + cmd.encode() + value)


def test_queries() -> None:
    m = module()
    response, _ = at(m, "SH")
    assert response == b"\x88\x01SH\x00" + bytes.fromhex("0013A200")
    assert at(m, "SL")[1].value == bytes.fromhex("12345678")
    assert at(m, "NP")[1].value == (73).to_bytes(2, "big")
    assert at(m, "NI")[1].value == b"node1"
    assert at(m, "HV")[1].value[0] == 0x23
    assert at(m, "VR")[1].value == b"\x80\x75"
    assert at(m, "AP")[1].value == b"\x01"
    assert at(m, "np")[1].status == AT_OK  # case-insensitive like the modules


def test_set_apply_and_queue() -> None:
    m = module()
    assert at(m, "MR", b"\x03")[1].status == AT_OK
    assert m.get("MR") == 3
    assert at(m, "NH", b"\x02", frame_type=0x09)[1].status == AT_OK
    assert m.get("NH") == 7  # queued, not yet applied
    assert at(m, "NH")[1].value == b"\x02"  # a query shows the queued value
    at(m, "AC")
    assert m.get("NH") == 2
    assert at(m, "NI", b"renamed")[1].status == AT_OK
    assert m.node_id == "renamed"


def test_errors() -> None:
    m = module()
    assert at(m, "ZZ")[1].status == AT_INVALID_COMMAND
    assert at(m, "MR", b"\x09")[1].status == AT_INVALID_PARAMETER
    assert at(m, "AP", b"\x00")[1].status == AT_INVALID_PARAMETER  # transparent mode: no
    assert at(m, "SH", b"\x00")[1].status == AT_ERROR  # read-only
    assert at(m, "NI", b"x" * 21)[1].status == AT_INVALID_PARAMETER


def test_frame_id_zero_gets_no_response() -> None:
    response, result = at(m := module(), "MR", b"\x02", fid=0)
    assert response is None and result.status == AT_OK and m.get("MR") == 2


def test_api_mode_effect_and_reset() -> None:
    m = module()
    assert "api_mode" in at(m, "AP", b"\x02")[1].effects
    assert m.api_mode == 2
    assert "reset" in at(m, "FR")[1].effects
    at(m, "MR", b"\x05")
    at(m, "RE")
    assert m.get("MR") == 1 and m.api_mode == 2


def test_write_only_and_dynamic() -> None:
    m = module()
    m.dynamic["DB"] = lambda: 0x55
    assert at(m, "DB")[1].value == b"\x55"
    assert at(m, "KY")[1].value == b""
    assert at(m, "KY", bytes(16))[1].status == AT_OK


def test_reset_drops_queued_changes_and_keeps_applied_ones() -> None:
    m = module()
    at(m, "DH", b"\x00\x00\x00\x07")  # applied at once (0x08)
    at(m, "NI", b"queued", frame_type=0x09)  # queued until AC
    assert at(m, "NI")[1].value == b"queued"  # a query shows the queued value
    m.reset()
    assert at(m, "NI")[1].value == b"node1"
    assert at(m, "DH")[1].value == b"\x00\x00\x00\x07"
    at(m, "AC")
    assert m.node_id == "node1"

"""The optional HMAC-SHA256 trailer and key loading."""

from __future__ import annotations

import hashlib
import hmac
import logging
import os
import re
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from tests.link.link_strategies import addresses, frames
from uavmesh.link import (
    AckFrame,
    BadFrame,
    DataFrame,
    HostnameFrame,
    Reason,
    Signer,
    SigningError,
    decode,
    encode,
    generate_key,
    load_key,
    load_signer,
)

KEY = bytes(range(32))
SOURCE = 0x0013A20040A1B2C3


def test_tag_is_hmac_sha256_over_big_endian_address_and_frame() -> None:
    frame = b"2,uav1"
    expected = hmac.new(KEY, bytes.fromhex("0013A20040A1B2C3") + frame, hashlib.sha256).digest()
    assert Signer(KEY).tag(SOURCE, frame) == expected[:8]
    assert Signer(KEY).sign(SOURCE, frame) == frame + expected[:8]


def test_verify_rejects_tampering_wrong_source_wrong_key_and_missing_tag() -> None:
    signer = Signer(KEY)
    raw = signer.sign(SOURCE, b"0,\x04")
    assert signer.verify(SOURCE, raw) == b"0,\x04"
    for i in range(len(raw)):
        tampered = bytearray(raw)
        tampered[i] ^= 0x01
        assert signer.verify(SOURCE, bytes(tampered)) is None
    assert signer.verify(SOURCE + 1, raw) is None
    assert Signer(bytes(32)).verify(SOURCE, raw) is None
    assert signer.verify(SOURCE, raw[:8]) is None
    assert signer.verify(SOURCE, b"0,\x04") is None


def test_decode_signed() -> None:
    signer = Signer(KEY)
    raw = encode(HostnameFrame("uav1"), source=SOURCE, signer=signer)
    assert decode(raw, source=SOURCE, signer=signer) == HostnameFrame("uav1")
    for bad in (raw[:-1] + bytes([raw[-1] ^ 1]), b"2,uav1", b"3", b"", raw[:5]):
        result = decode(bad, source=SOURCE, signer=signer)
        assert isinstance(result, BadFrame)
        assert result.reason in (Reason.BAD_SIGNATURE, Reason.EMPTY)
    # An unsigned receiver sees the trailer as part of the frame: never a valid hostname.
    assert isinstance(decode(raw), BadFrame)


def test_short_keys_and_bad_addresses_refused() -> None:
    with pytest.raises(SigningError, match="needs at least 16 bytes"):
        Signer(bytes(15))
    with pytest.raises(ValueError):
        Signer(KEY).tag(-1, b"3")
    with pytest.raises(ValueError):
        Signer(KEY).tag(1 << 64, b"3")


def test_repr_hides_key() -> None:
    assert repr(Signer(KEY)) == "Signer(<key hidden>)"


@given(frames, addresses)
def test_every_signed_frame_round_trips(frame: object, source: int) -> None:
    signer = Signer(KEY)
    raw = encode(frame, source=source, signer=signer)  # type: ignore[arg-type]
    assert decode(raw, source=source, signer=signer) == frame


@given(st.binary(max_size=120), addresses)
def test_signed_decode_never_raises(raw: bytes, source: int) -> None:
    result = decode(raw, source=source, signer=Signer(KEY))
    assert isinstance(result, BadFrame)  # a random 8-byte tag does not verify (p = 2^-64)


# -- keys -----------------------------------------------------------------------------------


def _key_file(tmp_path: Path, text: str, mode: int = 0o600) -> Path:
    path = tmp_path / "link.key"
    path.write_text(text)
    os.chmod(path, mode)
    return path


def test_load_key_from_file_and_env(tmp_path: Path) -> None:
    path = _key_file(tmp_path, KEY.hex()[:32] + "\n" + KEY.hex()[32:] + "\n")
    assert load_key(file=path) == KEY
    assert load_key(env="K", environ={"K": f"  {KEY.hex()}  "}) == KEY
    other = bytes(32).hex()
    assert load_key(file=path, env="K", environ={"K": other}) == bytes(32)  # env first
    assert load_key(file=path, env="K", environ={}) == KEY  # unset variable: the file
    assert load_key() is None
    assert load_signer() is None
    assert isinstance(load_signer(file=path), Signer)


def test_load_key_errors_never_show_the_key(tmp_path: Path) -> None:
    secret = "correct horse battery staple!"
    with pytest.raises(SigningError) as err:
        load_key(env="K", environ={"K": secret})
    assert secret not in str(err.value) and "K" in str(err.value)
    with pytest.raises(SigningError, match="at least 16"):
        load_key(env="K", environ={"K": "00" * 15})
    with pytest.raises(SigningError, match="not set"):
        load_key(env="UAVMESH_NO_SUCH_KEY", environ={})
    with pytest.raises(SigningError, match="cannot read"):
        load_key(file=tmp_path / "missing.key")


def test_world_readable_key_file_warns(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    path = _key_file(tmp_path, KEY.hex(), mode=0o644)
    with caplog.at_level(logging.WARNING, logger="uavmesh.link.signing"):
        assert load_key(file=path) == KEY
    assert "chmod 600" in caplog.text


def test_generate_key_loads() -> None:
    text = generate_key()
    assert len(load_key(env="K", environ={"K": text}) or b"") == 32
    assert generate_key() != text


def test_data_frames_signed_by_source(tmp_path: Path) -> None:
    signer = Signer(KEY)
    raw = encode(DataFrame(4, 0, 1.0, b"ab"), source=SOURCE, signer=signer)
    assert isinstance(decode(raw, source=SOURCE, signer=signer), DataFrame)
    forged = encode(AckFrame(4), source=SOURCE, signer=Signer(b"\xff" * 32))
    assert decode(forged, source=SOURCE, signer=signer) == BadFrame(
        Reason.BAD_SIGNATURE, "11-byte frame, tag does not verify")


def test_a_key_of_exactly_16_bytes_is_enough(tmp_path: Path) -> None:
    assert load_key(env="K", environ={"K": "ab" * 16}) == b"\xab" * 16
    assert load_key(file=_key_file(tmp_path, "cd" * 16)) == b"\xcd" * 16


def test_a_private_key_file_does_not_warn(tmp_path: Path,
                                          caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="uavmesh.link.signing"):
        assert load_key(file=_key_file(tmp_path, KEY.hex(), mode=0o400)) == KEY
    assert caplog.records == []


def test_key_file_errors_name_the_file(tmp_path: Path) -> None:
    path = _key_file(tmp_path, "not hex at all")
    with pytest.raises(SigningError, match=re.escape(f"in file {path} is not hex")):
        load_key(file=path)
    path.write_text(KEY.hex() + " caf\u00e9", encoding="utf-8")  # not ASCII: not a key file
    with pytest.raises(SigningError, match="cannot read signing key file"):
        load_key(file=path)


def test_load_key_reads_the_process_environment_by_default(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("UAVMESH_TEST_LINK_KEY", KEY.hex())
    assert load_key(env="UAVMESH_TEST_LINK_KEY") == KEY
    signer = load_signer(env="UAVMESH_TEST_LINK_KEY")
    assert signer is not None and signer.tag(SOURCE, b"3") == Signer(KEY).tag(SOURCE, b"3")


def test_load_signer_passes_the_variable_and_environment_on() -> None:
    signer = load_signer(env="K", environ={"K": KEY.hex()})
    assert signer is not None and signer.tag(SOURCE, b"3") == Signer(KEY).tag(SOURCE, b"3")


def test_a_tag_alone_carries_no_frame() -> None:
    signer = Signer(KEY)
    assert signer.verify(SOURCE, signer.tag(SOURCE, b"")) is None
    with pytest.raises(ValueError, match="radio address -1 is not a 64-bit unsigned integer"):
        signer.tag(-1, b"3")

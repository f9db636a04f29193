from __future__ import annotations

import pytest

from uavmesh.radio import BROADCAST, Address


def test_string_forms() -> None:
    a = Address("0013a20040A1B2C3")
    assert a == 0x0013A20040A1B2C3
    assert str(a) == "0013A20040A1B2C3"
    assert repr(a) == "Address('0013A20040A1B2C3')"
    assert Address("0x0013A20040A1B2C3") == a
    assert Address(a.packed) == a
    assert a.packed == bytes.fromhex("0013A20040A1B2C3")
    assert (a.high, a.low) == (0x0013A200, 0x40A1B2C3)


def test_is_an_int() -> None:
    a = Address(5)
    assert a + 1 == 6
    assert {a: 1}[5] == 1
    assert isinstance(a, int)


@pytest.mark.parametrize("bad", ["123", "zz13a20040a1b2c3", -1, 1 << 64, b"\x00"])
def test_rejects(bad: object) -> None:
    with pytest.raises(ValueError):
        Address(bad)  # type: ignore[arg-type]


def test_from_name_is_stable_and_digi() -> None:
    a = Address.from_name("ground")
    assert a == Address.from_name("ground")
    assert a != Address.from_name("uav1")
    assert a.high == 0x0013A200
    assert str(a) == "0013A200DBB3B50E"


def test_broadcast() -> None:
    assert BROADCAST.is_broadcast
    assert str(BROADCAST) == "000000000000FFFF"
    assert not Address.from_name("x").is_broadcast

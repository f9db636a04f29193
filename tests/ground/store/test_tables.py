"""Data tables: what each backend hands back becomes the type ``struct`` unpacks."""

from __future__ import annotations

import math
from decimal import Decimal

import pytest

from uavmesh.codec import Layout, compile_layout
from uavmesh.ground import Sample
from uavmesh.ground.store import Store
from uavmesh.ground.store.tables import TableSpec, quote, wrap_u64
from uavmesh.msgs import load_typestore

from ..helpers import write_msg_dir

U64_EDGES = (0, 1, 2**63 - 1, 2**63, 2**64 - 1)


def test_uint64_wraps_into_a_signed_integer_and_back() -> None:
    assert [wrap_u64(v) for v in U64_EDGES] == [0, 1, 2**63 - 1, -(2**63), -1]
    spec = TableSpec.build("x/msg/U", "00", ["v"], ["Q"])
    assert [spec.convert_out([wrap_u64(v)])["v"] for v in U64_EDGES] == list(U64_EDGES)


def test_readers_give_the_unpacked_types() -> None:
    spec = TableSpec.build("x/msg/M", "00", ["b", "u", "f", "d", "i"], ["?", "Q", "f", "d", "i"])
    # SQLite: booleans are integers, NaN is NULL; PostgreSQL: NUMERIC(20) is a Decimal.
    out = spec.convert_out([1, Decimal(2**64 - 1), None, 2.5, -3])
    assert out["b"] is True and out["i"] == -3 and out["d"] == 2.5 and math.isnan(out["f"])
    assert out["u"] == 2**64 - 1 and type(out["u"]) is int
    assert spec.convert_out([0, Decimal(5), 1.5, -0.0, 0])["u"] == 5
    assert type(spec.convert_out([0, Decimal(5), 1.5, -0.0, 0])["u"]) is int


@pytest.fixture(scope="module")
def all_types(tmp_path_factory: pytest.TempPathFactory) -> Layout:
    root = write_msg_dir(tmp_path_factory.mktemp("msgs"))
    return compile_layout(load_typestore([root]), "test_msgs/msg/AllTypes")


def test_every_uint64_edge_round_trips(store: Store, all_types: Layout) -> None:
    zero = {"?": False, "f": 0.0, "d": 0.0}
    values = [zero.get(code, 0) for code in all_types.codes]
    u64 = all_types.fields.index("u64")
    store.write([Sample(all_types, "u", "all", float(i), 1.5 + i, 0,
                        (*values[:u64], value, *values[u64 + 1:]))
                 for i, value in enumerate(U64_EDGES)])
    assert [r.fields["u64"] for r in store.query()] == list(U64_EDGES)


def test_table_names_are_the_documented_ones(pth: Layout) -> None:
    # Stored in ``layouts`` and checked against the type on every open: a store's format.
    assert TableSpec.for_layout(pth).table == f"environ_msgs_msg_Pth_{pth.digest_hex}"
    long_type = "pkg_" + "x" * 60 + "/msg/T"
    assert TableSpec.build(long_type, "0a1b2c3d", [], []).table == long_type[:50] + "_0a1b2c3d"


def test_a_field_is_its_own_column_up_to_63_bytes() -> None:
    fits, too_long = "a" * 63, "b" * 64
    spec = TableSpec.build("x/msg/M", "00", [fits, too_long, "t"], ["d", "d", "d"])
    assert spec.columns[0] == fits
    assert len(spec.columns[1].encode()) == 63 and spec.columns[1].startswith("b" * 54 + "~")
    assert spec.columns[2] not in ("t", fits, spec.columns[1])


def test_a_long_name_is_cut_on_a_character_boundary() -> None:
    # 54 bytes end inside the 27th "é": it is left out, not an error.
    (column,) = TableSpec.build("x/msg/M", "00", ["a" + "é" * 40], ["d"]).columns
    assert len(column.encode()) == 62 and column.startswith("a" + "é" * 26 + "~")


def test_stored_column_names_are_used_as_given() -> None:
    # A table written with other names (another version's rule) is read by its own names.
    assert TableSpec.build("x/msg/M", "00", ["a"], ["d"], ["col_a"]).columns == ("col_a",)


def test_quote_doubles_embedded_quotes() -> None:
    assert quote('a"b') == '"a""b"'

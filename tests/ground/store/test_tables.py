"""Data tables: what each backend hands back becomes the type ``struct`` unpacks."""

from __future__ import annotations

import math
from decimal import Decimal

import pytest

from uavmesh.codec import Layout, compile_layout
from uavmesh.ground import Sample
from uavmesh.ground.store import Store
from uavmesh.ground.store.tables import TableSpec, wrap_u64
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

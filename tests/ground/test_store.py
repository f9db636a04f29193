"""The store suite: every test runs on SQLite and on a real PostgreSQL (``store`` fixture)."""

from __future__ import annotations

import asyncio
import math
import sqlite3
from pathlib import Path
from typing import Any

import pytest

from uavmesh.codec import Layout, compile_layout
from uavmesh.ground import LinkEvent, Row, Sample, open_store
from uavmesh.ground.errors import StoreError, StoreMissingError, StoreUrlError
from uavmesh.ground.store import Store, parse_url
from uavmesh.ground.store.sqlite import SqliteStore
from uavmesh.ground.store.tables import MAX_IDENTIFIER, TableSpec
from uavmesh.ground.store.url import StoreUrl
from uavmesh.msgs import load_typestore

from .helpers import pth_sample, pth_series, write_msg_dir


@pytest.fixture(scope="module")
def all_types(tmp_path_factory: pytest.TempPathFactory) -> Layout:
    root = write_msg_dir(tmp_path_factory.mktemp("msgs"))
    return compile_layout(load_typestore([root]), "test_msgs/msg/AllTypes")


EXTREMES: dict[str, Any] = {
    "flag": True, "i8": -128, "u8": 255, "i16": -32768, "u16": 65535, "i32": -(2**31),
    "u32": 2**32 - 1, "i64": -(2**63), "u64": 2**64 - 1, "f32": 1.5, "f64": -1e300,
    "vec[0]": math.inf, "vec[1]": -math.inf, "vec[2]": math.nan, "t": 12.25, "seq": 9,
    "a_field_name_that_is_far_too_long_for_a_postgresql_identifier_of_63_bytes": 0.25,
}


def test_every_primitive_round_trips(store: Store, all_types: Layout) -> None:
    values = tuple(EXTREMES[name] for name in all_types.fields)
    assert store.write([Sample(all_types, "uav1", "all", 50.0, 50.5, 3, values)]) == 1
    (row,) = store.query()
    assert (row.uav, row.topic, row.type, row.t, row.t_rx, row.delay, row.seq) == (
        "uav1", "all", "test_msgs/msg/AllTypes", 50.0, 50.5, 0.5, 3)
    for name, expected in EXTREMES.items():
        got = row.fields[name]
        if isinstance(expected, float) and math.isnan(expected):
            assert math.isnan(got)
        else:
            assert got == expected and type(got) is type(expected), name
    flat = row.as_dict()
    assert flat["t"] == 50.0 and flat["msg.t"] == 12.25 and flat["msg.seq"] == 9
    assert all(len(c.encode()) <= MAX_IDENTIFIER for c in TableSpec.for_layout(all_types).columns)


def test_writes_are_idempotent(store: Store, pth: Layout) -> None:
    samples = pth_series(pth, 1200)
    assert store.write(samples[:700]) == 700
    assert store.write(samples) == 500
    assert store.write(samples) == 0
    assert store.count() == 1200
    # Same seq and time is the same sample, whatever its receive time.
    assert store.write([pth_sample(pth, samples[0].seq, samples[0].t, delay=9.0)]) == 0


def test_same_seq_at_another_time_is_a_new_row(store: Store, pth: Layout) -> None:
    assert store.write([pth_sample(pth, 5, 10.0), pth_sample(pth, 5, 35.6)]) == 2


def test_another_seq_at_the_same_time_is_a_new_row(store: Store, pth: Layout) -> None:
    # The key is (uav, topic, seq, t): two samples stamped with one GPS time are two samples.
    both = [pth_sample(pth, 5, 10.0), pth_sample(pth, 6, 10.0, pressure=990.0)]
    assert store.write(both) == 2
    assert [(r.seq, r.fields["pressure"]) for r in store.query()] == [(5, 1013.0), (6, 990.0)]


def test_query_filters_and_orders(store: Store, pth: Layout, typestore: Any) -> None:
    gas = compile_layout(typestore, "environ_msgs/msg/Gas")
    store.write(pth_series(pth, 10, uav="a", t0=0.0, period=1.0)
                + pth_series(pth, 10, uav="b", t0=0.5, period=1.0))
    store.write([Sample(gas, "a", "gas", 3.25, 3.5, 0, (2, 0.75))])
    rows = store.query()
    assert len(rows) == 21
    assert [r.t for r in rows] == sorted(r.t for r in rows)
    assert {r.uav for r in store.query(uav="b")} == {"b"}
    assert [r.t for r in store.query(uav="a", since=2.0, until=4.0)] == [2.0, 3.0, 3.25, 4.0]
    assert [r.topic for r in store.query(topic="gas")] == ["gas"]
    assert store.query(topic="gas")[0].fields == {"sensor_id": 2, "ppm": 0.75}
    assert len(store.query(limit=3)) == 3
    assert store.query(uav="nobody") == []
    assert [r.type for r in store.query(type="environ_msgs/msg/Gas")] == ["environ_msgs/msg/Gas"]


def test_delay_is_never_clamped(store: Store, pth: Layout) -> None:
    store.write([pth_sample(pth, 0, 100.0, delay=-0.25)])
    assert store.query()[0].delay == pytest.approx(-0.25)


def test_latest_is_the_newest_sample_time(store: Store, pth: Layout) -> None:
    store.write([pth_sample(pth, 2, 20.0, pressure=2.0), pth_sample(pth, 1, 10.0, pressure=1.0)])
    store.write([pth_sample(pth, 0, 5.0, pressure=0.5)])  # late arrival: not the latest
    store.write([pth_sample(pth, 0, 1.0, uav="uav2", pressure=9.0)])
    latest = store.latest()
    assert [(r.uav, r.seq, r.fields["pressure"]) for r in latest] == [
        ("uav1", 2, 2.0), ("uav2", 0, 9.0)]
    assert store.latest(uav="uav2")[0].delay == pytest.approx(0.05)
    store.write([pth_sample(pth, 3, 30.0, pressure=3.0)])
    assert store.latest(uav="uav1", topic="pth")[0].fields["pressure"] == 3.0


def test_events_are_idempotent_and_totalled(store: Store) -> None:
    events = [LinkEvent("duplicate", 1.0, "uav1", "pth", 4, 0.9),
              LinkEvent("bad_frame", 2.0, "uav1", detail="short"),
              LinkEvent("bad_frame", 3.0, "uav1", detail="short")]
    store.write([], events)
    store.write([], events)
    assert store.event_totals() == {("uav1", "pth", "duplicate"): 1, ("uav1", "*", "bad_frame"): 2}
    assert [e.kind for e in store.events(kind="bad_frame")] == ["bad_frame", "bad_frame"]
    assert store.events(uav="uav9") == []


def test_a_failed_batch_leaves_nothing_and_the_store_usable(
    store: Store, pth: Layout, typestore: Any
) -> None:
    gas = compile_layout(typestore, "environ_msgs/msg/Gas")
    broken = Sample(gas, "uav1", "gas", 1.0, 1.1, 0, (1,))  # one value short
    with pytest.raises(StoreError):
        store.write([pth_sample(pth, 0, 1.0), broken], [LinkEvent("drop", 1.0, "uav1")])
    assert store.count() == 0 and store.streams() == [] and store.event_totals() == {}
    good = Sample(gas, "uav1", "gas", 1.0, 1.1, 0, (1, 2.0))
    assert store.write([pth_sample(pth, 0, 1.0), good]) == 2
    assert store.integrity_check() == ["ok"]


def test_reopen_keeps_schema_and_rows(store_url: str, pth: Layout, all_types: Layout) -> None:
    with open_store(store_url) as first:
        first.write(pth_series(pth, 5))
    with open_store(store_url) as second:
        assert second.count() == 5
        assert second.write(pth_series(pth, 8)) == 3
        assert [s.topic for s in second.streams()] == ["pth"]
    with open_store(store_url, create=False) as reader:
        assert len(reader.query()) == 8


def test_two_layouts_of_one_topic_get_two_tables(store: Store, typestore: Any) -> None:
    full = compile_layout(typestore, "sensor_msgs/msg/NavSatFix")
    cut = compile_layout(typestore, "sensor_msgs/msg/NavSatFix", max_payload=40)
    assert full.digest != cut.digest
    store.write([Sample(full, "u", "fix", 1.0, 1.1, 0, tuple([0] * 2 + [1.0] * 12 + [0])),
                 Sample(cut, "u", "fix", 2.0, 2.1, 1, (0, 0, 5.0, 6.0, 7.0))])
    assert len({s.table for s in store.streams()}) == 2
    rows = store.query(topic="fix")
    assert [len(r.fields) for r in rows] == [15, 5]


def test_callback_subscription_sees_committed_rows(store: Store, pth: Layout) -> None:
    seen: list[Row] = []
    only_b: list[Row] = []
    sub = store.feed.subscribe(seen.append)
    store.feed.subscribe(only_b.append, uav="b", topic="pth")
    store.feed.subscribe(lambda row: 1 / 0)  # a failing subscriber harms nobody
    store.write(pth_series(pth, 3, uav="a") + pth_series(pth, 2, uav="b"))
    assert len(seen) == 5 and [r.uav for r in only_b] == ["b", "b"]
    assert only_b[0].fields["pressure"] == 1000.0
    sub.close()
    store.write(pth_series(pth, 3, uav="c"))
    assert len(seen) == 5 and len(only_b) == 2


def test_async_subscription(store: Store, pth: Layout) -> None:
    async def consume() -> list[Row]:
        async with store.feed.rows(uav="a") as live:
            loop = asyncio.get_running_loop()
            await loop.run_in_executor(None, store.write, pth_series(pth, 4, uav="a")
                                       + pth_series(pth, 4, uav="b"))
            return [await live.get(timeout=5) for _ in range(4)]

    rows = asyncio.run(consume())
    assert [r.seq for r in rows] == [0, 1, 2, 3] and {r.uav for r in rows} == {"a"}


def test_no_publication_without_commit(store: Store, pth: Layout, typestore: Any) -> None:
    seen: list[Row] = []
    store.feed.subscribe(seen.append)
    gas = compile_layout(typestore, "environ_msgs/msg/Gas")
    with pytest.raises(StoreError):
        store.write([pth_sample(pth, 0, 1.0), Sample(gas, "u", "g", 1.0, 1.0, 0, ())])
    assert seen == []


def test_integrity_check(store: Store, pth: Layout) -> None:
    store.write(pth_series(pth, 10))
    assert store.integrity_check() == ["ok"]


# ---------------------------------------------------------------------- URLs and SQLite options


def test_parse_url() -> None:
    assert parse_url(None).target == "uavmesh.sqlite"
    assert parse_url("sqlite:////abs/x.sqlite").target == "/abs/x.sqlite"
    assert parse_url("sqlite:///rel/x.sqlite?synchronous=FULL").options == {"synchronous": "FULL"}
    assert parse_url("flight.sqlite").backend == "sqlite"
    assert parse_url("postgresql://me@/db?host=/tmp").backend == "postgresql"
    assert parse_url("postgresql://me:secret@host/db").redacted == "postgresql://me:***@host/db"
    for bad in ("mysql://x", "sqlite://", "sqlite:x", "nothing"):
        with pytest.raises(StoreUrlError):
            parse_url(bad)


def test_a_database_without_wal_is_refused() -> None:
    # SQLite's temporary database (path "") cannot use WAL: its journal stays "delete".
    with pytest.raises(
        StoreError, match=r"^sqlite:///: cannot switch to WAL \(journal_mode is delete\)$"
    ):
        SqliteStore(StoreUrl("sqlite", "", {}))


def test_sqlite_options(tmp_path: Path) -> None:
    with open_store(f"sqlite:///{tmp_path}/a.sqlite?synchronous=FULL") as full:
        assert full._conn.execute("PRAGMA synchronous").fetchone()[0] == 2  # type: ignore[attr-defined]
        assert full._conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"  # type: ignore[attr-defined]
    with open_store(f"sqlite:///{tmp_path}/b.sqlite") as normal:
        assert normal._conn.execute("PRAGMA synchronous").fetchone()[0] == 1  # type: ignore[attr-defined]
    with pytest.raises(StoreUrlError):
        open_store(f"sqlite:///{tmp_path}/c.sqlite?synchronous=OFF")
    with pytest.raises(StoreUrlError):
        open_store(f"sqlite:///{tmp_path}/c.sqlite?colour=red")
    with pytest.raises(StoreMissingError):
        open_store(f"sqlite:///{tmp_path}/missing.sqlite", create=False)
    sqlite3.connect(tmp_path / "foreign.sqlite").execute("CREATE TABLE x (a)").connection.commit()
    with pytest.raises(StoreMissingError):
        open_store(f"sqlite:///{tmp_path}/foreign.sqlite", create=False)


def test_postgres_unreachable_is_a_store_error(tmp_path: Path) -> None:
    with pytest.raises(StoreError, match="cannot connect"):
        open_store(f"postgresql://nobody@/nodb?host={tmp_path}&connect_timeout=2")


def test_postgres_reconnects_after_losing_its_connection(pg_server: Any, pth: Layout) -> None:
    import psycopg

    with open_store(pg_server.create_database()) as store:
        store.write(pth_series(pth, 10))
        pid = store._conn.info.backend_pid  # type: ignore[attr-defined]
        with psycopg.connect(pg_server.url(), autocommit=True) as admin:
            admin.execute("SELECT pg_terminate_backend(%s)", (pid,))
        with pytest.raises(StoreError):
            store.write(pth_series(pth, 20))  # the batch in flight fails and is rolled back
        assert store.write(pth_series(pth, 20)) == 10  # the next attempt reconnects
        assert store.count() == 20
    with pytest.raises(StoreError, match="closed"):
        store.write(pth_series(pth, 1))

"""The SQL store beyond the store suite: latest rows, replay marks, series, one stream's rows,
table layouts and another writer's tables (on SQLite and PostgreSQL); the ``layouts`` table as
stored, and failures (on SQLite)."""

from __future__ import annotations

import copy
import json
import re
import sqlite3
from pathlib import Path
from typing import Any

import pytest

from uavmesh.codec import Layout, compile_layout
from uavmesh.ground import Row, Sample, open_store
from uavmesh.ground.errors import StoreError
from uavmesh.ground.store import Store, sql
from uavmesh.ground.store.sql import _where
from uavmesh.ground.store.tables import TableSpec
from uavmesh.msgs import load_typestore

from ..helpers import pth_sample

PTH = "environ_msgs/msg/Pth"


def marked(sample: Sample, src: str, code: int) -> Sample:
    return sample._replace(src=src, code=code)


def test_latest_rows_are_whole_and_filtered(store: Store, pth: Layout) -> None:
    store.write([pth_sample(pth, 1, 10.0, pressure=1.0),
                 pth_sample(pth, 2, 20.0, delay=0.25, pressure=2.0),
                 pth_sample(pth, 3, 30.0, topic="other", pressure=3.0),
                 pth_sample(pth, 4, 40.0, uav="uav2", pressure=4.0)])
    fields = {"serial": 7, "pressure": 2.0, "temperature": 21.5, "humidity": 40.0}
    newest = Row("uav1", "pth", PTH, 20.0, 20.25, 0.25, 2, fields)
    assert store.latest(uav="uav1", topic="pth") == [newest]
    assert [(r.uav, r.topic) for r in store.latest()] == [
        ("uav1", "other"), ("uav1", "pth"), ("uav2", "pth")]
    assert [(r.uav, r.topic) for r in store.latest(topic="pth")] == [("uav1", "pth"),
                                                                     ("uav2", "pth")]
    assert [r.seq for r in store.latest(uav="uav2")] == [4]


def test_replay_marks_are_the_newest_t_then_seq_per_source_and_code(store: Store,
                                                                    pth: Layout) -> None:
    a, b = "0013A20040000001", "0013A20040000002"
    store.write([marked(pth_sample(pth, 8, 12.0), a, 4), marked(pth_sample(pth, 7, 10.0), a, 4),
                 marked(pth_sample(pth, 1, 11.0), a, 5), pth_sample(pth, 9, 50.0)])  # no src
    store.write([marked(pth_sample(pth, 6, 9.0), a, 4),  # older: the mark stays
                 marked(pth_sample(pth, 3, 11.0), a, 5),  # same time, higher seq: newer
                 marked(pth_sample(pth, 2, 30.0), b, 4)])
    assert store.replay_marks() == {(a, 4): (12.0, 8), (a, 5): (11.0, 3), (b, 4): (30.0, 2)}
    assert store.replay_marks(since=12.0) == {(a, 4): (12.0, 8), (b, 4): (30.0, 2)}
    assert store.replay_marks(since=31.0) == {}


def test_series_of_a_stream_spans_its_tables(store: Store, pth: Layout, typestore: Any) -> None:
    cut = compile_layout(typestore, PTH, max_payload=14)  # another layout of the same topic
    assert cut.digest != pth.digest
    store.write([pth_sample(pth, 2, 30.0, delay=0.5), pth_sample(pth, 0, 10.0),
                 pth_sample(pth, 5, 5.0, uav="uav2"), pth_sample(pth, 6, 6.0, topic="other")])
    store.write([Sample(cut, "uav1", "pth", 20.0, 20.25, 1, (7, 1.0, 2.0, 3.0)[:len(cut.fields)])])
    expected = [(10.0, 0, pytest.approx(0.05)), (20.0, 1, 0.25), (30.0, 2, 0.5)]
    assert store.series("uav1", "pth") == expected
    every = store.all_series()
    assert every[("uav1", "pth")] == expected
    assert every[("uav2", "pth")] == [(5.0, 5, pytest.approx(0.05))]
    assert set(every) == {("uav1", "pth"), ("uav2", "pth"), ("uav1", "other")}


def test_stream_rows_and_table_spec(store: Store, pth: Layout) -> None:
    store.write([pth_sample(pth, 1, 2.0), pth_sample(pth, 0, 1.0),
                 pth_sample(pth, 9, 1.5, uav="uav2"), pth_sample(pth, 8, 1.5, topic="other")])
    stream = next(s for s in store.streams() if (s.uav, s.topic) == ("uav1", "pth"))
    rows = store.stream_rows(stream)
    assert [(r.uav, r.topic, r.seq) for r in rows] == [("uav1", "pth", 0), ("uav1", "pth", 1)]
    assert rows[0].fields["pressure"] == 1013.0
    spec = store.table_spec(stream.table)
    assert (spec.table, spec.type, spec.fields) == (stream.table, PTH, pth.fields)
    with pytest.raises(StoreError, match="no data table 'nothing'"):
        store.table_spec("nothing")


def test_a_topic_filter_holds_within_a_shared_table(store: Store, pth: Layout) -> None:
    # Both topics have one layout, so their rows share one table.
    store.write([pth_sample(pth, 0, 1.0, topic="a"), pth_sample(pth, 1, 2.0, topic="b")])
    assert len({s.table for s in store.streams()}) == 1
    assert [(r.topic, r.seq) for r in store.query(topic="b")] == [("b", 1)]
    assert [(r.topic, r.seq) for r in store.query(uav="uav1", topic="a")] == [("a", 0)]


def test_tables_another_writer_created_are_read(store_url: str, pth: Layout,
                                                typestore: Any) -> None:
    gas = compile_layout(typestore, "environ_msgs/msg/Gas")
    with open_store(store_url) as reader, open_store(store_url) as writer:
        reader.write([pth_sample(pth, 0, 1.0)])
        writer.write([Sample(gas, "uav1", "gas", 2.0, 2.5, 3, (1, 0.5))])
        (stream,) = [s for s in reader.streams() if s.topic == "gas"]
        assert reader.table_spec(stream.table).type == "environ_msgs/msg/Gas"
    cut = compile_layout(typestore, PTH, max_payload=14)
    with open_store(store_url) as reader, open_store(store_url) as writer:
        writer.write([Sample(cut, "uav2", "p2", 3.0, 3.5, 4, (7, 1.0, 2.0, 3.0)[:len(cut.fields)])])
        assert [(r.topic, r.seq) for r in reader.query(uav="uav2")] == [("p2", 4)]


def test_filters_speak_each_backends_placeholder() -> None:
    assert _where([("uav = ?", "a"), ("t >= ?", None), ("t <= ?", 2.0)], "%s") == (
        " WHERE uav = %s AND t <= %s", ["a", 2.0])
    assert _where([("uav = ?", None)], "?") == ("", [])


def test_latest_follows_the_later_sample_at_one_time_and_a_new_type(
    store: Store, pth: Layout, typestore: Any
) -> None:
    # One batch or two, at equal sample times the later sample is the latest.
    store.write([pth_sample(pth, 5, 10.0), pth_sample(pth, 6, 10.0),
                 pth_sample(pth, 1, 1.0, uav="uav2")])
    assert [(r.uav, r.seq) for r in store.latest()] == [("uav1", 6), ("uav2", 1)]
    store.write([pth_sample(pth, 7, 10.0)])
    assert store.latest(uav="uav1")[0].seq == 7
    gas = compile_layout(typestore, "environ_msgs/msg/Gas")
    store.write([Sample(gas, "uav1", "pth", 11.0, 11.5, 8, (1, 0.5))])  # the topic's new type
    (row,) = store.latest(uav="uav1")
    assert (row.type, row.seq, row.fields) == ("environ_msgs/msg/Gas", 8,
                                               {"sensor_id": 1, "ppm": 0.5})


def test_a_table_holding_other_fields_is_refused(tmp_path: Path, pth: Layout) -> None:
    path = tmp_path / "forged.sqlite"
    with open_store(f"sqlite:///{path}") as store:
        store.write([pth_sample(pth, 0, 1.0)])
    spec = TableSpec.for_layout(pth)
    other = ["x" + name for name in pth.fields]  # the same codes, other fields
    with sqlite3.connect(path) as conn:
        conn.execute("UPDATE layouts SET fields = ?, columns = ? WHERE table_name = ?",
                     (json.dumps(other), json.dumps(other), spec.table))
    gas = compile_layout(load_typestore(), "environ_msgs/msg/Gas")
    with open_store(f"sqlite:///{path}") as store:
        store.write([Sample(gas, "uav1", "gas", 1.0, 1.5, 0, (1, 0.5))])
        with pytest.raises(StoreError, match=r"holds other fields than layout .* \(a 4-byte"
                           r" digest collision\?\)$"):
            store.write([pth_sample(pth, 1, 2.0)])
        assert store.write([Sample(gas, "uav1", "gas", 2.0, 2.5, 1, (1, 0.5))]) == 1


def test_two_new_layouts_for_one_table_in_one_batch_are_refused(
    tmp_path: Path, pth: Layout
) -> None:
    forged = copy.copy(pth)  # the same type and digest, so the same table name ...
    forged.fields = tuple("x" + name for name in pth.fields)  # ... but other fields
    with open_store(f"sqlite:///{tmp_path / 'store.sqlite'}") as store:
        with pytest.raises(StoreError, match=r"holds other fields than layout .* \(a 4-byte"
                           r" digest collision\?\)$"):
            store.write([pth_sample(pth, 0, 1.0), pth_sample(forged, 1, 2.0)])
        assert store.latest() == []  # the batch is one transaction: nothing of it stays
        assert store.write([pth_sample(pth, 0, 1.0)]) == 1


def test_layouts_record_each_tables_column_names(tmp_path: Path, pth: Layout) -> None:
    path = tmp_path / "store.sqlite"
    with open_store(f"sqlite:///{path}") as store:
        store.write([pth_sample(pth, 0, 1.0)])
    with sqlite3.connect(path) as conn:
        rows = conn.execute("SELECT table_name, fields, columns FROM layouts").fetchall()
    assert [(t, json.loads(f), json.loads(c)) for t, f, c in rows] == [
        (TableSpec.for_layout(pth).table, list(pth.fields), list(pth.fields))]


def test_a_failed_read_is_a_store_error(tmp_path: Path) -> None:
    store = open_store(f"sqlite:///{tmp_path / 'closed.sqlite'}")
    store.close()
    with pytest.raises(StoreError, match=r"closed.sqlite: read failed: "):
        store.query()


def test_an_empty_write_adds_nothing(store: Store) -> None:
    assert store.write([]) == 0 and store.write([], []) == 0
    assert store.count() == 0 and store.event_totals() == {}


def test_a_failed_write_names_the_store(store: Store, pth: Layout) -> None:
    short = Sample(pth, "uav1", "pth", 1.0, 1.1, 0, (1, 2.0))  # values missing
    url = re.escape(store.url)  # type: ignore[attr-defined]
    with pytest.raises(StoreError, match=rf"^{url}: write failed: "):
        store.write([short])


def test_the_stream_cache_starts_over_past_its_bound(
    store: Store, pth: Layout, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(sql, "STREAM_CACHE", 2)
    sizes = []
    for i, topic in enumerate("abc"):
        store.write([pth_sample(pth, i, float(i), topic=topic)])
        sizes.append(len(store._streams))  # type: ignore[attr-defined]
    assert sizes == [1, 2, 1]  # at the bound it holds; past it, only the newest batch
    assert [s.topic for s in store.streams()] == ["a", "b", "c"]
    assert store.write([pth_sample(pth, 9, 9.0, topic="a")]) == 1

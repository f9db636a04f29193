"""``uavmesh query``, ``link-stats`` and ``export`` against a populated store."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

import pytest

from uavmesh.cli import main
from uavmesh.codec import Layout, compile_layout
from uavmesh.ground import LinkEvent, Sample, open_store
from uavmesh.ground.schema import ROW_KEYS

from .helpers import pth_series, write_msg_dir


def navsatfix(layout: Layout, uav: str, seq: int, t: float, delay: float) -> Sample:
    fields = dict.fromkeys(layout.fields, 0.0)
    fields.update({"status.status": 0, "status.service": 1, "position_covariance_type": 2,
                   "latitude": 47.0 + seq * 1e-4, "longitude": 8.0 + seq * 2e-4,
                   "altitude": 500.0 + seq})
    return Sample(layout, uav, "fix", t, t + delay, seq, tuple(fields[f] for f in layout.fields))


@pytest.fixture
def db(store_url: str, pth: Layout, typestore: Any) -> str:
    fix = compile_layout(typestore, "sensor_msgs/msg/NavSatFix")
    with open_store(store_url) as store:
        store.write(pth_series(pth, 20, uav="uav1", skip=frozenset({5, 6, 12}))
                    + pth_series(pth, 4, uav="uav2", t0=1000.05))
        store.write([navsatfix(fix, "uav1", i, 1000.0 + i, 0.01 * (i + 1)) for i in range(10)],
                    [LinkEvent("duplicate", 1000.4, "uav1", "pth", 4, 1000.4),
                     LinkEvent("bad_frame", 1000.7, "uav1", detail="short"),
                     LinkEvent("unknown_code", 1000.8, "uav2", "*", detail="code 77")])
    return store_url


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_query_json(db: str, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "query", "--db", db, "--uav", "uav1", "--topic", "pth", "--json")
    rows = json.loads(out)
    assert code == 0 and len(rows) == 17
    assert list(rows[0]) == [*ROW_KEYS, "serial", "pressure", "temperature", "humidity"]
    assert rows[0]["type"] == "environ_msgs/msg/Pth" and rows[0]["delay"] == pytest.approx(0.05)
    assert [r["seq"] for r in rows][:6] == [0, 1, 2, 3, 4, 7]


def test_query_time_range_and_csv(db: str, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "query", "--db", db, "--since", "1000.1", "--until", "1000.3",
                       "--csv")
    rows = list(csv.DictReader(io.StringIO(out)))
    assert code == 0 and {r["uav"] for r in rows} == {"uav1", "uav2"}
    assert all(1000.1 <= float(r["t"]) <= 1000.3 for r in rows)
    code, out, _ = run(capsys, "query", "--db", db, "--topic", "fix", "--latest", "--json")
    (latest,) = json.loads(out)
    assert latest["seq"] == 9 and latest["latitude"] == pytest.approx(47.0009)


def test_query_text_and_missing_store(db: str, tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "query", "--db", db, "--uav", "uav2")
    assert code == 0 and len(out.splitlines()) == 4 and "pressure=1000" in out
    assert run(capsys, "query", "--db", "ftp://x")[0] == 2
    assert run(capsys, "query", "--db", f"sqlite:///{tmp_path}/none.sqlite")[0] == 2


def test_link_stats_json(db: str, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "link-stats", "--db", db, "--json")
    stats = {(s["uav"], s["topic"]): s for s in json.loads(out)}
    assert code == 0
    assert set(stats) == {("uav1", "pth"), ("uav1", "fix"), ("uav1", "*"), ("uav2", "pth"),
                          ("uav2", "*")}
    pth = stats[("uav1", "pth")]
    assert (pth["packets"], pth["drops"], pth["duplicates"]) == (17, 3, 1)
    assert pth["drop_rate"] == pytest.approx(15.0)
    assert pth["delay_median"] == pytest.approx(0.05) and "bad_frames" not in pth
    fix = stats[("uav1", "fix")]
    assert fix["delay_q1"] == pytest.approx(0.0325) and fix["delay_p95"] == pytest.approx(0.0955)
    total = stats[("uav1", "*")]
    assert (total["packets"], total["drops"], total["bad_frames"], total["unknown_code"]) == (
        27, 3, 1, 0)
    assert stats[("uav2", "*")]["unknown_code"] == 1
    assert set(pth) == {"uav", "topic", "packets", "drops", "drop_rate", "duplicates",
                        "delay_mean", "delay_q1", "delay_median", "delay_q3", "delay_p95"}


def test_link_stats_table_and_plot(db: str, tmp_path: Path,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    plot = tmp_path / "delay.png"
    code, out, err = run(capsys, "link-stats", "--db", db, "--plot", str(plot))
    assert code == 0 and "uav1" in out and "10 fixes" in err
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_export_mcap_reads_back(db: str, tmp_path: Path, typestore: Any,
                                capsys: pytest.CaptureFixture[str]) -> None:
    from mcap.reader import make_reader

    out = tmp_path / "flight.mcap"
    code, _, err = run(capsys, "export", "--db", db, "--mcap", str(out))
    assert code == 0 and "31 messages" in err
    with open(out, "rb") as handle:
        reader = make_reader(handle)
        summary = reader.get_summary()
        assert summary is not None
        assert {c.topic for c in summary.channels.values()} == {"/uav1/pth", "/uav2/pth",
                                                                 "/uav1/fix"}
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        messages = [(s, c, m) for s, c, m in reader.iter_messages(topics=["/uav1/fix"])]
    assert len(messages) == 10
    schema, channel, message = messages[3]
    assert channel.message_encoding == "cdr" and schema.name == "sensor_msgs/msg/NavSatFix"
    assert "MSG: std_msgs/Header" in schema.data.decode()
    msg = typestore.deserialize_cdr(message.data, schema.name)
    assert msg.latitude == pytest.approx(47.0003) and msg.status.service == 1
    assert msg.header.stamp.sec == 1003 and msg.header.stamp.nanosec == 0
    assert message.publish_time == 1003 * 10**9
    assert message.log_time == round((1003 + 0.04) * 1e9)


def test_export_csv(db: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, _ = run(capsys, "export", "--db", db, "--csv", str(tmp_path / "csv"))
    files = sorted(p.name for p in (tmp_path / "csv").iterdir())
    assert code == 0 and files == ["uav1__fix.csv", "uav1__pth.csv", "uav2__pth.csv"]
    with open(tmp_path / "csv" / "uav1__pth.csv", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 17 and math.isclose(float(rows[-1]["pressure"]), 1019.0)


def test_export_refuses_to_overwrite_without_force(db: str, tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "flight.mcap"
    out.write_bytes(b"precious")
    code, _, err = run(capsys, "export", "--db", db, "--mcap", str(out))
    assert code == 2 and "exists (use --force" in err and out.read_bytes() == b"precious"
    code, _, err = run(capsys, "export", "--db", db, "--mcap", str(out), "--force")
    assert code == 0 and "31 messages" in err and out.read_bytes()[:5] == b"\x89MCAP"
    assert run(capsys, "export", "--db", db, "--csv", str(tmp_path / "csv"))[0] == 0
    code, _, err = run(capsys, "export", "--db", db, "--csv", str(tmp_path / "csv"))
    assert code == 2 and "exists" in err
    assert run(capsys, "export", "--db", db, "--csv", str(tmp_path / "csv"), "--force")[0] == 0


def test_export_mcap_skips_and_counts_times_beyond_a_ros_stamp(
        store_url: str, tmp_path: Path, typestore: Any,
        capsys: pytest.CaptureFixture[str]) -> None:
    from mcap.reader import make_reader

    fix = compile_layout(typestore, "sensor_msgs/msg/NavSatFix")
    with open_store(store_url) as store:
        store.write([navsatfix(fix, "uav1", 1, 2.0**31 + 5, 0.1),  # finite, past int32 sec
                     navsatfix(fix, "uav1", 2, 1000.0, 0.1),
                     navsatfix(fix, "uav1", 3, 2.0**31 - 0.25, 0.1),  # the last whole second
                     navsatfix(fix, "uav1", 4, -(2.0**31) - 1, 0.1)])
    out = tmp_path / "flight.mcap"
    code, _, err = run(capsys, "export", "--db", store_url, "--mcap", str(out))
    assert code == 0 and "2 messages" in err
    assert "(2 rows skipped, 2: sample time outside the ROS 2 stamp range)" in err
    with open(out, "rb") as handle:
        stamps = [typestore.deserialize_cdr(m.data, s.name).header.stamp.sec
                  for s, _c, m in make_reader(handle).iter_messages()]
    assert sorted(stamps) == [1000, 2**31 - 1]


def test_export_mcap_skips_a_stream_whose_type_is_unknown_here(
        store_url: str, tmp_path: Path, pth: Layout, capsys: pytest.CaptureFixture[str]) -> None:
    from uavmesh.msgs import load_typestore

    msgs = write_msg_dir(tmp_path / "msgs")
    custom = compile_layout(load_typestore([msgs]), "test_msgs/msg/AllTypes")
    values = tuple(0 for _ in custom.fields)
    with open_store(store_url) as store:
        store.write(pth_series(pth, 4) + [Sample(custom, "uav1", "all", 50.0 + i, 50.5 + i, i,
                                                 values) for i in range(3)])
    code, _, err = run(capsys, "export", "--db", store_url, "--mcap", str(tmp_path / "a.mcap"))
    assert code == 0 and "4 messages" in err and "3 rows skipped, 3: /uav1/all: cannot" in err
    code, _, err = run(capsys, "export", "--db", store_url, "--mcap", str(tmp_path / "b.mcap"),
                       "--msg-path", str(msgs))
    assert code == 0 and "7 messages" in err and "skipped" not in err


def test_export_csv_gives_streams_distinct_files(store_url: str, tmp_path: Path, pth: Layout,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    with open_store(store_url) as store:
        store.write(pth_series(pth, 3, topic="gps/fix") + pth_series(pth, 4, topic="gps_fix")
                    + pth_series(pth, 5, topic="pth"))
    code, _, err = run(capsys, "export", "--db", store_url, "--csv", str(tmp_path / "csv"))
    files = sorted((tmp_path / "csv").iterdir())
    assert code == 0 and "3 CSV files" in err and len(files) == 3
    assert "uav1__pth.csv" in {f.name for f in files}
    lengths = sorted(len(f.read_text(encoding="utf-8").splitlines()) - 1 for f in files)
    assert lengths == [3, 4, 5]  # nothing lost to a shared file name
    assert all(f.name.startswith("uav1__gps_fix__") for f in files if "pth" not in f.name)


def test_link_stats_reads_each_table_once(db: str, monkeypatch: pytest.MonkeyPatch,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    from uavmesh.ground.store import SqlStore

    def per_stream(*_args: object) -> None:
        raise AssertionError("link-stats must not query stream by stream")

    monkeypatch.setattr(SqlStore, "series", per_stream)
    code, out, _ = run(capsys, "link-stats", "--db", db, "--json")
    assert code == 0 and len(json.loads(out)) == 5


def test_query_into_a_closed_pipe_is_quiet(db: str, tmp_path: Path, pth: Layout) -> None:
    import subprocess
    import sys

    with open_store(db) as store:
        store.write(pth_series(pth, 3000, uav="uav9"))
    reader = subprocess.Popen(
        [sys.executable, "-m", "uavmesh.cli", "query", "--db", db, "--json"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )
    assert reader.stdout is not None and reader.stderr is not None
    reader.stdout.readline()  # `| head -1`
    reader.stdout.close()
    err = reader.stderr.read().decode()
    assert reader.wait(60) == 141
    assert "Traceback" not in err and "BrokenPipe" not in err


def test_commands_are_registered(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert all(name in out for name in ("ground", "query", "link-stats", "export"))


def test_package_exports_resolve() -> None:
    import uavmesh.ground as ground

    assert sorted(ground.__all__) == sorted(ground._WHERE)
    for name in ground.__all__:
        assert getattr(ground, name) is not None

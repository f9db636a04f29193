"""Replaying captures: exact link statistics, bad lines, idempotence, signing, the CLI."""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from uavmesh.cli import main
from uavmesh.codec import SIGNATURE_SIZE, Layout, compile_layout
from uavmesh.ground import CaptureReader, link_stats, open_store
from uavmesh.ground.capture import format_line, parse_line
from uavmesh.ground.replay import replay_capture
from uavmesh.ground.store import Store
from uavmesh.link import DataFrame, HostnameFrame, Signer, SpecFrame, encode

UAV1 = 0x0013A20040000001
UAV2 = 0x0013A20040000002
STRANGER = 0x0013A2004000FFFE
KEY = bytes(range(32))


class CaptureBuilder:
    """Frames of a made-up flight, written as capture lines with receive times."""

    def __init__(self, path: Path, signer: Signer | None = None) -> None:
        self.path = path
        self.lines: list[str] = []
        self.t = 100.0
        self.signer = signer

    def frame(self, src: int, raw: bytes, *, sign: bool = True) -> None:
        self.t += 0.01
        if self.signer is not None and sign:
            raw = self.signer.sign(src, raw)
        self.lines.append(format_line(self.t, src, raw))

    def hello(self, src: int, hostname: str, code: int, topic: str, layout: Layout) -> None:
        self.frame(src, HostnameFrame(hostname).encode())
        self.frame(src, SpecFrame.for_layout(code, topic, layout).encode())

    def data(self, src: int, code: int, seq: int, gps: float, payload: bytes) -> bytes:
        raw = encode(DataFrame(code, seq, gps, payload))
        self.frame(src, raw)
        return raw

    def write(self) -> Path:
        self.path.write_text("\n".join(self.lines) + "\n", encoding="utf-8")
        return self.path


def pth_payload(i: int) -> bytes:
    return struct.pack("<Hfff", 1, 900.0 + i, 15.0, 30.0)


def build_flight(builder: CaptureBuilder, pth: Layout, gas: Layout) -> None:
    """uav1/pth: 300 seqs (wraps), 7 dropped, 4 duplicated; uav1/gas: 20, 2 dropped;
    uav2/pth: 50, none dropped; 3 bad frames from uav1, 2 from uav2; 5 unknown-code frames
    from uav1; 2 data frames from a stranger; a refused spec from uav2."""
    builder.hello(UAV1, "uav1", 4, "pth", pth)
    builder.hello(UAV1, "uav1", 5, "gas", gas)
    builder.hello(UAV2, "uav2", 4, "pth", pth)
    dropped = {10, 11, 12, 200, 255, 256, 298}
    for i in range(300):
        gps = 1000.0 + i * 0.2
        if i not in dropped:
            raw = builder.data(UAV1, 4, i % 256, gps, pth_payload(i))
            if i in (3, 50, 256 - 1 - 1, 280):
                builder.frame(UAV1, raw)  # a mesh retry: the same frame again
        if i < 20 and i not in (7, 8):
            builder.data(UAV1, 5, i, gps, struct.pack("<Bf", 2, 0.5 * i))
        if i < 50:
            builder.data(UAV2, 4, i, gps + 0.05, pth_payload(i))
        if i in (30, 60, 90):
            builder.frame(UAV1, b"\x04\x00\x01")  # truncated data frame
        if i in (40, 41, 42, 43, 44):
            builder.data(UAV1, 99, i, gps, pth_payload(i))  # a code never announced
    builder.frame(UAV2, b"0,")  # malformed control frame
    builder.frame(UAV2, b"\x04\x07" + struct.pack("<d", 5.0) + b"\x00")  # wrong payload length
    builder.frame(UAV2, b"0,6,environ_msgs/msg/Pth,other,deadbeef")  # digest mismatch
    builder.data(STRANGER, 4, 0, 1.0, pth_payload(0))
    builder.data(STRANGER, 4, 1, 1.2, pth_payload(1))


EXPECTED = {
    ("uav1", "pth"): {"packets": 293, "drops": 7, "duplicates": 4},
    ("uav1", "gas"): {"packets": 18, "drops": 2, "duplicates": 0},
    ("uav2", "pth"): {"packets": 50, "drops": 0, "duplicates": 0},
    ("uav1", "*"): {"packets": 311, "drops": 9, "duplicates": 4, "bad_frames": 3,
                    "unknown_code": 5},
    ("uav2", "*"): {"packets": 50, "drops": 0, "duplicates": 0, "bad_frames": 2,
                    "unknown_code": 0},
}


@pytest.fixture(scope="module")
def gas(typestore: Any) -> Layout:
    return compile_layout(typestore, "environ_msgs/msg/Gas")


def stats_of(store: Store) -> dict[tuple[str, str], dict[str, Any]]:
    return {(s.uav, s.topic): s.as_dict() for s in link_stats(store)}


def check_expected(stats: dict[tuple[str, str], dict[str, Any]]) -> None:
    for key, expected in EXPECTED.items():
        got = {k: stats[key][k] for k in expected}
        assert got == expected, key


def test_replay_yields_exact_statistics(tmp_path: Path, store: Store, typestore: Any,
                                        pth: Layout, gas: Layout) -> None:
    builder = CaptureBuilder(tmp_path / "flight.jsonl")
    build_flight(builder, pth, gas)
    builder.lines[40:40] = ["not json at all", '{"t": 1.0, "src": "zz", "frame": "00"}',
                            '{"t": 1.0, "src": "0013A20040000001", "frame": "0g"}', "[1, 2]",
                            '{"src": "0013A20040000001", "frame": "00"}']
    capture = builder.write()
    result = replay_capture(capture, store, typestore, max_rows=64)
    assert result.bad_lines == 5 and result.samples == 361 and result.commits >= 6
    stats = stats_of(store)
    check_expected(stats)
    assert stats[("uav1", "pth")]["drop_rate"] == pytest.approx(100 * 7 / 300)
    uav2 = store.query(uav="uav2")
    assert all(r.delay == pytest.approx(r.t_rx - r.t) for r in uav2)  # never clamped
    delays = np.array([r.delay for r in uav2])
    assert stats[("uav2", "pth")]["delay_median"] == pytest.approx(float(np.median(delays)))
    assert stats[("uav2", "pth")]["delay_p95"] == pytest.approx(np.percentile(delays, 95))
    totals = store.event_totals()
    assert totals[("0013A2004000FFFE", "*", "unknown_host")] == 2
    assert totals[("uav2", "other", "refused")] == 1
    # Replaying the same capture again changes nothing: rows and events are idempotent.
    replay_capture(capture, store, typestore)
    assert stats_of(store) == stats
    assert store.count() == 361


def test_replay_of_a_signed_capture(tmp_path: Path, store: Store, typestore: Any) -> None:
    signer = Signer(KEY)
    layout = compile_layout(typestore, "environ_msgs/msg/Pth", trailer=SIGNATURE_SIZE)
    builder = CaptureBuilder(tmp_path / "signed.jsonl", signer)
    builder.hello(UAV1, "uav1", 4, "pth", layout)
    for i in range(10):
        builder.data(UAV1, 4, i, 50.0 + i, pth_payload(i))
    builder.frame(UAV1, encode(DataFrame(4, 10, 60.0, pth_payload(10))), sign=False)
    forged = Signer(bytes(32)).sign(UAV1, encode(DataFrame(4, 11, 61.0, pth_payload(11))))
    builder.frame(UAV1, forged, sign=False)
    capture = builder.write()
    replay_capture(capture, store, typestore, signer=signer)
    (pth_stats,) = [s for s in link_stats(store) if s.topic == "pth"]
    assert pth_stats.packets == 10
    assert store.event_totals()[("uav1", "*", "bad_frame")] == 2
    # Without the key the same capture yields nothing but bad frames... and no rows.
    with open_store(f"sqlite:///{tmp_path}/nokey.sqlite") as other:
        replay_capture(capture, other, typestore)
        assert other.count() == 0


def test_replay_of_packed_payloads_stores_every_frame(tmp_path: Path, store: Store,
                                                      typestore: Any, gas: Layout) -> None:
    signer = Signer(KEY)
    pth = compile_layout(typestore, "environ_msgs/msg/Pth", trailer=SIGNATURE_SIZE)
    gas_signed = compile_layout(typestore, "environ_msgs/msg/Gas", trailer=SIGNATURE_SIZE)
    builder = CaptureBuilder(tmp_path / "packed.jsonl", signer)
    builder.hello(UAV1, "uav1", 4, "pth", pth)
    builder.frame(UAV1, SpecFrame.for_layout(5, "gas", gas_signed).encode())
    for i in range(0, 12, 3):  # three Pth and one Gas frame per payload, one trailer each
        frames = [DataFrame(4, i + k, 70.0 + i + k, pth_payload(i + k)).encode() for k in range(3)]
        frames.append(DataFrame(5, i // 3, 70.0 + i, struct.pack("<Bf", 2, 0.5)).encode())
        builder.frame(UAV1, b"".join(frames))
    builder.frame(UAV1, DataFrame(4, 12, 83.0, pth_payload(12)).encode() + b"\x04")  # cut tail
    replay_capture(builder.write(), store, typestore, signer=signer)
    counts = {s.topic: s.packets for s in link_stats(store)}
    assert counts["pth"] == 13 and counts["gas"] == 4
    assert [r.t for r in store.query(uav="uav1", topic="pth")] == [
        *(70.0 + i for i in range(12)), 83.0]
    assert store.event_totals()[("uav1", "*", "bad_frame")] == 1


def test_capture_lines_round_trip() -> None:
    line = format_line(12.5, UAV1, b"\x00\xff")
    assert json.loads(line) == {"t": 12.5, "src": "0013A20040000001", "frame": "00ff"}
    frame = parse_line(line, 3)
    assert (frame.t, frame.src, frame.frame, frame.line) == (12.5, UAV1, b"\x00\xff", 3)
    for bad in ('{"t": true, "src": "0013A20040000001", "frame": ""}',
                '{"t": NaN, "src": "0013A20040000001", "frame": ""}',
                '{"t": 1, "src": "0013A20040000001", "frame": 5}'):
        with pytest.raises(ValueError):
            parse_line(bad)


def test_reader_counts_and_logs_bad_lines(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    path = tmp_path / "c.jsonl"
    path.write_text(format_line(1.0, UAV1, b"2,a") + "\n\n{oops\n" + format_line(2.0, UAV1, b"3")
                    + "\n", encoding="utf-8")
    reader = CaptureReader(path)
    assert [f.line for f in reader] == [1, 4]
    assert reader.bad_lines == 1 and reader.errors[0][0] == 3
    assert "c.jsonl:3" in caplog.text


def test_cli_replay_then_link_stats(tmp_path: Path, pth: Layout, gas: Layout,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    builder = CaptureBuilder(tmp_path / "flight.jsonl")
    build_flight(builder, pth, gas)
    capture = builder.write()
    db = f"sqlite:///{tmp_path}/cli.sqlite"
    assert main(["ground", "--replay", str(capture), "--db", db]) == 0
    assert "361 samples" in capsys.readouterr().out
    assert main(["link-stats", "--db", db, "--json"]) == 0
    stats = {(s["uav"], s["topic"]): s for s in json.loads(capsys.readouterr().out)}
    check_expected(stats)


def test_cli_ground_usage_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["ground"]) == 2
    bad = tmp_path / "ground.toml"
    bad.write_text('[radio]\nport = "/dev/null"\n[store]\nsynchronus = "FULL"\n')
    assert main(["ground", "--config", str(bad)]) == 2
    assert "store.synchronus: unknown key" in capsys.readouterr().err
    assert main(["ground", "--replay", str(tmp_path / "missing.jsonl")]) == 2
    no_radio = tmp_path / "replay-only.toml"
    no_radio.write_text('[store]\ndb = "sqlite:///x.sqlite"\n')
    assert main(["ground", "--config", str(no_radio)]) == 2
    assert "radio" in capsys.readouterr().err


def test_deeply_nested_json_lines_are_skipped_with_a_reason(
        tmp_path: Path, typestore: Any, pth: Layout, capsys: pytest.CaptureFixture[str]) -> None:
    depth = 200_000  # far past Python's recursion limit
    for nested in ("[" * depth + "]" * depth, '{"a":' * depth + "1" + "}" * depth):
        with pytest.raises(ValueError, match="brackets"):
            parse_line(nested)
    builder = CaptureBuilder(tmp_path / "nested.jsonl")
    builder.hello(UAV1, "uav1", 4, "pth", pth)
    builder.lines.append('{"t": [' * depth + "]}" * depth)
    for i in range(3):
        builder.data(UAV1, 4, i, 50.0 + i, pth_payload(i))
    capture = builder.write()
    reader = CaptureReader(capture)
    assert len(list(reader)) == 5 and reader.bad_lines == 1 and "brackets" in reader.errors[0][1]
    db = f"sqlite:///{tmp_path}/nested.sqlite"
    assert main(["ground", "--replay", str(capture), "--db", db]) == 0
    assert "3 samples, 1 bad lines" in capsys.readouterr().out


def test_replay_says_through_which_line_samples_are_committed(
        tmp_path: Path, store: Store, typestore: Any, pth: Layout) -> None:
    from uavmesh.ground.replay import ReplayResult

    builder = CaptureBuilder(tmp_path / "flight.jsonl")
    builder.hello(UAV1, "uav1", 4, "pth", pth)  # lines 1 and 2; samples from line 3 on
    for i in range(500):
        builder.data(UAV1, 4, i % 256, 50.0 + i, pth_payload(i))
    capture = builder.write()
    result = ReplayResult()
    seen: list[tuple[int, int]] = []
    replay_capture(capture, store, typestore, max_rows=7, result=result,
                   on_commit=lambda c: seen.append((result.committed_line, c.total_samples)))
    assert len(seen) == result.commits > 50
    for line, committed in seen:  # every sample up to committed_line is committed
        assert max(0, line - 2) <= committed
    assert seen[-1][0] >= seen[0][0] and result.committed_line == 502
    assert result.committed_samples == 500 == store.count()


def test_interrupted_replay_reports_what_it_committed(
        tmp_path: Path, pth: Layout, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    import uavmesh.ground.replay as replay
    import uavmesh.ground.runner as runner

    builder = CaptureBuilder(tmp_path / "flight.jsonl")
    builder.hello(UAV1, "uav1", 4, "pth", pth)
    for i in range(400):
        builder.data(UAV1, 4, i % 256, 50.0 + i, pth_payload(i))
    capture = builder.write()
    original = replay.CaptureReader.__iter__

    def interrupted(self: CaptureReader) -> Any:
        for frame in original(self):
            if frame.line == 303:  # Ctrl-C while line 303 is read
                raise KeyboardInterrupt
            yield frame

    monkeypatch.setattr(replay.CaptureReader, "__iter__", interrupted)
    monkeypatch.setattr(runner, "PLAIN_PROGRESS_S", 0.0)  # a progress line per commit
    db = f"sqlite:///{tmp_path}/cut.sqlite"
    assert main(["ground", "--replay", str(capture), "--db", db]) == 130
    err = capsys.readouterr().err.splitlines()
    assert err[-1].startswith(f"interrupted at {capture} line 302: 300 samples committed,"
                              " every sample through line 302 (")
    progress = [line for line in err if line.startswith(f"replay {capture}: line ")]
    assert progress and all(" of 402 (" in line for line in progress)
    with open_store(db) as store:
        assert store.count() == 300

"""Operator mistakes at the command line: each one exits 2 with one line that names what is
wrong and where, and never a traceback.

Every case runs the real ``uavmesh`` entry point in-process on a small workspace (a capture, a
populated store, config files, a regular file to put paths under, a directory that not even
root may write). Argument errors that argparse reports keep its usage line before the error.
"""

from __future__ import annotations

import struct
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from uavmesh.cli import main
from uavmesh.codec import compile_layout
from uavmesh.ground import Sample, open_store
from uavmesh.ground.capture import format_line
from uavmesh.link import DataFrame, HostnameFrame, SpecFrame
from uavmesh.msgs import load_typestore

UNWRITABLE = Path("/sys")
"""A directory nobody may create files in, root included (Linux sysfs)."""

GROUND = 'ground = "0013A20000000001"'


@dataclass(frozen=True)
class Case:
    """``argv`` (``{w}`` is the workspace) and a text the error line must contain."""

    name: str
    argv: tuple[str, ...]
    names: str
    argparse: bool = False
    needs_unwritable: bool = False


def case(name: str, names: str, *argv: str, argparse: bool = False,
         unwritable: bool = False) -> Case:
    return Case(name, argv, names, argparse, unwritable)


def build_workspace(root: Path) -> None:
    typestore = load_typestore()
    pth = compile_layout(typestore, "environ_msgs/msg/Pth")
    src = 0x0013A20040000001
    lines = [format_line(1.0, src, HostnameFrame("uav1").encode()),
             format_line(1.1, src, SpecFrame.for_layout(4, "pth", pth).encode())]
    for seq in range(5):
        payload = struct.pack("<Hfff", 1, 1000.0 + seq, 20.0, 50.0)
        lines.append(format_line(2.0 + seq, src, DataFrame(4, seq, 1.0 + seq, payload).encode()))
    (root / "capture.jsonl").write_text("\n".join(lines) + "\n", encoding="utf-8")
    with open_store(f"sqlite:///{root}/store.sqlite") as store:
        store.write([Sample(pth, "uav1", "pth", 100.0 + i, 100.1 + i, i, (1, 1000.0, 20.0, 50.0))
                     for i in range(5)])
    (root / "afile").write_text("not a directory\n", encoding="utf-8")
    (root / "full").mkdir()
    (root / "full" / "something").write_text("x", encoding="utf-8")
    (root / "existing.mcap").write_bytes(b"keep me")
    (root / "full-sensors").mkdir()
    (root / "full-sensors" / "probe.py").write_text("# mine\n", encoding="utf-8")
    (root / "notsqlite.sqlite").write_text("not a database", encoding="utf-8")
    configs = {
        "ground-latin1.toml": '# caf\xe9 config\n[store]\ndb = "sqlite:///x.sqlite"\n',
        "ground-badtoml.toml": "[store\n",
        "ground-unknown.toml": '[store]\nsynchronus = "FULL"\n',
        "ground-noradio.toml": '[store]\ndb = "sqlite:///x.sqlite"\n',
        "ground-password.toml": '[store]\ndb = "postgresql://u:secret@localhost/db"\n',
        "ground-scheme.toml": '[store]\ndb = "ftp://x"\n',
        "ground-keyfile.toml": f'[signing]\nkey_file = "{root}/missing.key"\n',
        "ground-pwfile.toml": '[store]\ndb = "postgresql://u@localhost/db"\n'
                              f'password_file = "{root}/missing-pw"\n',
        "ground-capture.toml": f'[radio]\nport = "{root}/no-such-port"\n[capture]\n'
                               f'path = "{root}/afile/capture.jsonl"\n',
        "ground-port.toml": f'[radio]\nport = "{root}/no-such-port"\n[store]\n'
                            f'db = "sqlite:///{root}/live.sqlite"\n',
        "uav-ok.toml": f'hostname = "plane1"\n[log]\ndir = "{root}/flights"\n',
        "uav-latin1.toml": f'# caf\xe9\nhostname = "plane1"\n[log]\ndir = "{root}/flights"\n',
        "uav-badtoml.toml": 'hostname = "plane1\n',
        "uav-unknown.toml": 'hostname = "plane1"\ncolour = "red"\n',
        "uav-dotdot.toml": f'hostname = "../../x"\n[log]\ndir = "{root}/flights"\n',
        "uav-abs.toml": f'hostname = "/abs"\n[log]\ndir = "{root}/flights"\n',
        "uav-dot.toml": f'hostname = "a/./b"\n[log]\ndir = "{root}/flights"\n',
        "uav-logfile.toml": f'hostname = "plane1"\n[log]\ndir = "{root}/afile/flights"\n',
        "uav-logsys.toml": f'hostname = "plane1"\n[log]\ndir = "{UNWRITABLE}/flights"\n',
        "uav-payload.toml": f'hostname = "plane1"\n[radio]\nport = "x"\n{GROUND}\n'
                            "max_payload = 0\n",
        "uav-sensor.toml": 'hostname = "plane1"\n[[sensor]]\nkind = "no.such:Sensor"\n',
        "uav-port.toml": f'hostname = "plane1"\n[log]\ndir = "{root}/flights"\n[radio]\n'
                         f'port = "{root}/no-such-port"\n{GROUND}\n',
        "uav-key.toml": f'hostname = "plane1"\n[log]\ndir = "{root}/flights"\n[radio]\n'
                        f'port = "{root}/no-such-port"\n{GROUND}\n'
                        f'signing_key_file = "{root}/missing.key"\n',
        "uav-rate.toml": 'hostname = "plane1"\n[[sensor]]\nkind = "sim.pth"\nrate_hz = -1\n',
        "uav-bus.toml": 'hostname = "plane1"\n[bus]\nkind = "zeromq"\n',
        "uav-ground.toml": 'hostname = "plane1"\n[radio]\nport = "x"\nground = "xyz"\n',
    }
    for name, text in configs.items():
        (root / name).write_bytes(text.encode("latin-1"))


CASES = [
    # ground
    case("ground-nothing", "--config", "ground"),
    case("ground-config-missing", "missing.toml", "ground", "--config", "{w}/missing.toml"),
    case("ground-config-latin1", "UTF-8", "ground", "--config", "{w}/ground-latin1.toml"),
    case("ground-config-latin1-replay", "ground-latin1.toml", "ground", "--config",
         "{w}/ground-latin1.toml", "--replay", "{w}/capture.jsonl"),
    case("ground-config-not-toml", "not valid TOML", "ground", "--config",
         "{w}/ground-badtoml.toml"),
    case("ground-config-unknown-key", "store.synchronus", "ground", "--config",
         "{w}/ground-unknown.toml"),
    case("ground-config-no-radio", "radio", "ground", "--config", "{w}/ground-noradio.toml"),
    case("ground-config-password", "password", "ground", "--config",
         "{w}/ground-password.toml"),
    case("ground-config-scheme", "ftp", "ground", "--config", "{w}/ground-scheme.toml"),
    case("ground-config-key-file", "missing.key", "ground", "--config",
         "{w}/ground-keyfile.toml", "--replay", "{w}/capture.jsonl"),
    case("ground-config-password-file", "missing-pw", "ground", "--config",
         "{w}/ground-pwfile.toml", "--replay", "{w}/capture.jsonl"),
    case("ground-config-is-dir", "full", "ground", "--config", "{w}/full"),
    case("ground-live-no-port", "no-such-port", "ground", "--config", "{w}/ground-port.toml"),
    case("ground-live-capture-under-file", "afile", "ground", "--config",
         "{w}/ground-capture.toml"),
    case("ground-live-capture-option-under-file", "--capture", "ground", "--config",
         "{w}/ground-port.toml", "--capture", "{w}/afile/c.jsonl"),
    case("ground-replay-missing", "missing.jsonl", "ground", "--replay", "{w}/missing.jsonl"),
    case("ground-replay-dir", "full", "ground", "--replay", "{w}/full"),
    case("ground-replay-with-capture", "--capture", "ground", "--replay", "{w}/capture.jsonl",
         "--capture", "{w}/out.jsonl"),
    case("ground-replay-payload-0", "--max-payload", "ground", "--replay", "{w}/capture.jsonl",
         "--max-payload", "0"),
    case("ground-replay-payload-10", "--max-payload", "ground", "--replay",
         "{w}/capture.jsonl", "--max-payload", "10"),
    case("ground-replay-payload-negative", "--max-payload", "ground", "--replay",
         "{w}/capture.jsonl", "--max-payload", "-5"),
    case("ground-replay-payload-huge", "--max-payload", "ground", "--replay",
         "{w}/capture.jsonl", "--max-payload", "70000"),
    case("ground-replay-payload-text", "--max-payload", "ground", "--replay",
         "{w}/capture.jsonl", "--max-payload", "big", argparse=True),
    case("ground-replay-db-scheme", "ftp", "ground", "--replay", "{w}/capture.jsonl", "--db",
         "ftp://x"),
    case("ground-replay-db-under-file", "afile", "ground", "--replay", "{w}/capture.jsonl",
         "--db", "sqlite:///{w}/afile/x.sqlite"),
    case("ground-replay-db-unwritable", "/sys", "ground", "--replay", "{w}/capture.jsonl",
         "--db", f"sqlite:///{UNWRITABLE}/x.sqlite", unwritable=True),
    case("ground-replay-db-not-sqlite", "notsqlite", "ground", "--replay",
         "{w}/capture.jsonl", "--db", "sqlite:///{w}/notsqlite.sqlite"),
    case("ground-replay-msg-path-missing", "no-msgs", "ground", "--replay",
         "{w}/capture.jsonl", "--msg-path", "{w}/no-msgs"),
    case("ground-unknown-option", "--colour", "ground", "--colour", argparse=True),
    # query
    case("query-scheme", "ftp", "query", "--db", "ftp://x"),
    case("query-missing-store", "none.sqlite", "query", "--db", "sqlite:///{w}/none.sqlite"),
    case("query-not-sqlite", "notsqlite", "query", "--db", "sqlite:///{w}/notsqlite.sqlite"),
    case("query-store-is-dir", "full", "query", "--db", "sqlite:///{w}/full"),
    case("query-since-text", "--since", "query", "--since", "yesterday", argparse=True),
    case("query-since-nan", "--since", "query", "--since", "nan", argparse=True),
    case("query-limit-negative", "--limit", "query", "--db", "sqlite:///{w}/store.sqlite",
         "--limit", "-1", argparse=True),
    case("query-json-and-csv", "--csv", "query", "--json", "--csv", argparse=True),
    # link-stats
    case("link-stats-missing-store", "none.sqlite", "link-stats", "--db",
         "sqlite:///{w}/none.sqlite"),
    case("link-stats-scheme", "ftp", "link-stats", "--db", "ftp://x"),
    case("link-stats-plot-missing-dir", "nodir", "link-stats", "--db",
         "sqlite:///{w}/store.sqlite", "--plot", "{w}/nodir/delay.png"),
    case("link-stats-plot-under-file", "afile", "link-stats", "--db",
         "sqlite:///{w}/store.sqlite", "--plot", "{w}/afile/delay.png"),
    # export
    case("export-nothing", "--mcap", "export", argparse=True),
    case("export-mcap-missing-dir", "nodir", "export", "--db", "sqlite:///{w}/store.sqlite",
         "--mcap", "{w}/nodir/out.mcap"),
    case("export-mcap-under-file", "afile", "export", "--db", "sqlite:///{w}/store.sqlite",
         "--mcap", "{w}/afile/out.mcap"),
    case("export-mcap-unwritable", "/sys", "export", "--db", "sqlite:///{w}/store.sqlite",
         "--mcap", f"{UNWRITABLE}/out.mcap", unwritable=True),
    case("export-mcap-exists", "existing.mcap", "export", "--db",
         "sqlite:///{w}/store.sqlite", "--mcap", "{w}/existing.mcap"),
    case("export-mcap-is-dir", "full", "export", "--db", "sqlite:///{w}/store.sqlite",
         "--mcap", "{w}/full"),
    case("export-csv-under-file", "afile", "export", "--db", "sqlite:///{w}/store.sqlite",
         "--csv", "{w}/afile/csv"),
    case("export-csv-unwritable", "/sys", "export", "--db", "sqlite:///{w}/store.sqlite",
         "--csv", f"{UNWRITABLE}/csv", unwritable=True),
    case("export-csv-is-file", "afile", "export", "--db", "sqlite:///{w}/store.sqlite",
         "--csv", "{w}/afile"),
    case("export-missing-store", "none.sqlite", "export", "--db", "sqlite:///{w}/none.sqlite",
         "--csv", "{w}/csv"),
    case("export-msg-path-missing", "no-msgs", "export", "--db", "sqlite:///{w}/store.sqlite",
         "--mcap", "{w}/new.mcap", "--msg-path", "{w}/no-msgs"),
    # uav
    case("uav-config-missing", "missing.toml", "uav", "--config", "{w}/missing.toml"),
    case("uav-config-latin1", "UTF-8", "uav", "--config", "{w}/uav-latin1.toml"),
    case("uav-config-latin1-check", "UTF-8", "uav", "--config", "{w}/uav-latin1.toml",
         "--check"),
    case("uav-config-not-toml", "not valid TOML", "uav", "--config", "{w}/uav-badtoml.toml"),
    case("uav-config-unknown-key", "colour", "uav", "--config", "{w}/uav-unknown.toml"),
    case("uav-hostname-dotdot", "hostname", "uav", "--config", "{w}/uav-dotdot.toml"),
    case("uav-hostname-absolute", "hostname", "uav", "--config", "{w}/uav-abs.toml"),
    case("uav-hostname-dot", "hostname", "uav", "--config", "{w}/uav-dot.toml"),
    case("uav-log-dir-under-file", "afile", "uav", "--config", "{w}/uav-logfile.toml",
         "--duration", "0.1"),
    case("uav-log-dir-unwritable", "/sys", "uav", "--config", "{w}/uav-logsys.toml",
         "--duration", "0.1", unwritable=True),
    case("uav-max-payload-0", "max_payload", "uav", "--config", "{w}/uav-payload.toml"),
    case("uav-sensor-unknown", "no.such", "uav", "--config", "{w}/uav-sensor.toml"),
    case("uav-no-port", "no-such-port", "uav", "--config", "{w}/uav-port.toml",
         "--duration", "0.1"),
    case("uav-signing-key-missing", "missing.key", "uav", "--config", "{w}/uav-key.toml",
         "--duration", "0.1"),
    case("uav-sensor-rate", "sensor[0].rate_hz", "uav", "--config", "{w}/uav-rate.toml"),
    case("uav-bus-kind", "bus.kind", "uav", "--config", "{w}/uav-bus.toml"),
    case("uav-ground-address", "radio.ground", "uav", "--config", "{w}/uav-ground.toml"),
    case("uav-duration-0", "--duration", "uav", "--config", "{w}/uav-ok.toml", "--duration",
         "0"),
    case("uav-no-config", "--config", "uav", argparse=True),
    # new-sensor
    case("new-sensor-type", "nope", "new-sensor", "probe", "--type", "nope/msg/Nothing",
         "--topic", "p", "--dir", "{w}/sensors"),
    case("new-sensor-dir-under-file", "afile", "new-sensor", "probe", "--type",
         "environ_msgs/msg/Pth", "--topic", "p", "--dir", "{w}/afile/sensors"),
    case("new-sensor-topic", "topic", "new-sensor", "probe", "--type", "environ_msgs/msg/Pth",
         "--topic", "bad,topic", "--dir", "{w}/sensors"),
    case("new-sensor-exists", "refusing to overwrite", "new-sensor", "probe", "--type",
         "environ_msgs/msg/Pth", "--topic", "p", "--dir", "{w}/full-sensors"),
    # mesh
    case("mesh-dir-under-file", "afile", "mesh", "--node", "g:0,0", "--dir", "{w}/afile/mesh"),
    case("mesh-np-0", "max_payload", "mesh", "--node", "g:0,0", "--dir", "{w}/m", "--np", "0"),
    case("mesh-node", "--node", "mesh", "--node", "bad", "--dir", "{w}/m", argparse=True),
    # layout and frame
    case("layout-type", "nope", "layout", "nope/msg/Nothing"),
    case("layout-payload-0", "max payload", "layout", "environ_msgs/msg/Pth", "--max-payload",
         "0"),
    case("layout-msg-path-missing", "no-msgs", "layout", "environ_msgs/msg/Pth", "--msg-path",
         "{w}/no-msgs"),
    case("frame-decode-hex", "zz", "frame", "decode", "zz"),
    case("frame-decode-key-file", "missing.key", "frame", "decode", "33", "--key-file",
         "{w}/missing.key", "--source", "0013A20040000001"),
    case("frame-decode-key-env", "NO_SUCH_VAR", "frame", "decode", "33", "--key-env",
         "NO_SUCH_VAR", "--source", "0013A20040000001"),
    case("frame-decode-key-not-hex", "not hex", "frame", "decode", "33", "--key-file",
         "{w}/afile", "--source", "0013A20040000001"),
    case("frame-encode-code", "code", "frame", "encode", "ack", "--code", "300"),
    # evaluate and mission
    case("evaluate-policy", "nope", "evaluate", "--policy", "nope", "--episodes", "1"),
    case("evaluate-policy-dir", "no-policy", "evaluate", "--policy", "{w}/no-policy",
         "--episodes", "1"),
    case("evaluate-episodes-0", "--episodes", "evaluate", "--episodes", "0"),
    case("evaluate-workers-0", "--workers", "evaluate", "--workers", "0"),
    case("evaluate-seed-negative", "--seed", "evaluate", "--seed", "-1"),
    case("evaluate-plot-under-file", "afile", "evaluate", "--policy", "greedy", "--episodes",
         "1", "--uavs", "1", "--no-progress", "--plot", "{w}/afile/plots"),
    case("evaluate-preset", "nope", "evaluate", "--preset", "nope", "--episodes", "1"),
    case("evaluate-uavs-0", "--uavs", "evaluate", "--uavs", "0", argparse=True),
    case("mission-out-under-file", "afile", "mission", "--out", "{w}/afile/m", "--quiet"),
    case("mission-out-not-empty", "full", "mission", "--out", "{w}/full", "--quiet"),
    case("mission-out-unwritable", "/sys", "mission", "--out", f"{UNWRITABLE}/m", "--quiet",
         unwritable=True),
    case("mission-policy", "nope", "mission", "--policy", "nope", "--out", "{w}/m1",
         "--quiet"),
    case("mission-policy-dir", "no-policy", "mission", "--policy", "{w}/no-policy", "--out",
         "{w}/m2", "--quiet"),
    case("mission-uavs-0", "uavs", "mission", "--uavs", "0", "--out", "{w}/m3", "--quiet"),
    case("mission-preset", "nope", "mission", "--preset", "nope", "--out", "{w}/m4",
         "--quiet"),
    case("mission-db-existing", "store.sqlite", "mission", "--db",
         "sqlite:///{w}/store.sqlite", "--out", "{w}/m5", "--quiet"),
    case("mission-realtime-speed", "--realtime", "mission", "--realtime", "--speed", "3",
         "--out", "{w}/m6", "--quiet"),
    case("mission-uavs-99", "uavs", "mission", "--uavs", "99", "--out", "{w}/m7", "--quiet"),
    case("mission-speed-0", "--speed", "mission", "--speed", "0", argparse=True),
    case("mission-cut-uplink-negative", "--cut-uplink-at", "mission", "--cut-uplink-at", "-1",
         argparse=True),
    case("mission-duration-0", "--duration", "mission", "--duration", "0", argparse=True),
]


@pytest.fixture(scope="module")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("operator")
    build_workspace(root)
    return root


def test_cases_have_distinct_names() -> None:
    assert len({c.name for c in CASES}) == len(CASES)


@pytest.mark.parametrize("op", CASES, ids=[c.name for c in CASES])
def test_operator_error_is_one_line_exit_2(op: Case, workspace: Path,
                                           capsys: pytest.CaptureFixture[str],
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    if op.needs_unwritable and not (sys.platform == "linux" and UNWRITABLE.is_dir()):
        pytest.skip("no directory that root cannot write on this system")
    monkeypatch.chdir(workspace)
    monkeypatch.delenv("UAVMESH_SIGNING_KEY", raising=False)
    argv = [part.replace("{w}", str(workspace)) for part in op.argv]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse
        assert op.argparse, f"{op.name}: argparse exit for a case that should reach the command"
        code = exc.code if isinstance(exc.code, int) else 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    if op.argparse:
        assert lines and lines[0].startswith("usage:")
        lines = lines[-1:]
    assert code == 2, f"{op.name}: exit {code}, stderr {err!r}"
    assert len(lines) == 1, f"{op.name}: expected one line, got {lines}"
    assert lines[0].startswith("uavmesh") and "error:" in lines[0], lines[0]
    assert op.names in lines[0], f"{op.name}: {op.names!r} not named in {lines[0]!r}"

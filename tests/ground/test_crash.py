"""Crash safety: SIGKILL an ingesting process; the store opens cleanly with every batch
it reported committed, and batches are all-or-nothing."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

from uavmesh.codec import Layout
from uavmesh.ground import open_store

from .helpers import pth_sample

SCRIPT = Path(__file__).with_name("crash_ingest.py")
KILL_AFTER_COMMITS = 8


def test_sigkill_mid_stream_loses_no_committed_batch(store_url: str, pth: Layout) -> None:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2] / "src")}
    proc = subprocess.Popen([sys.executable, str(SCRIPT), store_url], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    assert proc.stdout is not None
    reported = 0
    try:
        for line in proc.stdout:
            _, number, total = line.split()
            reported = int(total)
            if int(number) >= KILL_AFTER_COMMITS:
                proc.send_signal(signal.SIGKILL)  # while it ingests the next batch
                break
    finally:
        proc.kill()
        _, err = proc.communicate(timeout=30)
    assert proc.returncode == -signal.SIGKILL, err
    assert reported >= KILL_AFTER_COMMITS * 500 - 500
    with open_store(store_url, create=False) as store:
        assert store.integrity_check() == ["ok"]
        rows = store.query(uav="uav1", topic="pth")
        pressures = [row.fields["pressure"] for row in rows]
        # Every reported batch is there; what follows is whole batches, never a torn one.
        assert len(rows) >= reported and (len(rows) - reported) % 500 == 0
        assert pressures == [float(i) for i in range(len(rows))]
        assert [row.seq for row in rows[:300]] == [i % 256 for i in range(300)]
        assert store.latest()[0].fields["pressure"] == float(len(rows) - 1)
        # ... and the store takes new batches after the crash.
        assert store.write([pth_sample(pth, 0, 5.0, uav="uav2")]) == 1

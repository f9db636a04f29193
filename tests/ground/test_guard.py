"""The ground against a hostile radio neighbour: lock-out, restart replay, the radio source
address on every row, the store's replay marks and the upgrade of older stores."""

from __future__ import annotations

import random
import struct
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from uavmesh.clock import ManualClock
from uavmesh.codec import SIGNATURE_SIZE, Layout, compile_layout
from uavmesh.ground.config import GroundConfig
from uavmesh.ground.ingest import UNREGISTERED
from uavmesh.ground.replay import make_ingestor
from uavmesh.ground.station import GroundStation
from uavmesh.ground.store import Store, open_store
from uavmesh.link import DataFrame, HostnameFrame, Signer, SpecFrame, encode
from uavmesh.link.frames import format_address
from uavmesh.radio import LoopbackNetwork

from .helpers import pth_series

KEY = Signer(bytes(range(16)))
UAV = 0x0013A20040000001
GROUND = 0x0013A200400000FF


@pytest.fixture
def signed_pth(typestore: Any) -> Layout:
    return compile_layout(typestore, "environ_msgs/msg/Pth", trailer=SIGNATURE_SIZE)


def payload(i: int) -> bytes:
    return struct.pack("<Hfff", 7, 1000.0 + i, 20.0, 50.0)


def signed(frame: Any, source: int = UAV) -> bytes:
    return encode(frame, source=source, signer=KEY)


def test_100k_spoofed_addresses_then_a_signed_uav_stores_every_sample(
    tmp_path: Path, typestore: Any, signed_pth: Layout
) -> None:
    clock = ManualClock(1.4e9)
    with open_store(f"sqlite:///{tmp_path / 'g.sqlite'}") as store:
        ingestor = make_ingestor(store, typestore, clock, signer=KEY, address=GROUND,
                                 max_rows=5000)
        rng = random.Random(7)
        for n in range(100_000):
            ingestor.receive(0x0013A20050000000 + n, rng.randbytes(rng.randrange(1, 40)),
                             clock.now())
        for raw in (signed(HostnameFrame("uav1")),
                    signed(SpecFrame.for_layout(4, "pth", signed_pth))):
            ingestor.receive(UAV, raw, clock.now())
        for i in range(500):
            t = clock.advance(0.02)
            ingestor.receive(UAV, signed(DataFrame(4, i % 256, t, payload(i))), t)
        ingestor.close()
        assert store.count() == 500
        assert {r.src for r in store.query(uav="uav1")} == {format_address(UAV)}
        assert ingestor.session.stranger_stats().bad == {"bad signature": 100_000}
        # The junk is counted in the store, but not as 100 k rows (or 100 k "UAVs").
        assert store.event_totals() == {(UNREGISTERED, "*", "bad_frame"): 100_000}
        assert len(store.events()) <= 2


class Radio:
    """A signed UAV on the loopback network that records what it sends (for the attacker)."""

    def __init__(self, network: LoopbackNetwork, ground: int) -> None:
        self.transport = network.join(UAV)
        self.ground = ground
        self.sent: list[bytes] = []

    def send(self, frame: Any) -> None:
        raw = signed(frame)
        self.sent.append(raw)
        self.transport.send(self.ground, raw)

    def fly(self, layout: Layout, n: int, t0: float) -> None:
        self.send(HostnameFrame("uav1"))
        self.send(SpecFrame.for_layout(4, "pth", layout))
        for i in range(n):
            self.send(DataFrame(4, i % 256, t0 + i * 0.02, payload(i)))


@pytest.fixture
def network() -> Iterator[LoopbackNetwork]:
    net = LoopbackNetwork(max_payload=256)
    yield net
    net.close()


def run_station(network: LoopbackNetwork, ground: Any, store: Store, typestore: Any,
                frames: list[bytes] | None = None, uav: Radio | None = None,
                flight: tuple[Layout, int, float] | None = None) -> GroundStation:
    with GroundStation(ground, store, typestore, signer=KEY, max_delay=0.01) as station:
        if frames is not None and uav is not None:
            for raw in frames:
                uav.transport.send(int(ground.address), raw)
        if flight is not None and uav is not None:
            uav.fly(*flight)
        network.flush()
        assert station.flush(30.0)
    return station


def test_restart_replay_of_3000_signed_frames_accepts_none(
    network: LoopbackNetwork, store_url: str, typestore: Any, signed_pth: Layout
) -> None:
    ground = network.join(GROUND)
    uav = Radio(network, GROUND)
    t0 = time.time() - 120.0  # GPS time = the station's clock here (to_gps is the identity)
    with open_store(store_url) as store:
        run_station(network, ground, store, typestore, uav=uav, flight=(signed_pth, 3000, t0))
        assert store.count() == 3000
    recorded = list(uav.sent)
    with open_store(store_url) as store:  # the ground restarts; the attacker replays
        station = run_station(network, ground, store, typestore, frames=recorded, uav=uav)
        assert store.count() == 3000 and station.status().samples == 0
        bad = station.session.stats()[UAV].codes[4].bad
        assert bad == {"replayed": 3000}
        assert station.session.guard_stats().restored_marks == 1
    with open_store(store_url) as store:  # the genuine UAV restarts: newer GPS times
        run_station(network, ground, store, typestore, uav=uav,
                    flight=(signed_pth, 50, time.time() - 1.0))
        assert store.count() == 3050


def test_signed_data_31_years_old_is_refused_live(
    network: LoopbackNetwork, store: Store, typestore: Any, signed_pth: Layout
) -> None:
    ground = network.join(GROUND)
    uav = Radio(network, GROUND)
    station = run_station(network, ground, store, typestore, uav=uav,
                          flight=(signed_pth, 100, time.time() - 31 * 365.25 * 86400))
    assert store.count() == 0
    assert station.session.stats()[UAV].codes[4].bad == {"stale": 100}


def test_every_row_carries_its_radio_source_and_marks_are_kept(store: Store,
                                                              pth: Layout) -> None:
    samples = [s._replace(src="0013A20040000001", code=4) for s in pth_series(pth, 10)]
    samples += [s._replace(src="0013A20040000002", code=5)
                for s in pth_series(pth, 3, uav="uav2")]
    store.write(samples)
    assert {r.src for r in store.query(uav="uav1")} == {"0013A20040000001"}
    assert store.replay_marks() == {("0013A20040000001", 4): (1000.9, 9),
                                    ("0013A20040000002", 5): (1000.2, 2)}
    store.write([s._replace(src="0013A20040000001", code=4) for s in pth_series(pth, 2)])
    assert store.replay_marks(since=1000.5) == {("0013A20040000001", 4): (1000.9, 9)}


def test_a_store_without_src_is_upgraded_on_open(store_url: str, pth: Layout) -> None:
    with open_store(store_url) as store:
        store.write(pth_series(pth, 5))
        (stream,) = store.streams()
        with store._transaction():  # type: ignore[attr-defined]
            store._execute(f'ALTER TABLE "{stream.table}" DROP COLUMN src')  # type: ignore[attr-defined]
            store._execute("DROP TABLE schema_info")  # type: ignore[attr-defined]
            store._execute("DROP TABLE replay_marks")  # type: ignore[attr-defined]
    with open_store(store_url, create=False) as store:  # a reader upgrades it, too
        rows = store.query()
        assert len(rows) == 5 and {r.src for r in rows} == {""}
    with open_store(store_url) as store:
        store.write([s._replace(src="0013A20040000001", code=4)
                     for s in pth_series(pth, 1, t0=2000.0)])
        assert [r.src for r in store.query(since=2000.0)] == ["0013A20040000001"]


def test_fleet_section_becomes_session_limits() -> None:
    config = GroundConfig.model_validate({
        "fleet": {"hostnames": ["uav1"], "addresses": ["0013A20040000001"]},
        "link": {"max_sources": 8, "max_age_s": 60},
    })
    limits = config.session_limits()
    assert limits.fleet_hostnames == {"uav1"} and limits.fleet_addresses == {UAV}
    assert (limits.max_sources, limits.max_age, limits.max_ahead) == (8, 60.0, 5.0)
    assert GroundConfig().session_limits().fleet_hostnames is None
    with pytest.raises(ValueError, match="16 hex digits"):
        GroundConfig.model_validate({"fleet": {"addresses": ["12"]}})

"""Fixtures of the on-board runtime tests."""

from __future__ import annotations

import os
import random
from collections.abc import Iterator

import pytest
from rosbags.typesys.store import Typestore

from uavmesh.msgs import load_typestore

CYCLONEDDS_LOOPBACK = (
    "<CycloneDDS><Domain id='any'><General>"
    "<Interfaces><NetworkInterface address='127.0.0.1'/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast></General>"
    "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
    "<MaxAutoParticipantIndex>100</MaxAutoParticipantIndex>"
    "<Peers><Peer address='127.0.0.1'/></Peers></Discovery>"
    "</Domain></CycloneDDS>"
)
"""Cyclone DDS on loopback only, multicast off, unicast discovery of local participants."""


@pytest.fixture(scope="session")
def typestore() -> Typestore:
    return load_typestore()


@pytest.fixture
def dds_env(monkeypatch: pytest.MonkeyPatch) -> Iterator[int]:
    """CYCLONEDDS_URI pinned to loopback; yields a domain id no other test run is likely to use."""
    monkeypatch.setenv("CYCLONEDDS_URI", CYCLONEDDS_LOOPBACK)
    yield random.Random(os.getpid()).randrange(1, 200)

"""Fixtures of the simulation tests."""

from __future__ import annotations

import pytest
from rosbags.typesys.store import Typestore

from uavmesh.msgs import load_store


@pytest.fixture(scope="session")
def store() -> Typestore:
    return load_store()

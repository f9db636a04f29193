"""Fixtures of the simulation tests."""

from __future__ import annotations

import pytest
from rosbags.typesys.store import Typestore

from uavmesh.msgs import load_typestore


@pytest.fixture(scope="session")
def typestore() -> Typestore:
    return load_typestore()

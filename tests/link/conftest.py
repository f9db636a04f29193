from __future__ import annotations

from typing import Any

import pytest

from uavmesh.msgs import load_store


@pytest.fixture(scope="session")
def store() -> Any:
    return load_store()

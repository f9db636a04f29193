from __future__ import annotations

from typing import Any

import pytest

from uavmesh.msgs import load_typestore


@pytest.fixture(scope="session")
def typestore() -> Any:
    return load_typestore()

"""ROS 2 message types without a ROS 2 install.

The standard types come from the ``rosbags`` type store; bundled custom types live in
``definitions/<pkg>/msg/*.msg``; users add directories with the same convention.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from uavmesh._exports import lazy_exports
from uavmesh.msgs.errors import DuplicateTypeError, MsgDefinitionError, MsgError, UnknownTypeError

if TYPE_CHECKING:
    from uavmesh.msgs.bundled import ROLL_PLAN_TYPE
    from uavmesh.msgs.typestore import (
        BUNDLED_DIR,
        find_msg_files,
        load_typestore,
        normalize_type_name,
        resolve_type,
    )

_WHERE = {
    "ROLL_PLAN_TYPE": "bundled",
    "BUNDLED_DIR": "typestore",
    "find_msg_files": "typestore",
    "load_typestore": "typestore",
    "normalize_type_name": "typestore",
    "resolve_type": "typestore",
}

__all__ = [
    "BUNDLED_DIR",
    "ROLL_PLAN_TYPE",
    "DuplicateTypeError",
    "MsgDefinitionError",
    "MsgError",
    "UnknownTypeError",
    "find_msg_files",
    "load_typestore",
    "normalize_type_name",
    "resolve_type",
]

__getattr__, __dir__ = lazy_exports(globals(), _WHERE)

"""ROS 2 message types without a ROS 2 install.

The standard types come from the ``rosbags`` type store; bundled custom types live in
``definitions/<pkg>/msg/*.msg``; users add directories with the same convention.
"""

from uavmesh.msgs.bundled import ROLL_PLAN_TYPE
from uavmesh.msgs.errors import DuplicateTypeError, MsgDefinitionError, MsgError, UnknownTypeError
from uavmesh.msgs.typestore import (
    BUNDLED_DIR,
    find_msg_files,
    load_typestore,
    normalize_type_name,
    resolve_type,
)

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

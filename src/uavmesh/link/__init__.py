"""Wire protocol frames and the link sessions (docs/wire-format.md).

- :mod:`~uavmesh.link.frames`: the six frames, byte-exact ``encode`` / never-raising ``decode``.
- :mod:`~uavmesh.link.signing`: the optional 8-byte HMAC trailer and key loading.
- :mod:`~uavmesh.link.packing`: several data frames in one payload (:class:`Packer`,
  :func:`split_packed`), one signature over them.
- :class:`SenderSession`: the sender role (hostname, specs with back-off, data after ack).
- :class:`ReceiverSession`: the receiver role (registrations, acks, counters, samples), its
  tables bounded by :class:`SessionLimits` (what they evicted: :class:`GuardStats`).
- :class:`LinkEndpoint`: one node running both roles (uplink and downlink).

Sessions are pure state machines on an injected :class:`~uavmesh.clock.Clock`; they do no I/O.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from uavmesh._exports import lazy_exports
from uavmesh.link.errors import FrameError, LinkError, SessionError, SigningError

if TYPE_CHECKING:
    from uavmesh.link.endpoint import LinkEndpoint
    from uavmesh.link.frames import (
        AckFrame,
        BadFrame,
        DataFrame,
        Frame,
        HostnameFrame,
        Reason,
        SpecFrame,
        UnknownHostnameFrame,
        UnknownSensorFrame,
        decode,
        describe,
        encode,
    )
    from uavmesh.link.limits import GuardStats, SessionLimits
    from uavmesh.link.packing import (
        DEFAULT_PACK_BUDGET_S,
        Batch,
        Packer,
        Unpacker,
        UnpackStats,
        split_packed,
    )
    from uavmesh.link.receiver import (
        CodeStats,
        Outcome,
        Received,
        ReceiverSession,
        Registration,
        Sample,
        SourceStats,
    )
    from uavmesh.link.sender import Backoff, SenderSession, SenderStats, SensorState
    from uavmesh.link.signing import Signer, generate_key, load_key, load_signer

_WHERE = {
    "LinkEndpoint": "endpoint",
    "AckFrame": "frames",
    "BadFrame": "frames",
    "DataFrame": "frames",
    "Frame": "frames",
    "HostnameFrame": "frames",
    "Reason": "frames",
    "SpecFrame": "frames",
    "UnknownHostnameFrame": "frames",
    "UnknownSensorFrame": "frames",
    "decode": "frames",
    "describe": "frames",
    "encode": "frames",
    "GuardStats": "limits",
    "SessionLimits": "limits",
    "DEFAULT_PACK_BUDGET_S": "packing",
    "Batch": "packing",
    "Packer": "packing",
    "Unpacker": "packing",
    "UnpackStats": "packing",
    "split_packed": "packing",
    "CodeStats": "receiver",
    "Outcome": "receiver",
    "Received": "receiver",
    "ReceiverSession": "receiver",
    "Registration": "receiver",
    "Sample": "receiver",
    "SourceStats": "receiver",
    "Backoff": "sender",
    "SenderSession": "sender",
    "SenderStats": "sender",
    "SensorState": "sender",
    "Signer": "signing",
    "generate_key": "signing",
    "load_key": "signing",
    "load_signer": "signing",
}

__all__ = [
    "DEFAULT_PACK_BUDGET_S",
    "AckFrame",
    "Backoff",
    "BadFrame",
    "Batch",
    "CodeStats",
    "DataFrame",
    "Frame",
    "FrameError",
    "GuardStats",
    "HostnameFrame",
    "LinkEndpoint",
    "LinkError",
    "Outcome",
    "Packer",
    "Reason",
    "Received",
    "ReceiverSession",
    "Registration",
    "Sample",
    "SenderSession",
    "SenderStats",
    "SensorState",
    "SessionError",
    "SessionLimits",
    "Signer",
    "SigningError",
    "SourceStats",
    "SpecFrame",
    "UnknownHostnameFrame",
    "UnknownSensorFrame",
    "UnpackStats",
    "Unpacker",
    "decode",
    "describe",
    "encode",
    "generate_key",
    "load_key",
    "load_signer",
    "split_packed",
]

__getattr__, __dir__ = lazy_exports(globals(), _WHERE)

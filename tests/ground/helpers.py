"""Shared builders for the ground tests."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from uavmesh.codec import Layout
from uavmesh.ground.schema import Sample

ALL_TYPES_MSG = """\
# Every primitive the layout compiler packs, names that clash with fixed columns, a long name.
std_msgs/Header header
bool flag
int8 i8
uint8 u8
int16 i16
uint16 u16
int32 i32
uint32 u32
int64 i64
uint64 u64
float32 f32
float64 f64
float64[3] vec
float64 t
uint8 seq
float32 a_field_name_that_is_far_too_long_for_a_postgresql_identifier_of_63_bytes
string note
"""


def write_msg_dir(root: Path) -> Path:
    """A ``test_msgs/msg/AllTypes.msg`` definition directory under ``root``."""
    msg = root / "test_msgs" / "msg"
    msg.mkdir(parents=True, exist_ok=True)
    (msg / "AllTypes.msg").write_text(ALL_TYPES_MSG, encoding="utf-8")
    return root


def pth_sample(layout: Layout, seq: int, t: float, *, uav: str = "uav1", topic: str = "pth",
               delay: float = 0.05, pressure: float = 1013.0) -> Sample:
    return Sample(layout, uav, topic, t, t + delay, seq, (7, pressure, 21.5, 40.0))


def pth_series(layout: Layout, n: int, *, uav: str = "uav1", topic: str = "pth",
               t0: float = 1000.0, period: float = 0.1, skip: frozenset[int] = frozenset(),
               ) -> list[Sample]:
    """``n`` samples with seq = index mod 256 (indices in ``skip`` left out: drops)."""
    return [pth_sample(layout, i % 256, t0 + i * period, uav=uav, topic=topic,
                       pressure=1000.0 + i)
            for i in range(n) if i not in skip]


def values_of(layout: Layout, fields: dict[str, Any]) -> tuple[Any, ...]:
    return tuple(fields[name] for name in layout.fields)

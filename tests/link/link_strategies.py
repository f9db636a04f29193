"""Hypothesis strategies for link frames (shared by the link tests)."""

from __future__ import annotations

from hypothesis import strategies as st

from uavmesh.link import (
    AckFrame,
    DataFrame,
    Frame,
    HostnameFrame,
    SpecFrame,
    UnknownHostnameFrame,
    UnknownSensorFrame,
)
from uavmesh.link.frames import SENSOR_CODES

codes = st.sampled_from(SENSOR_CODES)
texts = st.from_regex(r"[A-Za-z0-9_./-]{1,64}", fullmatch=True)
type_names = st.from_regex(
    r"[A-Za-z][A-Za-z0-9_]{0,20}(/[A-Za-z][A-Za-z0-9_]{0,20}){1,2}", fullmatch=True
)
gps_times = st.floats(allow_nan=False, allow_infinity=False)
addresses = st.integers(min_value=0, max_value=(1 << 64) - 1)

frames: st.SearchStrategy[Frame] = st.one_of(
    st.builds(SpecFrame, codes, type_names, texts, st.binary(min_size=4, max_size=4)),
    st.builds(AckFrame, codes),
    st.builds(UnknownSensorFrame, codes),
    st.builds(HostnameFrame, texts),
    st.just(UnknownHostnameFrame()),
    st.builds(DataFrame, codes, st.integers(0, 255), gps_times, st.binary(max_size=246)),
)


@st.composite
def mutated(draw: st.DrawFn, base: st.SearchStrategy[bytes]) -> bytes:
    """``base`` bytes with a few bytes flipped, inserted, deleted or the tail cut."""
    data = bytearray(draw(base))
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["flip", "insert", "delete", "cut"]))
        pos = draw(st.integers(0, len(data)))
        if op == "flip" and pos < len(data):
            data[pos] ^= 1 << draw(st.integers(0, 7))
        elif op == "insert":
            data.insert(pos, draw(st.integers(0, 255)))
        elif op == "delete" and pos < len(data):
            del data[pos]
        elif op == "cut":
            del data[pos:]
    return bytes(data)

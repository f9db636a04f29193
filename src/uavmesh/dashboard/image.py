"""A map as a small PNG: a value per cell through a colour map, written with zlib only.

The dashboard and Foxglove send the belief as an image (a few kB) instead of a number per cell.
Row 0 of the PNG is the map's northern edge (y up on the map, down in an image).
"""

from __future__ import annotations

import struct
import zlib

import numpy as np
from numpy.typing import ArrayLike, NDArray

_STOPS = np.array([  # viridis at 0, 0.25, 0.5, 0.75, 1
    [68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37],
], dtype=np.float64)


def colourise(values: ArrayLike, low: float = 0.0, high: float = 1.0) -> NDArray[np.uint8]:
    """``(H, W)`` values -> ``(H, W, 3)`` RGB; NaN is black."""
    v = np.asarray(values, dtype=np.float64)
    span = high - low if high > low else 1.0
    scaled = np.clip((np.nan_to_num(v, nan=low) - low) / span, 0.0, 1.0) * (len(_STOPS) - 1)
    index = np.minimum(scaled.astype(np.int64), len(_STOPS) - 2)
    frac = (scaled - index)[..., None]
    rgb = _STOPS[index] * (1.0 - frac) + _STOPS[index + 1] * frac
    rgb[np.isnan(v)] = 0.0
    return np.round(rgb).astype(np.uint8)


def _chunk(kind: bytes, data: bytes) -> bytes:
    body = kind + data
    return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)


def encode_png(rgb: NDArray[np.uint8]) -> bytes:
    """An ``(H, W, 3)`` uint8 array as PNG bytes (8-bit RGB, no filter)."""
    height, width, channels = rgb.shape
    if channels != 3:
        raise ValueError(f"expected 3 channels, got {channels}")
    rows = np.concatenate([np.zeros((height, 1), np.uint8), rgb.reshape(height, -1)], axis=1)
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", header)
            + _chunk(b"IDAT", zlib.compress(rows.tobytes(), 6)) + _chunk(b"IEND", b""))


def map_png(cells: ArrayLike, low: float = 0.0, high: float = 1.0) -> bytes:
    """A map indexed ``[x, y]`` (the planner's layout) as a north-up PNG."""
    grid = np.asarray(cells, dtype=np.float64)
    return encode_png(colourise(grid.T[::-1], low, high))

"""Frame captures: every received frame as one JSON line, and reading them back.

A line is ``{"t": <GPS receive time>, "src": "<16 hex address>", "frame": "<hex>"}``. The
reader never stops on a bad line (not JSON, nested too deep, a missing or mistyped key, bad
hex): it counts it, logs it with its line number and goes on.
"""

from __future__ import annotations

import json
import logging
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, NamedTuple

log = logging.getLogger(__name__)

_HEX16 = re.compile(r"[0-9A-Fa-f]{16}")
_decode_json = json.JSONDecoder().decode

MAX_BRACKETS = 64
"""A capture line is one flat object; a line with more brackets than this is refused before
parsing, which bounds the nesting depth the JSON parser sees (no RecursionError)."""


class CapturedFrame(NamedTuple):
    """One received frame: receive time, 64-bit source address and the frame's bytes."""

    t: float
    src: int
    frame: bytes
    line: int = 0


def format_line(t: float, src: int, frame: bytes) -> str:
    """The capture line (without newline) for one frame."""
    return json.dumps({"t": t, "src": f"{int(src):016X}", "frame": frame.hex()})


def parse_line(text: str, line: int = 0) -> CapturedFrame:
    """Parse one capture line; ``ValueError`` says what is wrong with it."""
    brackets = text.count("{") + text.count("[")
    if brackets > MAX_BRACKETS:
        raise ValueError(f"not a capture line: {brackets} brackets (nested JSON?), at most"
                         f" {MAX_BRACKETS}")
    try:
        obj: Any = _decode_json(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"not JSON: {exc.msg}") from None
    try:
        t, src, frame = obj["t"], obj["src"], obj["frame"]
    except (TypeError, KeyError):
        raise ValueError(_missing(obj)) from None
    if type(t) not in (float, int) or not math.isfinite(t):
        raise ValueError(f"'t' must be a finite number, got {t!r}")
    if type(src) is not str or not _HEX16.fullmatch(src):
        raise ValueError(f"'src' must be 16 hex digits, got {src!r}")
    if type(frame) is not str:
        raise ValueError(f"'frame' must be a hex string, got {frame!r}")
    try:
        data = bytes.fromhex(frame)
    except ValueError:
        raise ValueError("'frame' is not valid hex") from None
    return CapturedFrame(float(t), int(src, 16), data, line)


def _missing(obj: Any) -> str:
    if not isinstance(obj, dict):
        return "not a JSON object"
    absent = [key for key in ("t", "src", "frame") if key not in obj]
    return f"missing key(s): {', '.join(absent)}"


@dataclass
class CaptureReader:
    """Iterate over a capture's good frames; ``bad_lines`` counts the skipped ones."""

    path: Path
    bad_lines: int = 0
    lines: int = 0
    errors: list[tuple[int, str]] = field(default_factory=list)

    def __iter__(self) -> Iterator[CapturedFrame]:
        with open(self.path, encoding="utf-8", errors="replace") as handle:
            for number, text in enumerate(handle, start=1):
                self.lines = number
                if not text.strip():
                    continue
                try:
                    yield parse_line(text, number)
                except ValueError as exc:
                    self.bad_lines += 1
                    self.errors.append((number, str(exc)))
                    log.warning("%s:%d: bad capture line skipped: %s", self.path, number, exc)


class CaptureWriter:
    """Append frames to a capture; :meth:`flush` pushes them to the OS (done per commit)."""

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._handle: IO[str] = open(self.path, "a", encoding="utf-8")  # noqa: SIM115
        self.frames = 0

    def write(self, t: float, src: int, frame: bytes) -> None:
        self._handle.write(format_line(t, src, frame) + "\n")
        self.frames += 1

    def flush(self) -> None:
        if not self._handle.closed:
            self._handle.flush()

    def close(self) -> None:
        if not self._handle.closed:
            self._handle.close()

    def __enter__(self) -> CaptureWriter:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

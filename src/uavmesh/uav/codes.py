"""Sensor codes, stable per hostname and topic across restarts (persisted in the flight directory).

Codes are 4-255 except 48-51 (ASCII '0'-'3', the control frames; docs/wire-format.md). The table
is a small JSON file, ``<log dir>/<hostname>/codes.json``, rewritten atomically when a code is
assigned, so a restarted node gives each topic the code the ground station already knows.
"""

from __future__ import annotations

import json
import logging
import os
import threading
from pathlib import Path

from uavmesh.uav.errors import CodeTableError

log = logging.getLogger(__name__)

CONTROL_CODES = frozenset(range(0x30, 0x34))
SENSOR_CODES: tuple[int, ...] = tuple(c for c in range(4, 256) if c not in CONTROL_CODES)
TABLE_NAME = "codes.json"


class CodeTable:
    """topic -> code, persisted to ``path`` (in memory only when ``path`` is None)."""

    def __init__(self, path: Path | None = None) -> None:
        self.path = path
        self._codes: dict[str, int] = {}
        self._types: dict[str, str] = {}
        self._lock = threading.Lock()
        if path is not None and path.exists():
            self._load(path)

    def _load(self, path: Path) -> None:
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            entries = data["codes"]
            for topic, entry in entries.items():
                code = int(entry["code"])
                if code not in SENSOR_CODES or code in self._codes.values():
                    raise ValueError(f"bad or repeated code {code} for {topic}")
                self._codes[str(topic)] = code
                self._types[str(topic)] = str(entry.get("type", ""))
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            raise CodeTableError(f"cannot read the sensor-code table {path}: {exc}") from exc
        log.info("loaded %d sensor codes from %s", len(self._codes), path)

    def code_for(self, topic: str, type_name: str = "") -> int:
        """The code of ``topic``, assigning (and persisting) the lowest free one if new."""
        with self._lock:
            if topic in self._codes:
                if type_name and self._types.get(topic) not in ("", type_name):
                    log.warning(
                        "topic %s changed type from %s to %s; it keeps code %d",
                        topic,
                        self._types[topic],
                        type_name,
                        self._codes[topic],
                    )
                    self._types[topic] = type_name
                    self._save()
                return self._codes[topic]
            used = set(self._codes.values())
            free = next((c for c in SENSOR_CODES if c not in used), None)
            if free is None:
                raise CodeTableError(f"all {len(SENSOR_CODES)} sensor codes are in use")
            self._codes[topic] = free
            self._types[topic] = type_name
            self._save()
            return free

    def get(self, topic: str) -> int | None:
        with self._lock:
            return self._codes.get(topic)

    def as_dict(self) -> dict[str, int]:
        with self._lock:
            return dict(self._codes)

    def _save(self) -> None:
        if self.path is None:
            return
        entries = {
            t: {"code": c, "type": self._types.get(t, "")} for t, c in sorted(self._codes.items())
        }
        text = json.dumps({"codes": entries}, indent=2, sort_keys=True) + "\n"
        tmp = self.path.with_name(self.path.name + ".tmp")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, self.path)
        except OSError as exc:
            raise CodeTableError(f"cannot write the sensor-code table {self.path}: {exc}") from exc

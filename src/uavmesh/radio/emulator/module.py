"""One virtual XBee module's AT-command interface (no I/O, no physics).

:class:`VirtualModule` keeps the AT parameters of a DigiMesh module and answers AT command
frames (0x08 applied, 0x09 queued) with AT Command Response frames (0x88). Commands that
need the network (ND, DN) or a reset (FR) are reported back to the caller as effects.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field

from uavmesh.radio.address import Address

__all__ = [
    "AT_ERROR",
    "AT_INVALID_COMMAND",
    "AT_INVALID_PARAMETER",
    "AT_OK",
    "AT_TX_FAILURE",
    "AtResult",
    "VirtualModule",
]

_log = logging.getLogger(__name__)

AT_OK = 0x00
AT_ERROR = 0x01
AT_INVALID_COMMAND = 0x02
AT_INVALID_PARAMETER = 0x03
AT_TX_FAILURE = 0x04

FRAME_AT = 0x08
FRAME_AT_QUEUE = 0x09
FRAME_AT_RESPONSE = 0x88


@dataclass(frozen=True)
class _Param:
    size: int  # bytes of a numeric value; 0 for a string
    default: int | str
    writable: bool = True
    lo: int = 0
    hi: int | None = None  # None: whatever fits in ``size`` bytes


# DigiMesh parameters of an XBee-PRO 900HP style module (subset with sensible defaults).
_PARAMS: dict[str, _Param] = {
    "ID": _Param(2, 0x7FFF),
    "HP": _Param(1, 0, hi=7),
    "CM": _Param(8, 0x00FFFFFFFFFFFFFF),
    "MT": _Param(1, 3, hi=0xF),
    "PL": _Param(1, 4, hi=4),
    "RR": _Param(1, 0x0A, hi=0xF),
    "MR": _Param(1, 1, hi=7),
    "NH": _Param(1, 7, lo=1, hi=0x20),
    "BH": _Param(1, 0, hi=0x20),
    "NN": _Param(1, 3, lo=1, hi=0x0A),
    "TO": _Param(1, 0xC0),
    "CE": _Param(1, 0, hi=4),
    "SM": _Param(1, 0, hi=8),
    "SO": _Param(1, 0),
    "SS": _Param(1, 0, writable=False),
    "NI": _Param(0, " "),
    "NT": _Param(2, 0x82, lo=0x20, hi=0x2EE0),
    "NO": _Param(1, 0, hi=7),
    "AP": _Param(1, 1, lo=1, hi=2),
    "AO": _Param(1, 0, hi=1),
    "BD": _Param(1, 3, hi=0x0A),
    "NB": _Param(1, 0, hi=2),
    "SB": _Param(1, 0, hi=1),
    "RO": _Param(1, 3),
    "FT": _Param(2, 0xBE, lo=0x11, hi=0xEE),
    "DH": _Param(4, 0),
    "DL": _Param(4, 0xFFFF),
    "MY": _Param(2, 0xFFFE, writable=False),
    "SH": _Param(4, 0, writable=False),
    "SL": _Param(4, 0, writable=False),
    "NP": _Param(2, 256, writable=False),
    "HV": _Param(2, 0x2341, writable=False),
    "VR": _Param(2, 0x8075, writable=False),
    "DD": _Param(4, 0x000C0000),
    "DB": _Param(1, 0, writable=False),
    "GD": _Param(2, 0, hi=0),  # counters: writing 0 resets them
    "EA": _Param(2, 0, hi=0),
    "TR": _Param(2, 0, hi=0),
    "UA": _Param(2, 0, hi=0),
    "ER": _Param(2, 0, hi=0),
    "BC": _Param(4, 0, hi=0),
    "%V": _Param(2, 0x0CE4, writable=False),
    "TP": _Param(2, 0x0019, writable=False),
    "AI": _Param(1, 0, writable=False),
    "EE": _Param(1, 0, hi=1),
    "KY": _Param(16, 0),  # write-only: queries answer OK with no value
}

_COUNTERS = {"GD", "EA", "TR", "UA", "ER", "BC"}
_COMMANDS = {"AC", "WR", "RE", "FR", "CN", "NR", "ND", "DN"}
_WRITE_ONLY = {"KY"}
_NI_MAX = 20


@dataclass
class AtResult:
    """The reply to one AT command and what else it asks of the mesh."""

    status: int
    value: bytes = b""
    #: Changes the mesh must act on: "api_mode", "reset", "network_reset",
    #: "node_discovery", "destination_node" (with ``argument``).
    effects: list[str] = field(default_factory=list)
    argument: bytes = b""
    respond: bool = True


class VirtualModule:
    """AT parameters and AT command handling of one module."""

    def __init__(
        self,
        address: Address,
        node_id: str,
        *,
        max_payload: int,
        api_mode: int,
        hardware_version: int,
        firmware_version: int,
        overrides: dict[str, int] | None = None,
    ) -> None:
        self.address = address
        self._values: dict[str, int | str] = {k: p.default for k, p in _PARAMS.items()}
        self._values["SH"] = address.high
        self._values["SL"] = address.low
        self._values["NP"] = max_payload
        self._values["AP"] = api_mode
        self._values["HV"] = hardware_version
        self._values["VR"] = firmware_version
        self._values["NI"] = node_id[:_NI_MAX] or " "
        for key, value in (overrides or {}).items():
            self._values[key] = value
        self._defaults = dict(self._values)
        self._pending: dict[str, int | str] = {}
        #: Read at query time for dynamic values (DB, counters).
        self.dynamic: dict[str, Callable[[], int]] = {}

    # -- parameter access (used by the mesh) ------------------------------------------------
    def get(self, name: str) -> int:
        value = self._values[name]
        assert isinstance(value, int)
        return value

    @property
    def node_id(self) -> str:
        return str(self._values["NI"])

    @property
    def api_mode(self) -> int:
        return self.get("AP")

    def set_value(self, name: str, value: int | str) -> None:
        self._values[name] = value

    def reset(self) -> None:
        """What a power cycle or a software reset does to the AT interface: queued (0x09)
        parameter changes not yet applied are lost; applied values stay."""
        self._pending.clear()

    # -- AT frames --------------------------------------------------------------------------
    def handle_frame(self, frame_data: bytes) -> tuple[bytes | None, AtResult]:
        """Answer a 0x08/0x09 frame: (0x88 response frame data or None, result)."""
        frame_type = frame_data[0]
        if len(frame_data) < 4:
            return None, AtResult(AT_ERROR, respond=False)
        frame_id = frame_data[1]
        try:
            command = frame_data[2:4].decode("ascii").upper()
        except UnicodeDecodeError:
            command = "??"
        parameter = bytes(frame_data[4:])
        result = self.execute(command, parameter, queued=frame_type == FRAME_AT_QUEUE)
        if frame_id == 0 or not result.respond:
            return None, result
        response = (
            bytes((FRAME_AT_RESPONSE, frame_id))
            + frame_data[2:4]
            + bytes((result.status,))
            + result.value
        )
        return response, result

    def execute(self, command: str, parameter: bytes, *, queued: bool = False) -> AtResult:
        """Run one AT command (also used for remote AT commands)."""
        if command in _COMMANDS:
            return self._command(command, parameter)
        spec = _PARAMS.get(command)
        if spec is None:
            return AtResult(AT_INVALID_COMMAND)
        if not parameter:
            if command in _WRITE_ONLY:
                return AtResult(AT_OK)
            return AtResult(AT_OK, self._encode(command, spec))
        if not spec.writable:
            return AtResult(AT_ERROR)
        value = self._decode(command, spec, parameter)
        if value is None:
            return AtResult(AT_INVALID_PARAMETER)
        result = AtResult(AT_OK)
        if queued:
            self._pending[command] = value
        else:
            self._pending[command] = value
            result.effects += self._apply()
        return result

    def _command(self, command: str, parameter: bytes) -> AtResult:
        if command == "AC":
            return AtResult(AT_OK, effects=self._apply())
        if command in ("WR", "CN"):
            return AtResult(AT_OK)
        if command == "RE":
            self._pending.clear()
            mode = self._values["AP"]
            self._values = dict(self._defaults)
            self._values["AP"] = mode  # RE keeps the interface usable until WR + reset
            return AtResult(AT_OK)
        if command == "FR":
            return AtResult(AT_OK, effects=["reset"])
        if command == "NR":
            return AtResult(AT_OK, effects=["network_reset"])
        if command == "ND":
            return AtResult(AT_OK, effects=["node_discovery"], argument=parameter, respond=False)
        if command == "DN":
            if not parameter:
                return AtResult(AT_INVALID_PARAMETER)
            return AtResult(AT_OK, effects=["destination_node"], argument=parameter, respond=False)
        return AtResult(AT_INVALID_COMMAND)  # pragma: no cover

    def _apply(self) -> list[str]:
        effects: list[str] = []
        for key, value in self._pending.items():
            if key in _COUNTERS:
                effects.append(f"reset_counter:{key}")
                continue
            if key == "AP" and value != self._values["AP"]:
                effects.append("api_mode")
            self._values[key] = value
        self._pending.clear()
        return effects

    def _encode(self, command: str, spec: _Param) -> bytes:
        if command in self.dynamic:
            value: int | str = self.dynamic[command]()
        else:
            value = self._pending.get(command, self._values[command])
        if spec.size == 0:
            return str(value).encode("ascii", errors="replace")
        assert isinstance(value, int)
        return (value & ((1 << (8 * spec.size)) - 1)).to_bytes(spec.size, "big")

    @staticmethod
    def _decode(command: str, spec: _Param, parameter: bytes) -> int | str | None:
        if spec.size == 0:
            try:
                text = parameter.decode("ascii")
            except UnicodeDecodeError:
                return None
            if len(text) > _NI_MAX or not text.isprintable():
                return None
            return text
        value = int.from_bytes(parameter, "big")
        hi = spec.hi if spec.hi is not None else (1 << (8 * spec.size)) - 1
        if not spec.lo <= value <= hi:
            return None
        return value

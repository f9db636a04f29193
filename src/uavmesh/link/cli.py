"""``uavmesh frame``: decode and encode wire frames (docs/wire-format.md), make signing keys."""

from __future__ import annotations

import argparse
import json
import struct
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from uavmesh.codec import Layout
    from uavmesh.link.signing import Signer

EXIT_USAGE = 2
EXIT_BAD_FRAME = 1
"""``frame decode`` of a frame the receiver would refuse: the decode is printed, then exit 1."""


class _UsageError(Exception):
    """A malformed command line or configuration: exit 2."""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "frame",
        help="decode or encode radio frames, make signing keys",
        description="Decode and encode the frames of the uavmesh wire protocol "
                    "(docs/wire-format.md).",
    )
    actions = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    _add_decode(actions)
    _add_encode(actions)
    keygen = actions.add_parser("keygen", help="print a new random signing key (hex)")
    keygen.set_defaults(handler=run_keygen)


def _add_layout_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--max-payload", type=int, default=256, metavar="N",
        help="radio payload limit the layout is compiled for (default 256)",
    )
    parser.add_argument(
        "--msg-path", type=Path, action="append", default=[], metavar="DIR",
        help="extra directory of <pkg>/msg/<Type>.msg files (repeatable)",
    )


def _add_key_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--key-file", type=Path, metavar="FILE", help="signing key file (hex)")
    parser.add_argument("--key-env", metavar="VAR", help="environment variable holding the key")
    parser.add_argument(
        "--source", metavar="ADDR",
        help="64-bit address (hex) of the frame's sender; required with a key",
    )


def _add_decode(actions: argparse._SubParsersAction) -> None:
    parser = actions.add_parser(
        "decode", help="decode one radio payload given in hex",
        description="Print the decoded frame (exit 0) or why it is bad (exit 1). A packed "
                    "payload (several data frames, one per line in the output) is split by "
                    "the layouts of the types given with --type.",
    )
    parser.add_argument("hex", metavar="HEX",
                        help="the payload's bytes in hex (spaces allowed)")
    parser.add_argument(
        "--type", action="append", default=[], metavar="[CODE=]TYPE",
        help="message type of a data frame's code (repeatable; without CODE=: the first "
             "frame's code)")
    _add_layout_options(parser)
    _add_key_options(parser)
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object per frame")
    parser.set_defaults(handler=run_decode)


def _add_encode(actions: argparse._SubParsersAction) -> None:
    parser = actions.add_parser("encode", help="encode one frame, print it in hex")
    kinds = parser.add_subparsers(dest="kind", required=True, metavar="KIND")
    spec = kinds.add_parser("spec", help="0,<code>,<type>,<topic>,<digest>")
    spec.add_argument("--code", type=int, required=True, help="sensor code, 4-255 except 48-51")
    spec.add_argument("--type", required=True, metavar="TYPE",
                      help="message type, e.g. environ_msgs/msg/Pth")
    spec.add_argument("--topic", required=True, help="topic, e.g. pth")
    spec.add_argument("--digest", metavar="HEX", help="default: the compiled layout's digest")
    for kind in ("ack", "unknown_sensor"):
        sub = kinds.add_parser(kind, help=f"{'0' if kind == 'ack' else '1'}, + code byte")
        sub.add_argument("--code", type=int, required=True, help="the sensor code")
    hostname = kinds.add_parser("hostname", help="2,<hostname>")
    hostname.add_argument("hostname", help="the UAV's hostname")
    kinds.add_parser("unknown_hostname", help="3")
    data = kinds.add_parser("data", help="code, seq, GPS time, packed fields")
    data.add_argument("--code", type=int, required=True, help="the sensor code")
    data.add_argument("--seq", type=int, default=0, help="sequence number 0-255 (default: 0)")
    data.add_argument("--gps-time", type=float, required=True, metavar="SECONDS",
                      help="the sample's GPS time in seconds")
    data.add_argument("--type", required=True, metavar="TYPE",
                      help="message type of the packed fields")
    data.add_argument(
        "--field", action="append", default=[], metavar="NAME=VALUE",
        help="a packed field by dotted name (repeatable; unset fields are 0)",
    )
    for sub in (spec, data):
        _add_layout_options(sub)
    for sub in kinds.choices.values():
        _add_key_options(sub)
        sub.set_defaults(handler=run_encode)


# -- handlers ---------------------------------------------------------------------------------


def _usage(args: argparse.Namespace, message: str) -> int:
    print(f"uavmesh frame {args.action}: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def run_decode(args: argparse.Namespace) -> int:
    try:
        raw = _parse_hex(args.hex)
        signer, source = _signing(args)
        layouts = _code_layouts(args, signer)
    except _UsageError as exc:
        return _usage(args, str(exc))
    infos = _decode_infos(raw, layouts, signer, source)
    for info in infos:
        print(json.dumps(info) if args.json else _text(info))
    return EXIT_BAD_FRAME if any(info["kind"] == "bad" for info in infos) else 0


def run_encode(args: argparse.Namespace) -> int:
    from uavmesh.link.errors import FrameError
    from uavmesh.link.frames import encode

    try:
        signer, source = _signing(args)
        frame = _build_frame(args, signer)
        raw = encode(frame, source=source, signer=signer)
    except (_UsageError, FrameError) as exc:
        return _usage(args, str(exc))
    print(raw.hex())
    return 0


def run_keygen(args: argparse.Namespace) -> int:
    from uavmesh.link.signing import generate_key

    print(generate_key())
    return 0


# -- helpers ----------------------------------------------------------------------------------


def _parse_hex(text: str) -> bytes:
    compact = "".join(text.split())
    if compact[:2].lower() == "0x":
        compact = compact[2:]
    try:
        return bytes.fromhex(compact)
    except ValueError:
        raise _UsageError(f"{text!r} is not hex") from None


def _signing(args: argparse.Namespace) -> tuple[Signer | None, int | None]:
    from uavmesh.link.errors import SigningError
    from uavmesh.link.signing import load_signer

    if args.key_file is None and args.key_env is None:
        return None, None
    try:
        signer = load_signer(args.key_file, args.key_env)
    except SigningError as exc:
        raise _UsageError(str(exc)) from None
    if args.source is None:
        raise _UsageError("a signing key needs --source (the sender's 64-bit address)")
    try:
        source = int(args.source, 16)
    except ValueError:
        raise _UsageError(f"--source {args.source!r} is not a hex address") from None
    if not 0 <= source < 1 << 64:
        raise _UsageError(f"--source {args.source!r} is not a 64-bit address")
    return signer, source


def _layout(args: argparse.Namespace, type_name: str, signer: Signer | None) -> Layout:
    from uavmesh.codec import SIGNATURE_SIZE, compile_layout
    from uavmesh.errors import UavmeshError
    from uavmesh.msgs import load_typestore

    trailer = SIGNATURE_SIZE if signer is not None else 0
    try:
        return compile_layout(load_typestore(args.msg_path), type_name, args.max_payload, trailer)
    except UavmeshError as exc:
        raise _UsageError(str(exc)) from None


FIRST_CODE = -1
"""Key of the layout given without ``CODE=``: it decodes the payload's first frame."""


def _code_layouts(args: argparse.Namespace, signer: Signer | None) -> dict[int, Layout]:
    layouts: dict[int, Layout] = {}
    for given in args.type:
        code_text, sep, type_name = given.rpartition("=")
        code = FIRST_CODE
        if sep:
            try:
                code = int(code_text)
            except ValueError:
                raise _UsageError(f"--type {given!r}: {code_text!r} is not a code") from None
        if code in layouts:
            which = f"code {code}" if code != FIRST_CODE else "the first frame"
            raise _UsageError(f"--type {given!r}: {which} has a type already")
        layouts[code] = _layout(args, type_name, signer)
    return layouts


def _decode_infos(
    raw: bytes, layouts: dict[int, Layout], signer: Signer | None, source: int | None
) -> list[dict[str, Any]]:
    """One description per frame of the payload: several when data frames were packed."""
    from uavmesh.link.frames import DataFrame, decode
    from uavmesh.link.packing import split_packed

    frame = decode(raw, source=source, signer=signer)
    if not isinstance(frame, DataFrame):
        return [_describe(frame, None)]
    if FIRST_CODE in layouts:
        layouts = {**layouts, frame.code: layouts[FIRST_CODE]}

    def size(code: int) -> int | None:
        layout = layouts.get(code)
        return layout.size if layout is not None else None

    return [_describe(part, layouts.get(part.code) if isinstance(part, DataFrame) else None)
            for part in split_packed(frame, size)]


def _describe(frame: Any, layout: Layout | None) -> dict[str, Any]:
    from uavmesh.link.frames import BadFrame, DataFrame, Reason, describe

    if isinstance(frame, DataFrame) and layout is not None and len(frame.payload) != layout.size:
        frame = BadFrame(
            Reason.BAD_LENGTH,
            f"data frame code {frame.code} seq {frame.seq}: payload of {len(frame.payload)}"
            f" bytes, {layout.type} has {layout.size}",
        )
    return describe(frame, layout if isinstance(frame, DataFrame) else None)


def _text(info: dict[str, Any]) -> str:
    kind = info["kind"]
    if kind == "bad":
        return f"bad: {info['reason']}" + (f" ({info['detail']})" if info["detail"] else "")
    fields = info.pop("fields", None)
    head = " ".join([kind, *(f"{k}={v}" for k, v in info.items() if k != "kind")])
    if fields is None:
        return head
    return "\n".join([head, *(f"  {name} = {value}" for name, value in fields.items())])


def _build_frame(args: argparse.Namespace, signer: Signer | None) -> Any:
    from uavmesh.link import frames

    if args.kind == "spec":
        if args.digest is not None:
            digest = _parse_hex(args.digest)
            return frames.SpecFrame(args.code, args.type, args.topic, digest)
        layout = _layout(args, args.type, signer)
        return frames.SpecFrame.for_layout(args.code, args.topic, layout)
    if args.kind == "ack":
        return frames.AckFrame(args.code)
    if args.kind == "unknown_sensor":
        return frames.UnknownSensorFrame(args.code)
    if args.kind == "hostname":
        return frames.HostnameFrame(args.hostname)
    if args.kind == "unknown_hostname":
        return frames.UnknownHostnameFrame()
    layout = _layout(args, args.type, signer)
    payload = _pack_fields(layout, args.field)
    return frames.DataFrame(args.code, args.seq, args.gps_time, payload)


def _pack_fields(layout: Layout, assignments: list[str]) -> bytes:
    values: dict[str, Any] = dict.fromkeys(layout.fields, 0)
    codes = dict(zip(layout.fields, layout.codes, strict=True))
    for item in assignments:
        name, sep, text = item.partition("=")
        if not sep or name not in codes:
            raise _UsageError(f"--field {item!r}: expected NAME=VALUE with NAME one of"
                              f" {', '.join(layout.fields)}")
        values[name] = _parse_value(codes[name], text, name)
    try:
        return struct.pack(layout.fmt, *values.values())
    except struct.error as exc:
        raise _UsageError(f"fields do not fit {layout.type}: {exc}") from None


def _parse_value(code: str, text: str, name: str) -> Any:
    try:
        if code == "?":
            if text.lower() not in ("0", "1", "true", "false"):
                raise ValueError(text)
            return text.lower() in ("1", "true")
        return float(text) if code in "fd" else int(text, 0)
    except ValueError:
        raise _UsageError(f"--field {name}: {text!r} is not a valid {code!r} value") from None

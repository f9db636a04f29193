"""``uavmesh layout``: show the compiled wire layout of a message type."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

EXIT_USAGE = 2


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "layout",
        help="show the compact wire layout of a ROS 2 message type",
        description="Compile a message type into its wire layout (docs/layout.md) and print it.",
    )
    parser.add_argument("type", metavar="TYPE", help="message type, e.g. environ_msgs/msg/Pth")
    parser.add_argument(
        "--max-payload",
        type=int,
        default=256,
        metavar="N",
        help="radio payload limit in bytes (default 256; 73 for XBee 3 2.4 GHz)",
    )
    parser.add_argument(
        "--msg-path",
        type=Path,
        action="append",
        default=[],
        metavar="DIR",
        help="extra directory of <pkg>/msg/<Type>.msg files (repeatable)",
    )
    parser.add_argument(
        "--signed", action="store_true", help="reserve the 8-byte signature trailer"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(handler=run_layout)


def run_layout(args: argparse.Namespace) -> int:
    from uavmesh.codec import SIGNATURE_SIZE, CodecError, compile_layout
    from uavmesh.msgs import MsgError, load_typestore

    try:
        typestore = load_typestore(args.msg_path)
        layout = compile_layout(
            typestore, args.type, args.max_payload, trailer=SIGNATURE_SIZE if args.signed else 0
        )
    except (MsgError, CodecError) as exc:
        print(f"uavmesh layout: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    info = layout.describe()
    if args.json:
        print(json.dumps(info))
        return 0
    status = "transmitted" if layout.transmit else "NOT transmitted (local log only)"
    print(f"{info['type']}  digest {info['digest']}  {status}")
    print(f"fmt {info['fmt']}  payload {layout.size} B  frame {layout.size + 10} B")
    for name, code in zip(layout.fields, layout.codes, strict=True):
        print(f"  {code}  {name}")
    if layout.dropped:
        print("dropped (flight log only): " + ", ".join(layout.dropped))
    if layout.truncated:
        print(f"truncated to fit {args.max_payload}-byte radio payloads")
    return 0

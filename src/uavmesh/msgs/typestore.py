"""Build a rosbags ``Typestore`` holding the ROS 2 types plus bundled and user ``.msg`` files."""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore
from rosbags.typesys.base import Nodetype
from rosbags.typesys.store import Typestore

from uavmesh.msgs.errors import DuplicateTypeError, MsgDefinitionError, UnknownTypeError

BUNDLED_DIR = Path(__file__).parent / "definitions"

_IDENT = r"[A-Za-z][A-Za-z0-9_]*"
_TYPE = rf"{_IDENT}(?:/(?:msg/)?{_IDENT})?(?:<=\d+)?(?:\[(?:<=)?\d*\])?"
_FIELD_LINE = re.compile(
    rf"^(?P<type>{_TYPE})\s+(?P<name>[a-z][a-z0-9_]*)(?:\s+(?P<default>\S.*))?$"
)
_CONST_LINE = re.compile(rf"^(?P<type>{_TYPE})\s+(?P<name>[A-Z][A-Z0-9_]*)\s*=\s*(?P<value>\S.*)$")
_BASE_TYPES = frozenset(
    [
        "bool",
        "byte",
        "char",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "float32",
        "float64",
        "string",
        "wstring",
    ]
)


@dataclass(frozen=True)
class MsgFile:
    """One ``<pkg>/msg/<Type>.msg`` file and the type name it defines."""

    path: Path
    type_name: str


def normalize_type_name(name: str) -> str:
    """``pkg/Type`` -> ``pkg/msg/Type``; other forms are returned unchanged."""
    parts = name.split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return name


def find_msg_files(root: Path) -> list[MsgFile]:
    """Every ``<pkg>/msg/<Type>.msg`` below ``root``, sorted by path."""
    if not root.is_dir():
        raise MsgDefinitionError(str(root), None, "message directory does not exist")
    found = []
    for path in sorted(root.rglob("*.msg")):
        if path.parent.name != "msg":
            raise MsgDefinitionError(
                str(path), None, "expected the layout <pkg>/msg/<Type>.msg for message files"
            )
        found.append(MsgFile(path, f"{path.parent.parent.name}/msg/{path.stem}"))
    return found


def _strip_comment(line: str) -> str:
    # A string constant may contain '#': everything after '=' is its value.
    const = _CONST_LINE.match(line.strip())
    if const and const["type"].startswith("string"):
        return line.strip()
    return line.split("#", 1)[0].strip()


_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$|^[+-]?0[xX][0-9a-fA-F]+$")


def _valid_default(type_token: str, default: str) -> bool:
    """A field default must be a literal of its type (arrays: a bracketed list)."""
    if type_token.endswith("]"):
        return default.startswith("[") and default.endswith("]")
    base = type_token.split("<=", 1)[0]
    if base in ("string", "wstring"):
        return True
    if base == "bool":
        return default.lower() in ("true", "false", "1", "0")
    if base in _BASE_TYPES:
        return bool(_NUMBER.match(default))
    return False  # nested messages have no defaults


def _check_lines(path: Path, text: str) -> dict[str, int]:
    """Validate each line's shape; return field name -> line number."""
    field_lines: dict[str, int] = {}
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = _strip_comment(raw)
        if not line:
            continue
        if line.startswith("==="):
            raise MsgDefinitionError(str(path), lineno, "a .msg file defines exactly one type")
        if _CONST_LINE.match(line):
            continue
        match = _FIELD_LINE.match(line)
        if match is None:
            raise MsgDefinitionError(
                str(path),
                lineno,
                f"cannot parse {raw.strip()!r}: expected 'TYPE name [default]'"
                " or 'TYPE NAME=value' (field names are lower_case, constants UPPER_CASE)",
            )
        name = match["name"]
        if match["default"] is not None and not _valid_default(match["type"], match["default"]):
            raise MsgDefinitionError(
                str(path),
                lineno,
                f"invalid default {match['default']!r} for {match['type']} {name}",
            )
        if name in field_lines:
            raise MsgDefinitionError(str(path), lineno, f"duplicate field {name!r}")
        field_lines[name] = lineno
    return field_lines


def _parse_file(msg_file: MsgFile) -> tuple[dict[str, object], dict[str, int]]:
    path = msg_file.path
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise MsgDefinitionError(str(path), None, f"cannot read: {exc}") from exc
    field_lines = _check_lines(path, text)
    try:
        types = get_types_from_msg(text, msg_file.type_name)
    except TypesysError as exc:
        raise MsgDefinitionError(str(path), None, f"rosbags cannot parse it: {exc}") from exc
    return dict(types), field_lines


def _referenced_names(
    fielddefs: Iterable[tuple[str, tuple[object, ...]]],
) -> Iterable[tuple[str, str]]:
    for field_name, desc in fielddefs:
        node, detail = desc
        if node in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            node, detail = detail[0]  # type: ignore[index]
        if node == Nodetype.NAME:
            yield field_name, str(detail)


def load_typestore(msg_paths: Sequence[Path] = ()) -> Typestore:
    """A recent ROS 2 type store plus the bundled types plus every ``.msg`` under ``msg_paths``.

    Raises ``MsgDefinitionError`` (file and line) for a malformed file or an unresolvable field
    type and ``DuplicateTypeError`` when two files, or a file and a standard type, define the
    same name.
    """
    typestore = get_typestore(Stores.LATEST)
    standard = set(typestore.fielddefs)
    origin: dict[str, Path] = {}
    pending: dict[str, object] = {}
    lines: dict[str, dict[str, int]] = {}
    for root in (BUNDLED_DIR, *map(Path, msg_paths)):
        for msg_file in find_msg_files(root):
            name = msg_file.type_name
            if name in origin:
                raise DuplicateTypeError(
                    f"type {name} is defined twice: {origin[name]} and {msg_file.path}"
                )
            if name in standard:
                raise DuplicateTypeError(
                    f"type {name} in {msg_file.path} would override the standard ROS 2 type"
                )
            types, field_lines = _parse_file(msg_file)
            origin[name] = msg_file.path
            lines[name] = field_lines
            pending.update(types)
    known = standard | set(pending)
    for name, typedef in pending.items():
        for field_name, ref in _referenced_names(typedef[1]):  # type: ignore[index]
            if ref not in known:
                raise MsgDefinitionError(
                    str(origin[name]),
                    lines[name].get(field_name),
                    f"unknown type {ref!r} of field {field_name!r}",
                )
    typestore.register(pending)  # type: ignore[arg-type]
    return typestore


def resolve_type(typestore: Typestore, type_name: str) -> str:
    """The typestore's full name for ``type_name`` (``pkg/Type`` accepted), or
    ``UnknownTypeError``."""
    full = normalize_type_name(type_name)
    if full in typestore.fielddefs:
        return full
    suggestions = difflib.get_close_matches(full, list(typestore.fielddefs), n=3, cutoff=0.6)
    if not suggestions:
        tail = full.rsplit("/", 1)[-1].lower()
        suggestions = [n for n in typestore.fielddefs if n.rsplit("/", 1)[-1].lower() == tail][:3]
    raise UnknownTypeError(type_name, suggestions)


def is_base_type(name: str) -> bool:
    return name in _BASE_TYPES

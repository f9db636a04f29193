from pathlib import Path

import pytest

from uavmesh.msgs import (
    DuplicateTypeError,
    MsgDefinitionError,
    UnknownTypeError,
    load_typestore,
    resolve_type,
)


def write_msg(root: Path, type_name: str, text: str) -> Path:
    pkg, _, name = type_name.split("/")
    path = root / pkg / "msg" / f"{name}.msg"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_bundled_types_present() -> None:
    typestore = load_typestore()
    fields = [name for name, _ in typestore.fielddefs["environ_msgs/msg/Pth"][1]]
    assert fields == ["header", "serial", "pressure", "temperature", "humidity"]
    assert [n for n, _ in typestore.fielddefs["environ_msgs/msg/Wind"][1]] == [
        "header",
        "u",
        "v",
        "w",
        "airspeed",
    ]
    assert [n for n, _ in typestore.fielddefs["environ_msgs/msg/Gas"][1]] == [
        "header",
        "sensor_id",
        "ppm",
    ]
    assert "sensor_msgs/msg/NavSatFix" in typestore.fielddefs


def test_user_directory_adds_types(tmp_path: Path) -> None:
    write_msg(tmp_path, "lab_msgs/msg/Probe", "std_msgs/Header header\nint16 reading\n")
    typestore = load_typestore([tmp_path])
    assert "lab_msgs/msg/Probe" in typestore.fielddefs
    assert resolve_type(typestore, "lab_msgs/Probe") == "lab_msgs/msg/Probe"


def test_user_type_may_reference_another_user_type(tmp_path: Path) -> None:
    write_msg(tmp_path, "lab_msgs/msg/Inner", "float32 x\n")
    write_msg(tmp_path, "lab_msgs/msg/Outer", "lab_msgs/Inner inner\nInner other\n")
    typestore = load_typestore([tmp_path])
    assert typestore.fielddefs["lab_msgs/msg/Outer"][1][0][1][1] == "lab_msgs/msg/Inner"


@pytest.mark.parametrize(
    ("text", "line"),
    [
        ("float32 ok\nfloat32 pres sure\n", 2),
        ("uint8\n", 1),
        ("# comment\n\nflo@t32 x\n", 3),
        ("uint8 X=\n", 1),
        ("int32 Bad_Name\n", 1),
        ("int32 a\nint32 a\n", 2),
    ],
)
def test_malformed_file_names_file_and_line(tmp_path: Path, text: str, line: int) -> None:
    path = write_msg(tmp_path, "bad_msgs/msg/Broken", text)
    with pytest.raises(MsgDefinitionError) as info:
        load_typestore([tmp_path])
    assert info.value.line == line
    assert str(path) in str(info.value)
    assert f":{line}:" in str(info.value)


def test_unknown_field_type_names_line(tmp_path: Path) -> None:
    write_msg(tmp_path, "bad_msgs/msg/Ref", "float32 x\nnope_msgs/Missing m\n")
    with pytest.raises(
        MsgDefinitionError, match=r"Ref.msg:2: unknown type 'nope_msgs/msg/Missing'"
    ):
        load_typestore([tmp_path])


def test_duplicate_across_directories_is_an_error(tmp_path: Path) -> None:
    write_msg(tmp_path / "a", "lab_msgs/msg/Probe", "int8 x\n")
    write_msg(tmp_path / "b", "lab_msgs/msg/Probe", "int16 x\n")
    with pytest.raises(DuplicateTypeError, match="defined twice"):
        load_typestore([tmp_path / "a", tmp_path / "b"])


def test_overriding_a_bundled_or_standard_type_is_an_error(tmp_path: Path) -> None:
    write_msg(tmp_path, "environ_msgs/msg/Pth", "int8 x\n")
    with pytest.raises(DuplicateTypeError):
        load_typestore([tmp_path])
    write_msg(tmp_path / "std", "std_msgs/msg/Header", "int8 x\n")
    with pytest.raises(DuplicateTypeError, match="standard"):
        load_typestore([tmp_path / "std"])


def test_missing_directory_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(MsgDefinitionError, match="does not exist"):
        load_typestore([tmp_path / "nowhere"])


def test_file_outside_msg_folder_is_an_error(tmp_path: Path) -> None:
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "Stray.msg").write_text("int8 x\n")
    with pytest.raises(MsgDefinitionError, match=r"<pkg>/msg/<Type>\.msg"):
        load_typestore([tmp_path])


def test_unknown_type_suggests_close_names() -> None:
    typestore = load_typestore()
    with pytest.raises(UnknownTypeError) as info:
        resolve_type(typestore, "environ_msgs/msg/Pht")
    assert "environ_msgs/msg/Pth" in info.value.suggestions

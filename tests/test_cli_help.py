"""Every option of every ``uavmesh`` command has help text, and names its default."""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from pathlib import Path

import pytest

from uavmesh.cli import build_parser


def commands(parser: argparse.ArgumentParser, prefix: str = "uavmesh"
             ) -> Iterator[tuple[str, argparse.ArgumentParser]]:
    """``(command path, parser)`` of ``parser`` and of every subcommand below it."""
    yield prefix, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from commands(sub, f"{prefix} {name}")


def options(parser: argparse.ArgumentParser) -> Iterator[argparse.Action]:
    for action in parser._actions:
        if not isinstance(action, argparse._HelpAction | argparse._SubParsersAction):
            yield action


def name_of(action: argparse.Action) -> str:
    return "/".join(action.option_strings) or action.dest


PARSER = build_parser()
COMMANDS = list(commands(PARSER))


def shows_default(action: argparse.Action) -> bool:
    """Flags and options without a default need not say it; the others must."""
    default = action.default
    if action.nargs == 0 or default in (None, argparse.SUPPRESS) or default == []:
        return True
    return "default" in (action.help or "")


def test_the_walk_finds_every_command() -> None:
    names = {path for path, _ in COMMANDS}
    assert {"uavmesh query", "uavmesh export", "uavmesh train", "uavmesh evaluate",
            "uavmesh frame encode data", "uavmesh mission"} <= names


@pytest.mark.parametrize(("path", "parser"), COMMANDS, ids=[path for path, _ in COMMANDS])
def test_every_option_has_help_and_its_default(path: str,
                                               parser: argparse.ArgumentParser) -> None:
    no_help = [name_of(a) for a in options(parser) if not (a.help and a.help.strip())]
    assert not no_help, f"{path}: options without help: {no_help}"
    no_default = [name_of(a) for a in options(parser) if not shows_default(a)]
    assert not no_default, f"{path}: options whose help does not give the default: {no_default}"
    if path != "uavmesh":
        assert parser.description or parser.format_usage(), path


def test_the_same_option_has_one_name_across_commands() -> None:
    train = dict(COMMANDS)["uavmesh train"]
    evaluate = dict(COMMANDS)["uavmesh evaluate"]
    assert "--full-map" in {o for a in train._actions for o in a.option_strings}
    assert "--full-map" in {o for a in evaluate._actions for o in a.option_strings}
    old = PARSER.parse_args(["train", "--out", "x", "--full"])
    new = PARSER.parse_args(["train", "--out", "x", "--full-map"])
    assert old.window is False and new.window is False  # --full: the deprecated alias
    assert PARSER.parse_args(["train", "--out", "x"]).window is True


def test_policy_dir_is_taken_wherever_a_policy_is_named(tmp_path: Path) -> None:
    """evaluate and mission resolve ``--policy DIR`` through the one policy registry."""
    import uavmesh.plan as plan
    from uavmesh.mission.cli import build_config

    trained = Path(plan.__file__).parent / "models" / "sac-uavmesh-window"
    assert PARSER.parse_args(["evaluate", "--policy", f"greedy,{trained}"]).policy == [
        "greedy", str(trained)]
    args = PARSER.parse_args(["mission", "--policy", str(trained), "--out", str(tmp_path)])
    assert build_config(args, tmp_path).policy == str(trained)  # validated, a directory
    for command in ("evaluate", "mission"):
        policy = next(a for a in dict(COMMANDS)[f"uavmesh {command}"]._actions
                      if "--policy" in a.option_strings)
        assert policy.metavar is not None and "DIR" in policy.metavar
        assert "trained policy directory" in (policy.help or "")

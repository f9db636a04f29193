"""Every fenced shell example of README.md and docs/ runs, as a reader would run it.

One test per document: its shell blocks (``bash``, ``sh``, ``shell``, ``console``) run in
document order in one fresh directory, so a later block may use what an earlier one wrote
(a mission's database, a config file). Python blocks are run by pytest-markdown-docs
(``pytest --markdown-docs README.md docs/``), not here.

- A ``bash`` / ``sh`` block is one bash script (``set -euo pipefail``).
- In a ``console`` block, each ``$ `` line is a command and the lines up to the next one are
  its expected stdout, compared with runs of whitespace folded to one space (so a long JSON
  line may be wrapped); a line ``...`` stands for any output.
- Install steps (``python3 -m venv``, ``. .venv/bin/activate``, ``pip install``) are left out
  of a ``&&`` chain: CI has installed the package already, with the README's own command.

An HTML comment right before a block (invisible on GitHub and in the built docs) adjusts it::

    <!-- doc-test: mission="--duration 5" set="--episodes 1 --steps 200,400" slow -->

- ``SUBCOMMAND="ARGS"`` appends ARGS to every ``uavmesh SUBCOMMAND`` of the block (argparse
  keeps the last value), so a long example runs short;
- ``set="--OPT V ..."`` replaces the value of ``--OPT`` wherever the block gives it; ``V1,V2``
  gives the first occurrence V1, the second V2 (the last value repeats);
- ``interrupt="S"`` (console) is for a command that runs until Ctrl-C: it gets SIGINT once
  it has printed the output shown (after S seconds at the latest);
- ``skip="why"`` leaves the block out (it needs hardware or installs packages);
- ``same-as="docs/PAGE.md"``: the block is a copy of one there, which runs; only the copy
  is checked;
- ``slow`` marks the document's test ``slow``.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from markdown_it import MarkdownIt

import uavmesh
from uavmesh.cli import main

ROOT = Path(__file__).resolve().parent.parent
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
SHELL_LANGS = {"bash", "sh", "shell", "console"}
DIRECTIVE_RE = re.compile(r"<!--\s*doc-test:(.*?)-->", re.DOTALL)
INSTALL_STEP_RE = re.compile(
    r"^(python3? -m venv\b|\. \.venv/bin/activate|source \.venv/|pip install\b)")
SEPARATOR_RE = re.compile(r"(\s*(?:&&|\|\||[|;&])\s*)")
REDIRECT_RE = re.compile(r"\s(?:\d?>>?|<)\s*\S")
BLOCK_TIMEOUT_S = 600
PROLOGUE = "set -euo pipefail\ntrap 'kill $(jobs -p) 2>/dev/null || true' EXIT\n"
"""Strict bash; background jobs a failed example left running are stopped."""


@dataclass
class Block:
    """One fenced shell block and its directive."""

    lang: str
    code: str
    line: int
    options: dict[str, str] = field(default_factory=dict)

    @property
    def where(self) -> str:
        return f"line {self.line}"


def parse_directive(text: str) -> dict[str, str]:
    """``key="value" flag`` pairs of a ``<!-- doc-test: ... -->`` comment (flags map to "")."""
    options: dict[str, str] = {}
    for token in shlex.split(text):
        key, _, value = token.partition("=")
        options[key] = value
    return options


def shell_blocks(path: Path) -> list[Block]:
    """The shell blocks of the Markdown file at ``path``, each with its directive."""
    tokens = MarkdownIt("commonmark").parse(path.read_text(encoding="utf-8"))
    blocks: list[Block] = []
    for index, token in enumerate(tokens):
        if token.type != "fence" or not token.map:
            continue
        lang = (token.info.split() or [""])[0]
        if lang not in SHELL_LANGS:
            continue
        options: dict[str, str] = {}
        before = tokens[index - 1] if index else None
        if before is not None and before.type == "html_block":
            found = DIRECTIVE_RE.search(before.content)
            if found:
                options = parse_directive(found.group(1))
        blocks.append(Block(lang, token.content, token.map[0] + 1, options))
    return blocks


def join_continuations(code: str) -> list[str]:
    """Lines of ``code`` with backslash continuations joined."""
    return code.replace("\\\n", " ").splitlines()


def strip_comment(line: str) -> tuple[str, str]:
    """(command, trailing ``# comment``) of a shell line (a ``#`` after whitespace)."""
    found = re.search(r"(?:^|\s)#", line)
    if found is None:
        return line, ""
    return line[: found.start()], line[found.start():]


def drop_install_steps(line: str) -> str:
    """``line`` without the install steps of its ``&&`` chain ("" if nothing is left)."""
    steps = [step for step in line.split("&&") if not INSTALL_STEP_RE.match(step.strip())]
    return " && ".join(step.strip() for step in steps)


class Rewriter:
    """Applies a block's directive to its ``uavmesh`` commands."""

    def __init__(self, options: dict[str, str]) -> None:
        reserved = {"set", "interrupt", "skip", "slow", "same-as"}
        self.append = {key: value for key, value in options.items() if key not in reserved}
        self.values: dict[str, list[str]] = {}
        pairs = shlex.split(options.get("set", ""))
        for opt, value in zip(pairs[::2], pairs[1::2], strict=True):
            self.values[opt] = value.split(",")
        self.seen: dict[str, int] = {}

    def command(self, segment: str) -> str:
        """One ``uavmesh ...`` command with its arguments adjusted."""
        words = segment.split()
        if not words or words[0] != "uavmesh":
            return segment
        redirect = REDIRECT_RE.search(segment)
        tail = segment[redirect.start():] if redirect else ""
        words = (segment[: redirect.start()] if redirect else segment).split()
        for i, word in enumerate(words[:-1]):
            if word in self.values:
                choices = self.values[word]
                n = self.seen.get(word, 0)
                words[i + 1] = choices[min(n, len(choices) - 1)]
                self.seen[word] = n + 1
        subcommand = next((w for w in words[1:] if not w.startswith("-")), "")
        extra = self.append.get(subcommand, "")
        return " ".join([*words, *extra.split()]) + tail

    def line(self, line: str) -> str:
        """A shell line with install steps dropped and every ``uavmesh`` command adjusted."""
        command, _comment = strip_comment(line)
        command = drop_install_steps(command)
        parts = SEPARATOR_RE.split(command)
        return "".join(part if SEPARATOR_RE.fullmatch(part) else self.command(part)
                       for part in parts)


def fold(text: str) -> str:
    return " ".join(text.split())


def matches(expected: list[str], actual: str) -> bool:
    """Whether ``actual`` shows ``expected`` (whitespace folded, ``...`` lines: any output)."""
    chunks: list[list[str]] = [[]]
    for line in expected:
        if line.strip() == "...":
            chunks.append([])
        else:
            chunks[-1].append(line)
    pattern = ".*".join(re.escape(fold("\n".join(chunk))) for chunk in chunks)
    return re.fullmatch(pattern, fold(actual), re.DOTALL) is not None


def console_commands(code: str) -> list[tuple[str, list[str]]]:
    """``(command, expected output lines)`` of a console block."""
    commands: list[tuple[str, list[str]]] = []
    for line in join_continuations(code):
        if line.startswith("$ "):
            commands.append((line[2:], []))
        elif commands:
            commands[-1][1].append(line)
    return commands


@pytest.fixture
def shell_env(tmp_path: Path) -> dict[str, str]:
    """An environment whose ``uavmesh`` is this checkout's, run by this interpreter."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    wrapper = bin_dir / "uavmesh"
    wrapper.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m uavmesh.cli "$@"\n')
    wrapper.chmod(0o755)
    env = dict(os.environ)
    env["PATH"] = f"{bin_dir}{os.pathsep}{env['PATH']}"
    env["PYTHONPATH"] = str(Path(uavmesh.__file__).resolve().parent.parent)
    env["MPLBACKEND"] = "Agg"
    return env


def run_script(block: Block, script: str, cwd: Path, env: dict[str, str]) -> None:
    result = subprocess.run(
        ["bash", "-c", PROLOGUE + script], cwd=cwd, env=env,
        capture_output=True, text=True, timeout=BLOCK_TIMEOUT_S, check=False,
    )
    assert result.returncode == 0, (
        f"{block.where}: exit {result.returncode}\n--- script\n{script}\n"
        f"--- stdout\n{result.stdout[-3000:]}\n--- stderr\n{result.stderr[-3000:]}"
    )


NOT_IN_PROCESS = {"mission", "mesh", "uav", "ground"}
"""Subcommands that run long, handle signals or start threads and processes: own process."""
SHELL_SYNTAX_RE = re.compile(r"[|&;<>$`*?(){}\\]")


def run_in_process(block: Block, command: str, cwd: Path) -> str | None:
    """Run a plain ``uavmesh ...`` command (no shell syntax) in this process, which saves a
    process start and its imports; None for any other command."""
    words = shlex.split(command)
    if not words or words[0] != "uavmesh" or SHELL_SYNTAX_RE.search(command):
        return None
    out, err = io.StringIO(), io.StringIO()
    with contextlib.chdir(cwd), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(words[1:])
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
    assert code == 0, f"{block.where}: `{command}` exit {code}\n{err.getvalue()[-3000:]}"
    return out.getvalue()


def default_sigint() -> None:
    """Ctrl-C as in a terminal: a test run in the background of a non-interactive shell
    inherits SIGINT ignored, and a shell cannot undo that for its commands."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def run_console_command(
    block: Block, command: str, expected: list[str], cwd: Path, env: dict[str, str]
) -> str:
    """Run one console command and return its stdout.

    With ``interrupt`` it is a command that runs until Ctrl-C: it gets SIGINT once its stdout
    shows the expected output, or after ``interrupt`` seconds at the latest.
    """
    if "interrupt" not in block.options:
        in_process = run_in_process(block, command, cwd)
        if in_process is not None:
            return in_process
    process = subprocess.Popen(
        ["bash", "-c", command], cwd=cwd, env=env, text=True, start_new_session=True,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=default_sigint,
    )
    if "interrupt" not in block.options:
        try:
            stdout, stderr = process.communicate(timeout=BLOCK_TIMEOUT_S)
        finally:
            process.kill()
        assert process.returncode == 0, (
            f"{block.where}: `{command}` exit {process.returncode}\n{stderr[-3000:]}")
        return stdout
    lines: list[str] = []
    assert process.stdout is not None
    reader = threading.Thread(target=lambda: lines.extend(iter(process.stdout.readline, "")),
                              daemon=True)
    reader.start()
    deadline = time.monotonic() + float(block.options["interrupt"])
    while time.monotonic() < deadline and process.poll() is None:
        if expected and matches(expected, "".join(lines)):
            break
        time.sleep(0.1)
    os.killpg(process.pid, signal.SIGINT)
    try:
        process.wait(timeout=60)
    finally:
        process.kill()
    reader.join(timeout=10)
    assert process.stderr is not None
    stderr = process.stderr.read()
    assert process.returncode in (0, 130, -signal.SIGINT), (
        f"{block.where}: `{command}` exit {process.returncode}\n{stderr[-3000:]}")
    return "".join(lines)


def in_process_lines(lines: list[str]) -> list[str] | None:
    """The commands of a script made only of short plain ``uavmesh`` commands, else None."""
    commands = [line for line in lines if line.strip()]
    for command in commands:
        words = command.split()
        if (words[0] != "uavmesh" or SHELL_SYNTAX_RE.search(command)
                or any(word in NOT_IN_PROCESS for word in words[1:2])):
            return None
    return commands


def run_block(block: Block, cwd: Path, env: dict[str, str]) -> None:
    rewriter = Rewriter(block.options)
    if block.lang != "console":
        lines = [rewriter.line(line) for line in join_continuations(block.code)]
        commands = in_process_lines(lines)
        if commands is None:
            run_script(block, "\n".join(lines), cwd, env)
        for command in commands or ():
            run_in_process(block, command, cwd)
        return
    for command, expected in console_commands(block.code):
        stdout = run_console_command(block, rewriter.line(command), expected, cwd, env)
        if expected:
            assert matches(expected, stdout), (
                f"{block.where}: `{command}` printed\n{stdout}\n--- the document shows\n"
                + "\n".join(expected)
            )


def document_params() -> list[object]:
    params: list[object] = []
    for path in DOCUMENTS:
        blocks = [b for b in shell_blocks(path)
                  if "skip" not in b.options and "same-as" not in b.options]
        if not blocks:
            continue
        marks = [pytest.mark.slow] if any("slow" in b.options for b in blocks) else []
        params.append(pytest.param(path, id=str(path.relative_to(ROOT)), marks=marks))
    return params


@pytest.mark.timeout(1200)
@pytest.mark.parametrize("path", document_params())
def test_document_examples_run(path: Path, tmp_path: Path, shell_env: dict[str, str]) -> None:
    work = tmp_path / "work"
    work.mkdir()
    for block in shell_blocks(path):
        if "skip" not in block.options and "same-as" not in block.options:
            run_block(block, work, shell_env)


def test_every_skip_says_why() -> None:
    for path in DOCUMENTS:
        for block in shell_blocks(path):
            if "skip" in block.options:
                assert block.options["skip"], f"{path.name} {block.where}: skip without a reason"


def test_copies_match_the_blocks_that_run() -> None:
    for path in DOCUMENTS:
        for block in shell_blocks(path):
            if "same-as" in block.options:
                original = [b.code for b in shell_blocks(ROOT / block.options["same-as"])]
                assert block.code in original, (
                    f"{path.name} {block.where}: differs from its original in "
                    f"{block.options['same-as']}")


def test_rewriter_drops_install_steps_and_shortens_commands() -> None:
    rewriter = Rewriter({"mission": "--duration 5", "set": "--steps 200,400"})
    line = "python3 -m venv .venv && . .venv/bin/activate && pip install -e . && uavmesh mission"
    assert rewriter.line(line) == "uavmesh mission --duration 5"
    shortened = rewriter.line("uavmesh train --steps 9 --out r  # c")
    assert shortened == "uavmesh train --steps 200 --out r"
    assert rewriter.line("uavmesh train --steps 9 > log") == "uavmesh train --steps 400 > log"
    assert rewriter.line("pip install -e '.[train]'   # torch") == ""


def test_console_output_matching() -> None:
    assert matches(['{"a": 1,', ' "b": 2}'], '{"a": 1, "b": 2}\n')
    assert matches(["first", "..."], "first\nsecond\nthird\n")
    assert not matches(["first"], "second\n")

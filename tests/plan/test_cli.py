"""``uavmesh evaluate`` end to end (in-process)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from uavmesh.cli import main


def test_evaluate_json(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code = main(
        [
            "evaluate",
            "--policy",
            "lawnmower,random",
            "--uavs",
            "1,2",
            "--episodes",
            "1",
            "--seed",
            "4",
            "--json",
            "--no-progress",
            "--plot",
            str(tmp_path),
        ]
    )
    assert code == 0
    out = capsys.readouterr().out.strip().splitlines()
    rows = [json.loads(line) for line in out]
    assert [(r["policy"], r["uavs"]) for r in rows] == [
        ("lawnmower", 1),
        ("lawnmower", 2),
        ("random", 1),
        ("random", 2),
    ]
    assert all(r["preset"] == "uavmesh" and r["seed"] == 4 for r in rows)
    assert (tmp_path / "reward_uavmesh.png").exists()


def test_evaluate_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert (
        main(
            [
                "evaluate",
                "--policy",
                "greedy",
                "--uavs",
                "1",
                "--episodes",
                "1",
                "--preset",
                "thesis-2022",
                "--no-progress",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "thesis-2022" in out and "greedy" in out


@pytest.mark.parametrize(
    "argv",
    [
        ["--policy", "bogus"],
        ["--policy", "greedy", "--turn-taking"],
        ["--policy", "trained.onnx"],
        ["--preset", "nope"],
        ["--episodes", "0"],
    ],
)
def test_evaluate_bad_usage_exits_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", "--no-progress", *argv]) == 2
    assert "uavmesh evaluate:" in capsys.readouterr().err


def test_bad_uav_list_is_a_usage_error() -> None:
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "--uavs", "0,x"])
    assert exc.value.code == 2

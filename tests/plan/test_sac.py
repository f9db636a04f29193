"""SAC training, ONNX export and parity (tiny budgets)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch
from stable_baselines3 import SAC

from uavmesh.plan.onnx_policy import OnnxPolicy
from uavmesh.plan.policies import PolicyContext
from uavmesh.plan.sac import TrainConfig, train
from uavmesh.plan.sac.config import TrainConfigError
from uavmesh.plan.sac.export import torch_outputs
from uavmesh.plan.sac.train import make_env


def tiny_config(out: Path, **overrides: object) -> TrainConfig:
    values: dict[str, object] = {
        "out": out,
        "preset": "thesis-2022",
        "steps": 300,
        "seed": 3,
        "learning_starts": 100,
        "buffer_size": 1000,
        "batch_size": 32,
        "train_freq": 50,
        "gradient_steps": 5,
        "eval_every": 150,
        "eval_episodes": 1,
    }
    values.update(overrides)
    return TrainConfig(**values)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sac") / "run"
    result = train(tiny_config(out))
    assert result.steps == 300
    return out


def test_tiny_run_writes_everything(trained: Path) -> None:
    for name in (
        "actor.onnx",
        "critic.onnx",
        "policy.json",
        "best.zip",
        "final.zip",
        "eval.jsonl",
        "training.png",
        "config.json",
    ):
        assert (trained / name).is_file(), name
    evals = [json.loads(line) for line in (trained / "eval.jsonl").read_text().splitlines()]
    assert [e["step"] for e in evals] == [150, 300]
    assert all(0.0 <= e["crash_rate"] <= 1.0 for e in evals)
    meta = json.loads((trained / "policy.json").read_text())
    assert meta["preset"] == "thesis-2022" and meta["window"] is True
    assert meta["image_shape"] == [3, 46, 46]


def test_onnx_matches_torch(trained: Path) -> None:
    model = SAC.load(trained / "best.zip", device="cpu")
    env = make_env(tiny_config(trained))
    rng = np.random.default_rng(0)
    images, vectors = [], []
    for seed in range(8):
        obs, _ = env.reset(seed=seed)
        images.append(obs["image"])
        vectors.append(obs["vector"])
    image, vector = np.stack(images), np.stack(vectors)
    action = rng.uniform(-1, 1, (8, 1)).astype(np.float32)
    torch_act, torch_q = torch_outputs(model, image, vector, action)
    policy = OnnxPolicy(trained)
    onnx_act = policy.actions({"image": image, "vector": vector})
    onnx_q = policy.values({"image": image, "vector": vector}, action)
    np.testing.assert_allclose(onnx_act, torch_act.reshape(-1), atol=1e-4)
    np.testing.assert_allclose(onnx_q, torch_q.reshape(-1), atol=1e-4)
    # and SB3's own deterministic predict agrees with the exported mean action
    sb3_act, _ = model.predict({"image": image, "vector": vector}, deterministic=True)
    np.testing.assert_allclose(onnx_act, sb3_act.reshape(-1), atol=1e-4)


def test_onnx_policy_acts_in_range(trained: Path) -> None:
    env = make_env(tiny_config(trained))
    obs, _ = env.reset(seed=1)
    policy = OnnxPolicy(trained)
    sim = env.unwrapped.sim  # type: ignore[attr-defined]
    action = policy.act(obs, PolicyContext(sim, 0))
    assert -1.0 <= action <= 1.0
    assert isinstance(policy.value(obs, action), float)


def _critic_step(model: SAC, env_config: TrainConfig) -> None:
    """One gradient step of a critic loss (towards a fixed target) with the critic's optimiser."""
    env = make_env(env_config)
    images, vectors = [], []
    for seed in range(8):
        obs, _ = env.reset(seed=seed)
        images.append(obs["image"])
        vectors.append(obs["vector"])
    batch = {
        "image": torch.as_tensor(np.stack(images)),
        "vector": torch.as_tensor(np.stack(vectors)),
    }
    actions = torch.linspace(-1.0, 1.0, 8).reshape(8, 1)
    model.policy.set_training_mode(True)
    q1, q2 = model.critic(batch, actions)
    loss = ((q1 - 5.0) ** 2).mean() + ((q2 - 5.0) ** 2).mean()
    model.critic.optimizer.zero_grad()
    loss.backward()
    model.critic.optimizer.step()


def test_the_critic_trains_its_own_cnn(trained: Path) -> None:
    model = SAC.load(trained / "best.zip", device="cpu")
    assert model.critic.features_extractor is not model.actor.features_extractor
    critic_cnn = [p.detach().clone() for p in model.critic.features_extractor.parameters()]
    actor_cnn = [p.detach().clone() for p in model.actor.features_extractor.parameters()]
    _critic_step(model, tiny_config(trained))
    after = list(model.critic.features_extractor.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(critic_cnn, after, strict=True))
    actor_after = model.actor.features_extractor.parameters()
    assert all(torch.equal(a, b) for a, b in zip(actor_cnn, actor_after, strict=True))


def test_out_dir_is_never_overwritten(trained: Path) -> None:
    with pytest.raises(TrainConfigError, match="not empty"):
        train(tiny_config(trained))


def test_resume_continues_from_checkpoint(trained: Path, tmp_path: Path) -> None:
    import shutil

    run = tmp_path / "copy"
    shutil.copytree(trained, run)
    result = train(tiny_config(run, steps=450, learning_rate=2e-4), resume=True)
    assert result.steps == 450
    steps = [json.loads(x)["step"] for x in (run / "eval.jsonl").read_text().splitlines()]
    assert steps == [150, 300, 450]
    (change,) = [json.loads(x) for x in (run / "resume.jsonl").read_text().splitlines()]
    assert change == {"step": 300, "learning_rate": 2e-4, "previous_learning_rate": 5e-5}
    model = SAC.load(run / "final.zip", device="cpu")
    assert model.learning_rate == 2e-4 and model.lr_schedule(1.0) == 2e-4
    for optimizer in (model.actor.optimizer, model.critic.optimizer):
        assert [g["lr"] for g in optimizer.param_groups] == [2e-4]


def test_sb3_statistics_stay_in_the_run_directory(
    trained: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import shutil
    import tempfile

    temp = tmp_path / "system-temp"
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temp))
    assert (trained / "sb3" / "from-step-000000000" / "progress.csv").is_file()
    run = tmp_path / "copy"
    shutil.copytree(trained, run)
    for _ in range(2):  # the second resume starts from the same checkpoint: a new segment
        train(tiny_config(run, steps=350), resume=True)  # no checkpoint at 350 (every 150)
    segments = sorted(p.name for p in (run / "sb3").iterdir())
    assert segments == ["from-step-000000000", "from-step-000000300", "from-step-000000300-2"]
    assert not list(temp.iterdir())


def test_resume_without_checkpoint_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(TrainConfigError, match="no checkpoint"):
        train(tiny_config(tmp_path / "empty"), resume=True)


def test_bad_config_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(TrainConfigError, match="steps"):
        tiny_config(tmp_path, steps=0)
    with pytest.raises(TrainConfigError, match="gamma"):
        tiny_config(tmp_path, gamma=1.5)


def test_missing_policy_files_give_clear_error(tmp_path: Path) -> None:
    from uavmesh.plan.errors import PolicyError

    with pytest.raises(PolicyError, match=r"policy\.json is missing"):
        OnnxPolicy(tmp_path)


@pytest.mark.parametrize("preset", ["uavmesh", "thesis-2022"])
def test_shipped_policy_rarely_crashes(preset: str) -> None:
    from uavmesh.plan.evaluation import evaluate

    (result,) = evaluate(
        ["sac"],
        [1],
        episodes=20,
        seed=7,
        preset=preset,
        compute_wind_rmse=False,
        keep_trajectories=False,
    )
    assert result.to_json()["crash_rate"] <= 0.05


def test_select_checkpoint_ships_the_validated_best(trained: Path, tmp_path: Path) -> None:
    import shutil

    from uavmesh.plan.sac.train import SELECTION_FILE, select_checkpoint

    run = tmp_path / "select"
    shutil.copytree(trained, run)
    point = select_checkpoint(tiny_config(run), episodes=2)
    rows = [json.loads(x) for x in (run / SELECTION_FILE).read_text().splitlines()]
    assert sorted(r["step"] for r in rows) == [150, 300]
    best = min(rows, key=lambda r: (r["crash_rate"], -r["reward_mean"]))
    assert point.step == best["step"]
    assert json.loads((run / "policy.json").read_text())["selected_from"] == best["checkpoint"]


def test_an_exported_policy_validates_on_the_selection_episodes(
    trained: Path, tmp_path: Path
) -> None:
    """The shipped-policy comparison flies the same episodes as checkpoint selection."""
    import shutil

    from uavmesh.plan.sac.train import SELECTION_FILE, select_checkpoint, validate_policy_dir

    run = tmp_path / "against"
    shutil.copytree(trained, run)
    point = select_checkpoint(tiny_config(run), episodes=2)
    exported = validate_policy_dir(tiny_config(run), run, episodes=2)
    assert exported.reward_mean == pytest.approx(point.reward_mean, rel=1e-3)
    assert exported.crash_rate == point.crash_rate
    rows = [json.loads(x) for x in (run / SELECTION_FILE).read_text().splitlines()]
    assert rows[-1]["checkpoint"] == str(run)

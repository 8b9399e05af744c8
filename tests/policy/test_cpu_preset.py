"""``--policy.preset=cpu``: the documented CPU configuration, trained by stock lerobot-train, run by lerobot-eval."""

from __future__ import annotations

import json
import subprocess
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from lerobot_emma.policies.emma.configuration_emma import PRESETS, EmmaConfig
from lerobot_emma.policies.emma.modeling_emma import ConvNetBackbone, EmmaPolicy
from tests.policy.tiny import REPO_ID


def test_preset_fills_defaults_and_explicit_values_win() -> None:
    config = EmmaConfig(preset="cpu", n_layers=3)
    for name, value in PRESETS["cpu"].items():
        assert getattr(config, name) == (3 if name == "n_layers" else value), name
    assert config.preset is None  # expanded: a saved config reloads to the same fields
    reloaded = EmmaConfig(**{f.name: getattr(config, f.name) for f in fields(config) if f.init})
    assert all(getattr(reloaded, f.name) == getattr(config, f.name) for f in fields(config) if f.init)
    with pytest.raises(ValueError, match="unknown EMMA preset 'gpu'"):
        EmmaConfig(preset="gpu")


@pytest.mark.slow
def test_cpu_preset_checkpoint_trains_and_runs_in_lerobot_eval(
    tiny_dataset: tuple[Path, list],
    tmp_path: Path,
    console_script: Callable[[str], str],
    run_command: Callable[..., subprocess.CompletedProcess[str]],
) -> None:
    out = tmp_path / "train"
    train = [console_script("lerobot-train"), "--policy.type=emma", "--policy.preset=cpu", "--policy.device=cpu"]
    train += [f"--dataset.repo_id={REPO_ID}", f"--dataset.root={tiny_dataset[0]}", "--policy.push_to_hub=false"]
    train += ["--steps=2", "--batch_size=4", "--num_workers=0", "--save_freq=2", f"--output_dir={out}"]
    run_command(train, timeout=400)
    checkpoint = out / "checkpoints" / "last" / "pretrained_model"
    saved = json.loads((checkpoint / "config.json").read_text())
    assert saved["vision_backbone"] == "convnet" and saved["use_amp"] and saved["preset"] is None
    policy = EmmaPolicy.from_pretrained(checkpoint)
    assert isinstance(policy.model.ego_backbone, ConvNetBackbone) and policy.config.n_action_steps == 10

    evaluation = tmp_path / "eval"
    cmd = [console_script("lerobot-eval"), f"--policy.path={checkpoint}", "--policy.device=cpu"]
    cmd += ["--env.type=emma", "--env.task=handover_wine", "--env.episode_length=12", "--eval.n_episodes=1"]
    cmd += ["--eval.batch_size=1", f"--output_dir={evaluation}"]
    run_command(cmd, timeout=400)
    info = json.loads((evaluation / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 1 and np.isfinite(info["overall"]["avg_sum_reward"])

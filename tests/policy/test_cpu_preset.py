"""``--policy.preset=cpu``: the documented CPU configuration, trained by stock lerobot-train, run by lerobot-eval."""

from __future__ import annotations

import json
import subprocess
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
import torch

from lerobot_emma.policies.emma.configuration_emma import PRESETS, EmmaConfig, bf16_autocast_is_native
from lerobot_emma.policies.emma.modeling_emma import ConvNetBackbone, EmmaPolicy
from tests.policy.tiny import REPO_ID


def test_preset_fills_defaults_and_explicit_values_win() -> None:
    config = EmmaConfig(preset="cpu", n_layers=3, device="cpu")
    expected = {**PRESETS["cpu"], "n_layers": 3, "use_amp": bf16_autocast_is_native("cpu")}
    for name, value in expected.items():
        assert getattr(config, name) == value, name
    assert config.preset is None  # expanded: a saved config reloads to the same fields
    reloaded = EmmaConfig(**{f.name: getattr(config, f.name) for f in fields(config) if f.init})
    assert all(getattr(reloaded, f.name) == getattr(config, f.name) for f in fields(config) if f.init)
    with pytest.raises(ValueError, match="unknown EMMA preset 'gpu'"):
        EmmaConfig(preset="gpu")


def test_preset_with_a_velocity_head_keeps_its_yaw_pass_off() -> None:
    """Mobile ALOHA at the CPU scale: the preset's yaw pass turns future poses, which a velocity head has none of
    (an explicit yaw with velocity targets stays refused)."""
    config = EmmaConfig(preset="cpu", navigation_target="velocity", device="cpu")
    assert config.transfer_ego_yaw_rad == 0.0 and config.image_size == PRESETS["cpu"]["image_size"]
    with pytest.raises(ValueError, match="transfer_ego_yaw_rad"):
        EmmaConfig(navigation_target="velocity", transfer_ego_yaw_rad=0.3, transfer_inputs="shared", device="cpu")


@pytest.mark.parametrize("native", [True, False])
def test_preset_autocasts_to_bf16_only_where_bf16_is_native(monkeypatch: pytest.MonkeyPatch, native: bool) -> None:
    """An AVX2-only CPU emulates bf16: the preset's training step measured 3.0 s there against 0.2 s in fp32."""
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: False)
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: native)
    assert EmmaConfig(preset="cpu", device="cpu").use_amp is native
    assert EmmaConfig(preset="cpu", device="cuda").use_amp  # the CUDA autocast path is native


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
    assert saved["vision_backbone"] == "convnet" and saved["preset"] is None
    assert saved["use_amp"] == bf16_autocast_is_native("cpu")
    policy = EmmaPolicy.from_pretrained(checkpoint)
    assert isinstance(policy.model.ego_backbone, ConvNetBackbone) and policy.config.n_action_steps == 10

    evaluation = tmp_path / "eval"
    cmd = [console_script("lerobot-eval"), f"--policy.path={checkpoint}", "--policy.device=cpu"]
    cmd += ["--env.type=emma", "--env.task=handover_wine", "--env.episode_length=12", "--eval.n_episodes=1"]
    cmd += ["--eval.batch_size=1", f"--output_dir={evaluation}"]
    run_command(cmd, timeout=400)
    info = json.loads((evaluation / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 1 and np.isfinite(info["overall"]["avg_sum_reward"])

"""``--policy.type=emma_separate``: two models trained on their own heads, switched at run time on the phase head."""

from __future__ import annotations

import copy
import json
import subprocess
from collections.abc import Callable
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from lerobot_emma import schema
from lerobot_emma.policies.emma.configuration_emma import EmmaSeparateConfig
from lerobot_emma.policies.emma.modeling_emma import EmmaSeparatePolicy
from tests.policy.test_policy_emma import collate, make_all
from tests.policy.tiny import N_FRAMES, POLICY_SIZES

HUMAN_AND_ROBOT = [2, N_FRAMES // 2, N_FRAMES + 2, N_FRAMES + N_FRAMES // 2]


def separate_config(**overrides) -> EmmaSeparateConfig:
    return EmmaSeparateConfig(**{"device": "cpu", "dropout": 0.0, **POLICY_SIZES, **overrides})


def _grad_norm(module: torch.nn.Module) -> float:
    return sum(float(p.grad.abs().sum()) for p in module.parameters() if p.grad is not None)


def test_each_model_learns_only_from_the_heads_it_is_used_for(tiny_dataset) -> None:
    policy, pre, _, dataset = make_all(tiny_dataset[0], separate_config())
    assert isinstance(policy, EmmaSeparatePolicy)
    loss, info = policy.forward(pre(collate(dataset, HUMAN_AND_ROBOT)))
    loss.backward()
    manipulation, navigation = policy.model, policy.navigation_model
    assert _grad_norm(manipulation.joints_head) > 0 and _grad_norm(manipulation.trunk) > 0
    assert _grad_norm(navigation.nav_head) > 0 and _grad_norm(navigation.phase_head) > 0
    assert _grad_norm(navigation.ee_head) > 0 and _grad_norm(navigation.trunk) > 0
    for head in (manipulation.nav_head, manipulation.phase_head, manipulation.ee_head, navigation.joints_head):
        assert _grad_norm(head) == 0.0
    assert info["joints_loss"] > 0 and info["nav_loss"] > 0


def test_arms_follow_the_manipulation_model_and_the_base_the_navigation_model(tiny_dataset) -> None:
    policy, pre, _, dataset = make_all(tiny_dataset[0], separate_config())
    batch = pre(collate(dataset, [N_FRAMES + 2]))
    base = policy.predict_action_chunk(copy.deepcopy(batch))
    with torch.no_grad():
        policy.navigation_model.nav_head[-1].bias += 0.5  # navigation only: the phase head is untouched
    nav_moved = policy.predict_action_chunk(copy.deepcopy(batch))
    torch.testing.assert_close(nav_moved[..., :14], base[..., :14], rtol=0, atol=0)
    with torch.no_grad():
        policy.model.joints_head[-1].bias += 0.05
        policy.model.nav_head[-1].bias += 0.5  # the manipulation model's own navigation head is never read
    both_moved = policy.predict_action_chunk(copy.deepcopy(batch))
    torch.testing.assert_close(both_moved[..., 14:], nav_moved[..., 14:], rtol=0, atol=0)
    assert not torch.equal(both_moved[..., :14], nav_moved[..., :14])


def test_switching_cannot_be_turned_off() -> None:
    with pytest.raises(ValueError, match="use_phase_modulation must be true"):
        separate_config(use_phase_modulation=False)


def test_lerobot_train_saves_both_models_and_lerobot_eval_runs_them_on_push_chair(
    tiny_dataset,
    train_command: Callable[[Path, Path, int], list[str]],
    run_command: Callable[..., subprocess.CompletedProcess[str]],
    console_script: Callable[[str], str],
    tmp_path: Path,
) -> None:
    out = tmp_path / "run"
    flags = train_command(tiny_dataset[0], out, 2)
    run_command([flag.replace("--policy.type=emma", "--policy.type=emma_separate") for flag in flags], timeout=300)
    path = out / "checkpoints" / "last" / "pretrained_model"
    policy = EmmaSeparatePolicy.from_pretrained(path)
    assert policy.config.type == "emma_separate"
    saved = load_file(path / "model.safetensors")
    navigation = {k.removeprefix("navigation_model."): v for k, v in saved.items() if k.startswith("navigation_model.")}
    assert navigation, sorted(saved)[:5]
    for name, tensor in policy.navigation_model.state_dict().items():
        torch.testing.assert_close(tensor, navigation[name], rtol=0, atol=0)
    _, pre, _, dataset = make_all(tiny_dataset[0], policy.config)
    chunk = policy.predict_action_chunk(pre(collate(dataset, [N_FRAMES + 2])))
    assert chunk.shape == (1, policy.config.chunk_size, len(schema.ROBOT_COMMAND_NAMES))
    evaluation = tmp_path / "eval"
    cmd = [console_script("lerobot-eval"), f"--policy.path={path}", "--env.type=emma", "--env.task=push_chair"]
    cmd += ["--env.episode_length=8", "--env.image_size=64", "--eval.n_episodes=1", "--eval.batch_size=1"]
    run_command([*cmd, "--policy.device=cpu", f"--output_dir={evaluation}"], timeout=300)
    assert json.loads((evaluation / "eval_info.json").read_text())["overall"]["n_episodes"] == 1

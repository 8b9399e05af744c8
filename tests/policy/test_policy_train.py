"""``lerobot-train --policy.type=emma`` end to end (stock CLI, plugin auto-discovery), checkpoint reload."""

from __future__ import annotations

import json
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.datasets import LeRobotDataset
from lerobot.policies.factory import make_pre_post_processors
from safetensors.torch import load_file

from lerobot_emma import schema
from lerobot_emma.policies.emma.modeling_emma import EmmaPolicy
from lerobot_emma.policies.emma.processor_emma import EmmaSourceNormalizerStep
from lerobot_emma.policies.emma.stats import compute_source_stats, resolve_source_stats
from tests.policy.tiny import N_FRAMES, REPO_ID

RunCommand = Callable[..., subprocess.CompletedProcess[str]]


@pytest.mark.slow
def test_lerobot_train_checkpoint_reloads_offline_with_identical_outputs(
    tiny_dataset: tuple[Path, list], trained_checkpoint: Path
) -> None:
    root, ckpt = tiny_dataset[0], trained_checkpoint
    assert (ckpt / "model.safetensors").is_file() and (ckpt / "policy_preprocessor.json").is_file()
    policy = EmmaPolicy.from_pretrained(ckpt)
    assert policy.config.chunk_size == 8 and policy.config.use_phase_modulation
    # the weights are the trained ones from the file
    saved = load_file(ckpt / "model.safetensors")
    for name, tensor in policy.state_dict().items():
        torch.testing.assert_close(tensor, saved[name], rtol=0, atol=0)
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(ckpt))
    # the saved per-source statistics are the dataset's, recomputed independently here
    step = next(s for s in pre.steps if isinstance(s, EmmaSourceNormalizerStep))
    expected = resolve_source_stats(compute_source_stats(root, 8))
    for source, per_key in expected.items():
        for key, st in per_key.items():
            np.testing.assert_allclose(step.state_dict()[f"{source}.{key}.mean"].numpy(), st["mean"], rtol=1e-6)
            np.testing.assert_allclose(step.state_dict()[f"{source}.{key}.std"].numpy(), st["std"], rtol=1e-6)
    dataset = LeRobotDataset(REPO_ID, root=root)
    batch = torch.utils.data.default_collate([dataset[N_FRAMES + 3], dataset[N_FRAMES + 9]])  # robot frames
    obs = {k: v for k, v in batch.items() if k.startswith("observation.")}
    first = post(policy.select_action(pre(dict(obs))))
    again = EmmaPolicy.from_pretrained(ckpt)
    pre2, post2 = make_pre_post_processors(again.config, pretrained_path=str(ckpt))
    second = post2(again.select_action(pre2(dict(obs))))
    assert first.shape == (2, len(schema.ROBOT_COMMAND_NAMES))
    torch.testing.assert_close(first, second, rtol=0, atol=0)
    assert float(first[:, 14].abs().max()) <= 1.6 and float(first[:, 15].abs().max()) <= 1.5


@pytest.mark.slow
def test_accelerate_two_processes(
    tiny_dataset: tuple[Path, list],
    tmp_path: Path,
    console_script: Callable[[str], str],
    train_command: Callable[[Path, Path, int], list[str]],
    run_command: RunCommand,
) -> None:
    """Two DDP processes on CPU (gloo). ``accelerate launch --cpu`` alone starts a single process (simple
    launcher), so the multi-process launcher (torchrun) is requested; without GPUs it runs on CPU.

    The run takes 15-25 s here (11 runs, 6 of them beside two busy-looping processes); once in CI it hung past 400 s
    after creating the policy, so a run past 150 s is started once more, with the hung run's output tail printed.
    """
    out = tmp_path / "ddp"
    launch = [console_script("accelerate"), "launch", "--multi_gpu", "--num_processes", "2", "--num_machines", "1"]
    launch += ["--mixed_precision", "no", "--dynamo_backend", "no"]
    cmd, cpu_only = [*launch, *train_command(tiny_dataset[0], out, 2)], {"CUDA_VISIBLE_DEVICES": ""}
    try:
        proc = run_command(cmd, timeout=150, env=cpu_only)
    except pytest.fail.Exception as hung:
        if "ran past" not in str(hung):
            raise
        print(f"DDP run hung, starting it once more; the hung run:\n{hung}")
        shutil.rmtree(out, ignore_errors=True)
        proc = run_command(cmd, timeout=150, env=cpu_only)
    assert (out / "checkpoints" / "last" / "pretrained_model" / "model.safetensors").is_file()
    assert "Effective batch size: 4 x 2 = 8" in proc.stdout + proc.stderr


@pytest.mark.slow
def test_lerobot_eval_runs_the_checkpoint_in_the_sim_env(
    trained_checkpoint: Path, tmp_path: Path, console_script: Callable[[str], str], run_command: RunCommand
) -> None:
    out = tmp_path / "eval"
    cmd = [
        console_script("lerobot-eval"),
        f"--policy.path={trained_checkpoint}",
        "--env.type=emma",
        "--env.task=handover_wine",
    ]
    cmd += ["--env.episode_length=8", "--env.image_size=64", "--eval.n_episodes=2", "--eval.batch_size=1"]
    cmd += ["--policy.device=cpu", f"--output_dir={out}"]
    run_command(cmd, timeout=300)
    info = json.loads((out / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 2
    videos = [Path(p) for p in info["overall"]["video_paths"]]
    assert len(videos) == 2 and all(v.stat().st_size > 0 for v in videos)

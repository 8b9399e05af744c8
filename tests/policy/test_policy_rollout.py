"""An EMMA checkpoint in the loop on ``--robot.type=emma_sim`` through LeRobot's own deployment CLI.

LeRobot 0.6.1's ``lerobot-record`` is teleoperation-only (it refuses to start without ``--teleop.type`` and
points policy deployment to ``lerobot-rollout``), so the hardware user's path is ``lerobot-rollout
--strategy.type=episodic --policy.path=<checkpoint> --robot.type=emma``; here the same command drives the
simulated robot. A 3-step ``lerobot-train`` checkpoint is rolled out for one short episode recorded without
video compression, then LeRobot's own loader reads the dataset back and the checkpoint, reloaded here,
reproduces the first recorded command from the first recorded observation.
"""

from __future__ import annotations

import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.datasets import LeRobotDataset
from lerobot.policies.factory import make_pre_post_processors
from lerobot.utils.feature_utils import hw_to_dataset_features

from lerobot_emma import robot_observation, schema
from lerobot_emma.policies.emma.modeling_emma import EmmaPolicy
from lerobot_emma.robots.emma_sim import EmmaSim, EmmaSimConfig

IMAGE_SIZE = 32
SEED = 3
REPO_ID = "local/rollout_emma_sim"


def rollout_args(checkpoint: Path, root: Path) -> list[str]:
    """The documented ``lerobot-rollout`` command's arguments (docs/sim_rollout.md), sized for a test."""
    return [
        "--strategy.type=episodic",
        f"--policy.path={checkpoint}",
        "--robot.type=emma_sim",
        "--robot.task=handover_wine",
        f"--robot.seed={SEED}",
        f"--robot.image_size={IMAGE_SIZE}",
        "--fps=10",
        f"--dataset.repo_id={REPO_ID}",
        f"--dataset.root={root}",
        "--dataset.fps=10",
        "--dataset.num_episodes=1",
        "--dataset.episode_time_s=3",
        "--dataset.reset_time_s=0",
        "--dataset.single_task=Hand over the wine glass",
        "--dataset.video=false",
        "--dataset.push_to_hub=false",
        "--strategy.reset_to_initial_position=false",
        "--return_to_initial_position=false",
        "--play_sounds=false",
        "--device=cpu",
    ]


@pytest.mark.slow
def test_lerobot_rollout_runs_an_emma_checkpoint_on_the_sim_robot(
    trained_checkpoint: Path,
    tmp_path: Path,
    console_script: Callable[[str], str],
    run_command: Callable[..., subprocess.CompletedProcess[str]],
) -> None:
    root = tmp_path / "rollout"
    proc = run_command([console_script("lerobot-rollout"), *rollout_args(trained_checkpoint, root)], timeout=240)
    assert "Rollout finished" in proc.stdout + proc.stderr

    ds = LeRobotDataset(REPO_ID, root=root)
    assert ds.num_episodes == 1 and ds.meta.robot_type == EmmaSim.name
    assert 2 <= ds.num_frames <= 31  # at most 3 s at 10 fps

    # The dataset holds exactly the sim robot's features as LeRobot maps them (flat 66-D state, three cameras).
    sim_cfg = EmmaSimConfig(task="handover_wine", seed=SEED, image_size=IMAGE_SIZE, calibration_dir=tmp_path / "cal")
    sim = EmmaSim(sim_cfg)
    expected = hw_to_dataset_features(sim.observation_features, "observation", use_video=False)
    for key, feature in expected.items():
        assert ds.features[key]["shape"] == feature["shape"], key
    assert tuple(ds.features["observation.state"]["names"]) == robot_observation.ROBOT_STATE_NAMES
    assert tuple(ds.features["action"]["names"]) == schema.ROBOT_COMMAND_NAMES

    # Frame 0 is the sim's seeded reset observation, read here from an independently built sim robot.
    sim.connect()
    try:
        reset = sim.get_observation()
    finally:
        sim.disconnect()
    first = ds[0]
    np.testing.assert_allclose(
        first["observation.state"].numpy(), [reset[n] for n in robot_observation.ROBOT_STATE_NAMES], rtol=0, atol=1e-5
    )
    np.testing.assert_array_equal(
        (first["observation.images.ego"].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8), reset["ego"]
    )

    # The recorded commands are the checkpoint's: reloaded here, it maps observation 0 to command 0.
    policy = EmmaPolicy.from_pretrained(trained_checkpoint)
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(trained_checkpoint))
    obs = {k: v.unsqueeze(0) for k, v in first.items() if k.startswith("observation.")}
    with torch.inference_mode():
        command = post(policy.select_action(pre(obs)))[0]
    torch.testing.assert_close(command, first["action"], rtol=1e-4, atol=1e-4)

    actions = torch.stack([ds[i]["action"] for i in range(ds.num_frames)])
    assert actions.shape == (ds.num_frames, len(schema.ROBOT_COMMAND_NAMES)) and torch.isfinite(actions).all()
    assert float(actions[:, 14].abs().max()) <= 1.6 and float(actions[:, 15].abs().max()) <= 1.5
    # The sim robot executed them: its joints and odometry (in the recorded state) left the reset state.
    split = robot_observation.split_robot_state(ds[ds.num_frames - 1]["observation.state"].numpy())
    reset_split = robot_observation.split_robot_state(first["observation.state"].numpy())
    for key in (schema.OBS_STATE, schema.OBS_BASE_POSE):
        assert np.abs(split[key] - reset_split[key]).max() > 1e-4, key

"""The converted navigation labels drive the robot: a human episode's retargeted (v, omega), replayed on the
simulated TRACER base from the same start, ends where the retargeted path ends (issue "EMMA learns", item c)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from lerobot_emma import schema
from lerobot_emma.datasets.human import HumanConvertConfig, build_human_episode
from lerobot_emma.envs.env import EmmaEnv
from lerobot_emma.envs.sim import READY_JOINTS
from lerobot_emma.geometry import wrap_angle
from lerobot_emma.human_sim.config import HumanDemoConfig
from lerobot_emma.human_sim.recorder import record_episode

A = schema.ACTION_SLICES


@pytest.mark.parametrize("seed", [0, 7])
def test_replaying_retargeted_commands_reaches_the_retargeted_end(tmp_path: Path, seed: int) -> None:
    recording = tmp_path / "rec"
    record_episode(recording, "handover_wine", seed, HumanDemoConfig(image_size=32))
    episode = build_human_episode(recording, HumanConvertConfig(image_height=32, image_width=32))
    action = episode.arrays[schema.ACTION]
    poses, commands = action[:, A["base_pose"]], action[:, A["base_command"]]
    travelled = float(np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1).sum())
    assert travelled > 3.0  # the person walks to the recipient: a real navigation segment

    env = EmmaEnv("handover_wine", render_cameras=False)
    env.reset(seed=seed)
    env.sim.reset(base_pose=tuple(poses[0]))
    for v, omega in commands[:-1]:  # the command of frame t moves the base from pose t to pose t + 1
        env.sim.apply(np.concatenate([READY_JOINTS, [v, omega]]))
    end = env.sim.base_pose()
    env.close()
    assert float(np.linalg.norm(end[:2] - poses[-1, :2])) < 0.25
    assert abs(float(wrap_angle(end[2] - poses[-1, 2]))) < math.radians(15.0)

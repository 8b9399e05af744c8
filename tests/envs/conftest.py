"""Fixtures of the simulation tests: a physics-only EMMA env and the command that holds the robot still."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from lerobot_emma.envs.env import EmmaEnv
from lerobot_emma.envs.sim import READY_JOINTS


@pytest.fixture(scope="module")
def physics_env() -> Iterator[EmmaEnv]:
    """The handover task without camera rendering (physics, observations, success stages), one per module."""
    env = EmmaEnv("handover_wine", render_cameras=False)
    yield env
    env.close()


@pytest.fixture
def hold_command() -> np.ndarray:
    """The 16-D command holding the ready pose: 14 ready joints, base linear and angular velocity zero."""
    return np.concatenate([READY_JOINTS, [0.0, 0.0]])

"""The ``emma_sim`` LeRobot ``Robot``: the MuJoCo EMMA env behind exactly the hardware robot's features.

Observations and actions use :func:`lerobot_emma.robot_observation.robot_observation_features` /
:func:`~lerobot_emma.robot_observation.robot_action_features`, like the hardware ``emma`` robot, and the
non-image values come from the same :class:`~lerobot_emma.robot_observation.RobotObservationBuilder` (through the
env). The running simulation is registered under ``config.sim_id`` in :data:`ACTIVE_SIMS` so that the
``emma_expert`` teleoperator can script the same scene.
"""

from __future__ import annotations

import logging
import time
from functools import cached_property

import numpy as np
from lerobot.robots import Robot

from lerobot_emma import robot_observation, schema
from lerobot_emma.embodiment import rig
from lerobot_emma.robot_command import COMMAND_LOWER, COMMAND_UPPER, check_command
from lerobot_emma.robots.emma_sim.config_emma_sim import EmmaSimConfig

__all__ = ["ACTIVE_SIMS", "EmmaSim"]

logger = logging.getLogger(__name__)

#: Command dims the DART perturbation moves: the 12 arm joints (not the grippers, not the base).
PERTURBED_JOINTS = np.array([i for i, name in enumerate(schema.ROBOT_COMMAND_NAMES[:14]) if "gripper" not in name])

#: Connected simulated robots by ``sim_id`` (the scripted teleoperator looks its scene up here).
ACTIVE_SIMS: dict[str, EmmaSim] = {}


class EmmaSim(Robot):
    """Simulated EMMA robot: three cameras, 14 joints, unicycle base; a new seeded scene per episode."""

    config_class = EmmaSimConfig
    name = "emma_sim"

    def __init__(self, config: EmmaSimConfig):
        super().__init__(config)
        self.config = config
        self.env = None
        self.episode_index = -1
        self._episode_start: float | None = None  # wall time of the episode's first observation
        self.cameras = {name: name for name in rig.CAMERA_NAMES}  # MuJoCo camera names (lerobot-record counts them)

    @cached_property
    def observation_features(self) -> dict:
        return robot_observation.robot_observation_features((self.config.image_size, self.config.image_size, 3))

    @cached_property
    def action_features(self) -> dict:
        return robot_observation.robot_action_features()

    @property
    def is_connected(self) -> bool:
        return self.env is not None

    @property
    def is_calibrated(self) -> bool:
        return True

    def calibrate(self) -> None:
        """Nothing to calibrate in simulation."""

    def configure(self) -> None:
        """Nothing to configure in simulation."""

    def connect(self, calibrate: bool = True) -> None:
        """Build the scene and start the first episode."""
        if self.is_connected:
            raise RuntimeError(f"{self} is already connected")
        from lerobot_emma.envs.env import EmmaEnv

        self.env = EmmaEnv(
            self.config.task, static=self.config.static, image_size=self.config.image_size, fps=self.config.fps
        )
        ACTIVE_SIMS[self.config.sim_id] = self
        self.new_episode()

    def new_episode(self) -> None:
        """Reset the scene with the next seed."""
        self.episode_index += 1
        seed = self.config.seed + self.episode_index
        half = np.asarray(self.config.base_start_noise, dtype=float)
        offset = np.random.default_rng([seed, 0xBA5E]).uniform(-half, half) if half.any() else None
        self.obs, self.info = self.env.reset(seed=seed, options={"base_offset": offset})
        self._episode_start = None
        self._done_logged = False
        self._noise_rng = np.random.default_rng([self.config.seed + self.episode_index, 0xDA27])
        self._noise = np.zeros(len(PERTURBED_JOINTS))
        logger.info("emma_sim: episode %d (seed %d)", self.episode_index, self.config.seed + self.episode_index)

    def get_observation(self) -> dict:
        if not self.is_connected:
            raise RuntimeError(f"{self} is not connected")
        episode_s = self.config.episode_time_s + self.config.reset_time_s
        now = time.perf_counter()
        if (
            self.config.wall_clock_episodes
            and self._episode_start is not None
            and now - self._episode_start >= episode_s
        ):
            self.new_episode()
        if self._episode_start is None:  # counted from the first observation: lerobot-record's episode timer starts
            self._episode_start = now  # after connect() (a clock from the reset ended its first episode early)
        flat = {}
        for key, names in robot_observation.STATE_LAYOUT:
            raw = self.obs["agent_pos"] if key == schema.OBS_STATE else self.obs[key.removeprefix("observation.")]
            flat.update(zip(names, np.asarray(raw, dtype=np.float64).reshape(-1).tolist(), strict=True))
        for cam in rig.CAMERA_NAMES:
            flat[cam] = self.obs["pixels"][cam]
        return flat

    def send_action(self, action: dict) -> dict:
        if not self.is_connected:
            raise RuntimeError(f"{self} is not connected")
        missing = [k for k in schema.ROBOT_COMMAND_NAMES if k not in action]
        if missing:
            raise KeyError(f"emma_sim action lacks {missing}; expected keys {schema.ROBOT_COMMAND_NAMES}")
        command = np.array([float(action[k]) for k in schema.ROBOT_COMMAND_NAMES])
        if self.config.joint_noise_rad > 0:
            command = self._perturbed(command)
        applied = self.env.sim.apply(command)
        status = self.env.task_def.update()
        self.obs = self.env._observation()
        self.info = self.env._info()
        if status.done and not self._done_logged:
            self._done_logged = True
            logger.info(
                "emma_sim: episode %d: %s, stage %s", self.episode_index, status.failure or "success", status.stage
            )
        return dict(zip(schema.ROBOT_COMMAND_NAMES, applied.tolist(), strict=True))

    def _perturbed(self, command: np.ndarray) -> np.ndarray:
        """``command`` with the next step of the episode's Ornstein-Uhlenbeck noise on its arm joints (DART).

        The command is checked first, so a command the robot would reject is still rejected, unperturbed.
        """
        out = check_command(command)
        decay = np.exp(-1.0 / (self.config.fps * self.config.joint_noise_time_s))
        fresh = self._noise_rng.normal(0.0, self.config.joint_noise_rad, len(PERTURBED_JOINTS))
        self._noise = decay * self._noise + np.sqrt(1.0 - decay**2) * fresh
        lower, upper = COMMAND_LOWER[PERTURBED_JOINTS], COMMAND_UPPER[PERTURBED_JOINTS]
        out[PERTURBED_JOINTS] = np.clip(out[PERTURBED_JOINTS] + self._noise, lower, upper)
        return out

    def disconnect(self) -> None:
        if not self.is_connected:
            raise RuntimeError(f"{self} is not connected")
        self.env.close()
        self.env = None
        if ACTIVE_SIMS.get(self.config.sim_id) is self:
            del ACTIVE_SIMS[self.config.sim_id]

"""The ``emma_expert`` teleoperator: :class:`lerobot_emma.envs.expert.ScriptedExpert` behind LeRobot's API.

It scripts the scene of the connected ``emma_sim`` robot with the same ``sim_id`` (looked up when the first
action is asked for, since ``lerobot-record`` connects the teleoperator before the robot) and restarts its
script whenever the robot starts a new episode.
"""

from __future__ import annotations

from functools import cached_property

from lerobot.teleoperators.teleoperator import Teleoperator

from lerobot_emma import robot_observation, schema
from lerobot_emma.teleoperators.emma_expert.config_emma_expert import EmmaExpertConfig

__all__ = ["EmmaExpert"]


class EmmaExpert(Teleoperator):
    """Scripted expert producing the 16-D robot command for the simulated robot."""

    config_class = EmmaExpertConfig
    name = "emma_expert"

    def __init__(self, config: EmmaExpertConfig):
        super().__init__(config)
        self.config = config
        self._connected = False
        self._expert = None
        self._episode = None

    @cached_property
    def action_features(self) -> dict:
        return robot_observation.robot_action_features()

    @cached_property
    def feedback_features(self) -> dict:
        return {}

    @property
    def is_connected(self) -> bool:
        return self._connected

    @property
    def is_calibrated(self) -> bool:
        return True

    def connect(self, calibrate: bool = True) -> None:
        self._connected = True

    def calibrate(self) -> None:
        """Nothing to calibrate."""

    def configure(self) -> None:
        """Nothing to configure."""

    def _robot(self):
        from lerobot_emma.robots.emma_sim import ACTIVE_SIMS

        robot = ACTIVE_SIMS.get(self.config.sim_id)
        if robot is None:
            raise RuntimeError(
                f"emma_expert: no connected emma_sim robot with sim_id={self.config.sim_id!r} "
                "(use --robot.type=emma_sim with the same --robot.sim_id)"
            )
        return robot

    def get_action(self) -> dict[str, float]:
        if not self._connected:
            raise RuntimeError(f"{self} is not connected")
        from lerobot_emma.envs.expert import ScriptedExpert

        robot = self._robot()
        if self._expert is None or self._episode != robot.episode_index or self._expert.sim is not robot.env.sim:
            self._expert = ScriptedExpert(robot.env.task_def, robot.env.sim, self.config.mode)
            self._episode = robot.episode_index
        command = self._expert.act()
        return dict(zip(schema.ROBOT_COMMAND_NAMES, command.tolist(), strict=True))

    def send_feedback(self, feedback: dict) -> None:
        """The scripted expert takes no feedback."""

    def disconnect(self) -> None:
        self._connected = False
        self._expert = None

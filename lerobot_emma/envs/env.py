"""Gymnasium env of the EMMA tasks (``--env.type=emma``): robot-frame observations exactly as the schema's.

Observation dict (LeRobot's ``preprocess_observation`` maps each key to the schema feature named on the
right, so a policy trained on converted data sees the same keys at eval):

=============================  =============================================  =============================
key                            content                                        policy feature
=============================  =============================================  =============================
``pixels/ego``, ``pixels/wrist_left``, ``pixels/wrist_right``  uint8 HWC      ``observation.images.<name>``
``agent_pos`` (14)             joints (rad) + gripper opening [0, 1]          ``observation.state``
``ee_pos`` (6)                 gripper xyz L, R by FK in the ego camera frame ``observation.ee_pos``
``waypoints`` (3 K_h)          odometry waypoint history, ego frame at t      ``observation.waypoints``
``camera_pose`` (7)            ego camera in the odometry world, xyz + xyzw   ``observation.camera_pose``
``base_pose`` (3)              odometry (x, y, heading)                       ``observation.base_pose``
``embodiment`` (1), ``valid`` (5)  robot id, validity flags                   ``observation.embodiment`` / ``.valid``
=============================  =============================================  =============================

All non-image observations come from :class:`lerobot_emma.robot_observation.RobotObservationBuilder` (the robots'
and converters' implementation). Action: the 16-D robot command (``schema.ROBOT_COMMAND_NAMES``), checked by
:func:`lerobot_emma.robot_command.check_command` as on the robots: a rejected command ends the episode as a
failure, :data:`REJECTED_COMMAND`.
``info``: ``is_success``, ``stage`` (current subtask), ``stages_reached``, ``stage_names``, ``failure``.
``lerobot-eval`` keeps only ``is_success`` and the rewards, so a terminated episode also logs how it ended
(:data:`OUTCOME_LOG`: seed, ``success`` or the failure reason, stage); an episode without that line timed out. A
collision also logs the robot geom and the world geom that touched (:data:`COLLISION_LOG`).
"""

from __future__ import annotations

import dataclasses
import logging
import math

import gymnasium as gym
import mujoco
import numpy as np

from lerobot_emma import schema
from lerobot_emma.embodiment.base import MAX_ANGULAR_VELOCITY, MAX_LINEAR_VELOCITY
from lerobot_emma.embodiment.rig import CAMERA_NAMES
from lerobot_emma.envs import scene
from lerobot_emma.envs.sim import READY_JOINTS, EmmaSimulation
from lerobot_emma.envs.tasks import Task, TaskStatus, make_task
from lerobot_emma.geometry import se2_compose
from lerobot_emma.robot_command import CommandRejected
from lerobot_emma.robot_observation import RobotObservationBuilder

__all__ = ["COLLISION_LOG", "OBS_KEY_TO_FEATURE", "OUTCOME_LOG", "EmmaEnv", "apply_layout"]

logger = logging.getLogger(__name__)

#: Logged when an episode terminates, with its reset seed, ``success`` or the failure reason, and the stage.
OUTCOME_LOG = "emma env: episode on seed %s ended: %s at stage %s"
#: Logged after :data:`OUTCOME_LOG` when an episode ends in a collision: its seed, the robot geom and the world geom.
COLLISION_LOG = "emma env: episode on seed %s collided: %s touched %s"
#: Failure reason of an episode whose policy sent a command ``robot_command.check_command`` rejects.
REJECTED_COMMAND = "rejected_command"

#: Raw env observation key -> the schema feature LeRobot maps it to.
OBS_KEY_TO_FEATURE: dict[str, str] = {
    **{f"pixels/{c}": f"observation.images.{c}" for c in CAMERA_NAMES},
    "agent_pos": schema.OBS_STATE,
    "ee_pos": schema.OBS_EE_POS,
    "waypoints": schema.OBS_WAYPOINTS,
    "camera_pose": schema.OBS_CAMERA_POSE,
    "base_pose": schema.OBS_BASE_POSE,
    "embodiment": schema.OBS_EMBODIMENT,
    "valid": schema.OBS_VALID,
}
_VECTOR_KEYS = {k: v for k, v in OBS_KEY_TO_FEATURE.items() if not k.startswith("pixels/")}


def apply_layout(model: mujoco.MjModel, data: mujoco.MjData, layout: scene.SceneLayout) -> None:
    """Move the tables, mats, oven, free objects and person of a compiled scene to a layout (after ``mj_resetData``)."""
    for name, (x, y) in layout.tables.items():
        model.body_pos[model.body(name).id][:2] = (x, y)
    if layout.oven is not None:
        model.body_pos[model.body("oven").id][:2] = layout.oven
    for name, (x, y) in layout.mats.items():
        model.body_pos[model.body(name).id][:2] = (x, y)
    for name, (x, y, yaw) in layout.objects.items():
        adr = model.joint(f"{name}_joint").qposadr[0]
        z = model.qpos0[adr + 2]
        data.qpos[adr : adr + 7] = (x, y, z, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    if layout.person is not None:
        x, y, yaw = layout.person
        mocap = model.body("person").mocapid[0]
        data.mocap_pos[mocap] = (x, y, 0.0)
        data.mocap_quat[mocap] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        for side in ("right", "left"):
            pos, quat = scene.person_hand_pose(layout.person, side)
            hid = model.body(f"person_{side}_hand").mocapid[0]
            data.mocap_pos[hid], data.mocap_quat[hid] = pos, quat


class EmmaEnv(gym.Env):
    """One EMMA task in MuJoCo with LeRobot-style observations; seeds randomize the layout."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": schema.FPS}

    def __init__(
        self,
        task: str = "handover_wine",
        static: bool = False,
        image_size: int = schema.IMAGE_SHAPE[0],
        render_cameras: bool = True,
        render_mode: str | None = "rgb_array",
        fps: int = schema.FPS,
    ):
        super().__init__()
        # ``task`` is the name, as LeRobot's envs have it: lerobot-eval's async envs fetch it from their worker
        # processes (pickled), which the Task, holding the simulator and its renderer, cannot be.
        self.task = task
        self.task_def: Task = make_task(task, static=static)
        self.task_description = self.task_def.description
        self.render_mode = render_mode
        self.image_shape = (image_size, image_size, 3)
        self.fps = fps
        self._rng = np.random.default_rng()
        self._layout = self.task_def.sample_layout(np.random.default_rng(0))
        model = scene.build_scene_model(self._layout)
        self.sim = EmmaSimulation(model, fps=fps, image_shape=self.image_shape, render=render_cameras)
        self.builder = RobotObservationBuilder()
        img = gym.spaces.Box(0, 255, self.image_shape, dtype=np.uint8)
        self.observation_space = gym.spaces.Dict(
            {
                "pixels": gym.spaces.Dict({c: img for c in CAMERA_NAMES}),
                **{
                    k: gym.spaces.Box(-np.inf, np.inf, (len(schema.emma_features()[f]["names"]),), dtype=np.float32)
                    for k, f in _VECTOR_KEYS.items()
                },
            }
        )
        lo = np.full(len(schema.ROBOT_COMMAND_NAMES), -np.pi, dtype=np.float32)
        hi = -lo
        lo[[6, 13]], hi[[6, 13]] = 0.0, 1.0
        lo[14:], hi[14:] = (-MAX_LINEAR_VELOCITY, -MAX_ANGULAR_VELOCITY), (MAX_LINEAR_VELOCITY, MAX_ANGULAR_VELOCITY)
        self.action_space = gym.spaces.Box(lo, hi, dtype=np.float32)
        self.status: TaskStatus | None = None
        self._episode_seed: int | None = None

    # ---------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """A new episode of the task on ``seed``; ``options={"base_offset": (dx, dy, dyaw)}`` starts the base that far
        from the scene's start pose (in that pose's frame), the rest of the scene as the seed draws it."""
        super().reset(seed=seed)
        self._episode_seed = seed
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._layout = self.task_def.sample_layout(self._rng)
        offset = (options or {}).get("base_offset")
        if offset is not None:
            if np.shape(offset) != (3,) or not np.all(np.isfinite(offset)):
                raise ValueError(f"reset option base_offset must be finite (dx, dy, dyaw), got {offset!r}")
            robot = tuple(float(v) for v in se2_compose(np.asarray(self._layout.robot), np.asarray(offset)))
            self._layout = dataclasses.replace(self._layout, robot=robot)
        m, d = self.sim.model, self.sim.data
        self.sim.reset(self._layout.robot, READY_JOINTS)
        apply_layout(m, d, self._layout)
        mujoco.mj_forward(m, d)
        self.status = self.task_def.reset(self.sim)
        # The task's start state, then objects settle under the servos' hold (not recorded).
        hold = np.concatenate([self.task_def.arrange(self.sim), [0.0, 0.0]])
        for _ in range(5):
            self.sim.apply(hold)
        self.sim.time_step = 0
        self.status = self.task_def.reset(self.sim)
        self.builder.reset()
        return self._observation(), self._info()

    def step(self, action: np.ndarray):
        was_done = self.status is not None and self.status.done
        try:
            self.sim.apply(np.asarray(action, dtype=np.float64))
            status = self.task_def.update()
        except CommandRejected as exc:  # a faulty policy ends its episode as a failure of its own kind
            status = self.status
            if not status.done:
                status.failure = REJECTED_COMMAND
                logger.warning("seed %s: %s", self._episode_seed, exc)
        terminated = status.done
        if terminated and not was_done:
            logger.info(OUTCOME_LOG, self._episode_seed, status.failure or "success", status.stage)
            if "collision" in status.info:
                logger.info(COLLISION_LOG, self._episode_seed, *status.info["collision"])
        reward = float(status.reached) / len(status.stages)
        return self._observation(), reward, terminated, False, self._info()

    def render(self) -> np.ndarray:
        """A third-person frame (``overview`` camera) for videos."""
        return self.sim.render_view("overview", 240, 320)

    def close(self) -> None:
        self.sim.close()

    # ---------------------------------------------------------------- helpers
    def robot_observation(self) -> dict[str, np.ndarray]:
        """The schema's robot observation keys (float32) from joint readings and odometry."""
        return self.builder(self.sim.joints(), self.sim.base_pose())

    def _observation(self) -> dict:
        obs = self.robot_observation()
        out = {"pixels": self.sim.render_cameras(CAMERA_NAMES)}
        for key, feature in _VECTOR_KEYS.items():
            out[key] = obs[feature]
        return out

    def _info(self) -> dict:
        st = self.status
        assert st is not None
        return {
            "is_success": st.success,
            "stage": st.stage,
            "stages_reached": st.reached,
            "stage_names": st.stages,
            "failure": st.failure or "",
        }

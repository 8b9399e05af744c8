"""The EMMA MuJoCo simulation core shared by the gym env (``env.py``) and the ``emma_sim`` robot.

:class:`EmmaSimulation` owns one compiled scene and executes the 16-D robot command (``schema.ROBOT_COMMAND_NAMES``):
14 joint targets (arm joints in rad to the position servos, grippers as a normalized opening in [0, 1]
mapped to the finger servo with ``viperx.gripper_finger_position_from_opening``) and the base (v, omega) as a
unicycle, clamped to |v| <= 1.6 m/s and |omega| <= 1.5 rad/s. The base joints are driven kinematically: each
physics substep sets the planar joints' velocity (and integrates the pose exactly), so the base cannot slip
sideways, yet its geoms collide with the world and collisions are detected by the task.

Readings are what the hardware robot reads: 14 joints (arm joints in rad, gripper opening from the finger
position) and the base odometry pose (x, y, heading). Cameras render headless (``MUJOCO_GL=egl``) with the
scene's shadows and multisampling off.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from lerobot_emma import schema
from lerobot_emma.embodiment import viperx as vx
from lerobot_emma.embodiment.rig import CAMERA_NAMES
from lerobot_emma.envs import mjcf
from lerobot_emma.robot_command import check_command

__all__ = ["READY_JOINTS", "EmmaSimulation"]

#: Arm "ready" pose: grippers raised in front of the chassis, horizontal, above table height.
READY_ARM = np.array([0.0, -0.449, 1.291, 0.0, -0.844, 0.0])
READY_JOINTS = np.concatenate([READY_ARM, [1.0], READY_ARM, [1.0]])


class EmmaSimulation:
    """One MuJoCo scene with the EMMA robot: command execution, readings, cameras and contacts."""

    def __init__(
        self,
        model: mujoco.MjModel,
        fps: int = schema.FPS,
        image_shape: tuple[int, int, int] = schema.IMAGE_SHAPE,
        render: bool = True,
    ):
        self.model = model
        self.data = mujoco.MjData(model)
        self.fps = fps
        self.n_substeps = max(1, round(1.0 / (fps * model.opt.timestep)))
        self.model.opt.timestep = 1.0 / (fps * self.n_substeps)
        self.image_shape = tuple(image_shape)
        self.render_enabled = render
        self._renderer: mujoco.Renderer | None = None
        self._view_renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        self._base_qpos = np.array([model.joint(n).qposadr[0] for n in mjcf.BASE_JOINT_NAMES])
        self._base_qvel = np.array([model.joint(n).dofadr[0] for n in mjcf.BASE_JOINT_NAMES])
        self._arm_qpos = {
            side: np.array([model.joint(f"{side}_{n}").qposadr[0] for n in vx.ARM_JOINT_NAMES]) for side in schema.SIDES
        }
        self._finger_qpos = {
            side: (model.joint(f"{side}_left_finger").qposadr[0], model.joint(f"{side}_right_finger").qposadr[0])
            for side in schema.SIDES
        }
        self._ctrl = np.array([model.actuator(n).id for n in mjcf.robot_actuator_names()])
        robot_bodies = set(_subtree_bodies(model, model.body("base").id))
        self.robot_geoms = np.array([model.geom_bodyid[g] in robot_bodies for g in range(model.ngeom)])
        self._pads = {
            side: (model.geom(f"{side}_left_finger_pad").id, model.geom(f"{side}_right_finger_pad").id)
            for side in schema.SIDES
        }
        self._stamp = 0  # bumped at every physics change, keys the contact cache
        self._contacts_at = -1
        self._contacts = np.zeros((0, 2), dtype=int)
        self.time_step = 0

    # ------------------------------------------------------------------ state
    def reset(self, base_pose: tuple[float, float, float], joints: np.ndarray = READY_JOINTS) -> None:
        """Reset physics to the model's default object poses, the robot at ``base_pose`` with ``joints``."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._base_qpos] = base_pose
        self.set_joints(joints)
        self.data.ctrl[self._ctrl] = self._ctrl_from_joints(np.asarray(joints, dtype=np.float64))
        mujoco.mj_forward(self.model, self.data)
        self._stamp += 1
        self.time_step = 0

    def set_joints(self, joints: np.ndarray) -> None:
        """Place the arms (qpos) at 14 joint readings; used at reset only."""
        joints = np.asarray(joints, dtype=np.float64)
        for k, side in enumerate(schema.SIDES):
            q = joints[7 * k : 7 * k + 7]
            self.data.qpos[self._arm_qpos[side]] = q[:6]
            finger = float(vx.gripper_finger_position_from_opening(q[6]))
            left, right = self._finger_qpos[side]
            self.data.qpos[left], self.data.qpos[right] = finger, -finger

    def joints(self) -> np.ndarray:
        """14 joint readings: per arm 6 joints (rad) and the gripper opening in [0, 1]."""
        out = []
        for side in schema.SIDES:
            out.extend(self.data.qpos[self._arm_qpos[side]])
            out.append(float(vx.gripper_opening_from_finger_position(self.data.qpos[self._finger_qpos[side][0]])))
        return np.array(out)

    def commanded_joints(self) -> np.ndarray:
        """The 14 joint targets the servos hold now (grippers as openings): what a command continues from."""
        joints = self.data.ctrl[self._ctrl].copy()
        for i in schema.GRIPPER_INDICES:
            joints[i] = vx.gripper_opening_from_finger_position(joints[i])
        return joints

    def base_pose(self) -> np.ndarray:
        """Odometry pose (x, y, heading) of the base."""
        return self.data.qpos[self._base_qpos].copy()

    # ------------------------------------------------------------------ command
    @staticmethod
    def _ctrl_from_joints(joints: np.ndarray) -> np.ndarray:
        ctrl = joints.copy()
        for i in schema.GRIPPER_INDICES:
            ctrl[i] = vx.gripper_finger_position_from_opening(joints[i])
        return ctrl

    def apply(self, command: np.ndarray) -> np.ndarray:
        """Execute one control period of a 16-D command; returns the command actually applied (clamped).

        :func:`lerobot_emma.robot_command.check_command` decides: a rejected command raises ``CommandRejected``
        before anything moves.
        """
        command = check_command(command)
        joints, (v, omega) = command[:14], command[14:]
        self.data.ctrl[self._ctrl] = self._ctrl_from_joints(joints)
        dt = self.model.opt.timestep
        for _ in range(self.n_substeps):
            x, y, th = self.data.qpos[self._base_qpos]
            # Exact unicycle integration over the substep (arc), then the velocity for the dynamics.
            if abs(omega) > 1e-9:
                nth = th + omega * dt
                nx = x + v / omega * (math.sin(nth) - math.sin(th))
                ny = y - v / omega * (math.cos(nth) - math.cos(th))
            else:
                nth, nx, ny = th, x + v * dt * math.cos(th), y + v * dt * math.sin(th)
            self.data.qvel[self._base_qvel] = (v * math.cos(th), v * math.sin(th), omega)
            mujoco.mj_step(self.model, self.data)
            self.data.qpos[self._base_qpos] = (nx, ny, nth)
        mujoco.mj_forward(self.model, self.data)
        self._stamp += 1
        self.time_step += 1
        return np.concatenate([joints, [v, omega]])

    # ------------------------------------------------------------------ sensing
    def render_cameras(self, cameras: tuple[str, ...] = CAMERA_NAMES) -> dict[str, np.ndarray]:
        """uint8 HWC images of the named cameras (zeros when rendering is off)."""
        h, w, _ = self.image_shape
        if not self.render_enabled:
            return {name: np.zeros(self.image_shape, dtype=np.uint8) for name in cameras}
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, h, w)
        out = {}
        for name in cameras:
            self._renderer.update_scene(self.data, camera=name)
            out[name] = self._renderer.render().copy()
        return out

    def render_view(self, camera: str = "overview", height: int = 240, width: int = 320) -> np.ndarray:
        """One uint8 frame of any camera at any size (for videos); one renderer per size, kept until close.

        Creating a renderer costs ~0.1 s (an OpenGL context), more than 20 frames: ``lerobot-eval`` calls
        this every step while it records an episode video.
        """
        renderer = self._view_renderers.get((height, width))
        if renderer is None:
            renderer = self._view_renderers[(height, width)] = mujoco.Renderer(self.model, height, width)
        renderer.update_scene(self.data, camera=camera)
        return renderer.render().copy()

    def contacts(self) -> np.ndarray:
        """(ncon, 2) geom ids of the active contacts (cached until the next physics step)."""
        if self._contacts_at != self._stamp:
            n = self.data.ncon
            self._contacts = np.stack([self.data.contact.geom1[:n], self.data.contact.geom2[:n]], axis=1).astype(int)
            self._contacts_at = self._stamp
        return self._contacts

    def robot_world_contacts(self, allowed_geoms: set[int]) -> list[tuple[str, str]]:
        """(robot geom, world geom) names of contacts between the robot and world geoms not in ``allowed_geoms``."""
        out = []
        pairs = self.contacts()
        mixed = pairs[self.robot_geoms[pairs[:, 0]] != self.robot_geoms[pairs[:, 1]]]
        for g1, g2 in mixed:
            robot_g, world_g = (g1, g2) if self.robot_geoms[g1] else (g2, g1)
            if int(world_g) in allowed_geoms:
                continue
            out.append((self.model.geom(int(robot_g)).name, self.model.geom(int(world_g)).name))
        return out

    def pad_contact(self, side: str, geoms: set[int]) -> tuple[bool, bool]:
        """Whether the (left pad, right pad) of arm ``side`` touch any of ``geoms``."""
        left_pad, right_pad = self._pads[side]
        pairs = self.contacts()
        if not len(pairs):
            return False, False
        other = np.isin(pairs, list(geoms))
        touch_l = bool(
            ((pairs[:, 0] == left_pad) & other[:, 1]).any() or ((pairs[:, 1] == left_pad) & other[:, 0]).any()
        )
        touch_r = bool(
            ((pairs[:, 0] == right_pad) & other[:, 1]).any() or ((pairs[:, 1] == right_pad) & other[:, 0]).any()
        )
        return touch_l, touch_r

    def close(self) -> None:
        """Release the renderers."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        for renderer in self._view_renderers.values():
            renderer.close()
        self._view_renderers.clear()


def _subtree_bodies(model: mujoco.MjModel, root: int) -> list[int]:
    return [b for b in range(model.nbody) if _is_descendant(model, b, root)]


def _is_descendant(model: mujoco.MjModel, body: int, root: int) -> bool:
    while body != 0:
        if body == root:
            return True
        body = model.body_parentid[body]
    return root == 0

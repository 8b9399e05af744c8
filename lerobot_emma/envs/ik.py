"""Arm inverse kinematics through ``mink`` on the generated ViperX model (used by the scripted expert).

One standalone arm model (``mjcf.viperx_arm_mjcf``, ``base_link`` at the origin) serves both arms: a target
in the robot ``base`` frame is moved into the arm's ``base_link`` frame with the rig's mount transform, and
mink's differential IK (a ``FrameTask`` on the ``ee`` site = ``ee_gripper_link``, a light ``PostureTask``,
``ConfigurationLimit``) is iterated to convergence.
"""

from __future__ import annotations

import mink
import mujoco
import numpy as np

from lerobot_emma.embodiment import rig as rig_lib
from lerobot_emma.embodiment import viperx as vx
from lerobot_emma.envs import mjcf

__all__ = [
    "GRASP_DEPTH",
    "GRASP_PITCH",
    "SIDE_GRASP",
    "ArmIK",
    "default_arm_ik",
    "pitched_grasp",
    "rot_x",
    "rot_y",
    "rot_z",
]

SIDE_GRASP = np.diag([1.0, -1.0, -1.0])  # ee x forward (approach), fingers closing along base y, horizontal
GRASP_DEPTH = 0.015  # m the gripper reaches past a grasp point: the object sits mid-pad (ee is near the tips)
GRASP_PITCH = np.radians(55.0)  # pitch of the table-top grasps
_IK: list[ArmIK] = []


def rot_x(a: float) -> np.ndarray:
    """Rotation about x by ``a`` rad."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """Rotation about y by ``a`` rad."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a: float) -> np.ndarray:
    """Rotation about z by ``a`` rad."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def pitched_grasp(yaw: float, pitch: float = GRASP_PITCH) -> np.ndarray:
    """Gripper approaching along the base-frame direction ``yaw``, pitched down by ``pitch``, fingers closing
    horizontally across it (a straight top-down grasp is beyond the inverted arm's wrist limit)."""
    return rot_z(yaw) @ rot_y(pitch) @ SIDE_GRASP


class ArmIK:
    """Position + orientation IK of one ViperX arm with targets in the robot base frame."""

    def __init__(self, rig: rig_lib.RigGeometry | None = None, dt: float = 0.05):
        self.rig = rig or rig_lib.RigGeometry()
        self.model = mujoco.MjModel.from_xml_string(mjcf.viperx_arm_mjcf("", wrist_camera=None))
        self.configuration = mink.Configuration(self.model)
        self.task = mink.FrameTask("ee", "site", position_cost=1.0, orientation_cost=1.0, lm_damping=1e-3)
        self.posture = mink.PostureTask(self.model, cost=1e-3)
        self.limits = [mink.ConfigurationLimit(self.model)]
        self.dt = dt
        self._arm_dofs = np.array([self.model.joint(n).qposadr[0] for n in vx.ARM_JOINT_NAMES])
        self._mount_inv = {
            "left": np.linalg.inv(rig_lib.mount_transform(self.rig.left_mount)),
            "right": np.linalg.inv(rig_lib.mount_transform(self.rig.right_mount)),
        }

    def solve(
        self,
        side: str,
        position: np.ndarray,
        rotation: np.ndarray,
        q0: np.ndarray,
        iters: int = 60,
        tol: float = 1e-3,
    ) -> tuple[np.ndarray, float]:
        """Arm joints placing ``ee_gripper_link`` at a base-frame pose; returns (q, position error in m)."""
        if side not in self._mount_inv:
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        target = np.eye(4)
        target[:3, :3] = rotation
        target[:3, 3] = position
        arm_target = self._mount_inv[side] @ target
        q = np.zeros(self.model.nq)
        q[self._arm_dofs] = vx.clip_to_limits(np.asarray(q0, dtype=np.float64))
        q[self._arm_dofs[-1] + 1 :] = (vx.GRIPPER_FINGER_POSITION_OPEN, -vx.GRIPPER_FINGER_POSITION_OPEN)
        self.configuration.update(q)
        self.task.set_target(mink.SE3.from_matrix(arm_target))
        self.posture.set_target(q)
        err = np.inf
        for _ in range(iters):
            vel = mink.solve_ik(
                self.configuration, [self.task, self.posture], self.dt, "daqp", 1e-3, limits=self.limits
            )
            self.configuration.integrate_inplace(vel, self.dt)
            err_vec = self.task.compute_error(self.configuration)
            err = float(np.linalg.norm(err_vec[:3]))
            if err < tol and np.linalg.norm(err_vec[3:]) < 10 * tol:
                break
        return self.configuration.q[self._arm_dofs].copy(), err

    def ee_in_base(self, side: str, q: np.ndarray) -> np.ndarray:
        """4x4 pose of ``ee_gripper_link`` in the robot base frame (table FK + mount)."""
        mount = self.rig.left_mount if side == "left" else self.rig.right_mount
        return rig_lib.mount_transform(mount) @ vx.forward_kinematics(q)


def default_arm_ik() -> ArmIK:
    """One mink IK solver per process for the default rig (the simulated robot's)."""
    if not _IK:
        _IK.append(ArmIK())
    return _IK[0]

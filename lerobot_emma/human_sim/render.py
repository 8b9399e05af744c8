"""Ego rendering of the simulated person: the head camera's view at every RGB frame, into ``rgb.mp4``.

Each frame poses the mocap head and hands and the free bodies the motion script moves (kinematics only),
renders the upright pinhole ``human_ego`` camera with MuJoCo and stores it through the camera model
(:meth:`lerobot_emma.human_sim.camera.EgoCamera.to_stored`: upright pinhole, or Aria-like fisheye rotated).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from lerobot_emma.aria.writers import RgbVideoWriter
from lerobot_emma.human_sim.camera import EgoCamera
from lerobot_emma.human_sim.motion import MotionState, rz

__all__ = ["render_video"]

# OpenCV camera axes -> MuJoCo camera axes (x right, y up, looking along -z)
_CV_TO_MJ = np.diag([1.0, -1.0, -1.0])


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).reshape(9))
    return q


def _free_qpos_address(model: mujoco.MjModel, body: str) -> int:
    """qpos index of the free joint of ``body`` (the objects a script moves are free bodies)."""
    b = model.body(body)
    joint = int(model.body_jntadr[b.id])
    if joint < 0 or model.jnt_type[joint] != mujoco.mjtJoint.mjJNT_FREE:
        raise ValueError(f"body {body!r} has no free joint: the simulated person can only move free bodies")
    return int(model.jnt_qposadr[joint])


def render_video(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    frames: MotionState,
    camera: EgoCamera,
    timestamps_us: np.ndarray,
    folder: Path,
    fps: float,
) -> None:
    """Render the head camera at every RGB frame time into ``folder/rgb.mp4`` + ``rgb_timestamps.csv``."""
    head = model.body_mocapid[model.body("human_head").id]
    hands = [model.body_mocapid[model.body(f"human_{s}_hand").id] for s in ("left", "right")]
    objects = {name: _free_qpos_address(model, name) for name in frames.objects}
    renderer = mujoco.Renderer(model, camera.render_size, camera.render_size)
    try:
        with RgbVideoWriter(folder / "rgb.mp4", folder / "rgb_timestamps.csv", fps) as video:
            for i in range(len(frames.t)):
                data.mocap_pos[head] = frames.eye[i]
                data.mocap_quat[head] = _quat_wxyz(frames.R_world_camera[i] @ _CV_TO_MJ)
                hand_q = _quat_wxyz(rz(np.array(frames.hand_yaw[i])))
                for side, mocap in enumerate(hands):
                    data.mocap_pos[mocap] = frames.palm[i, side]
                    data.mocap_quat[mocap] = hand_q
                for name, adr in objects.items():
                    pose = frames.objects[name][i]  # position, or position + quaternion (wxyz)
                    data.qpos[adr : adr + 3] = pose[:3]
                    data.qpos[adr + 3 : adr + 7] = pose[3:] if len(pose) == 7 else (1.0, 0.0, 0.0, 0.0)
                mujoco.mj_kinematics(model, data)
                mujoco.mj_camlight(model, data)
                renderer.update_scene(data, camera="human_ego")
                video.write(camera.to_stored(renderer.render()), int(timestamps_us[i]))
    finally:
        renderer.close()

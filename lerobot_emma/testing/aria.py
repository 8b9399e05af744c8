"""Fake Aria recording folders with known geometry, written through :mod:`lerobot_emma.aria.writers`.

Layout (C) of :mod:`lerobot_emma.aria.layout`: ``slam/closed_loop_trajectory.csv`` (1 kHz),
``hand_tracking/wrist_and_palm_poses.csv`` (v1, ~30 Hz), ``calibration.json`` (a pinhole camera looking
along device +x) and an exported ``rgb.mp4`` + ``rgb_timestamps.csv``; or the real MPS sample linked in with
a video synthesized at its times.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from lerobot_emma.aria import writers
from lerobot_emma.aria.calibration import CameraCalibration, rgb_calibration
from lerobot_emma.aria.camera_models import camera_model
from lerobot_emma.aria.mps import read_closed_loop_trajectory
from lerobot_emma.geometry import invert_pose, transform_points
from lerobot_emma.testing.images import pattern_frame
from lerobot_emma.testing.paths import omnidirectional_human_path

__all__ = [
    "T_DEVICE_CAMERA_FORWARD",
    "fisheye_dot_frame",
    "rotating_head_recording",
    "sample_recording",
    "walking_recording",
    "yaw_pose",
]

# Device frame of the synthetic head: x forward, y left, z up; the camera looks along device +x.
T_DEVICE_CAMERA_FORWARD = np.array(
    [[0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)
UTC_OFFSET_NS = 1_700_000_000_000_000_000
WRIST_BEHIND_PALM = np.array([0.05, 0.0, 0.0])  # device frame


def yaw_pose(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    """4x4 pose at (x, y, z) rotated by ``yaw`` about world z."""
    c, s = np.cos(yaw), np.sin(yaw)
    t = np.eye(4)
    t[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    t[:3, 3] = x, y, z
    return t


def _write_trajectory(root: Path, times_us: np.ndarray, T_world_device: np.ndarray) -> None:
    (root / "slam").mkdir(parents=True, exist_ok=True)
    writers.write_closed_loop_trajectory(
        root / "slam" / "closed_loop_trajectory.csv",
        times_us,
        T_world_device,
        graph_uid="graph-0",
        utc_offset_ns=UTC_OFFSET_NS,
    )


def _write_hands(root: Path, times_us: np.ndarray, palms_device: np.ndarray) -> None:
    """A v1 hand file from (M, 2, 3) palms in the device frame; NaN = untracked."""
    (root / "hand_tracking").mkdir(parents=True, exist_ok=True)
    tracked = np.isfinite(palms_device).all(axis=2)
    writers.write_wrist_and_palm_poses(
        root / "hand_tracking" / "wrist_and_palm_poses.csv",
        times_us,
        np.where(tracked, 0.9, -1.0),
        palms_device - WRIST_BEHIND_PALM,
        palms_device,
    )


def _write_forward_pinhole(root: Path, image_size: tuple[int, int]) -> None:
    """``calibration.json`` of a 90 degree (vertical) pinhole camera along device +x, frames stored upright."""
    w, h = image_size
    f = 0.5 * h
    params = np.array([f, f, (w - 1) / 2, (h - 1) / 2])
    calibration = CameraCalibration("camera-rgb", T_DEVICE_CAMERA_FORWARD, "Pinhole", params, (w, h))
    writers.write_calibration_json(root / "calibration.json", calibration)


def _write_video(root: Path, frames: Callable[[int], np.ndarray], times_us: np.ndarray, fps: int) -> None:
    """``rgb.mp4`` + ``rgb_timestamps.csv``: ``frames(i)`` is the RGB uint8 image of frame i."""
    root.mkdir(parents=True, exist_ok=True)
    with writers.RgbVideoWriter(root / "rgb.mp4", root / "rgb_timestamps.csv", fps, crf=18, preset="ultrafast") as v:
        for i, t in enumerate(times_us):
            v.write(frames(i), int(t))


def rotating_head_recording(
    root: Path,
    duration_s: float = 2.0,
    fps: int = 30,
    turn_deg: float = 90.0,
    hand_world: tuple[float, float, float] = (1.0, 0.2, 1.2),
    image_size: tuple[int, int] = (64, 64),
    with_hands: bool = True,
) -> Path:
    """A head at (0, 0, 1.6) turning ``turn_deg`` about the vertical while a hand stays fixed in the world.

    Pinhole ``calibration.json`` (90 degree field of view, camera along device +x, frames stored upright),
    1 kHz trajectory, 30 Hz hands (the right hand untracked), RGB at ``fps``.
    """
    t_traj = np.arange(0, int(duration_s * 1e6) + 1, 1000, dtype=np.int64) + 10_000_000
    yaw = np.radians(turn_deg) * (t_traj - t_traj[0]) / (t_traj[-1] - t_traj[0])
    poses = np.stack([yaw_pose(0.0, 0.0, 1.6, a) for a in yaw])
    _write_trajectory(root, t_traj, poses)
    if with_hands:
        pick = np.unique(np.append(np.arange(0, len(t_traj), 33), len(t_traj) - 1))  # ~30 Hz, both ends
        palms = np.full((len(pick), 2, 3), np.nan)
        palms[:, 0] = transform_points(invert_pose(poses[pick]), np.asarray(hand_world))
        _write_hands(root, t_traj[pick], palms)
    _write_forward_pinhole(root, image_size)
    t_rgb = t_traj[0] + np.round(np.arange(int(round(duration_s * fps)) + 1) * 1e6 / fps).astype(np.int64)
    _write_video(root, lambda i: pattern_frame(i, *image_size), t_rgb, fps)  # first and last frame at the ends
    return root


def walking_recording(
    root: Path, duration_s: float = 10.0, fps: int = 30, image_size: tuple[int, int] = (256, 256), seed: int = 0
) -> Path:
    """A person walking omnidirectionally with a free-looking head, hands in front of the chest."""
    path = omnidirectional_human_path(duration_s + 0.1, 1000.0, seed=seed)
    t_traj = np.arange(len(path), dtype=np.int64) * 1000 + 50_000_000
    _write_trajectory(root, t_traj, np.stack([yaw_pose(x, y, 1.6, a) for x, y, a in path]))
    t_hand = t_traj[::33]
    wobble = 0.05 * np.sin(np.arange(len(t_hand)) / 10.0)
    palms = np.empty((len(t_hand), 2, 3))
    palms[:, 0] = np.stack([0.4 + wobble, np.full_like(wobble, 0.2), np.full_like(wobble, -0.4)], axis=1)
    palms[:, 1] = np.stack([0.4 - wobble, np.full_like(wobble, -0.2), np.full_like(wobble, -0.4)], axis=1)
    _write_hands(root, t_hand, palms)
    _write_forward_pinhole(root, image_size)
    t_rgb = t_traj[0] + np.round(np.arange(int(duration_s * fps)) * 1e6 / fps).astype(np.int64)
    _write_video(root, lambda i: pattern_frame(i, *image_size), t_rgb, fps)
    return root


def fisheye_dot_frame(calibration: CameraCalibration, size: tuple[int, int], point_sensor: np.ndarray) -> np.ndarray:
    """A dark frame of ``size`` with a bright dot where ``point_sensor`` (camera frame) projects."""
    u, v = camera_model(calibration, size).project(np.asarray(point_sensor, dtype=np.float64))
    image = np.full((size[1], size[0], 3), 20, dtype=np.uint8)
    cv2.circle(image, (int(round(u)), int(round(v))), max(3, size[0] // 60), (255, 255, 255), -1, cv2.LINE_AA)
    return image


def sample_recording(
    root: Path, sample: Path, fps: int = 30, size: tuple[int, int] = (352, 352), duration_s: float | None = None
) -> Path:
    """The real MPS sample (linked, not copied) with an RGB video synthesized at its device timestamps."""
    for rel in (
        "trajectory/closed_loop_trajectory.csv",
        "trajectory/online_calibration.jsonl",
        "hand_tracking/wrist_and_palm_poses.csv",
    ):
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).symlink_to((sample / rel).resolve())
    trajectory = read_closed_loop_trajectory(sample / "trajectory" / "closed_loop_trajectory.csv")
    t0, t1 = int(trajectory.timestamps_us[0]), int(trajectory.timestamps_us[-1])
    if duration_s is not None:
        t1 = min(t1, t0 + int(duration_s * 1e6))
    times = t0 + 5000 + np.round(np.arange(int((t1 - t0 - 10_000) * fps / 1e6)) * 1e6 / fps).astype(np.int64)
    calibration = rgb_calibration(sample / "trajectory" / "online_calibration.jsonl")
    base = fisheye_dot_frame(calibration, size, np.array([0.0, 0.0, 1.0]))

    def frame(i: int) -> np.ndarray:
        image = base.copy()
        cv2.putText(image, str(i), (size[0] // 3, size[1] // 3), cv2.FONT_HERSHEY_SIMPLEX, 1.0, (0, 255, 0), 2)
        return np.maximum(image, pattern_frame(i, *size) // 3)

    _write_video(root, frame, times, fps)
    return root

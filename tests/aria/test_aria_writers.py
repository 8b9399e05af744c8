"""The Aria writers: what they write reads back through the readers, with the real sample's layouts."""

from __future__ import annotations

from pathlib import Path

import av
import numpy as np
import pytest

from lerobot_emma.aria import (
    read_calibration_json,
    read_closed_loop_trajectory,
    read_frame_timestamps,
    read_open_loop_trajectory,
    read_wrist_and_palm_poses,
    writers,
)
from lerobot_emma.aria.calibration import CameraCalibration
from lerobot_emma.geometry import pose_matrix


def _header(path: Path) -> list[str]:
    return path.read_text().splitlines()[0].split(",")


def _circle(n: int = 2001) -> tuple[np.ndarray, np.ndarray]:
    """A device walking a circle of radius 2 m at 1 rad/s, facing along its path, sampled at 1 kHz."""
    ts = np.arange(n, dtype=np.int64) * 1000 + 5_000_000
    t = (ts - ts[0]) / 1e6
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, 0, 3], T[:, 1, 3], T[:, 2, 3] = 2.0 * np.cos(t), 2.0 * np.sin(t), 1.6
    heading = t + np.pi / 2
    T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = np.cos(heading), -np.sin(heading), np.sin(heading), np.cos(heading)
    return ts, T


def test_trajectories_read_back_with_analytic_velocities(tmp_path: Path) -> None:
    ts, T = _circle()
    closed = writers.write_closed_loop_trajectory(tmp_path / "c.csv", ts, T, graph_uid="g", utc_offset_ns=7)
    opened = writers.write_open_loop_trajectory(tmp_path / "o.csv", ts, T, session_uid="g", utc_offset_ns=7)
    traj = read_closed_loop_trajectory(closed)
    np.testing.assert_array_equal(traj.timestamps_us, ts)
    np.testing.assert_array_equal(traj.utc_timestamps_ns, ts * 1000 + 7)
    back = np.stack([pose_matrix(p, q) for p, q in zip(traj.positions, traj.quaternions, strict=True)])
    np.testing.assert_allclose(back, T, atol=1e-6)
    inner = slice(1, -1)  # central differences: exact up to O(dt^2) inside, one-sided at the ends
    np.testing.assert_allclose(traj.linear_velocity[inner], np.tile([2.0, 0.0, 0.0], (len(ts) - 2, 1)), atol=1e-5)
    np.testing.assert_allclose(traj.angular_velocity_device[inner], np.tile([0, 0, 1.0], (len(ts) - 2, 1)), atol=1e-5)
    np.testing.assert_allclose(traj.gravity, np.tile([0.0, 0.0, -9.81], (len(ts), 1)))
    odo = read_open_loop_trajectory(opened)
    np.testing.assert_allclose(odo.positions, traj.positions)
    speed = np.linalg.norm(odo.linear_velocity[inner], axis=1)  # odometry frame: the tangent of the circle
    np.testing.assert_allclose(speed, 2.0, atol=1e-5)


@pytest.mark.parametrize("version", [1, 2])
def test_hands_read_back_untracked_as_nan(tmp_path: Path, version: int) -> None:
    n = 5
    ts = np.arange(n, dtype=np.int64) * 33_333
    conf = np.array([[0.9, -1.0], [0.8, 0.7], [0.0, 0.95], [0.9, 0.9], [0.5, -1.0]])
    rng = np.random.default_rng(0)
    wrist, palm = rng.normal(size=(n, 2, 3)), rng.normal(size=(n, 2, 3))
    palm[0, 1] = np.nan  # an untracked hand may carry anything
    normals = (rng.normal(size=(n, 2, 3)), rng.normal(size=(n, 2, 3))) if version == 2 else ()
    path = writers.write_wrist_and_palm_poses(tmp_path / "h.csv", ts, conf, wrist, palm, *normals)
    hands = read_wrist_and_palm_poses(path)
    assert hands.version == version
    tracked = conf > 0
    np.testing.assert_array_equal(hands.left_tracked, tracked[:, 0])
    np.testing.assert_array_equal(hands.right_tracked, tracked[:, 1])
    np.testing.assert_allclose(hands.left_palm[tracked[:, 0]], palm[tracked[:, 0], 0], atol=1e-6)
    np.testing.assert_allclose(hands.right_wrist[tracked[:, 1]], wrist[tracked[:, 1], 1], atol=1e-6)
    assert np.isnan(hands.right_palm[~tracked[:, 1]]).all()
    assert set(np.unique(hands.right_confidence[~tracked[:, 1]])) == {-1.0}  # MPS's untracked hand
    if version == 2:
        np.testing.assert_allclose(hands.left_palm_normal[tracked[:, 0]], normals[0][tracked[:, 0], 0], atol=1e-6)
    with pytest.raises(ValueError, match="NaN/inf in a tracked hand"):
        writers.write_wrist_and_palm_poses(tmp_path / "bad.csv", ts, np.ones((n, 2)), wrist, palm)


def test_written_columns_are_the_real_sample_columns(tmp_path: Path, mps_sample: Path) -> None:
    """Each CSV writer writes the header of the same file in the real MPS sample, column for column."""
    ts, T = _circle(3)
    n = len(ts)
    conf, points = np.ones((n, 2)), np.zeros((n, 2, 3))
    written = {
        "trajectory/closed_loop_trajectory.csv": writers.write_closed_loop_trajectory(
            tmp_path / "c.csv", ts, T, graph_uid="g", utc_offset_ns=0
        ),
        "trajectory/open_loop_trajectory.csv": writers.write_open_loop_trajectory(
            tmp_path / "o.csv", ts, T, session_uid="g", utc_offset_ns=0
        ),
        "hand_tracking/wrist_and_palm_poses.csv": writers.write_wrist_and_palm_poses(
            tmp_path / "h1.csv", ts, conf, points, points
        ),
        "hand_tracking/wrist_and_palm_poses_v2.csv": writers.write_wrist_and_palm_poses(
            tmp_path / "h2.csv", ts, conf, points, points, points, points
        ),
    }
    for name, path in written.items():
        assert _header(path) == _header(mps_sample / name), name


def test_calibration_json_reads_back(tmp_path: Path) -> None:
    T = pose_matrix(np.array([0.01, -0.02, 0.003]), np.array([0.3, 0.1, 0.0, 0.9486832980505138]))
    params = np.array([300.0, 255.5, 255.5, 0.1, -0.05, 0.01, 0.0, 0.0, 0.0, 1e-4, -1e-4, 0.0, 0.0, 0.0, 0.0])
    calib = CameraCalibration("camera-rgb", T, "FisheyeRadTanThinPrism", params, (512, 512))
    back = read_calibration_json(writers.write_calibration_json(tmp_path / "calibration.json", calib))
    assert (back.label, back.model, back.image_size) == ("camera-rgb", "FisheyeRadTanThinPrism", (512, 512))
    np.testing.assert_allclose(back.T_device_camera, T, atol=1e-12)
    np.testing.assert_array_equal(back.params, params)


def test_rgb_video_and_its_timestamps(tmp_path: Path) -> None:
    stamps = [1_000, 34_333, 67_667]
    frames = [np.full((16, 24, 3), 60 * (i + 1), dtype=np.uint8) for i in range(3)]
    with writers.RgbVideoWriter(tmp_path / "rgb.mp4", tmp_path / "rgb_timestamps.csv", fps=30) as video:
        for frame, t in zip(frames, stamps, strict=True):
            video.write(frame, t)
        with pytest.raises(ValueError, match="not after"):
            video.write(frames[0], stamps[-1])
    np.testing.assert_array_equal(read_frame_timestamps(tmp_path / "rgb_timestamps.csv"), stamps)
    with av.open(str(tmp_path / "rgb.mp4")) as container:
        decoded = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
    assert len(decoded) == 3 and decoded[0].shape == (16, 24, 3)
    np.testing.assert_allclose([d.mean() for d in decoded], [60, 120, 180], atol=3)

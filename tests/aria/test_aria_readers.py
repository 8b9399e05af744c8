"""Tests of the Aria/MPS readers against the real public MPS sample and corrupted copies of it."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lerobot_emma.aria import (
    FISHEYE624_PARAM_NAMES,
    AriaRecording,
    MPSFormatError,
    read_calibration_json,
    read_closed_loop_trajectory,
    read_frame_timestamps,
    read_online_calibration,
    read_open_loop_trajectory,
    read_wrist_and_palm_poses,
    rgb_calibration,
)


def data_rows(path: Path) -> list[list[str]]:
    with path.open(newline="") as f:
        return list(csv.reader(f))[1:]


# --------------------------------------------------------------------------------------------
# Real sample: trajectories
# --------------------------------------------------------------------------------------------


def test_closed_loop_trajectory_matches_file(mps_sample: Path) -> None:
    path = mps_sample / "trajectory" / "closed_loop_trajectory.csv"
    traj = read_closed_loop_trajectory(path)
    rows = data_rows(path)
    assert len(traj) == len(rows) == 11517
    assert traj.timestamps_us.dtype == np.int64
    assert np.all(np.diff(traj.timestamps_us) > 0)
    assert traj.positions.shape == (11517, 3) and traj.quaternions.shape == (11517, 4)
    np.testing.assert_allclose(np.linalg.norm(traj.quaternions, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(traj.gravity_world, np.tile([0.0, 0.0, -9.81], (len(traj), 1)))
    # quaternion order xyzw and positions straight from the columns
    header = open(path).readline().strip().split(",")
    last = rows[-1]
    cols = ["qx_world_device", "qy_world_device", "qz_world_device", "qw_world_device"]
    np.testing.assert_allclose(traj.quaternions[-1], [float(last[header.index(c)]) for c in cols], atol=1e-8)
    assert traj.timestamps_us[0] == int(rows[0][header.index("tracking_timestamp_us")])
    assert traj.graph_uid == "ea7288b8-b6a0-012d-8156-257aba6bd796"
    assert traj.frame == "world" and traj.quality_score.shape == (11517,)
    # README: ~7.4 m walk in ~11.4 s
    assert 11.0 < (traj.timestamps_us[-1] - traj.timestamps_us[0]) * 1e-6 < 12.0
    path_len = np.linalg.norm(np.diff(traj.positions, axis=0), axis=1).sum()
    assert 6.5 < path_len < 8.5


def test_geo_variants_give_identical_poses(mps_sample: Path) -> None:
    geo = read_closed_loop_trajectory(mps_sample / "trajectory" / "closed_loop_trajectory_geo_available.csv")
    nogeo = read_closed_loop_trajectory(mps_sample / "trajectory" / "closed_loop_trajectory_geo_missing.csv")
    full = read_closed_loop_trajectory(mps_sample / "trajectory" / "closed_loop_trajectory.csv")
    assert len(geo) == len(nogeo) == 199
    for a, b in ((geo, nogeo), (geo, full)):
        n = min(len(a), len(b))
        np.testing.assert_array_equal(a.timestamps_us[:n], b.timestamps_us[:n])
        np.testing.assert_array_equal(a.positions[:n], b.positions[:n])
        np.testing.assert_array_equal(a.quaternions[:n], b.quaternions[:n])
        np.testing.assert_array_equal(a.gravity[:n], b.gravity[:n])


def test_open_loop_trajectory(mps_sample: Path) -> None:
    ol = read_open_loop_trajectory(mps_sample / "trajectory" / "open_loop_trajectory.csv")
    cl = read_closed_loop_trajectory(mps_sample / "trajectory" / "closed_loop_trajectory.csv")
    assert ol.frame == "odometry" and len(ol) == 11517
    np.testing.assert_array_equal(ol.timestamps_us, cl.timestamps_us)


# --------------------------------------------------------------------------------------------
# Real sample: hands
# --------------------------------------------------------------------------------------------


def _tracked_in_file(path: Path, column: str) -> np.ndarray:
    header = open(path).readline().strip().split(",")
    return np.array([float(r[header.index(column)]) > 0 for r in data_rows(path)])


@pytest.mark.parametrize("name", ["wrist_and_palm_poses.csv", "wrist_and_palm_poses_v2.csv"])
def test_hands_untracked_are_nan(name: str, mps_sample: Path) -> None:
    path = mps_sample / "hand_tracking" / name
    hands = read_wrist_and_palm_poses(path)
    assert len(hands) == len(data_rows(path)) == 122
    assert hands.version == (2 if "v2" in name else 1)
    assert np.all(np.diff(hands.timestamps_us) > 0)
    for side in ("left", "right"):
        tracked = getattr(hands, f"{side}_tracked")
        np.testing.assert_array_equal(tracked, _tracked_in_file(path, f"{side}_tracking_confidence"))
        for part in ("wrist", "palm"):
            xyz = getattr(hands, f"{side}_{part}")
            assert np.isnan(xyz[~tracked]).all(), "untracked hand must be NaN, never the origin"
            assert np.isfinite(xyz[tracked]).all()
            assert not np.any(np.all(xyz[tracked] == 0, axis=1))
    # What the file says: left never tracked, right tracked in 6 of 122 frames.
    assert hands.left_tracked.sum() == 0 and np.isnan(hands.left_wrist).all()
    assert hands.right_tracked.sum() == 6
    assert hands.right_tracked.mean() == pytest.approx(6 / 122)


def test_hands_v2_matches_v1_and_has_normals(mps_sample: Path) -> None:
    v1 = read_wrist_and_palm_poses(mps_sample / "hand_tracking" / "wrist_and_palm_poses.csv")
    v2 = read_wrist_and_palm_poses(mps_sample / "hand_tracking" / "wrist_and_palm_poses_v2.csv")
    np.testing.assert_array_equal(v1.timestamps_us, v2.timestamps_us)
    np.testing.assert_array_equal(v1.right_tracked, v2.right_tracked)
    np.testing.assert_array_equal(v1.right_wrist, v2.right_wrist)
    np.testing.assert_array_equal(v1.right_palm, v2.right_palm)
    assert v1.right_palm_normal is None
    tracked = v2.right_tracked
    for normal in (v2.right_palm_normal, v2.right_wrist_normal):
        np.testing.assert_allclose(np.linalg.norm(normal[tracked], axis=1), 1.0, atol=1e-4)
        assert np.isnan(normal[~tracked]).all()
    assert np.isnan(v2.left_palm_normal).all()


def test_hands_v2_sample_quirk_follows_official_reader(mps_sample: Path) -> None:
    """In the v2 sample the -1 of an untracked right hand sits under tz_right_palm_device.

    The official reader maps by header: right_tracking_confidence reads 0 there -> untracked;
    the stray -1 must not leak out as a palm at z = -1 m.
    """
    path = mps_sample / "hand_tracking" / "wrist_and_palm_poses_v2.csv"
    header = open(path).readline().strip().split(",")
    rows = np.array(data_rows(path), dtype=float)
    untracked_right = rows[:, header.index("right_tracking_confidence")] <= 0
    assert untracked_right.sum() == 116
    assert np.all(rows[untracked_right, header.index("right_tracking_confidence")] == 0)
    assert np.all(rows[untracked_right, header.index("tz_right_palm_device")] == -1)
    hands = read_wrist_and_palm_poses(path)
    assert np.isnan(hands.right_palm[untracked_right]).all()


# --------------------------------------------------------------------------------------------
# Real sample: calibration and frame conventions
# --------------------------------------------------------------------------------------------


def _assert_rigid(T: np.ndarray) -> None:
    assert T.shape == (4, 4)
    R = T[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])
    assert np.linalg.norm(T[:3, 3]) < 0.2  # cameras sit within a few cm of the device origin


def test_online_calibration_parses(mps_sample: Path) -> None:
    path = mps_sample / "trajectory" / "online_calibration.jsonl"
    records = read_online_calibration(path)
    n_lines = sum(1 for line in open(path) if line.strip())
    assert len(records) == n_lines == 122
    ts = np.array([t for t, _ in records])
    assert np.all(np.diff(ts) > 0) and ts[0] == 148502610
    calib = records[0][1]
    assert calib.label == "camera-rgb"
    assert calib.model == "FisheyeRadTanThinPrism"
    assert calib.params.shape == (len(FISHEYE624_PARAM_NAMES),) == (15,)
    assert calib.image_size is None  # this sample has no ImageSizes field
    f, cx, cy = calib.params[:3]
    assert 1000 < f < 1500 and 1300 < cx < 1600 and 1300 < cy < 1600  # 2880x2880 full-res sensor
    for _, c in records:
        _assert_rigid(c.T_device_camera)
    mid = rgb_calibration(path)
    np.testing.assert_array_equal(mid.T_device_camera, records[len(records) // 2][1].T_device_camera)
    # device frame == left SLAM camera frame
    slam_left = read_online_calibration(path, label="camera-slam-left")[0][1]
    np.testing.assert_allclose(slam_left.T_device_camera, np.eye(4), atol=1e-9)
    _assert_rigid(read_online_calibration(path, label="camera-slam-right")[0][1].T_device_camera)


def test_rgb_optical_axis_in_device_frame(mps_sample: Path) -> None:
    """RGB camera +z in the device (= left SLAM camera) frame: ~39 deg from the SLAM-left axis."""
    calib = rgb_calibration(mps_sample / "trajectory" / "online_calibration.jsonl")
    z = calib.optical_axis_device
    assert np.linalg.norm(z) == pytest.approx(1.0)
    angles = np.degrees(np.arccos(np.clip(z, -1.0, 1.0)))  # angle to device x, y, z axes
    print(f"RGB optical axis in device frame: {z}, angles to device x/y/z [deg]: {angles}")
    np.testing.assert_allclose(angles, [84.74, 128.56, 39.05], atol=0.05)
    # In the world frame the RGB camera looks ~10 deg below horizontal while walking.
    traj = read_closed_loop_trajectory(mps_sample / "trajectory" / "closed_loop_trajectory.csv")
    z_world = Rotation.from_quat(traj.quaternions).apply(z)  # xyzw, R_world_device
    elevation = np.degrees(np.arcsin(z_world[:, 2]))
    assert -20 < np.median(elevation) < 0


def test_calibration_json_fallback(tmp_path: Path) -> None:
    T = np.eye(4)
    T[:3, 3] = [0.01, -0.02, 0.0]
    doc = {"label": "camera-rgb", "T_device_camera": T.tolist(), "model": "Pinhole",
           "params": [300.0, 300.0, 320.0, 240.0], "image_size": [640, 480]}  # fmt: skip
    (tmp_path / "calibration.json").write_text(json.dumps(doc))
    calib = rgb_calibration(tmp_path / "calibration.json")
    assert calib.model == "Pinhole" and calib.image_size == (640, 480)
    assert calib.principal_point == (320.0, 240.0)
    np.testing.assert_array_equal(calib.T_device_camera, T)
    bad = dict(doc, T_device_camera=(2 * np.eye(4)).tolist())
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    with pytest.raises(MPSFormatError, match=r"bad\.json.*not a proper rigid transform"):
        read_calibration_json(tmp_path / "bad.json")
    (tmp_path / "few.json").write_text(json.dumps(dict(doc, params=[1.0, 2.0])))
    with pytest.raises(MPSFormatError, match=r"few\.json.*Pinhole needs 4 params, got 2"):
        read_calibration_json(tmp_path / "few.json")
    (tmp_path / "nosize.json").write_text(json.dumps({k: v for k, v in doc.items() if k != "image_size"}))
    with pytest.raises(MPSFormatError, match=r"nosize\.json.*missing key\(s\): image_size"):
        read_calibration_json(tmp_path / "nosize.json")


def test_online_calibration_bad_inputs(tmp_path: Path, mps_sample: Path) -> None:
    lines = (mps_sample / "trajectory" / "online_calibration.jsonl").read_text().splitlines()[:3]
    cut = tmp_path / "cut.jsonl"
    cut.write_text("\n".join(lines[:2] + [lines[2][:500]]))
    with pytest.raises(MPSFormatError, match=r"cut\.jsonl: line 3: invalid JSON \(truncated last line\?\)"):
        read_online_calibration(cut)
    with pytest.raises(MPSFormatError, match=r"no camera with Label 'camera-et'"):
        read_online_calibration(mps_sample / "trajectory" / "online_calibration.jsonl", label="camera-et")
    dup = tmp_path / "dup.jsonl"
    dup.write_text("\n".join([lines[0], lines[0]]))
    with pytest.raises(MPSFormatError, match=r"dup\.jsonl: line 2: duplicate tracking_timestamp_us"):
        read_online_calibration(dup)
    (tmp_path / "empty.jsonl").write_text("")
    with pytest.raises(MPSFormatError, match=r"empty\.jsonl: empty file"):
        read_online_calibration(tmp_path / "empty.jsonl")


# --------------------------------------------------------------------------------------------
# Layout
# --------------------------------------------------------------------------------------------


def test_layout_of_flat_sample(mps_sample: Path) -> None:
    rec = AriaRecording.from_folder(mps_sample)
    assert rec.closed_loop_trajectory == (mps_sample / "trajectory" / "closed_loop_trajectory.csv").resolve()
    assert rec.online_calibration == (mps_sample / "trajectory" / "online_calibration.jsonl").resolve()
    assert rec.calibration == rec.online_calibration and rec.calibration_json is None
    assert rec.open_loop_trajectory == (mps_sample / "trajectory" / "open_loop_trajectory.csv").resolve()
    assert rec.wrist_and_palm_poses == (mps_sample / "hand_tracking" / "wrist_and_palm_poses.csv").resolve()
    assert rec.vrs == (mps_sample / "vrs" / "aea_recording.vrs").resolve()
    assert rec.rgb_source == "vrs" and rec.has_hands


def _touch(path: Path, text: str = "") -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_layout_mps_cli_and_video_forms(tmp_path: Path) -> None:
    cli = tmp_path / "cli"
    _touch(cli / "rec1.vrs")
    _touch(cli / "other.vrs")
    _touch(cli / "mps_rec1_vrs" / "slam" / "closed_loop_trajectory.csv")
    _touch(cli / "mps_rec1_vrs" / "slam" / "online_calibration.jsonl")
    rec = AriaRecording.from_folder(cli)
    assert rec.mps_dir.name == "mps_rec1_vrs" and rec.vrs.name == "rec1.vrs"
    assert rec.wrist_and_palm_poses is None and not rec.has_hands  # hands optional -> masked
    _touch(cli / "mps_rec1_vrs" / "hand_tracking" / "wrist_and_palm_poses.csv")
    assert AriaRecording.from_folder(cli).has_hands

    vid = tmp_path / "vid"
    _touch(vid / "mps" / "slam" / "closed_loop_trajectory.csv")
    _touch(vid / "calibration.json", "{}")
    _touch(vid / "rgb.mp4")
    with pytest.raises(FileNotFoundError, match=r"vid: rgb\.mp4 present but missing rgb_timestamps\.csv"):
        AriaRecording.from_folder(vid)
    _touch(vid / "rgb_timestamps.csv", "tracking_timestamp_us\n100\n200\n")
    rec = AriaRecording.from_folder(vid)
    assert rec.rgb_source == "video" and rec.calibration.name == "calibration.json"
    np.testing.assert_array_equal(read_frame_timestamps(rec.rgb_timestamps), [100, 200])


def test_layout_missing_files(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"does not exist"):
        AriaRecording.from_folder(tmp_path / "nope")
    root = tmp_path / "rec"
    root.mkdir()
    with pytest.raises(FileNotFoundError, match=r"rec: missing closed_loop_trajectory\.csv .*slam"):
        AriaRecording.from_folder(root)
    _touch(root / "slam" / "closed_loop_trajectory.csv")
    with pytest.raises(FileNotFoundError, match=r"rec: missing calibration.*online_calibration\.jsonl"):
        AriaRecording.from_folder(root)
    _touch(root / "slam" / "online_calibration.jsonl")
    with pytest.raises(FileNotFoundError, match=r"rec: missing RGB"):
        AriaRecording.from_folder(root)
    assert AriaRecording.from_folder(root, require_rgb=False).rgb_source is None
    _touch(root / "a.vrs")
    _touch(root / "vrs" / "b.vrs")
    with pytest.raises(FileNotFoundError, match=r"rec: 2 \.vrs files"):
        AriaRecording.from_folder(root)


# --------------------------------------------------------------------------------------------
# Corrupted copies
# --------------------------------------------------------------------------------------------


@pytest.fixture
def traj_lines(mps_sample: Path) -> list[str]:
    return (mps_sample / "trajectory" / "closed_loop_trajectory_geo_missing.csv").read_text().splitlines()


def _write(tmp_path: Path, name: str, lines: list[str], newline: bool = True) -> Path:
    path = tmp_path / name
    path.write_text("\n".join(lines) + ("\n" if newline else ""))
    return path


def _replace_field(line: str, index: int, value: str) -> str:
    fields = line.split(",")
    fields[index] = value
    return ",".join(fields)


def test_truncated_last_line(tmp_path: Path, traj_lines: list[str]) -> None:
    path = _write(tmp_path, "cut.csv", traj_lines[:-1] + [traj_lines[-1][:60]], newline=False)
    with pytest.raises(MPSFormatError, match=r"cut\.csv: truncated file: last line \(line 200\) has \d+ of 20"):
        read_closed_loop_trajectory(path)
    # cut inside the last field: field count intact but the value is empty
    path = _write(tmp_path, "cut2.csv", traj_lines[:-1] + [traj_lines[-1].rsplit(",", 1)[0] + ","], False)
    with pytest.raises(MPSFormatError, match=r"cut2\.csv: NaN/inf.*data row 198 \(line 200\).*truncated"):
        read_closed_loop_trajectory(path)


def test_nan_row(tmp_path: Path, traj_lines: list[str]) -> None:
    lines = list(traj_lines)
    lines[10] = _replace_field(lines[10], 4, "nan")  # ty_world_device
    with pytest.raises(MPSFormatError, match=r"nan\.csv: NaN/inf .* data row 9 \(line 11\): ty_world_device"):
        read_closed_loop_trajectory(_write(tmp_path, "nan.csv", lines))
    lines = list(traj_lines)
    lines[5] = _replace_field(lines[5], 7, "inf")
    with pytest.raises(MPSFormatError, match=r"inf\.csv: NaN/inf .* data row 4 .*qy_world_device"):
        read_closed_loop_trajectory(_write(tmp_path, "inf.csv", lines))
    lines = list(traj_lines)
    lines[5] = _replace_field(lines[5], 3, "abc")
    with pytest.raises(MPSFormatError, match=r"text\.csv: .*non-numeric .* tx_world_device='abc'"):
        read_closed_loop_trajectory(_write(tmp_path, "text.csv", lines))


def test_non_monotonic_and_duplicate_timestamps(tmp_path: Path, traj_lines: list[str]) -> None:
    lines = list(traj_lines)
    lines[20], lines[21] = lines[21], lines[20]
    with pytest.raises(MPSFormatError, match=r"swap\.csv: timestamps not strictly increasing .* data row 20"):
        read_closed_loop_trajectory(_write(tmp_path, "swap.csv", lines))
    lines = list(traj_lines)
    lines[31] = _replace_field(lines[31], 1, lines[30].split(",")[1])
    with pytest.raises(MPSFormatError, match=r"dup\.csv: duplicate timestamp .* data row 30 \(line 32\)"):
        read_closed_loop_trajectory(_write(tmp_path, "dup.csv", lines))


def test_missing_column(tmp_path: Path, traj_lines: list[str]) -> None:
    drop = traj_lines[0].split(",").index("qw_world_device")
    lines = [",".join(f for i, f in enumerate(line.split(",")) if i != drop) for line in traj_lines]
    with pytest.raises(MPSFormatError, match=r"nocol\.csv: missing required column\(s\): qw_world_device"):
        read_closed_loop_trajectory(_write(tmp_path, "nocol.csv", lines))


def test_header_only_and_empty(tmp_path: Path, traj_lines: list[str]) -> None:
    with pytest.raises(MPSFormatError, match=r"header\.csv: header only, no data rows"):
        read_closed_loop_trajectory(_write(tmp_path, "header.csv", traj_lines[:1]))
    with pytest.raises(MPSFormatError, match=r"empty\.csv: file is empty"):
        read_closed_loop_trajectory(_write(tmp_path, "empty.csv", [], newline=False))
    with pytest.raises(MPSFormatError, match=r"one\.csv: only 1 data row\(s\); need at least 2"):
        read_closed_loop_trajectory(_write(tmp_path, "one.csv", traj_lines[:2]))
    with pytest.raises(FileNotFoundError, match=r"absent\.csv: file not found"):
        read_closed_loop_trajectory(tmp_path / "absent.csv")


def test_wrong_column_count(tmp_path: Path, traj_lines: list[str]) -> None:
    lines = list(traj_lines)
    lines[50] = lines[50] + ",0.5"
    with pytest.raises(MPSFormatError, match=r"extra\.csv: wrong column count: data row 49 \(line 51\) has 21"):
        read_closed_loop_trajectory(_write(tmp_path, "extra.csv", lines))
    lines = list(traj_lines)
    lines[50] = lines[50].rsplit(",", 1)[0]
    with pytest.raises(MPSFormatError, match=r"short\.csv: wrong column count: data row 49 .* has 19 fields"):
        read_closed_loop_trajectory(_write(tmp_path, "short.csv", lines))


def test_quaternion_norm(tmp_path: Path, traj_lines: list[str]) -> None:
    header = traj_lines[0].split(",")
    qcols = [header.index(f"q{a}_world_device") for a in "xyzw"]
    lines = list(traj_lines)
    q = np.array([float(lines[3].split(",")[i]) for i in qcols]) * 1.0005
    for i, v in zip(qcols, q, strict=True):
        lines[3] = _replace_field(lines[3], i, f"{v:.9f}")
    traj = read_closed_loop_trajectory(_write(tmp_path, "near.csv", lines))  # renormalized
    assert np.linalg.norm(traj.quaternions[2]) == pytest.approx(1.0, abs=1e-12)
    for i, v in zip(qcols, q * 1.1, strict=True):
        lines[3] = _replace_field(lines[3], i, f"{v:.9f}")
    with pytest.raises(MPSFormatError, match=r"far\.csv: quaternion .* not unit-norm at data row 2"):
        read_closed_loop_trajectory(_write(tmp_path, "far.csv", lines))


def test_multiple_graphs(tmp_path: Path, traj_lines: list[str]) -> None:
    lines = list(traj_lines)
    for k in range(150, len(lines)):
        lines[k] = _replace_field(lines[k], 0, "second-graph")
    path = _write(tmp_path, "graphs.csv", lines)
    with pytest.raises(MPSFormatError, match=r"graphs\.csv: 2 disconnected SLAM graphs .*second-graph \(50 rows\)"):
        read_closed_loop_trajectory(path)
    second = read_closed_loop_trajectory(path, graph_uid="second-graph")
    assert len(second) == 50 and second.graph_uid == "second-graph"
    with pytest.raises(MPSFormatError, match=r"graphs\.csv: graph_uid 'zzz' not found"):
        read_closed_loop_trajectory(path, graph_uid="zzz")


def test_hand_file_bad_inputs(tmp_path: Path, mps_sample: Path) -> None:
    lines = (mps_sample / "hand_tracking" / "wrist_and_palm_poses_v2.csv").read_text().splitlines()
    dup = list(lines)
    dup[3] = _replace_field(dup[3], 0, dup[2].split(",")[0])
    with pytest.raises(MPSFormatError, match=r"hdup\.csv: duplicate timestamp .* data row 2 \(line 4\)"):
        read_wrist_and_palm_poses(_write(tmp_path, "hdup.csv", dup))
    drop = lines[0].split(",").index("nz_right_wrist_device")
    partial = [",".join(f for i, f in enumerate(line.split(",")) if i != drop) for line in lines]
    with pytest.raises(MPSFormatError, match=r"partial\.csv: v2 file with incomplete normal .*nz_right_wrist"):
        read_wrist_and_palm_poses(_write(tmp_path, "partial.csv", partial))
    nan = list(lines)
    nan[112] = _replace_field(nan[112], 10, "nan")  # ty_right_wrist_device of a tracked row
    with pytest.raises(MPSFormatError, match=r"hnan\.csv: NaN/inf .* data row 111 .*ty_right_wrist_device"):
        read_wrist_and_palm_poses(_write(tmp_path, "hnan.csv", nan))
    with pytest.raises(MPSFormatError, match=r"hcut\.csv: truncated file"):
        read_wrist_and_palm_poses(_write(tmp_path, "hcut.csv", lines[:-1] + [lines[-1][:30]], False))
    with pytest.raises(MPSFormatError, match=r"hnocol\.csv: missing required column\(s\): tracking_timestamp_us"):
        read_wrist_and_palm_poses(_write(tmp_path, "hnocol.csv", [lines[0].replace("tracking_", "t_", 1)]))


def test_frame_timestamps_bad(tmp_path: Path) -> None:
    with pytest.raises(MPSFormatError, match=r"ts\.csv: timestamps not strictly increasing .* data row 2"):
        read_frame_timestamps(_write(tmp_path, "ts.csv", ["tracking_timestamp_us", "10", "20", "15"]))
    with pytest.raises(MPSFormatError, match=r"ts2\.csv: non-integer tracking_timestamp_us at data row 1"):
        read_frame_timestamps(_write(tmp_path, "ts2.csv", ["tracking_timestamp_us", "10", "20.5"]))

"""Human converter: rectification, frame correctness, the real MPS sample, retargeting, bad input, hub push."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_emma import schema, testing
from lerobot_emma.aria.calibration import T_SENSOR_UPRIGHT, CameraCalibration
from lerobot_emma.aria.camera_models import PinholeCamera, fisheye624_project
from lerobot_emma.aria.mps import MPSFormatError
from lerobot_emma.aria.rectify import Rectifier
from lerobot_emma.datasets.human import HumanConvertConfig, build_human_episode, output_times
from lerobot_emma.datasets.writer import ConversionError, Job, WriteOptions, convert_jobs, push_to_hub
from lerobot_emma.embodiment import rig
from lerobot_emma.geometry import ground_project, pose_matrix, unicycle_step, wrap_angle
from lerobot_emma.scripts import convert_human
from lerobot_emma.scripts.convert_human import ConvertHumanConfig
from tests.datasets.parquet import column, parquet_table

# The factory FISHEYE624 calibration of the sample VRS's camera-rgb (1408 x 1408), copied from projectaria-tools.
ARIA_RGB_PARAMS = np.array(
    [607.012997, 718.517935, 703.047929, 0.404985506, -0.496065517, 0.236688974, 0.994819149, -1.57394808,
     0.608672819, -3.67219054e-04, -7.41390536e-04, -5.83998484e-04, -2.19341242e-04, 1.93626855e-04,
     -2.04247340e-04]
)  # fmt: skip
ARIA_RGB = CameraCalibration("camera-rgb", np.eye(4), "FisheyeRadTanThinPrism", ARIA_RGB_PARAMS, (1408, 1408))


def convert(monkeypatch: pytest.MonkeyPatch, *argv: str) -> dict:
    """Run ``lerobot-emma-convert-human`` on ``argv`` as its console script parses it."""
    monkeypatch.setattr(sys, "argv", ["lerobot-emma-convert-human", *argv])
    return convert_human.main()


def convert_cli(monkeypatch: pytest.MonkeyPatch, *argv: str) -> None:
    """Run the ``lerobot-emma-convert-human`` console script on ``argv`` (errors: one line, exit 1)."""
    monkeypatch.setattr(sys, "argv", ["lerobot-emma-convert-human", *argv])
    convert_human.cli()


def bright_centroid(image: np.ndarray) -> np.ndarray:
    mask = image.min(axis=2) > 128  # the white dot (the rest of the test frames is dimmer or coloured)
    v, u = np.nonzero(mask)
    assert len(u) > 0, "the dot is not in the rectified image"
    return np.array([u.mean(), v.mean()])


@pytest.mark.parametrize("point_upright", [(0.0, 0.0, 1.0), (0.35, -0.2, 1.0), (-0.5, 0.4, 1.2)])
def test_rectification_maps_a_3d_point_to_the_pinhole_pixel(point_upright) -> None:
    """A dot rendered where the fisheye model sees a 3D point lands where the upright pinhole model predicts."""
    point_upright = np.asarray(point_upright)
    point_sensor = T_SENSOR_UPRIGHT[:3, :3] @ point_upright
    size = (704, 704)  # half resolution: the calibration is rescaled
    frame = testing.fisheye_dot_frame(ARIA_RGB, size, point_sensor)
    target = PinholeCamera.from_fov(224, 224, 90.0)
    rectified = Rectifier(ARIA_RGB, size, target, upright="auto")(frame)
    assert rectified.shape == (224, 224, 3)
    np.testing.assert_allclose(bright_centroid(rectified), target.project(point_upright), atol=0.75)


def test_fisheye624_matches_projectaria_tools(mps_sample: Path) -> None:
    """Our FISHEYE624 projection equals projectaria-tools' own on the sample VRS calibration."""
    pytest.importorskip("projectaria_tools")
    vrs = mps_sample / "vrs" / "aea_recording.vrs"
    from lerobot_emma.datasets.frames import VrsFrames

    frames = VrsFrames(vrs)
    assert frames.size == (1408, 1408) and len(frames.timestamps_us) == 8
    calib = frames.calibration()
    native = frames.provider.get_device_calibration().get_camera_calib("camera-rgb")
    rng = np.random.default_rng(0)
    points = np.column_stack([rng.uniform(-0.8, 0.8, (50, 2)), rng.uniform(0.6, 2.0, 50)])
    ours = fisheye624_project(points, calib.params)
    theirs = np.array([native.project_no_checks(p) for p in points])
    np.testing.assert_allclose(ours, theirs, atol=1e-6)
    image = next(frames.iter_frames([0]))
    assert image.shape == (1408, 1408, 3) and image.dtype == np.uint8


@pytest.fixture(scope="module")
def rotating(tmp_path_factory) -> tuple[Path, Path]:
    """A head turning 90 degrees while the left hand stays fixed in the world, converted once."""
    root = tmp_path_factory.mktemp("rotating")
    recording = testing.rotating_head_recording(root / "rec", duration_s=2.0, fps=30, image_size=(48, 48))
    out = root / "dataset"
    small = HumanConvertConfig(image_height=32, image_width=32)
    convert_human.main(ConvertHumanConfig(recordings=str(recording), output=out, repo_id="local/test", convert=small,
                                          quiet=True))  # fmt: skip
    return recording, out


def expected_camera_point(hand: np.ndarray, head: np.ndarray, yaw: float) -> np.ndarray:
    """Camera (x right, y down, z forward) coordinates of a world point for a level head at ``yaw``."""
    d = hand - head
    return np.array([np.sin(yaw) * d[0] - np.cos(yaw) * d[1], -d[2], np.cos(yaw) * d[0] + np.sin(yaw) * d[1]])


def test_head_rotating_90_degrees_rotates_the_camera_frame_hand(rotating) -> None:
    """Through LeRobot's loader and express_action_chunk: camera-frame hands follow the head, chunks stay at t."""
    _, out = rotating
    ds = LeRobotDataset("local/test", root=out, delta_timestamps={"action": [k / 30 for k in range(10)]})
    hand, head = np.array([1.0, 0.2, 1.2]), np.array([0.0, 0.0, 1.6])
    n = len(ds)
    assert n == 61  # 2 s at 30 fps, both ends included
    first, last = ds[0], ds[n - 1]
    ee0, ee1 = first[schema.OBS_EE_POS].numpy()[:3], last[schema.OBS_EE_POS].numpy()[:3]
    np.testing.assert_allclose(ee0, expected_camera_point(hand, head, 0.0), atol=1e-4)
    np.testing.assert_allclose(ee1, expected_camera_point(hand, head, np.pi / 2), atol=1e-4)
    # The 90 degree head turn rotates the camera-frame hand by -90 degrees about the camera's vertical axis.
    rot = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    np.testing.assert_allclose(ee1, rot @ ee0, atol=1e-4)
    for t in (0, 30, 45):
        item = ds[t]
        chunk = schema.express_action_chunk(
            item["action"].numpy(), item[schema.OBS_CAMERA_POSE].numpy(), item[schema.OBS_BASE_POSE].numpy()
        )
        yaw_t = np.pi / 2 * t / 60
        # A hand fixed in the world stays put in the camera frame *at t*, whatever the head does next.
        np.testing.assert_allclose(chunk.ee_camera[:, :3], np.tile(expected_camera_point(hand, head, yaw_t), (10, 1)),
                                   atol=1e-4)  # fmt: skip
        np.testing.assert_allclose(chunk.ee_camera[0, :3], item[schema.OBS_EE_POS].numpy()[:3], atol=1e-4)
        # The untracked right hand is filler: exactly zero with its flag 0, in observation and action.
        assert np.all(chunk.valid[:, 1] == 1) and np.all(chunk.valid[:, 2] == 0)
        assert np.all(item["action"].numpy()[:, schema.ACTION_SLICES["ee_world"]][:, 3:] == 0)
        assert np.all(item[schema.OBS_EE_POS].numpy()[3:] == 0) and item[schema.OBS_VALID].numpy()[3] == 0
        # The camera turns with the head: its optical axis at t is the analytic heading.
        pose = item[schema.OBS_CAMERA_POSE].numpy().astype(np.float64)
        optical = pose_matrix(pose[:3], pose[3:])[:3, 2]
        np.testing.assert_allclose(optical, [np.cos(yaw_t), np.sin(yaw_t), 0.0], atol=1e-4)


def test_human_rows_carry_exact_filler_and_flags(rotating) -> None:
    """Human frames: embodiment 0, joints and wrist cameras exactly zero with validity 0, navigation valid."""
    _, out = rotating
    df = parquet_table(out)
    assert np.all(column(df, schema.OBS_EMBODIMENT) == float(schema.Embodiment.HUMAN))
    assert np.all(column(df, schema.OBS_STATE) == 0)
    valid = column(df, schema.OBS_VALID)
    assert np.all(valid[:, :2] == 0) and np.all(valid[:, 4] == 1)
    action = column(df, schema.ACTION)
    assert np.all(action[:, schema.ACTION_SLICES["joints"]] == 0)
    np.testing.assert_array_equal(action[:, schema.ACTION_SLICES["valid"]][0], [0, 1, 0, 1, 1])
    ds = LeRobotDataset("local/test", root=out)
    item = ds[10]
    assert float(item[schema.OBS_IMAGE_WRIST_LEFT].abs().max()) == 0.0
    assert float(item[schema.OBS_IMAGE_EGO].max()) > 0.2


def test_deterministic_parquet(rotating, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Same input, same options, here from the command line with a glob pattern: identical parquet contents."""
    recording, out = rotating
    again = tmp_path / "again"
    convert(monkeypatch, f"--recordings={recording.parent / 're*'}", f"--output={again}", "--repo_id=local/test",
            "--convert.image_height=32", "--convert.image_width=32", "--quiet=true")  # fmt: skip
    pd.testing.assert_frame_equal(parquet_table(out), parquet_table(again))


def test_push_to_hub_offline_fails_clearly_and_keeps_the_dataset(rotating, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    _, out = rotating
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    with pytest.raises(ConversionError, match="local dataset at .* is complete and unchanged"):
        push_to_hub(copy, "someone/emma_human")
    assert len(LeRobotDataset("local/test", root=copy)) == 61


def test_retargeted_and_raw_navigation(tmp_path: Path) -> None:
    """Eq. 1 commands are within limits and integrate to the stored poses; --convert.retarget=false is the head path."""
    recording = testing.walking_recording(tmp_path / "walk", duration_s=4.0, fps=30, image_size=(32, 32))
    options = WriteOptions(fps=30, image_shape=(32, 32, 3))
    retarget = build_human_episode(recording, HumanConvertConfig(image_height=32, image_width=32))
    raw = build_human_episode(recording, HumanConvertConfig(image_height=32, image_width=32, retarget=False))
    action = retarget.arrays[schema.ACTION].astype(np.float64)
    poses = action[:, schema.ACTION_SLICES["base_pose"]]
    v, omega = action[:, schema.ACTION_SLICES["base_command"]].T
    assert np.abs(v).max() <= 1.6 + 1e-3 and np.abs(omega).max() <= 1.5 + 1e-3
    stepped = unicycle_step(poses[:-1], v[:-1], omega[:-1], 1 / 30)
    np.testing.assert_allclose(stepped[:, :2], poses[1:, :2], atol=1e-4)
    camera = raw.arrays[schema.OBS_CAMERA_POSE].astype(np.float64)
    head = ground_project(pose_matrix(camera[:, :3], camera[:, 3:]))
    raw_poses = raw.arrays[schema.ACTION].astype(np.float64)[:, schema.ACTION_SLICES["base_pose"]]
    # The base that puts the robot's ego camera (rig.camera_pose_in_world) where the person's camera is.
    robot_camera = np.stack([rig.camera_pose_in_world(pose, rig.RigGeometry()) for pose in raw_poses])
    np.testing.assert_allclose(robot_camera[:, :2], camera[:, :2], atol=1e-5)
    np.testing.assert_allclose(wrap_angle(raw_poses[:, 2] - head[:, 2]), 0, atol=1e-5)
    np.testing.assert_allclose(raw.arrays[schema.OBS_BASE_POSE], raw_poses, atol=1e-5)
    head_config = HumanConvertConfig(image_height=32, image_width=32, retarget=False, camera_ahead_m=0.0)
    at_head = build_human_episode(recording, head_config)
    np.testing.assert_allclose(at_head.arrays[schema.OBS_BASE_POSE][:, :2], head[:, :2], atol=1e-5)
    assert np.abs(retarget.arrays[schema.OBS_BASE_POSE] - raw.arrays[schema.OBS_BASE_POSE]).max() > 1e-3
    config = HumanConvertConfig(image_height=32, image_width=32)
    job = Job(build_human_episode, (recording, config), "walk")
    summary = convert_jobs([job], tmp_path / "ds", "local/w", options, progress=False)
    assert summary["frames"] == retarget.num_frames == 120


def test_real_mps_sample_with_synthesized_video(tmp_path: Path, mps_sample: Path) -> None:
    """The real sample converts; the fisheye optical-axis dot lands at the centre of the upright pinhole view."""
    recording = testing.sample_recording(tmp_path / "rec", mps_sample, fps=30, size=(176, 176), duration_s=4.0)
    out = tmp_path / "human"
    small = HumanConvertConfig(image_height=64, image_width=64)
    cfg = ConvertHumanConfig(recordings=[str(recording)], output=out, repo_id="local/sample", convert=small,
                             preview=Path("preview.png"), quiet=True)  # fmt: skip
    summary = convert_human.main(cfg)
    assert summary["frames"] >= 100
    ds = LeRobotDataset("local/sample", root=out)
    item = ds[5]
    image = item[schema.OBS_IMAGE_EGO].permute(1, 2, 0).numpy() * 255
    np.testing.assert_allclose(bright_centroid(image), [31.5, 31.5], atol=1.5)
    assert ds.meta.fps == 30 and ds.meta.robot_type == schema.ROBOT_TYPE
    png = Path(summary["preview"])
    assert png == out / "preview.png" and png.stat().st_size > 1000


def _copy_recording(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, symlinks=True)
    return dst


def test_missing_hand_file_masks_hands(rotating, tmp_path: Path) -> None:
    recording = _copy_recording(rotating[0], tmp_path / "rec")
    (recording / "hand_tracking" / "wrist_and_palm_poses.csv").unlink()
    episode = build_human_episode(recording, HumanConvertConfig(image_height=16, image_width=16))
    assert np.all(episode.arrays[schema.OBS_EE_POS] == 0)
    assert np.all(episode.arrays[schema.OBS_VALID][:, 2:4] == 0)
    assert np.all(episode.arrays[schema.ACTION][:, schema.ACTION_SLICES["valid"]][:, 1:3] == 0)


@pytest.mark.parametrize(
    ("corrupt", "message"),
    [
        ("truncate_trajectory", "closed_loop_trajectory.csv: truncated file"),
        ("nan_trajectory", "closed_loop_trajectory.csv: NaN/inf"),
        ("nonmonotonic_rgb", "rgb_timestamps.csv: timestamps not strictly increasing"),
        ("shift_rgb", "rgb.mp4: RGB frames span .* do not overlap the trajectory"),
        ("one_frame", "rgb.mp4: only 1 frame"),
        ("frame_count", "rgb.mp4: 61 video frames but rgb_timestamps.csv has 59"),
    ],
)
def test_bad_input_names_file_and_problem(rotating, tmp_path: Path, corrupt: str, message: str) -> None:
    recording = _copy_recording(rotating[0], tmp_path / "rec")
    traj = recording / "slam" / "closed_loop_trajectory.csv"
    stamps = recording / "rgb_timestamps.csv"
    lines = stamps.read_text().splitlines()
    if corrupt == "truncate_trajectory":
        traj.write_text(traj.read_text()[:-40])
    elif corrupt == "nan_trajectory":
        rows = traj.read_text().splitlines()
        fields = rows[5].split(",")
        fields[3] = "nan"
        rows[5] = ",".join(fields)
        traj.write_text("\n".join(rows) + "\n")
    elif corrupt == "nonmonotonic_rgb":
        lines[3], lines[4] = lines[4], lines[3]
        stamps.write_text("\n".join(lines) + "\n")
    elif corrupt in ("shift_rgb", "one_frame"):
        t_end = int(traj.read_text().splitlines()[-1].split(",")[1])
        shift = 10_000_000 if corrupt == "shift_rgb" else t_end - int(lines[1].split(",")[1])
        rows = [lines[0]] + [f"{i},{int(r.split(',')[1]) + shift}" for i, r in enumerate(lines[1:])]
        stamps.write_text("\n".join(rows) + "\n")
    elif corrupt == "frame_count":
        stamps.write_text("\n".join(lines[:-2]) + "\n")
    with pytest.raises((MPSFormatError, ValueError), match=message):
        build_human_episode(recording, HumanConvertConfig(image_height=16, image_width=16))


def test_cli_reports_bad_input_and_refuses_to_overwrite(rotating, tmp_path: Path, monkeypatch) -> None:
    with pytest.raises(SystemExit, match="missing closed_loop_trajectory.csv"):
        convert_cli(monkeypatch, f"--recordings={tmp_path}", f"--output={tmp_path / 'x'}", "--convert.fps=30")
    with pytest.raises(SystemExit, match=r"no folder matches .*nothing_\*"):
        convert_cli(monkeypatch, f"--recordings={tmp_path / 'nothing_*'}", f"--output={tmp_path / 'x'}")
    with pytest.raises(SystemExit, match="already exists"):
        convert_cli(monkeypatch, f"--recordings=[{rotating[0]}]", f"--output={rotating[1]}", "--quiet=true")


def test_vrs_not_overlapping_the_trajectory_is_an_error(tmp_path: Path, mps_sample: Path) -> None:
    """The sample VRS was recorded at another time than the sample MPS: the error names both files."""
    pytest.importorskip("projectaria_tools")
    root = tmp_path / "rec"
    for rel in (
        "trajectory/closed_loop_trajectory.csv",
        "trajectory/online_calibration.jsonl",
        "vrs/aea_recording.vrs",
    ):
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).symlink_to(mps_sample / rel)
    with pytest.raises(
        MPSFormatError, match=r"aea_recording.vrs: RGB frames span .* the trajectory .*closed_loop_trajectory.csv"
    ):
        build_human_episode(root, HumanConvertConfig(resample=True))  # the sample's RGB is 20 fps


def test_rgb_frames_outside_the_trajectory_are_dropped_with_a_warning(caplog: pytest.LogCaptureFixture) -> None:
    rgb = 1_000_000 + np.arange(100) * 33_333
    with caplog.at_level("WARNING", logger="lerobot_emma.datasets.human"):
        _, shown = output_times(rgb, (int(rgb[10]), int(rgb[89])), 30, 30, Path("rgb.mp4"), Path("traj.csv"), 0.5)
    assert shown.min() == 10 and shown.max() <= 89
    assert (
        "rgb.mp4: 20 of 100 RGB frames lie outside the trajectory's time span and are dropped (10 before, 10 after)"
        in caplog.text
    )
    with pytest.raises(
        MPSFormatError, match="only 80 frame.* of its 100 RGB frames .* fewer than --convert.min_rgb_overlap=0.9"
    ):
        output_times(rgb, (int(rgb[10]), int(rgb[89])), 30, 30, Path("rgb.mp4"), Path("traj.csv"), 0.9)
    with pytest.raises(ValueError, match="min_rgb_overlap must be a fraction"):
        HumanConvertConfig(min_rgb_overlap=1.5)

"""Robot converter: ALOHA HDF5 (JPEG and raw), base odometry, units, recorded emma_sim datasets, bad input."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import cv2
import h5py
import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_emma import schema, testing
from lerobot_emma.datasets.aloha_hdf5 import AlohaFormatError, read_aloha_episode
from lerobot_emma.datasets.outcomes import OUTCOMES_FILE
from lerobot_emma.datasets.robot import (
    RobotConvertConfig,
    active_length,
    build_aloha_episode,
    build_lerobot_episode,
    fit_image,
    resample_indices,
    to_schema_joints,
)
from lerobot_emma.embodiment import viperx
from lerobot_emma.embodiment.rig import RigGeometry
from lerobot_emma.geometry import pose_matrix, transform_points
from lerobot_emma.robot_observation import RobotObservationBuilder, flatten_observation, robot_observation_features
from lerobot_emma.scripts import convert_robot
from lerobot_emma.scripts.convert_robot import ConvertRobotConfig
from tests.datasets.parquet import column, parquet_table


@pytest.fixture(scope="module")
def converted(tmp_path_factory) -> tuple[Path, Path, Path]:
    """A static JPEG-compressed and a mobile raw-image ALOHA episode, converted by the CLI with 2 workers."""
    root = tmp_path_factory.mktemp("aloha")
    static = testing.write_aloha_hdf5(root / "in" / "episode_0.hdf5", n=50, compressed=True, mobile=False)
    mobile = testing.write_aloha_hdf5(root / "in" / "episode_1.hdf5", n=100, compressed=False, mobile=True, seed=1)
    out = root / "robot"
    small = RobotConvertConfig(image_height=32, image_width=32, resample=True)  # ALOHA's 50 Hz -> 30 fps
    convert_robot.main(ConvertRobotConfig(episodes=root / "in", output=out, repo_id="local/robot", convert=small,
                                          num_workers=2, quiet=True))  # fmt: skip
    return static, mobile, out


def test_aloha_static_episode(converted) -> None:
    """Joints resampled 50 -> 30 Hz, FK grippers in the ego camera frame, navigation masked with exact zeros."""
    static, _, out = converted
    df = parquet_table(out)
    ep = df[df["episode_index"] == 0]
    with h5py.File(static) as f:
        qpos, action = f["/observations/qpos"][()], f["/action"][()]
    idx = resample_indices(len(qpos), 50, 30)
    assert len(ep) == len(idx) == 30 and np.array_equal(idx[:4], [0, 2, 3, 5])
    np.testing.assert_allclose(column(ep, schema.OBS_STATE), qpos[idx], atol=1e-6)
    acts = column(ep, schema.ACTION)
    np.testing.assert_allclose(acts[:, schema.ACTION_SLICES["joints"]], action[idx], atol=1e-6)
    # Grippers: ViperX FK through the rig's mounts, seen from the ego camera, agree with the world targets.
    camera = column(ep, schema.OBS_CAMERA_POSE)
    ee_cam = column(ep, schema.OBS_EE_POS).reshape(-1, 2, 3)
    ee_world = transform_points(pose_matrix(camera[:, :3], camera[:, 3:])[:, None], ee_cam)
    np.testing.assert_allclose(acts[:, schema.ACTION_SLICES["ee_world"]].reshape(-1, 2, 3), ee_world, atol=1e-5)
    rig = RigGeometry()
    left = viperx.forward_kinematics(qpos[idx[0], :6])[:3, 3]
    mount = np.array(rig.left_mount.pos)
    # Inverted mount (roll pi): base_link x forward, y and z flipped.
    np.testing.assert_allclose(ee_world[0, 0], mount + left * np.array([1.0, -1.0, -1.0]), atol=1e-5)
    # Static: base pose, command, phase are filler zeros with their flags 0; joints and grippers valid.
    nav = np.r_[schema.ACTION_SLICES["base_pose"], schema.ACTION_SLICES["base_command"], schema.ACTION_SLICES["phase"]]
    assert np.all(acts[:, nav] == 0)
    np.testing.assert_array_equal(acts[:, schema.ACTION_SLICES["valid"]], np.tile([1, 1, 1, 0, 0], (len(ep), 1)))
    assert np.all(column(ep, schema.OBS_BASE_POSE) == 0)
    assert np.all(column(ep, schema.OBS_EMBODIMENT) == float(schema.Embodiment.ROBOT))


def test_aloha_images_decode_to_the_source_frames(converted) -> None:
    """The ego / wrist videos show the source frames, centre-cropped and resized (up to AV1 compression)."""
    static, _, out = converted
    ds = LeRobotDataset("local/robot", root=out)
    episode = read_aloha_episode(static)
    for key, cam in ((schema.OBS_IMAGE_EGO, "cam_high"), (schema.OBS_IMAGE_WRIST_RIGHT, "cam_right_wrist")):
        decoded = (ds[4][key].permute(1, 2, 0).numpy() * 255).astype(np.float64)
        source = episode.images(cam, np.array([resample_indices(50, 50, 30)[4]]))[0]
        h, w = source.shape[:2]
        expected = cv2.resize(source[:, (w - h) // 2 : (w - h) // 2 + h], (32, 32), interpolation=cv2.INTER_AREA)
        assert np.abs(decoded - expected).mean() < 12.0


def test_lossless_conversion_decodes_to_the_frames_exactly(converted, tmp_path: Path) -> None:
    """``--lossless=true``: the video decodes to the resized source frame within RGB <-> YUV rounding (the lossy
    default, 4:2:0 at crf 23, misses by far more at 32 px)."""
    _, mobile, lossy_out = converted
    (tmp_path / "in").mkdir()
    (tmp_path / "in" / mobile.name).symlink_to(mobile)
    out = tmp_path / "robot"
    small = RobotConvertConfig(image_height=32, image_width=32, resample=True)
    convert_robot.main(ConvertRobotConfig(episodes=tmp_path / "in", output=out, repo_id="local/lossless", convert=small,
                                          lossless=True, quiet=True))  # fmt: skip
    source = read_aloha_episode(mobile).images("cam_high", np.array([resample_indices(100, 50, 30)[7]]))[0]
    expected = fit_image(source, (32, 32, 3)).astype(np.float64)
    errors = []
    for root, repo_id, episode in ((out, "local/lossless", 0), (lossy_out, "local/robot", 1)):
        ds = LeRobotDataset(repo_id, root=root, episodes=[episode])
        decoded = ds[7][schema.OBS_IMAGE_EGO].permute(1, 2, 0).numpy() * 255
        errors.append(np.abs(decoded - expected).max())
    assert errors[0] <= 2.0 < 10.0 < errors[1], errors


def test_mobile_episode_integrates_base_velocities(converted) -> None:
    """Constant (v, omega) after the first half: the base pose follows the analytic arc; phases labelled."""
    _, mobile, out = converted
    df = parquet_table(out)
    ep = df[df["episode_index"] == 1]
    with h5py.File(mobile) as f:
        base_action = f["/base_action"][()]
    idx = resample_indices(100, 50, 30)
    pose = column(ep, schema.OBS_BASE_POSE)
    t_src = np.arange(100) / 50.0
    start = int(np.argmax(base_action[:, 0] > 0))
    tau = np.clip(t_src[idx] - t_src[start], 0, None)
    v, w = 0.4, 0.3
    expected = np.stack([v / w * np.sin(w * tau), v / w * (1 - np.cos(w * tau)), w * tau], axis=1)
    np.testing.assert_allclose(pose, expected, atol=5e-3)  # explicit Euler at 50 Hz
    acts = column(ep, schema.ACTION)
    np.testing.assert_allclose(acts[:, schema.ACTION_SLICES["base_pose"]], pose, atol=1e-6)
    np.testing.assert_allclose(acts[:, schema.ACTION_SLICES["base_command"]], base_action[idx], atol=1e-6)
    assert np.all(acts[:, schema.ACTION_SLICES["valid"]][:, 3:] == 1)
    assert set(np.unique(acts[:, schema.ACTION_SLICES["phase"]])) <= {0.0, 1.0}
    # The ego camera rides on the base: its ground position moves with the base pose.
    camera = column(ep, schema.OBS_CAMERA_POSE)
    heading = pose[:, 2]
    offset = RigGeometry().ego_pos[0]
    np.testing.assert_allclose(camera[:, 0], pose[:, 0] + offset * np.cos(heading), atol=1e-5)


def test_gripper_and_joint_units() -> None:
    joints = np.zeros((2, 14))
    joints[0, [6, 13]] = viperx.GRIPPER_JOINT_OPEN
    joints[1, [6, 13]] = viperx.GRIPPER_JOINT_CLOSE
    np.testing.assert_allclose(to_schema_joints(joints, "rad", "joint_rad")[:, [6, 13]], [[1, 1], [0, 0]])
    degrees = np.full((1, 14), 30.0)  # within every ViperX joint limit
    degrees[0, [6, 13]] = 50.0
    out = to_schema_joints(degrees, "deg", "range_0_100")
    np.testing.assert_allclose(out[0, 0], np.pi / 6)
    np.testing.assert_allclose(out[0, [6, 13]], 0.5)
    finger = np.zeros((1, 14))
    finger[0, [6, 13]] = viperx.GRIPPER_FINGER_POSITION_OPEN
    np.testing.assert_allclose(to_schema_joints(finger, "rad", "finger_m")[0, [6, 13]], 1.0)
    wide = np.zeros((48, 64, 3), np.uint8)
    wide[:, 8:56] = 255
    assert fit_image(wide, (16, 16, 3)).min() == 255  # the centre crop removes the black side bands


# The mobile episode's base: commanded (0.3 m/s, 0.1 rad/s), its odometry an exact arc at (0.25 m/s, 0.5 rad/s), as a
# base that does not follow its command would record.
COMMANDED, MEASURED = (0.3, 0.1), (0.25, 0.5)


def _arc(t: np.ndarray, v: float, omega: float) -> np.ndarray:
    """(N, 3) poses of a unicycle at constant (v, omega) from the origin, integrated exactly."""
    return np.stack([v / omega * np.sin(omega * t), v / omega * (1 - np.cos(omega * t)), omega * t], axis=1)


def _recorded_emma_sim(root: Path, n: int = 20) -> Path:
    """A dataset in the layout lerobot-record writes for --robot.type=emma_sim: a mobile then a static episode."""
    from lerobot.utils.feature_utils import hw_to_dataset_features

    obs_features = robot_observation_features((32, 32, 3))
    features = {
        **hw_to_dataset_features(dict.fromkeys(schema.ROBOT_COMMAND_NAMES, float), "action"),
        **hw_to_dataset_features(obs_features, "observation"),
    }
    ds = LeRobotDataset.create("local/emma_record", 30, features, root=root, robot_type="emma_sim")
    builder = RobotObservationBuilder()
    t = np.arange(n) / 30
    for mobile, task in ((True, "hand over the glass"), (False, "wipe the table")):
        builder.reset()
        for i in range(n):
            q = np.zeros(14)
            q[[1, 8]] = -0.3 + 0.1 * np.sin(t[i])
            q[[6, 13]] = 0.5
            base = _arc(t[i : i + 1], *MEASURED)[0] if mobile else np.zeros(3)
            obs = builder(q, base)
            frame = {"observation.state": np.array(list(flatten_observation(obs).values()), dtype=np.float32)}
            frame["action"] = np.concatenate([q, COMMANDED if mobile else [0.0, 0.0]]).astype(np.float32)
            for k, name in enumerate(("ego", "wrist_left", "wrist_right")):
                frame[f"observation.images.{name}"] = np.roll(testing.pattern_frame(i, 32, 32), 3 * k, axis=0)
            frame["task"] = task
            ds.add_frame(frame)
        ds.save_episode(parallel_encoding=False)
    ds.finalize()
    return root


def test_lerobot_recorded_emma_sim_dataset(tmp_path: Path) -> None:
    """A lerobot-record dataset of emma_sim converts: same observations, joint targets, task, mobile labels."""
    root = _recorded_emma_sim(tmp_path / "rec")
    episode = build_lerobot_episode(root, 0, RobotConvertConfig(image_height=32, image_width=32))
    assert episode.task == "hand over the glass" and episode.num_frames == 20 and episode.info["mobile"]
    df = parquet_table(root)
    state = np.stack(df[df["episode_index"] == 0]["observation.state"].to_numpy())
    from lerobot_emma.robot_observation import split_robot_state

    recorded = split_robot_state(state)
    for key in (schema.OBS_STATE, schema.OBS_EE_POS, schema.OBS_WAYPOINTS, schema.OBS_CAMERA_POSE,
                schema.OBS_BASE_POSE):  # fmt: skip
        np.testing.assert_allclose(episode.arrays[key], recorded[key], atol=1e-5)
    acts = episode.arrays[schema.ACTION]
    np.testing.assert_allclose(acts[:, schema.ACTION_SLICES["base_command"]], np.tile(COMMANDED, (20, 1)), atol=1e-6)
    assert np.all(acts[:, schema.ACTION_SLICES["valid"]] == 1)
    frames = list(episode.images())
    assert len(frames) == 20 and frames[3][schema.OBS_IMAGE_EGO].shape == (32, 32, 3)
    assert np.abs(frames[3][schema.OBS_IMAGE_EGO].astype(float) - testing.pattern_frame(3, 32, 32)).mean() < 20
    static = build_lerobot_episode(root, 1, RobotConvertConfig(image_height=32, image_width=32))
    assert static.task == "wipe the table" and not static.info["mobile"] and static.num_frames == 20
    flags = static.arrays[schema.ACTION][:, schema.ACTION_SLICES["valid"]]
    np.testing.assert_array_equal(flags, np.tile([1, 1, 1, 0, 0], (20, 1)))
    assert (
        np.abs(list(static.images())[0][schema.OBS_IMAGE_EGO].astype(float) - testing.pattern_frame(0, 32, 32)).mean()
        < 20
    )


def test_odometry_base_velocity_is_what_the_base_did(tmp_path: Path) -> None:
    """``base_velocity=odometry``: the navigation action is the velocity of the recorded odometry arc, not the
    command; the base poses are the odometry either way; an HDF5 episode, without odometry, is refused."""
    root = _recorded_emma_sim(tmp_path / "rec")
    small = {"image_height": 32, "image_width": 32}
    by_odometry = build_lerobot_episode(root, 0, RobotConvertConfig(**small, base_velocity="odometry")).arrays
    by_command = build_lerobot_episode(root, 0, RobotConvertConfig(**small)).arrays
    velocity = by_odometry[schema.ACTION][:, schema.ACTION_SLICES["base_command"]]
    np.testing.assert_allclose(velocity, np.tile(MEASURED, (20, 1)), atol=1e-4)  # odometry stored as float32
    for key in (schema.OBS_BASE_POSE, schema.OBS_WAYPOINTS):
        np.testing.assert_array_equal(by_odometry[key], by_command[key])
    pose = schema.ACTION_SLICES["base_pose"]
    np.testing.assert_array_equal(by_odometry[schema.ACTION][:, pose], by_command[schema.ACTION][:, pose])
    static = build_lerobot_episode(root, 1, RobotConvertConfig(**small, base_velocity="odometry")).arrays
    assert not static[schema.ACTION][:, schema.ACTION_SLICES["base_command"]].any()  # static: navigation masked
    hdf5 = testing.write_aloha_hdf5(tmp_path / "episode_0.hdf5", n=20, compressed=False, mobile=True)
    with pytest.raises(ValueError, match=r"episode_0.hdf5: --convert.base_velocity=odometry .* has none"):
        build_aloha_episode(hdf5, RobotConvertConfig(**small, base_velocity="odometry"))
    with pytest.raises(ValueError, match="base_velocity must be one of"):
        RobotConvertConfig(base_velocity="wheels")


def test_static_phase_labels_from_the_recordings_outcomes(tmp_path: Path) -> None:
    """Static episode 1 done on its 12th frame: manipulation up to it, navigation after; the mobile episode keeps
    Alg. 1; without ``done_frame`` the error names the outcomes file."""
    root = _recorded_emma_sim(tmp_path / "rec")
    outcomes = [{"episode_index": 0, "done_frame": None}, {"episode_index": 1, "done_frame": 12}]
    (root / OUTCOMES_FILE).write_text(json.dumps(outcomes))
    config = RobotConvertConfig(image_height=32, image_width=32, static_phase_from_outcomes=True)
    acts = build_lerobot_episode(root, 1, config).arrays[schema.ACTION]
    np.testing.assert_array_equal(acts[:, schema.ACTION_SLICES["phase"]][:, 0], [0.0] * 12 + [1.0] * 8)
    np.testing.assert_array_equal(acts[:, schema.ACTION_SLICES["valid"]], np.tile([1, 1, 1, 0, 1], (20, 1)))
    mobile = build_lerobot_episode(root, 0, config).arrays[schema.ACTION]  # never reads its (absent) done frame
    assert np.all(mobile[:, schema.ACTION_SLICES["valid"]] == 1)
    (root / OUTCOMES_FILE).write_text(json.dumps(outcomes[:1]))
    with pytest.raises(ValueError, match=r"episode_outcomes.json: episode 1 has no done_frame"):
        build_lerobot_episode(root, 1, config)


@pytest.mark.parametrize(
    ("corrupt", "message"),
    [
        ("missing_action", "missing /action"),
        ("qpos_shape", r"/observations/qpos has shape \(20, 7\), expected \(T, 14\)"),
        ("nan", "NaN/inf in /observations/qpos at row 3"),
        ("empty", "empty episode"),
        ("missing_camera", "missing camera.*cam_left_wrist"),
        ("short_images", "cam_high has 10 frames, qpos has 20"),
        ("not_hdf5", "not a readable HDF5 file"),
    ],
)
def test_bad_hdf5_names_file_and_key(tmp_path: Path, corrupt: str, message: str) -> None:
    path = tmp_path / "episode.hdf5"
    if corrupt == "not_hdf5":
        path.write_text("not hdf5")
    else:
        testing.write_aloha_hdf5(path, n=20, image_hw=(8, 8), compressed=False)
        with h5py.File(path, "a") as f:
            if corrupt == "missing_action":
                del f["/action"]
            elif corrupt == "qpos_shape":
                del f["/observations/qpos"]
                f["/observations/qpos"] = np.zeros((20, 7))
            elif corrupt == "nan":
                f["/observations/qpos"][3, 2] = np.nan
            elif corrupt == "empty":
                for key in ("/observations/qpos", "/action"):
                    del f[key]
                    f[key] = np.zeros((0, 14))
            elif corrupt == "missing_camera":
                del f["/observations/images/cam_left_wrist"]
            elif corrupt == "short_images":
                data = f["/observations/images/cam_high"][:10]
                del f["/observations/images/cam_high"]
                f["/observations/images/cam_high"] = data
    with pytest.raises(AlohaFormatError, match=message) as info:
        build_aloha_episode(path)
    assert str(path) in str(info.value)


def convert(monkeypatch: pytest.MonkeyPatch, *argv: str) -> None:
    """Run the ``lerobot-emma-convert-robot`` console script on ``argv``."""
    monkeypatch.setattr(sys, "argv", ["lerobot-emma-convert-robot", *argv])
    convert_robot.cli()


def test_cli_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = f"--output={tmp_path / 'out'}"
    with pytest.raises(SystemExit, match="no \\*.hdf5 episodes"):
        convert(monkeypatch, f"--episodes={tmp_path}", out, "--quiet=true")
    bad = tmp_path / "bad.hdf5"
    bad.write_text("x")
    with pytest.raises(SystemExit, match="bad.hdf5: not a readable HDF5 file"):
        convert(monkeypatch, f"--episodes=[{bad}]", out, "--quiet=true")
    with pytest.raises(SystemExit, match="no input episodes: give --episodes"):
        convert(monkeypatch, out)
    with pytest.raises(SystemExit, match="--episode_indices selects episodes of --lerobot_root"):
        convert(monkeypatch, f"--episodes={bad}", "--episode_indices=[0]", out)
    assert not (tmp_path / "out").exists()


def test_active_length_keeps_the_last_command_change_plus_the_hold() -> None:
    command = np.zeros((100, 3))
    command[:, 0] = np.minimum(np.arange(100), 39) / 39  # moves until frame 39, then holds there
    assert active_length(command, fps=30, hold_s=None) == 100
    assert active_length(command, fps=30, hold_s=0.5) == 40 + 15
    assert active_length(command, fps=30, hold_s=10.0) == 100
    assert active_length(np.zeros((100, 3)), fps=30, hold_s=0.0) == 1  # never moved: the first frame


def test_idle_tail_is_trimmed_when_asked(tmp_path: Path) -> None:
    """The expert idles once the task is done: those frames look like the start and are dropped on request."""
    path = testing.write_aloha_hdf5(tmp_path / "episode_0.hdf5", n=100, compressed=False)
    with h5py.File(path, "r+") as f:
        f["/action"][60:] = f["/action"][60]  # the operator holds from source frame 60 (50 Hz)
    small = {"image_height": 32, "image_width": 32, "resample": True}
    full = build_aloha_episode(path, RobotConvertConfig(**small))
    trimmed = build_aloha_episode(path, RobotConvertConfig(**small, trim_idle_tail_s=0.2))
    assert full.info["idle_tail_frames_dropped"] == 0 and full.num_frames == 60
    # last change at source frame 60 = output frame 36 (30 fps), plus 0.2 s = 6 frames
    assert trimmed.num_frames == 36 + 1 + 6 and trimmed.info["idle_tail_frames_dropped"] == 60 - 43
    np.testing.assert_array_equal(trimmed.arrays[schema.ACTION], full.arrays[schema.ACTION][:43])
    assert len(list(trimmed.images())) == 43
    with pytest.raises(ValueError, match="trim_idle_tail_s must be >= 0"):
        RobotConvertConfig(trim_idle_tail_s=-1.0)

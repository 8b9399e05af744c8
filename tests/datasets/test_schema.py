"""Tests of the EMMA dataset schema: documented layout, LeRobot round trip, and express_action_chunk."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lerobot_emma.schema import (
    ACTION,
    ACTION_FLAG_DIMS,
    ACTION_GROUPS,
    ACTION_NAMES,
    ACTION_SLICES,
    FPS,
    GRIPPER_INDICES,
    IMAGE_KEYS,
    JOINT_NAMES,
    OBS_BASE_POSE,
    OBS_CAMERA_POSE,
    OBS_EE_POS,
    OBS_EMBODIMENT,
    OBS_IMAGE_EGO,
    OBS_IMAGE_WRIST_LEFT,
    OBS_IMAGE_WRIST_RIGHT,
    OBS_STATE,
    OBS_VALID,
    OBS_WAYPOINTS,
    ROBOT_COMMAND_NAMES,
    ROBOT_TYPE,
    WAYPOINT_HISTORY,
    Embodiment,
    blank_frame,
    emma_features,
    express_action_chunk,
    waypoint_names,
)

N_ACTION = 14 + 6 + 3 + 2 + 1 + 5  # joints, ee_world, base_pose, base_command, phase, valid

# --------------------------------------------------------------------------------------------
# Layout
# --------------------------------------------------------------------------------------------


def test_constants() -> None:
    assert FPS == 30
    assert ROBOT_TYPE == "emma"
    assert WAYPOINT_HISTORY == 10
    assert int(Embodiment.HUMAN) == 0 and int(Embodiment.ROBOT) == 1
    assert IMAGE_KEYS == ("observation.images.ego", "observation.images.wrist_left", "observation.images.wrist_right")
    assert (OBS_IMAGE_EGO, OBS_IMAGE_WRIST_LEFT, OBS_IMAGE_WRIST_RIGHT) == IMAGE_KEYS


def test_emma_features_keys_and_shapes() -> None:
    features = emma_features()
    expected_shapes = {
        "observation.images.ego": (224, 224, 3),
        "observation.images.wrist_left": (224, 224, 3),
        "observation.images.wrist_right": (224, 224, 3),
        "observation.state": (14,),
        "observation.ee_pos": (6,),
        "observation.waypoints": (3 * WAYPOINT_HISTORY,),
        "observation.camera_pose": (7,),
        "observation.base_pose": (3,),
        "observation.embodiment": (1,),
        "observation.valid": (5,),
        "action": (N_ACTION,),
    }
    assert set(features) == set(expected_shapes)
    for key, shape in expected_shapes.items():
        spec = features[key]
        assert tuple(spec["shape"]) == shape, key
        assert len(spec["names"]) == (len(shape) if key in IMAGE_KEYS else shape[0]), key
        assert len(set(spec["names"])) == len(spec["names"]), key
        if key in IMAGE_KEYS:
            assert spec["dtype"] == "video"
            assert list(spec["names"]) == ["height", "width", "channels"]
        else:
            assert spec["dtype"] == "float32"
    assert list(features[OBS_STATE]["names"]) == list(JOINT_NAMES)
    assert list(features[ACTION]["names"]) == list(ACTION_NAMES)
    assert list(features[OBS_CAMERA_POSE]["names"]) == ["x", "y", "z", "qx", "qy", "qz", "qw"]
    assert list(features[OBS_BASE_POSE]["names"]) == ["x", "y", "theta"]
    assert list(features[OBS_EE_POS]["names"]) == ["left_x", "left_y", "left_z", "right_x", "right_y", "right_z"]


def test_emma_features_options() -> None:
    features = emma_features(image_shape=(32, 48, 3), waypoint_history=4, use_videos=False)
    for key in IMAGE_KEYS:
        assert features[key]["dtype"] == "image"
        assert tuple(features[key]["shape"]) == (32, 48, 3)
    assert tuple(features[OBS_WAYPOINTS]["shape"]) == (12,)
    assert list(features[OBS_WAYPOINTS]["names"]) == list(waypoint_names(4))
    # each call returns independent dicts (no shared mutable state between image features)
    features[OBS_IMAGE_EGO]["shape"] = (1, 1, 3)
    assert tuple(features[OBS_IMAGE_WRIST_LEFT]["shape"]) == (32, 48, 3)
    assert tuple(emma_features()[OBS_IMAGE_EGO]["shape"]) == (224, 224, 3)


@pytest.mark.parametrize("image_shape", [(32, 32), (32, 32, 4), (0, 32, 3), (32, 32, 3, 1)])
def test_emma_features_rejects_bad_image_shape(image_shape) -> None:
    with pytest.raises(ValueError):
        emma_features(image_shape=image_shape)


def test_emma_features_rejects_empty_waypoint_history() -> None:
    with pytest.raises(ValueError):
        emma_features(waypoint_history=0)


def test_waypoint_names_newest_first() -> None:
    assert waypoint_names(2) == ("wp0.x", "wp0.y", "wp0.theta", "wp1.x", "wp1.y", "wp1.theta")
    assert len(waypoint_names()) == 30


def test_action_slices_partition_action_names() -> None:
    assert list(ACTION_GROUPS) == ["joints", "ee_world", "base_pose", "base_command", "phase", "valid"]
    assert set(ACTION_SLICES) == set(ACTION_GROUPS)
    sizes = {"joints": 14, "ee_world": 6, "base_pose": 3, "base_command": 2, "phase": 1, "valid": 5}
    covered = []
    for group, sl in ACTION_SLICES.items():
        assert sl.step in (None, 1)
        assert sl.stop - sl.start == sizes[group], group
        assert ACTION_NAMES[sl] == ACTION_GROUPS[group], group
        covered.extend(range(sl.start, sl.stop))
    assert covered == list(range(len(ACTION_NAMES)))  # contiguous, in order, no overlap, no gap
    assert len(ACTION_NAMES) == N_ACTION
    assert len(set(ACTION_NAMES)) == len(ACTION_NAMES)
    assert ACTION_NAMES[ACTION_SLICES["ee_world"]] == tuple(
        f"ee_world.{s}_{a}" for s in ("left", "right") for a in "xyz"
    )
    assert ACTION_NAMES[ACTION_SLICES["base_pose"]] == ("base.x", "base.y", "base.theta")
    assert ACTION_NAMES[ACTION_SLICES["base_command"]] == ("base.v", "base.omega")
    assert ACTION_NAMES[ACTION_SLICES["valid"]] == (
        "valid.joints",
        "valid.ee_left",
        "valid.ee_right",
        "valid.base",
        "valid.phase",
    )


def test_action_flag_dims_are_phase_and_validity() -> None:
    names = [ACTION_NAMES[i] for i in ACTION_FLAG_DIMS]
    assert names == ["phase", "valid.joints", "valid.ee_left", "valid.ee_right", "valid.base", "valid.phase"]


def test_joint_and_command_names() -> None:
    assert len(JOINT_NAMES) == 14 and len(set(JOINT_NAMES)) == 14
    assert all(n.startswith("left_") for n in JOINT_NAMES[:7])
    assert all(n.startswith("right_") for n in JOINT_NAMES[7:])
    assert [n.removeprefix("left_") for n in JOINT_NAMES[:7]] == [n.removeprefix("right_") for n in JOINT_NAMES[7:]]
    assert [JOINT_NAMES[i] for i in GRIPPER_INDICES] == ["left_gripper", "right_gripper"]
    assert len(ROBOT_COMMAND_NAMES) == 16 and len(set(ROBOT_COMMAND_NAMES)) == 16
    assert ROBOT_COMMAND_NAMES[:14] == tuple(f"{j}.pos" for j in JOINT_NAMES)
    assert ROBOT_COMMAND_NAMES[14:] == ("base_linear.vel", "base_angular.vel")
    assert ACTION_NAMES[ACTION_SLICES["joints"]] == tuple(f"joint.{j}" for j in JOINT_NAMES)


def test_blank_frame_matches_features() -> None:
    features = emma_features(image_shape=(16, 24, 3), waypoint_history=3)
    frame = blank_frame(features)
    assert set(frame) == set(features)
    for key, spec in features.items():
        value = frame[key]
        assert isinstance(value, np.ndarray), key
        assert value.shape == tuple(spec["shape"]), key
        assert value.dtype == (np.uint8 if spec["dtype"] in ("image", "video") else np.float32), key
        assert not value.any(), key
    # LeRobot's default features are never part of a frame
    with_defaults = {**features, "timestamp": {"dtype": "float32", "shape": (1,), "names": None}}
    with_defaults["frame_index"] = {"dtype": "int64", "shape": (1,), "names": None}
    assert set(blank_frame(with_defaults)) == set(features)
    # frames are independent buffers
    frame[OBS_STATE][0] = 1.0
    assert blank_frame(features)[OBS_STATE][0] == 0.0


# --------------------------------------------------------------------------------------------
# LeRobotDataset round trip
# --------------------------------------------------------------------------------------------


def _frame(features: dict, i: int) -> dict:
    rng = np.random.default_rng(i)
    frame = blank_frame(features)
    frame[OBS_IMAGE_EGO][:] = (np.arange(32 * 32 * 3).reshape(32, 32, 3) * 7 + 11 * i) % 256
    frame[OBS_IMAGE_WRIST_LEFT][:, :, 0] = 200  # red
    frame[OBS_STATE][:] = i + np.arange(14) / 10
    frame[OBS_EE_POS][:] = rng.normal(size=6)
    frame[OBS_WAYPOINTS][:] = rng.normal(size=30)
    frame[OBS_CAMERA_POSE][:] = [i, 0.0, 1.5, 0.0, 0.0, 0.0, 1.0]
    frame[OBS_BASE_POSE][:] = [0.1 * i, -0.2 * i, 4 * math.pi + 0.1 * i]  # continuous heading, not wrapped
    frame[OBS_EMBODIMENT][:] = float(Embodiment.HUMAN if i % 2 else Embodiment.ROBOT)
    frame[OBS_VALID][:] = [0, 0, 1, i % 2, 1]
    frame[ACTION][:] = rng.normal(size=N_ACTION)
    frame[ACTION][ACTION_SLICES["valid"]] = [0, 1, 1, 1, 1]
    frame["task"] = "set the table"
    return frame


def test_lerobot_dataset_round_trip(tmp_path: Path) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = emma_features(image_shape=(32, 32, 3), use_videos=False)
    root = tmp_path / "ds"
    dataset = LeRobotDataset.create(
        repo_id="local/emma_schema_test",
        fps=FPS,
        features=features,
        root=root,
        robot_type=ROBOT_TYPE,
        use_videos=False,
    )
    frames = [_frame(features, i) for i in range(10)]
    for frame in frames:
        dataset.add_frame({k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in frame.items()})
    dataset.save_episode()
    dataset.finalize()

    loaded = LeRobotDataset("local/emma_schema_test", root=root)
    assert len(loaded) == 10
    assert loaded.meta.total_episodes == 1
    assert loaded.meta.robot_type == ROBOT_TYPE
    assert loaded.fps == FPS
    for key, spec in features.items():
        assert tuple(loaded.meta.features[key]["shape"]) == tuple(spec["shape"]), key
        assert loaded.meta.features[key]["dtype"] == spec["dtype"], key
        assert list(loaded.meta.features[key]["names"]) == list(spec["names"]), key

    for i in (0, 3, 9):
        item = loaded[i]
        written = frames[i]
        assert item["task"] == "set the table"
        assert int(item["frame_index"]) == i and int(item["episode_index"]) == 0
        assert float(item["timestamp"]) == pytest.approx(i / FPS, abs=1e-6)
        for key in IMAGE_KEYS:
            image = item[key].numpy()
            assert image.shape == (3, 32, 32), key  # LeRobot returns channel-first floats in [0, 1]
            np.testing.assert_array_equal(np.round(image.transpose(1, 2, 0) * 255).astype(np.uint8), written[key])
        for key in (OBS_STATE, OBS_EE_POS, OBS_WAYPOINTS, OBS_CAMERA_POSE, OBS_BASE_POSE, OBS_VALID, ACTION):
            value = item[key].numpy()
            assert value.shape == tuple(features[key]["shape"]), key
            np.testing.assert_array_equal(value, written[key], err_msg=key)
        # a (1,) feature may come back as a scalar tensor: compare its single value
        assert item[OBS_EMBODIMENT].numel() == 1
        assert float(item[OBS_EMBODIMENT]) == float(written[OBS_EMBODIMENT][0])


# --------------------------------------------------------------------------------------------
# express_action_chunk
# --------------------------------------------------------------------------------------------


def camera_pose_7(forward, image_up, position) -> np.ndarray:
    """observation.camera_pose (xyz + quaternion xyzw) of an OpenCV camera built from its view directions."""
    z = np.asarray(forward, float) / np.linalg.norm(forward)
    y = -np.asarray(image_up, float) / np.linalg.norm(image_up)
    x = np.cross(y, z)
    return np.concatenate([position, Rotation.from_matrix(np.stack([x, y, z], axis=1)).as_quat()])


def chunk(k: int) -> np.ndarray:
    return np.zeros((k, N_ACTION))


def test_express_action_chunk_head_turning_about_vertical() -> None:
    # hands fixed in the world; the camera at (0, 0, 1.5) looks along +x, then turns 90 deg to look along +y
    action = chunk(1)
    action[0, ACTION_SLICES["ee_world"]] = [2.0, 0.0, 1.0, 0.0, 3.0, 1.5]
    before = express_action_chunk(action, camera_pose_7((1, 0, 0), (0, 0, 1), [0.0, 0.0, 1.5]), np.zeros(3))
    after = express_action_chunk(action, camera_pose_7((0, 1, 0), (0, 0, 1), [0.0, 0.0, 1.5]), np.zeros(3))
    # facing +x: right = -y world, down = -z world, forward = +x world
    np.testing.assert_allclose(before.ee_camera, [[0.0, 0.5, 2.0, -3.0, 0.0, 0.0]], atol=1e-12)
    # facing +y: right = +x world, forward = +y world
    np.testing.assert_allclose(after.ee_camera, [[2.0, 0.5, 0.0, 0.0, 0.0, 3.0]], atol=1e-12)


def test_express_action_chunk_translated_camera() -> None:
    action = chunk(2)
    action[:, ACTION_SLICES["ee_world"]] = [[1.0, 2.0, 3.0, 1.0, 2.0, 3.0], [1.0, 2.5, 3.0, 0.0, 2.0, 3.0]]
    # camera looking straight down (-z) from (1, 2, 4), image-up along +y
    out = express_action_chunk(action, camera_pose_7((0, 0, -1), (0, 1, 0), [1.0, 2.0, 4.0]), np.zeros(3))
    # right = +x world, down = -y world, forward = -z world
    np.testing.assert_allclose(
        out.ee_camera, [[0.0, 0.0, 1.0, 0.0, 0.0, 1.0], [0.0, -0.5, 1.0, -1.0, 0.0, 1.0]], atol=1e-12
    )


def test_express_action_chunk_base_targets() -> None:
    action = chunk(4)
    base = ACTION_SLICES["base_pose"]
    action[0, base] = [1.0, 3.0, np.pi / 2]  # 2 m ahead of a base at (1, 1) facing +y
    action[1, base] = [0.0, 1.0, np.pi]  # 1 m to its left, turned left by 90 deg
    action[2, base] = [1.0, 1.0, np.pi / 2 + 4 * np.pi + 0.3]  # two turns later: relative heading stays 0.3
    action[3, base] = [1.0, 1.0, np.pi / 2 - 1.5 * np.pi]  # -270 deg is +90 deg
    out = express_action_chunk(action, np.array([0, 0, 0, 0, 0, 0, 1.0]), np.array([1.0, 1.0, np.pi / 2]))
    expected = [[2.0, 0.0, 0.0], [0.0, 1.0, np.pi / 2], [0.0, 0.0, 0.3], [0.0, 0.0, np.pi / 2]]
    np.testing.assert_allclose(out.base_relative, expected, atol=1e-9)
    assert np.all(out.base_relative[:, 2] >= -np.pi) and np.all(out.base_relative[:, 2] < np.pi)
    # the same targets seen from a base whose continuous heading already made several turns
    out_turned = express_action_chunk(
        action, np.array([0, 0, 0, 0, 0, 0, 1.0]), np.array([1.0, 1.0, np.pi / 2 + 6 * np.pi])
    )
    np.testing.assert_allclose(out_turned.base_relative, expected, atol=1e-9)


def test_express_action_chunk_passes_other_groups_through() -> None:
    rng = np.random.default_rng(0)
    action = rng.normal(size=(5, N_ACTION))
    out = express_action_chunk(action, np.array([0.3, -1.0, 1.2, 0, 0, 0, 1.0]), np.array([0.0, 0.0, 0.4]))
    np.testing.assert_array_equal(out.joints, action[:, :14])
    np.testing.assert_array_equal(out.base_command, action[:, 23:25])
    np.testing.assert_array_equal(out.phase, action[:, 25])
    np.testing.assert_array_equal(out.valid, action[:, 26:31])
    assert out.ee_camera.shape == (5, 6) and out.base_relative.shape == (5, 3)
    # identity rotation: camera-frame positions are the world positions minus the camera position
    np.testing.assert_allclose(out.ee_camera, action[:, 14:20] - np.tile([0.3, -1.0, 1.2], 2), atol=1e-12)


def test_express_action_chunk_accepts_float32_dataset_rows() -> None:
    action = chunk(3).astype(np.float32)
    out = express_action_chunk(action, np.array([0, 0, 0, 0, 0, 0, 1], np.float32), np.zeros(3, np.float32))
    assert out.ee_camera.shape == (3, 6)


@pytest.mark.parametrize("shape", [(N_ACTION,), (4, N_ACTION - 1), (4, N_ACTION + 1), (2, 4, N_ACTION)])
def test_express_action_chunk_rejects_wrong_shape(shape) -> None:
    with pytest.raises(ValueError):
        express_action_chunk(np.zeros(shape), np.array([0, 0, 0, 0, 0, 0, 1.0]), np.zeros(3))

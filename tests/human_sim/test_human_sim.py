"""Tests of the simulated person: its recording is a real-format Aria recording whose content is the scripted truth.

One rendered episode is recorded per module (a few seconds) and read back only through the project's real
Aria readers, the ones used on the public MPS sample; facts are checked against the independent scripted
truth in ``ground_truth.json``, the real sample's column layouts, and the rendered pixels.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import av
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lerobot_emma import human_sim
from lerobot_emma.aria import (
    AriaRecording,
    CameraCalibration,
    read_closed_loop_trajectory,
    read_frame_timestamps,
    read_open_loop_trajectory,
    read_wrist_and_palm_poses,
    rgb_calibration,
    writers,
)
from lerobot_emma.aria.align import device_poses_at, palms_in_world
from lerobot_emma.aria.calibration import upright_T_device_camera
from lerobot_emma.aria.camera_models import PinholeCamera
from lerobot_emma.aria.rectify import Rectifier
from lerobot_emma.datasets.ego import recording_phases
from lerobot_emma.envs import scene as task_scene
from lerobot_emma.geometry import ground_project, invert_pose, transform_points, up_from_gravity, wrap_angle
from lerobot_emma.human_sim.body import NECK_TO_EYE
from lerobot_emma.human_sim.motions.handover_wine import PALM_TO_STEM
from lerobot_emma.phase import MANIPULATION, NAVIGATION, identify_phases, mean_over_frames
from lerobot_emma.scripts import record_human

SEED = 3
# an upright pinhole camera and the Aria-like fisheye stored rotated; small frames and a brisk walk keep this fast
CAMERAS = {
    "pinhole": human_sim.HumanDemoConfig(image_size=160, walk_speed=1.2),
    "fisheye": human_sim.HumanDemoConfig(camera_model="fisheye", image_size=128, walk_speed=1.2),
}


@pytest.fixture(scope="module")
def episodes(tmp_path_factory: pytest.TempPathFactory) -> dict[str, human_sim.EpisodeInfo]:
    root = tmp_path_factory.mktemp("human")
    return {name: human_sim.record_episode(root / name, "handover_wine", SEED, cfg) for name, cfg in CAMERAS.items()}


@pytest.fixture(scope="module", params=sorted(CAMERAS))
def episode(request: pytest.FixtureRequest, episodes: dict[str, human_sim.EpisodeInfo]) -> human_sim.EpisodeInfo:
    return episodes[request.param]


@pytest.fixture(scope="module")
def rec(episode: human_sim.EpisodeInfo) -> AriaRecording:
    return AriaRecording.from_folder(episode.path)


@pytest.fixture(scope="module")
def truth(episode: human_sim.EpisodeInfo) -> dict:
    return json.loads((episode.path / human_sim.GROUND_TRUTH).read_text())


@pytest.fixture(scope="module")
def video(rec: AriaRecording) -> list[np.ndarray]:
    with av.open(str(rec.rgb_video)) as container:
        return [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]


def _T_device_upright(calib: CameraCalibration) -> np.ndarray:
    """The upright ego camera: pinhole frames are stored upright, fisheye (Aria sensor) frames rotated."""
    return calib.T_device_camera if calib.model == "Pinhole" else upright_T_device_camera(calib)


def _camera_poses(rec: AriaRecording) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(frame timestamps, T_world_camera of the stored frames, T_world_upright) at the RGB frames."""
    traj = read_closed_loop_trajectory(rec.closed_loop_trajectory)
    ts = read_frame_timestamps(rec.rgb_timestamps)
    calib = rgb_calibration(rec.calibration)
    T_world_device = device_poses_at(traj, ts)
    return ts, T_world_device @ calib.T_device_camera, T_world_device @ _T_device_upright(calib)


def _header(path: Path) -> list[str]:
    return path.read_text().splitlines()[0].strip().split(",")


# ------------------------------------------------------------------------------------------------ format
def test_recording_parses_with_the_real_readers(rec: AriaRecording, video: list[np.ndarray], truth: dict) -> None:
    assert rec.rgb_source == "video" and rec.has_hands and rec.calibration == rec.calibration_json
    traj = read_closed_loop_trajectory(rec.closed_loop_trajectory)
    np.testing.assert_allclose(np.median(np.diff(traj.timestamps_us)), 1000)  # ~1 kHz device clock, us
    np.testing.assert_allclose(traj.gravity, np.tile([0.0, 0.0, -9.81], (len(traj), 1)))
    assert np.all(traj.quality_score > 0) and traj.utc_timestamps_ns is not None
    odo = read_open_loop_trajectory(rec.open_loop_trajectory)
    np.testing.assert_array_equal(odo.timestamps_us, traj.timestamps_us)
    hands = read_wrist_and_palm_poses(rec.wrist_and_palm_poses)
    assert hands.version == 2
    assert hands.left_tracked.any() and hands.right_tracked.any() and not hands.right_tracked.all()
    assert set(np.unique(hands.right_confidence[~hands.right_tracked])) == {-1.0}  # MPS's untracked hand
    stamps = read_frame_timestamps(rec.rgb_timestamps)
    assert len(stamps) == len(video) == len(truth["frames"]["phase"])
    np.testing.assert_array_equal(stamps, truth["frames"]["tracking_timestamp_us"])
    np.testing.assert_allclose(np.diff(stamps), 1e6 / 30, atol=1)
    assert traj.timestamps_us[0] <= stamps[0] and stamps[-1] <= traj.timestamps_us[-1]
    calib = rgb_calibration(rec.calibration)
    size = calib.image_size
    assert calib.model in ("Pinhole", "FisheyeRadTanThinPrism") and video[0].shape == (size[1], size[0], 3)
    # the written velocities are the device's, in the device frame (MPS convention), to finite differences
    t = traj.timestamps_us / 1e6
    R = np.stack([device_poses_at(traj, traj.timestamps_us[i : i + 1])[0, :3, :3] for i in range(0, len(t), 997)])
    v_world = np.gradient(traj.positions, t, axis=0)[::997]
    np.testing.assert_allclose(traj.linear_velocity[::997], np.einsum("nji,nj->ni", R, v_world), atol=2e-3)
    rot = Rotation.from_quat(traj.quaternions)
    omega = (rot[:-1].inv() * rot[1:]).as_rotvec() / np.diff(t)[:, None]  # body-frame rate between samples
    np.testing.assert_allclose(traj.angular_velocity_device[1:-1:997], omega[1::997], atol=2e-2)


def test_column_layouts_equal_the_real_sample(rec: AriaRecording, mps_sample: Path) -> None:
    assert _header(rec.closed_loop_trajectory) == _header(mps_sample / "trajectory" / "closed_loop_trajectory.csv")
    assert _header(rec.open_loop_trajectory) == _header(mps_sample / "trajectory" / "open_loop_trajectory.csv")
    assert _header(rec.wrist_and_palm_poses) == _header(mps_sample / "hand_tracking" / "wrist_and_palm_poses_v2.csv")
    # the RGB extrinsics are the real sample's: the device frame is the left SLAM camera, not the RGB camera
    real = rgb_calibration(mps_sample / "trajectory" / "online_calibration.jsonl")
    ours = rgb_calibration(rec.calibration)
    np.testing.assert_allclose(_T_device_upright(ours), upright_T_device_camera(real), atol=1e-6)


# ------------------------------------------------------------------------------------------------ motion
def test_ground_projection_matches_the_scripted_walk(rec: AriaRecording, truth: dict) -> None:
    traj = read_closed_loop_trajectory(rec.closed_loop_trajectory)
    _, _, T_world_camera = _camera_poses(rec)
    ground = ground_project(T_world_camera, up=up_from_gravity(traj.gravity[0]))
    frames = truth["frames"]
    np.testing.assert_allclose(ground[:, :2], np.asarray(frames["camera_position"])[:, :2], atol=1e-4)
    np.testing.assert_allclose(wrap_angle(ground[:, 2] - np.asarray(frames["head_yaw"])), 0.0, atol=1e-4)
    np.testing.assert_allclose(T_world_camera[:, 2, 3], 1.6, atol=0.05)  # eye height
    body = np.asarray(frames["body_pose"])
    offset = np.linalg.norm(ground[:, :2] - body[:, :2], axis=1)  # the eye sits ahead of the neck, plus sway
    assert offset.max() < NECK_TO_EYE + 0.03 and np.median(offset) > NECK_TO_EYE - 0.02
    walked = np.linalg.norm(np.diff(body[:, :2], axis=0), axis=1).sum()
    start, recipient = body[0, :2], np.asarray(truth["scene"]["person"][:2])
    assert walked > np.linalg.norm(recipient - start) - 1.0  # it walked to the recipient


def test_walk_is_omnidirectional_and_head_yaw_is_decoupled(rec: AriaRecording, truth: dict) -> None:
    _, _, T_world_camera = _camera_poses(rec)
    head = ground_project(T_world_camera)[:, 2]  # heading seen in the recording
    body = np.asarray(truth["frames"]["body_pose"])
    vel = np.gradient(body[:, :2], 1 / 30, axis=0)
    moving = np.linalg.norm(vel, axis=1) > 0.2
    walk_dir = np.arctan2(vel[:, 1], vel[:, 0])
    off = np.abs(wrap_angle(head - walk_dir))[moving]
    assert (off < np.radians(15)).mean() > 0.4  # mostly walking forward, looking ahead
    assert ((off > np.radians(60)) & (off < np.radians(120))).sum() >= 10  # side steps
    assert (off > np.radians(150)).sum() >= 5  # a step backwards
    assert ((off > np.radians(20)) & (off < np.radians(50))).sum() >= 5  # a head glance while walking
    # turning in place: the heading sweeps > 90 deg while the body stays within 5 cm
    speed = np.linalg.norm(vel, axis=1)
    still = speed < 0.05
    turn_rate = np.abs(np.gradient(np.unwrap(head), 1 / 30))
    assert (still & (turn_rate > 1.0)).sum() >= 15
    # head yaw differs from the torso heading where scripted (the head leads the turns)
    assert np.abs(wrap_angle(head - body[:, 2])).max() > np.radians(40)


def test_carrying_hand_is_at_the_glass(rec: AriaRecording, truth: dict) -> None:
    traj = read_closed_loop_trajectory(rec.closed_loop_trajectory)
    hands = read_wrist_and_palm_poses(rec.wrist_and_palm_poses)
    ts = np.asarray(truth["frames"]["tracking_timestamp_us"])
    palms = palms_in_world(hands, traj, ts)
    glass = np.asarray(truth["frames"]["glass_position"])
    holder = np.asarray(truth["frames"]["glass_holder"])
    held = (holder == 1) & np.isfinite(palms[:, 1]).all(axis=1)
    assert held.sum() >= 20
    stem = glass[held] + [0.0, 0.0, truth["scene"]["glass_grasp_height"]]
    np.testing.assert_allclose(np.linalg.norm(palms[held, 1] - stem, axis=1), PALM_TO_STEM, atol=0.01)
    # handed over: the glass ends with its bowl at the recipient's grasp site, and the glass moved there
    bowl = glass[-1] + [0.0, 0.0, truth["scene"]["glass_bowl_height"]]
    np.testing.assert_allclose(bowl, truth["scene"]["recipient_grasp"], atol=0.01)
    assert holder[0] == 0 and holder[-1] == 2


# ------------------------------------------------------------------------------------------------ pixels
def _patch(img: np.ndarray, u: float, v: float) -> np.ndarray:
    i, j = int(round(v)), int(round(u))
    assert 1 <= i < img.shape[0] - 1 and 1 <= j < img.shape[1] - 1, f"({u:.1f}, {v:.1f}) outside the image"
    return np.median(img[i - 1 : i + 2, j - 1 : j + 2].reshape(-1, 3), axis=0)


def _project(T_world_camera: np.ndarray, calib: CameraCalibration, point: np.ndarray) -> tuple[float, float]:
    """Pixel of a world point by analytic geometry: pinhole, or the equidistant fisheye ``r = f * theta``.

    The simulated fisheye is a Fisheye624 calibration with zero distortion coefficients, for which the model
    reduces to ``r = f * theta`` about the principal point (independent of the project's camera models).
    """
    x, y, z = transform_points(invert_pose(T_world_camera), point)
    assert z > 0
    if calib.model == "Pinhole":
        fx, fy, cx, cy = calib.params
        return fx * x / z + cx, fy * y / z + cy
    f, cx, cy, *distortion = calib.params
    assert not any(distortion), "the simulated fisheye has no distortion"
    r = np.hypot(x, y)
    theta = np.arctan2(r, z)
    return cx + f * theta * x / r, cy + f * theta * y / r


def test_world_points_project_to_where_they_are_seen(rec: AriaRecording, video: list[np.ndarray], truth: dict):
    calib = rgb_calibration(rec.calibration)
    _, T_sensor, T_upright = _camera_poses(rec)
    glass = np.asarray(truth["frames"]["glass_position"])
    bowl = glass[0] + [0.0, 0.0, truth["scene"]["glass_bowl_height"]]
    mat = np.array([*truth["scene"]["mats"]["mat"], task_scene.TABLE_HEIGHT]) + [0.1, 0.16, 0.002]
    # frame 0 as stored, through the written T_device_camera and intrinsics
    c_bowl = _patch(video[0], *_project(T_sensor[0], calib, bowl))
    c_mat = _patch(video[0], *_project(T_sensor[0], calib, mat))
    assert c_bowl.min() > 160 and c_bowl.max() - c_bowl.min() < 60, c_bowl  # the pale glass
    assert c_mat[2] > c_mat[0] + 80, c_mat  # the blue mat
    if calib.model != "Pinhole":  # Aria-like frames are stored rotated: np.rot90(k=-1) is projectaria's upright
        upright = np.rot90(video[0], k=-1)
        np.testing.assert_allclose(_patch(upright, *_project(T_upright[0], calib, bowl)), c_bowl, atol=1)
    # at the handover stance the recipient is in view: skin-coloured head, green shirt
    px, py, _ = truth["scene"]["person"]
    start = next(s for s in truth["segments"] if s["name"] == "handover")
    k = int(np.searchsorted(truth["frames"]["tracking_timestamp_us"], start["start_us"])) + 5
    head = _patch(video[k], *_project(T_sensor[k], calib, np.array([px, py, 1.62])))
    shirt = _patch(video[k], *_project(T_sensor[k], calib, np.array([px, py, 1.2])))
    assert head[0] > head[1] > head[2] and head[0] > 140, head
    assert shirt[1] > shirt[0] + 20 and shirt[1] > shirt[2] + 20, shirt


def _frames(path: Path) -> list[np.ndarray]:
    with av.open(str(path / "rgb.mp4")) as container:
        return [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]


def test_rectified_fisheye_equals_the_pinhole_view(episodes: dict[str, human_sim.EpisodeInfo]) -> None:
    """The converter's rectification of the rotated fisheye stream gives the pinhole stream of the same scene."""
    pinhole, fisheye = (AriaRecording.from_folder(episodes[k].path) for k in ("pinhole", "fisheye"))
    size = CAMERAS["pinhole"].image_size
    target = PinholeCamera.from_fov(size, size, CAMERAS["pinhole"].camera.fov_deg)
    rectifier = Rectifier(rgb_calibration(fisheye.calibration), (128, 128), target, upright="auto")
    a, b = _frames(pinhole.root), _frames(fisheye.root)
    for k in (0, len(a) // 2, len(a) - 1):
        n = size // 8  # compare 8x8-pixel blocks: the fisheye has fewer pixels
        ref = a[k].reshape(n, 8, n, 8, 3).mean(axis=(1, 3))
        got = rectifier(b[k]).astype(float).reshape(n, 8, n, 8, 3).mean(axis=(1, 3))
        assert np.abs(got - ref).mean() < 4.0, k  # measured ~1.8
        rotated = np.rot90(got, k=1)  # a frame left rotated (wrong upright convention) would not match
        assert np.abs(rotated - ref).mean() > 2 * np.abs(got - ref).mean(), k


# ------------------------------------------------------------------------------------------------ phases
def test_phase_identification_scores_against_the_truth(rec: AriaRecording, truth: dict) -> None:
    traj = read_closed_loop_trajectory(rec.closed_loop_trajectory)
    hands = read_wrist_and_palm_poses(rec.wrist_and_palm_poses)
    ts, _, T_world_camera = _camera_poses(rec)
    labels = identify_phases(T_world_camera[:, :3, 3], palms_in_world(hands, traj, ts), fps=30.0)
    phase = np.asarray(truth["frames"]["phase"])
    assert set(np.unique(phase)) == {MANIPULATION, NAVIGATION}
    assert [s["phase"] for s in truth["segments"]] == [MANIPULATION, NAVIGATION, MANIPULATION, NAVIGATION]
    assert mean_over_frames(labels, phase) >= 0.9
    # The bench's and the demo's path: the recording labelled at 30 fps, the sidecar read at those times.
    own_times = np.asarray(truth["frames"]["tracking_timestamp_us"])
    np.testing.assert_array_equal(human_sim.ground_truth_phases(rec.root, own_times), phase)
    times, _, diag = recording_phases(rec.root, 30.0)
    assert mean_over_frames(diag.labels, human_sim.ground_truth_phases(rec.root, times)) >= 0.9


def test_ground_truth_phases_need_the_sidecar(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="ground_truth.json: no ground truth"):
        human_sim.ground_truth_phases(tmp_path, np.array([0]))


# ------------------------------------------------------------------------------------------------ CLI, errors
def record(monkeypatch: pytest.MonkeyPatch, *argv: str) -> list[dict]:
    """Run ``lerobot-emma-record-human`` on ``argv`` as its console script parses it."""
    monkeypatch.setattr(sys, "argv", ["lerobot-emma-record-human", *argv])
    return record_human.main()


def test_cli_writes_seeded_episodes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "human"
    summaries = record(monkeypatch, "--episodes=2", "--seed=5", f"--out={out}", "--sim.render=false")
    assert [s["seed"] for s in summaries] == [5, 6]
    index = json.loads((out / record_human.INDEX).read_text())
    assert [Path(e["path"]).name for e in index["episodes"]] == ["episode_000000", "episode_000001"]
    people = []
    for e in index["episodes"]:
        rec = AriaRecording.from_folder(e["path"], require_rgb=False)
        assert rec.rgb_source is None and read_closed_loop_trajectory(rec.closed_loop_trajectory).frame == "world"
        people.append(json.loads((Path(e["path"]) / human_sim.GROUND_TRUTH).read_text())["scene"]["person"])
    assert people[0] != people[1]
    # same seed, same recording (byte for byte), here from a config object instead of a command line
    again = tmp_path / "again"
    record_human.main(record_human.RecordHumanConfig(out=again, seed=5, sim=human_sim.HumanDemoConfig(image_size=64)))
    csv = Path("mps/slam/closed_loop_trajectory.csv")
    assert (again / "episode_000000" / csv).read_bytes() == (out / "episode_000000" / csv).read_bytes()
    # an existing episode is not overwritten without --overwrite=true
    with pytest.raises(SystemExit, match="already exists .*--overwrite=true"):
        record(monkeypatch, "--episodes=1", f"--out={out}", "--sim.render=false")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--episodes=0"], "--episodes must be >= 1"),
        (["--seed=-1"], "--seed must be >= 0"),
        (["--task=fly_to_mars"], "--task must be one of grocery_shopping, handover_wine"),
        (["--sim.fps=0"], "HumanDemoConfig.fps"),
        (["--sim.image_size=4"], "HumanDemoConfig.image_size"),
        (["--episodes=two"], "`episodes`: Couldn't parse 'two'"),
    ],
)
def test_cli_rejects_bad_arguments(
    tmp_path: Path, argv: list[str], message: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """A value the config rejects is a one-line error naming the option; nothing is written."""
    monkeypatch.setattr(sys, "argv", ["lerobot-emma-record-human", *argv, f"--out={tmp_path / 'x'}"])
    with pytest.raises(SystemExit) as exc:
        record_human.cli()
    assert exc.value.code != 0
    assert message in f"{exc.value.code}\n{capsys.readouterr().err}"
    assert not (tmp_path / "x").exists()


def test_api_errors_are_clear(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ValueError, match="unknown simulated-person task 'table_flip'"):
        human_sim.record_episode(tmp_path / "a", "table_flip", 0)
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        human_sim.record_episode(tmp_path / "a", seed=-3)
    with pytest.raises(ValueError, match="camera_model"):
        human_sim.HumanDemoConfig(camera_model="sideways")
    with pytest.raises(ValueError, match="field of view"):
        human_sim.HumanDemoConfig(camera_model="fisheye", fov_deg=179.0)
    with pytest.raises(ValueError, match="walk_speed"):
        human_sim.HumanDemoConfig(walk_speed=5.0)
    (tmp_path / "taken").mkdir()
    with pytest.raises(FileExistsError, match="already exists"):
        human_sim.record_episode(tmp_path / "taken", config=human_sim.HumanDemoConfig(image_size=64))

    # a failure while writing leaves no half-written recording behind
    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(writers, "write_calibration_json", boom)
    with pytest.raises(OSError, match="disk full"):
        human_sim.record_episode(tmp_path / "b", config=human_sim.HumanDemoConfig(image_size=64))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


def test_motion_scripts_are_registered_per_task() -> None:
    """The extension point for new tasks: one registered motion script per task of envs.tasks."""
    from lerobot_emma.envs.tasks import TASKS
    from lerobot_emma.human_sim.motion import MotionScript, motion_script, register_motion
    from lerobot_emma.human_sim.motions.handover_wine import HandoverWineMotion

    assert {"handover_wine", "handover_wine_scene_gen"} <= set(human_sim.HUMAN_TASKS) <= set(TASKS)
    assert motion_script("handover_wine_scene_gen") is HandoverWineMotion
    with pytest.raises(ValueError, match="already registered"):
        register_motion("handover_wine")(type("AnotherHandover", (MotionScript,), {}))
    with pytest.raises(ValueError, match="unknown simulated-person task 'fly'"):
        motion_script("fly")


def test_push_chair_hands_hold_the_posts_and_the_chair_ends_pushed_in(tmp_path: Path) -> None:
    """The MPS hand tracking puts the palms at the chair's posts while it moves with them, and the chair ends
    where the task's ``push_in`` stage counts it as pushed in, square to the edge."""
    from lerobot_emma.envs.tasks import TUCK_GAP, TUCK_YAW_TOL

    info = human_sim.record_episode(tmp_path / "chair", "push_chair", 2, human_sim.HumanDemoConfig(image_size=64))
    rec = AriaRecording.from_folder(info.path)
    truth = json.loads((info.path / human_sim.GROUND_TRUTH).read_text())
    assert [s["name"] for s in truth["segments"]] == ["walk_to_chair", "grasp_chair", "push_in", "release"]
    ts = np.asarray(truth["frames"]["tracking_timestamp_us"])
    palms = palms_in_world(
        read_wrist_and_palm_poses(rec.wrist_and_palm_poses), read_closed_loop_trajectory(rec.closed_loop_trajectory), ts
    )
    chair = np.asarray(truth["frames"]["chair_pose"])
    push = next(s for s in truth["segments"] if s["name"] == "push_in")
    pushing = (ts >= push["start_us"]) & (ts < push["end_us"]) & np.isfinite(palms).all(axis=(1, 2))
    assert pushing.sum() >= 30 and np.ptp(chair[pushing, 0]) > 1.0  # it moved with the hands
    px, py, _, _ = task_scene.CHAIR_POSTS
    for side, sy in ((0, 1.0), (1, -1.0)):  # hands (left, right) and posts (+y, -y)
        c, s = np.cos(chair[pushing, 2]), np.sin(chair[pushing, 2])
        post = chair[pushing, :2] + np.column_stack([c * px - s * sy * py, s * px + c * sy * py])
        gap = np.linalg.norm(palms[pushing, side, :2] - post, axis=1)
        np.testing.assert_allclose(gap, PALM_TO_STEM, atol=0.01)
        np.testing.assert_allclose(palms[pushing, side, 2], task_scene.CHAIR_GRASP_HEIGHT, atol=0.01)
    x, y, yaw = chair[-1]
    edge_x = truth["scene"]["table_edge_x"]
    assert 0.0 < edge_x - (x + task_scene.CHAIR_BACK_FRONT) < TUCK_GAP and abs(yaw) < TUCK_YAW_TOL
    np.testing.assert_allclose(chair[0], truth["scene"]["chair_start"], atol=1e-6)


def test_table_service_person_serves_the_table_and_alg1_finds_its_phases(tmp_path: Path) -> None:
    """Each held object stays rigid with the tracked palm(s) holding it, every object ends where the task's
    ``place_*`` stages want it (utensils left of the mat, croissant on the plate, plate on the mat centre, on the
    table top), and Alg. 1 with the paper's values labels the eight segments (MoF >= 0.92, issue target)."""
    from lerobot_emma.envs.tasks import TableService
    from lerobot_emma.human_sim.holding import BOTH, LEFT, ON, REST, RIGHT

    config = human_sim.HumanDemoConfig(render=False)
    info = human_sim.record_episode(tmp_path / "service", "table_service", 4, config)
    rec = AriaRecording.from_folder(info.path, require_rgb=False)
    truth = json.loads((info.path / human_sim.GROUND_TRUTH).read_text())
    assert [(s["name"], s["phase"]) for s in truth["segments"]] == [
        ("pick_utensils", MANIPULATION), ("walk_to_dining", NAVIGATION), ("place_utensils", MANIPULATION),
        ("walk_to_kitchen", NAVIGATION), ("pick_croissant", MANIPULATION), ("place_croissant", MANIPULATION),
        ("pick_plate", MANIPULATION), ("carry_plate", NAVIGATION), ("place_plate", MANIPULATION),
    ]  # fmt: skip
    frames = truth["frames"]
    ts = np.asarray(frames["tracking_timestamp_us"])
    palms = palms_in_world(
        read_wrist_and_palm_poses(rec.wrist_and_palm_poses), read_closed_loop_trajectory(rec.closed_loop_trajectory), ts
    )
    grips = {LEFT: palms[:, 0], RIGHT: palms[:, 1], BOTH: palms.mean(axis=1)}
    carried = {}
    for name, hand in (("utensils", LEFT), ("croissant_0", RIGHT), ("plate", BOTH)):
        position, holder = np.asarray(frames[f"{name}_position"]), np.asarray(frames[f"{name}_holder"])
        held = (holder == hand) & np.isfinite(grips[hand]).all(axis=1)
        assert held.sum() >= 30 and np.ptp(np.linalg.norm(position[held] - grips[hand][held], axis=1)) < 0.01, name
        carried[name] = np.ptp(position[held, 1])
        assert holder[0] == REST
        np.testing.assert_allclose(position[0], truth["scene"]["objects"][name][:2] + [position[0, 2]], atol=1e-6)
    assert carried["utensils"] > 1.5 and carried["plate"] > 1.5  # from the kitchen to the dining table
    last = {n: np.asarray(frames[f"{n}_position"])[-1] for n in ("utensils", "plate", "croissant_0")}
    mat = tuple(truth["scene"]["mats"]["dining_mat"])
    np.testing.assert_allclose(last["utensils"][:2], TableService.utensils_place_xy(mat), atol=0.005)
    np.testing.assert_allclose(last["plate"][:2], mat, atol=0.005)
    on_table = task_scene.TABLE_HEIGHT + np.array([task_scene.UTENSILS_HALF[2], 0.0])
    np.testing.assert_allclose([last["utensils"][2], last["plate"][2]], on_table, atol=0.005)
    croissant_off_centre = np.linalg.norm(last["croissant_0"][:2] - last["plate"][:2])
    assert croissant_off_centre < task_scene.PLATE_RADIUS - task_scene.CROISSANT_HALF[0]
    assert last["croissant_0"][2] > last["plate"][2] + task_scene.PLATE_FLOOR
    assert np.asarray(frames["croissant_0_holder"])[-1] == ON
    times, _, diag = recording_phases(rec.root, 30.0)
    assert mean_over_frames(diag.labels, human_sim.ground_truth_phases(rec.root, times)) >= 0.92


def test_grocery_person_bags_the_groceries_and_alg1_finds_its_phases(tmp_path: Path) -> None:
    """Both hands grab the pouch and the chip bag at once and hold them rigidly, the popcorn bag and the shopping
    bag are carried by both hands, every product ends in the bag and the bag on the back table; Alg. 1 with the
    paper's values labels the seven segments (MoF >= 0.92)."""
    from lerobot_emma.envs.tasks import GroceryShopping
    from lerobot_emma.human_sim.holding import BOTH, LEFT, ON, RIGHT

    info = human_sim.record_episode(tmp_path / "shop", "grocery_shopping", 3, human_sim.HumanDemoConfig(render=False))
    rec = AriaRecording.from_folder(info.path, require_rgb=False)
    truth = json.loads((info.path / human_sim.GROUND_TRUTH).read_text())
    assert [s["phase"] for s in truth["segments"]] == [MANIPULATION] * 5 + [NAVIGATION, MANIPULATION]
    frames = truth["frames"]
    ts = np.asarray(frames["tracking_timestamp_us"])
    palms = palms_in_world(
        read_wrist_and_palm_poses(rec.wrist_and_palm_poses), read_closed_loop_trajectory(rec.closed_loop_trajectory), ts
    )
    grips = {LEFT: palms[:, 0], RIGHT: palms[:, 1], BOTH: palms.mean(axis=1)}
    holders = {n: np.asarray(frames[f"{n}_holder"]) for n in (*task_scene.PRODUCTS, "shopping_bag")}
    both_held = (holders["juice_pouch"] == LEFT) & (holders["chip_bag"] == RIGHT)
    assert both_held.sum() >= 30  # grabbed at once
    for name, hand in (("juice_pouch", LEFT), ("chip_bag", RIGHT), ("popcorn", BOTH), ("shopping_bag", BOTH)):
        position = np.asarray(frames[f"{name}_position"])
        held = (holders[name] == hand) & np.isfinite(grips[hand]).all(axis=1)
        assert held.sum() >= 30 and np.ptp(np.linalg.norm(position[held] - grips[hand][held], axis=1)) < 0.01, name
    bag = np.asarray(frames["shopping_bag_position"])
    assert np.ptp(bag[:, 0]) > 1.5  # carried to the table behind
    table = truth["scene"]["tables"]["back_table"]
    assert abs(bag[-1, 2] - task_scene.BACK_TABLE_HEIGHT) < 0.005
    assert np.all(np.abs(bag[-1, :2] - table) < np.subtract(task_scene.TABLE_HALF, max(task_scene.BAG_HALF[:2])))
    for name in task_scene.PRODUCTS:  # in the bag, standing on its floor, from the moment each was let go
        assert holders[name][-1] == ON
        inside = np.asarray(frames[f"{name}_position"])[-1] - bag[-1]
        assert np.all(np.abs(inside[:2]) < np.subtract(task_scene.BAG_HALF[:2], task_scene.BAG_WALL)), name
        assert 0 < inside[2] < 2 * task_scene.BAG_HALF[2], name
    assert GroceryShopping.name == truth["task"]
    times, _, diag = recording_phases(rec.root, 30.0)
    assert mean_over_frames(diag.labels, human_sim.ground_truth_phases(rec.root, times)) >= 0.92


def _handover_motion(config: human_sim.HumanDemoConfig, seed: int):
    from lerobot_emma.human_sim.motions.handover_wine import HandoverWineMotion

    person = (-1.5, -3.0, 1.0)
    grasp = task_scene.person_hand_pose(person)[0]
    return HandoverWineMotion(
        np.array([0.78, 0.05, 0.76]), grasp, person, 0.12, 0.06, np.random.default_rng(seed), config
    )


def _stance_and_back_step(motion) -> tuple[np.ndarray, float, float]:
    """The glass in the person's body frame at the start, their heading there, and how far they walk before turning."""
    from lerobot_emma.human_sim.motion import rz

    walk = next(s for s in motion.segments if s.name == "walk_to_person")
    channels = motion.channels_at(np.linspace(0.0, walk.end, 5000), "xy", "yaw")
    xy, yaw = channels["xy"], channels["yaw"].reshape(-1)
    glass_local = rz(np.array(-yaw[0]))[:2, :2] @ (motion.glass_start[:2] - xy[0])
    turn_starts = int(np.argmax(np.abs(yaw - yaw[0]) > 1e-3))
    return glass_local, float(yaw[0]), float(np.linalg.norm(xy[turn_starts] - xy[0]))


def test_varied_person_stands_and_backs_away_within_its_ranges() -> None:
    """``--sim.stance_jitter_m/_rad`` and ``--sim.back_step_m``: each seed's stance (where the glass is in the person's
    body frame, their heading) and back step lie in their ranges and differ between seeds; the default person keeps
    the script's one stance (the glass 0.45 m ahead, 0.12 m right) and 0.4-m back step for every seed."""
    for seed in range(3):
        glass, heading, back = _stance_and_back_step(_handover_motion(human_sim.HumanDemoConfig(), seed))
        np.testing.assert_allclose([*glass, heading, back], [0.45, -0.12, 0.0, 0.4], atol=1e-9)
    varied = human_sim.HumanDemoConfig(stance_jitter_m=0.05, stance_jitter_rad=0.3, back_step_m=(0.3, 0.8))
    stances = np.array([np.hstack(_stance_and_back_step(_handover_motion(varied, seed))) for seed in range(20)])
    assert np.all(np.abs(stances[:, :2] - [0.45, -0.12]) <= 0.05 + 1e-9)
    assert np.all(np.abs(stances[:, 2]) <= 0.3) and np.all(
        (stances[:, 3] >= 0.3 - 1e-6) & (stances[:, 3] <= 0.8 + 1e-6)
    )
    assert np.all(np.ptp(stances, axis=0) > [0.05, 0.05, 0.3, 0.25])  # spread over most of each range


def test_stance_variation_is_refused_where_a_task_does_not_implement_it(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="handover_wine only"):
        human_sim.record_episode(
            tmp_path / "a", "push_chair", 0, human_sim.HumanDemoConfig(image_size=64, back_step_m=(0.3, 0.5))
        )
    with pytest.raises(ValueError, match="back_step_m"):
        human_sim.HumanDemoConfig(back_step_m=(0.8, 0.3))

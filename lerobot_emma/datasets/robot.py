"""Robot episodes -> EMMA schema episodes (embodiment ROBOT).

Sources
    * ALOHA / Mobile ALOHA act-plus-plus HDF5 (:mod:`lerobot_emma.datasets.aloha_hdf5`): ``cam_high`` is the
      ego camera, ``cam_left_wrist`` / ``cam_right_wrist`` the wrist cameras.
    * A LeRobotDataset recorded by ``lerobot-record`` on the ``emma`` / ``emma_sim`` robots: ``observation.state``
      in :data:`lerobot_emma.robot_observation.ROBOT_STATE_NAMES` order, ``action`` the 16-D
      :data:`lerobot_emma.schema.ROBOT_COMMAND_NAMES`, cameras ``observation.images.{ego,wrist_left,wrist_right}``.

Observations come from :class:`lerobot_emma.robot_observation.RobotObservationBuilder` (the function the env and the
robots use at run time): gripper positions by ViperX forward kinematics in the ego camera frame through the
rig's hand-eye extrinsics, camera pose and waypoint history from the base odometry. Base poses are integrated
from the base velocities (explicit Euler, :func:`lerobot_emma.geometry.integrate_unicycle`) when present.

Actions (world frame, :mod:`lerobot_emma.schema`): joint targets, gripper xyz in the world (FK of the observed
joints, like the human rows' observed palms), and for mobile episodes the base pose, base command (or the velocity
read back from the odometry, ``base_velocity="odometry"``) and the phase label (Alg. 1 on camera and gripper
tracks). Static episodes keep navigation and phase as filler zeros with their flags 0: masked, never learned as
"stand still".

Units: joints in radians, grippers a normalized opening. ALOHA HDF5 grippers are already normalized
(``gripper_unit='normalized'``); ``joint_rad`` / ``finger_m`` convert servo angles / finger positions with the
ViperX table. LeRobot Dynamixel buses report degrees (``joint_unit='deg'``) and ``RANGE_0_100`` grippers
(``gripper_unit='range_0_100'``).
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from lerobot_emma import schema
from lerobot_emma.datasets.aloha_hdf5 import ALOHA_FPS, CAMERAS, read_aloha_episode
from lerobot_emma.datasets.episode import Episode, action_rows, check_frame_rate
from lerobot_emma.datasets.outcomes import OUTCOMES_FILE, read_outcomes
from lerobot_emma.embodiment import viperx
from lerobot_emma.embodiment.rig import RigGeometry, grippers_in_base, world_T_base
from lerobot_emma.geometry import arc_velocities, integrate_unicycle, transform_points
from lerobot_emma.outputs import lerobot_dataset_info
from lerobot_emma.phase import PhaseConfig, identify_phases
from lerobot_emma.robot_command import COMMAND_LOWER, COMMAND_UPPER, LIMIT_MARGIN, beyond_limits
from lerobot_emma.robot_observation import ROBOT_STATE_NAMES, RobotObservationBuilder, split_robot_state

logger = logging.getLogger(__name__)

GRIPPER_UNITS = ("normalized", "joint_rad", "finger_m", "range_0_100")
JOINT_UNITS = ("rad", "deg")
BASE_VELOCITIES = ("command", "odometry")
CAMERA_KEYS = {"cam_high": schema.OBS_IMAGE_EGO, "cam_left_wrist": schema.OBS_IMAGE_WRIST_LEFT,
               "cam_right_wrist": schema.OBS_IMAGE_WRIST_RIGHT}  # fmt: skip


@dataclass
class RobotConvertConfig:
    """Options of the robot converter (the CLI flags of ``lerobot-emma-convert-robot``)."""

    fps: int = schema.FPS  # output rate, the human converter's too (datasets merge only at one rate)
    resample: bool = False  # a source at another rate than ``fps``: resample it (nearest frame; else refused)
    source_fps: int | None = None  # HDF5 only: recording rate (default ALOHA's 50 Hz)
    image_height: int = schema.IMAGE_SHAPE[0]
    image_width: int = schema.IMAGE_SHAPE[1]
    crop: str = "center"  # "center": crop to the output aspect ratio before resizing; "none": stretch
    joint_unit: str = "rad"
    gripper_unit: str | None = None  # None: "normalized" (ALOHA HDF5 and the emma robots' schema units)
    mobile: str = "auto"  # "auto": mobile when base velocities are present and non-zero; "yes" / "no"
    task: str = "robot demonstration"  # HDF5 episodes carry no task; LeRobot datasets keep theirs
    rig: RigGeometry = field(default_factory=RigGeometry)
    waypoint_history: int = schema.WAYPOINT_HISTORY
    phase_config: PhaseConfig = field(default_factory=PhaseConfig)
    # Seconds kept after the last change of the command (arm targets or base command); later frames, where the
    # operator or expert idles once the task is done, are dropped. None keeps every frame. An idle tail looks like
    # the episode's start to the policy (same pose, same proprioception) and teaches it to stay there.
    trim_idle_tail_s: float | None = None
    # Static episodes of a sim recording get phase labels: manipulation up to the frame their task was done on
    # (``done_frame`` in the recording's episode outcomes), navigation after it, where the mobile task moves on
    # (handover_wine's pick segment is followed by the walk to the person). False keeps their phase masked.
    static_phase_from_outcomes: bool = False
    # The base velocity a mobile episode stores as its navigation action (``base.v``, ``base.omega``): "command",
    # what the operator or expert commanded; "odometry", what the base did, read back from the recorded odometry
    # poses (:func:`lerobot_emma.geometry.arc_velocities`): the Mobile ALOHA baseline's base action. LeRobot
    # recordings only: an ALOHA HDF5 episode has no odometry poses, its ``/base_action`` is taken as recorded.
    base_velocity: str = "command"

    def __post_init__(self) -> None:
        if self.trim_idle_tail_s is not None and not self.trim_idle_tail_s >= 0:
            raise ValueError(f"trim_idle_tail_s must be >= 0 seconds or None, got {self.trim_idle_tail_s!r}")
        if self.joint_unit not in JOINT_UNITS:
            raise ValueError(f"joint_unit must be one of {JOINT_UNITS}, got {self.joint_unit!r}")
        if self.gripper_unit is not None and self.gripper_unit not in GRIPPER_UNITS:
            raise ValueError(f"gripper_unit must be one of {GRIPPER_UNITS}, got {self.gripper_unit!r}")
        if self.crop not in ("center", "none"):
            raise ValueError(f"crop must be 'center' or 'none', got {self.crop!r}")
        if self.mobile not in ("auto", "yes", "no"):
            raise ValueError(f"mobile must be 'auto', 'yes' or 'no', got {self.mobile!r}")
        if self.base_velocity not in BASE_VELOCITIES:
            raise ValueError(f"base_velocity must be one of {BASE_VELOCITIES}, got {self.base_velocity!r}")

    @property
    def image_shape(self) -> tuple[int, int, int]:
        return (self.image_height, self.image_width, 3)


UNIT_HINT = (
    "joints must be radians (--convert.joint_unit=deg converts degrees), grippers a normalized opening "
    f"(--convert.gripper_unit={'|'.join(GRIPPER_UNITS[1:])} converts the others), the base command m/s and rad/s"
)


def check_ranges(source: str, key: str, joints: np.ndarray, base_command: np.ndarray | None = None) -> None:
    """Refuse schema-unit values beyond the robot's limits by more than ``robot_command.LIMIT_MARGIN`` of the range.

    So far out is a unit mistake (degrees stored as radians, a 0-100 gripper, a runaway base), not noise: the
    error names the source, the column, the first such frame and the option that converts the unit.
    """
    n = len(joints)
    values = np.zeros((n, len(schema.ROBOT_COMMAND_NAMES)))
    values[:, : len(schema.JOINT_NAMES)] = joints
    if base_command is not None:
        values[:, len(schema.JOINT_NAMES) :] = base_command
    bad = beyond_limits(values)
    if not bad.any():
        return
    row, col = (int(i) for i in np.argwhere(bad)[0])
    name = schema.ROBOT_COMMAND_NAMES[col]
    raise ValueError(
        f"{source}: {key} {name} = {values[row, col]:.4g} at frame {row} is beyond its limits "
        f"[{COMMAND_LOWER[col]:.4g}, {COMMAND_UPPER[col]:.4g}] by more than {100 * LIMIT_MARGIN:.0f}% of the range "
        f"(in {int(bad.any(axis=1).sum())} of {n} frames): {UNIT_HINT}"
    )


def to_schema_joints(
    joints: np.ndarray,
    joint_unit: str = "rad",
    gripper_unit: str = "normalized",
    source: str = "input",
    key: str = "joints",
) -> np.ndarray:
    """(N, 14) joints in the source units -> radians and a normalized gripper opening: range-checked
    (:func:`check_ranges`, the error names ``source`` and ``key``), then the grippers clipped to [0, 1]."""
    out = np.array(joints, dtype=np.float64)
    arm = [i for i in range(len(schema.JOINT_NAMES)) if i not in schema.GRIPPER_INDICES]
    grip = list(schema.GRIPPER_INDICES)
    if joint_unit == "deg":
        out[:, arm] = np.radians(out[:, arm])
    g = out[:, grip]
    if gripper_unit == "range_0_100":
        g = g / 100.0
    elif gripper_unit == "joint_rad":
        g = viperx.gripper_opening_from_joint(np.radians(g) if joint_unit == "deg" else g)
    elif gripper_unit == "finger_m":
        g = viperx.gripper_opening_from_finger_position(g)
    elif gripper_unit != "normalized":
        raise ValueError(f"unknown gripper unit {gripper_unit!r}")
    out[:, grip] = g
    check_ranges(source, key, out)
    out[:, grip] = np.clip(out[:, grip], 0.0, 1.0)
    return out


def resample_indices(n_source: int, source_fps: float, fps: float) -> np.ndarray:
    """Source frame index nearest to each output frame time (same start, same duration)."""
    n_out = int(np.floor((n_source - 1) * fps / source_fps + 1e-9)) + 1
    return np.minimum(np.round(np.arange(n_out) * source_fps / fps).astype(np.int64), n_source - 1)


def active_length(command: np.ndarray, fps: float, hold_s: float | None, tolerance: float = 1e-4) -> int:
    """Frames up to the last change of ``command`` (N, D) plus ``hold_s`` seconds (all of them: ``hold_s`` None)."""
    n = len(command)
    if hold_s is None or n < 2:
        return n
    changes = np.flatnonzero(np.abs(np.diff(command, axis=0)).max(axis=1) > tolerance)
    last = int(changes[-1]) + 1 if changes.size else 0
    return min(n, last + 1 + int(round(hold_s * fps)))


def fit_image(image: np.ndarray, shape: tuple[int, int, int], crop: str = "center") -> np.ndarray:
    """Resize an (H, W, 3) frame to ``shape``, centre-cropped to its aspect ratio first."""
    h, w = image.shape[:2]
    th, tw = shape[:2]
    if crop == "center":
        if w * th > h * tw:  # too wide
            cw = max(1, round(h * tw / th))
            image = image[:, (w - cw) // 2 : (w - cw) // 2 + cw]
        elif w * th < h * tw:
            ch = max(1, round(w * th / tw))
            image = image[(h - ch) // 2 : (h - ch) // 2 + ch]
    if image.shape[:2] == (th, tw):
        return np.ascontiguousarray(image)
    # Box filter for real downscales (anti-aliasing); bilinear below 2x, where it is as good and much cheaper.
    shrink = min(image.shape[0] / th, image.shape[1] / tw)
    return cv2.resize(image, (tw, th), interpolation=cv2.INTER_AREA if shrink >= 2 else cv2.INTER_LINEAR)


def robot_arrays(
    joints: np.ndarray,
    joint_targets: np.ndarray,
    base_pose: np.ndarray | None,
    base_command: np.ndarray | None,
    fps: int,
    config: RobotConvertConfig,
    static_phase: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Schema arrays for (N, 14) schema-unit joints; ``base_pose`` None = static episode (navigation masked, phase
    ``static_phase`` or masked)."""
    n = len(joints)
    mobile = base_pose is not None
    poses = base_pose if mobile else np.zeros((n, 3))
    builder = RobotObservationBuilder(config.rig, config.waypoint_history)
    builder.reset()
    rows = [builder(q, p) for q, p in zip(joints, poses, strict=True)]
    obs = {key: np.stack([r[key] for r in rows]) for key in rows[0]}
    world_T_bases = world_T_base(poses)
    ee_world = transform_points(world_T_bases[:, None], grippers_in_base(joints, config.rig))  # (n, 2, 3)
    phase = None if mobile else static_phase
    if mobile:
        if n < 2:
            raise ValueError("a mobile episode needs at least 2 frames for phase labels")
        phase = identify_phases(
            obs[schema.OBS_CAMERA_POSE][:, :3].astype(np.float64), ee_world, fps, config.phase_config
        )
    obs[schema.ACTION] = action_rows(
        n,
        joints=joint_targets,
        ee_world=ee_world,
        base_pose=poses if mobile else None,
        base_command=base_command if mobile else None,
        phase=phase,
    )
    return obs


def build_aloha_episode(path: str | Path, config: RobotConvertConfig | None = None) -> Episode:
    """Convert one act-plus-plus HDF5 episode into a schema :class:`Episode` (images stream lazily)."""
    config = config or RobotConvertConfig()
    if config.base_velocity != "command":
        raise ValueError(
            f"{path}: --convert.base_velocity={config.base_velocity} reads the base velocity from odometry poses, and "
            "an ALOHA HDF5 episode has none (its /base_action is taken as recorded: --convert.base_velocity=command)"
        )
    episode = read_aloha_episode(path)
    source_fps = config.source_fps or ALOHA_FPS
    check_frame_rate(str(episode.path), source_fps, config.fps, config.resample)
    idx = resample_indices(len(episode), source_fps, config.fps)
    commands = episode.action if episode.base_action is None else np.hstack([episode.action, episode.base_action])
    idx = idx[: active_length(commands[idx], config.fps, config.trim_idle_tail_s)]
    gripper_unit = config.gripper_unit or "normalized"
    joints = to_schema_joints(episode.qpos, config.joint_unit, gripper_unit, str(episode.path), "/observations/qpos")
    targets = to_schema_joints(episode.action, config.joint_unit, gripper_unit, str(episode.path), "/action")
    if episode.base_action is not None:
        check_ranges(str(episode.path), "/base_action", targets, episode.base_action)
    base_pose = command = None
    has_motion = episode.base_action is not None and np.abs(episode.base_action).max() > 0
    mobile = bool(config.mobile == "yes" or (config.mobile == "auto" and has_motion))
    if mobile:
        if episode.base_action is None:
            raise ValueError(f"{episode.path}: mobile='yes' but the episode has no /base_action")
        v, omega = episode.base_action[:, 0], episode.base_action[:, 1]
        base_pose = integrate_unicycle(np.zeros(3), v, omega, 1.0 / source_fps)[idx]
        command = episode.base_action[idx]
    arrays = robot_arrays(joints[idx], targets[idx], base_pose, command, config.fps, config)
    shape, crop = config.image_shape, config.crop

    def reduction(camera: str) -> int:
        """JPEG DCT downscale factor that still leaves at least the output size (after the centre crop)."""
        if not episode.compressed:
            return 1
        h, w = _jpeg_size(episode, camera)
        if crop == "center":
            scale = max(shape[0] / h, shape[1] / w)  # the crop keeps the output aspect ratio
            h, w = round(shape[0] / scale), round(shape[1] / scale)
        return max(f for f in (1, 2, 4, 8) if h // f >= shape[0] and w // f >= shape[1] or f == 1)

    def images() -> Iterator[dict[str, np.ndarray]]:
        reduce = {camera: reduction(camera) for camera in CAMERAS}

        def camera_frames(camera: str, sel: np.ndarray) -> list[np.ndarray]:
            return [fit_image(image, shape, crop) for image in episode.images(camera, sel, reduce[camera])]

        chunk = 32
        with ThreadPoolExecutor(max_workers=len(CAMERAS)) as pool:  # cv2 decodes and resizes without the GIL
            for start in range(0, len(idx), chunk):
                sel = idx[start : start + chunk]
                per_cam = dict(zip(CAMERA_KEYS.values(), pool.map(camera_frames, CAMERAS, [sel] * 3), strict=True))
                for k in range(len(sel)):
                    yield {key: frames[k] for key, frames in per_cam.items()}

    info = {"fps": config.fps, "source_fps": source_fps, "frames": len(idx), "mobile": mobile}
    info["idle_tail_frames_dropped"] = len(resample_indices(len(episode), source_fps, config.fps)) - len(idx)
    return Episode(source=str(episode.path), task=config.task, arrays=arrays, images=images, info=info)


def _jpeg_size(episode, camera: str) -> tuple[int, int]:
    """(height, width) of the first JPEG frame of a camera."""
    first = episode.images(camera, np.array([0]))[0]
    return first.shape[0], first.shape[1]


def _check_names(root: Path, key: str, names: list | None, expected: tuple[str, ...]) -> None:
    if names is None or tuple(names) != tuple(expected):
        raise ValueError(
            f"{root}: {key} names do not match the emma robots' layout (expected {len(expected)} names starting "
            f"{list(expected[:3])}, got {None if names is None else list(names)[:3]}...); was it recorded with "
            "lerobot-record --robot.type=emma or emma_sim?"
        )


def lerobot_episode_count(root: str | Path) -> int:
    """Number of episodes in a recorded LeRobotDataset at ``root`` (never looked up on the hub)."""
    return int(lerobot_dataset_info(Path(root))["total_episodes"])


def _decode_episode_video(path: Path, start_s: float, n: int, fps: int) -> list[np.ndarray]:
    import av

    frames = []
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        for frame in container.decode(stream):
            if frame.time is None or frame.time < start_s - 0.5 / fps:
                continue
            frames.append(frame.to_ndarray(format="rgb24"))
            if len(frames) == n:
                break
    if len(frames) != n:
        raise ValueError(f"{path}: found {len(frames)} frames from t={start_s:.3f}s, the episode has {n}")
    return frames


def _done_frame(root: Path, episode_index: int) -> int:
    """Frames of episode ``episode_index`` up to the one its task was done on, from the sim recording's outcomes."""
    outcome = next((o for o in read_outcomes(root) if o["episode_index"] == episode_index), None)
    if outcome is None or outcome.get("done_frame") is None:
        raise ValueError(
            f"{root / OUTCOMES_FILE}: episode {episode_index} has no done_frame (its task was never done, or the "
            "recorder predates it): static phase labels need it (--convert.static_phase_from_outcomes=false)"
        )
    return int(outcome["done_frame"])


def build_lerobot_episode(
    root: str | Path, episode_index: int, config: RobotConvertConfig | None = None, repo_id: str = "local/emma_record"
) -> Episode:
    """Convert episode ``episode_index`` of a dataset recorded on emma / emma_sim into a schema episode."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    config = config or RobotConvertConfig()
    root = Path(root)
    dataset = LeRobotDataset(repo_id, root=root, episodes=[episode_index])
    features = dataset.meta.features
    for key in ("observation.state", "action"):
        if key not in features:
            raise ValueError(f"{root}: missing feature {key!r}")
    _check_names(root, "observation.state", features["observation.state"].get("names"), ROBOT_STATE_NAMES)
    _check_names(root, "action", features["action"].get("names"), schema.ROBOT_COMMAND_NAMES)
    missing = [k for k in schema.IMAGE_KEYS if k not in features]
    if missing:
        raise ValueError(f"{root}: missing camera feature(s) {missing}")
    not_video = [k for k in schema.IMAGE_KEYS if features[k]["dtype"] != "video"]
    if not_video:
        raise ValueError(f"{root}: camera feature(s) {not_video} are not stored as video (record with video on)")
    table = dataset.hf_dataset.with_format("numpy")
    state = np.asarray(table["observation.state"], dtype=np.float64)
    command = np.asarray(table["action"], dtype=np.float64)
    if len(state) == 0:
        raise ValueError(f"{root}: episode {episode_index} is empty")
    if not (np.isfinite(state).all() and np.isfinite(command).all()):
        raise ValueError(f"{root}: NaN/inf in observation.state or action of episode {episode_index}")
    task_index = int(np.asarray(table["task_index"])[0])
    task = str(dataset.meta.tasks.index[task_index])
    src_fps = int(dataset.meta.fps)
    check_frame_rate(f"{root} episode {episode_index}", src_fps, config.fps, config.resample)
    resampled = resample_indices(len(state), src_fps, config.fps)
    idx = resampled[: active_length(command[resampled], config.fps, config.trim_idle_tail_s)]
    parts = split_robot_state(state)
    gripper_unit = config.gripper_unit or "normalized"
    source = f"{root} episode {episode_index}"
    units = (config.joint_unit, gripper_unit, source)
    joints = to_schema_joints(parts[schema.OBS_STATE], *units, "observation.state")
    targets = to_schema_joints(command[:, : len(schema.JOINT_NAMES)], *units, "action")
    base = parts[schema.OBS_BASE_POSE]
    base_cmd = command[:, len(schema.JOINT_NAMES) :]
    check_ranges(source, "action", targets, base_cmd)
    has_motion = np.abs(base_cmd).max() > 1e-6 or np.ptp(base, axis=0).max() > 1e-4
    mobile = bool(config.mobile == "yes" or (config.mobile == "auto" and has_motion))
    if mobile and config.base_velocity == "odometry":
        if len(base) < 2:
            raise ValueError(f"{source}: --convert.base_velocity=odometry needs at least 2 frames of odometry")
        base_cmd = arc_velocities(base, 1.0 / src_fps)
        check_ranges(source, "observation.state's odometry (read back as base velocities)", targets, base_cmd)
    static_phase = None
    if config.static_phase_from_outcomes and not mobile:
        static_phase = (np.arange(len(state)) >= _done_frame(root, episode_index)).astype(np.float64)[idx]
    arrays = robot_arrays(
        joints[idx],
        targets[idx],
        base[idx] if mobile else None,
        base_cmd[idx] if mobile else None,
        config.fps,
        config,
        static_phase,
    )
    ep = dataset.meta.episodes[episode_index]
    shape, crop, n_src = config.image_shape, config.crop, len(state)

    def images() -> Iterator[dict[str, np.ndarray]]:
        decoded = {}
        for key in schema.IMAGE_KEYS:
            path = root / dataset.meta.get_video_file_path(episode_index, key)
            decoded[key] = _decode_episode_video(path, float(ep[f"videos/{key}/from_timestamp"]), n_src, src_fps)
        for i in idx:
            yield {key: fit_image(frames[i], shape, crop) for key, frames in decoded.items()}

    info = {"fps": config.fps, "source_fps": src_fps, "frames": len(idx), "mobile": mobile}
    info["idle_tail_frames_dropped"] = len(resampled) - len(idx)
    return Episode(source=source, task=task, arrays=arrays, images=images, info=info)

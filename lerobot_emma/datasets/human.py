"""One Aria recording -> one EMMA schema episode (embodiment HUMAN).

Steps (paper IV-A; frames as :mod:`lerobot_emma.schema` defines them):

1. Read the recording folder (:class:`lerobot_emma.aria.AriaRecording`): MPS trajectory, optional hand
   poses, camera calibration, RGB frames (exported video or VRS) with device timestamps.
2. Output frame times: a regular grid at ``fps`` (default: the schema's 30; an RGB stream at another rate only
   with ``resample``) over the span where RGB frames and the trajectory overlap; each output frame shows the
   RGB frame nearest in time. When ``fps`` is the RGB rate, labels are evaluated at each frame's own capture
   time, otherwise at the grid time.
3. Ego camera pose ``T_world_camera = T_world_device(t) @ T_device_camera_upright`` (SE(3) interpolation of
   the ~1 kHz trajectory, slerp rotations); palms in the world at t (each hand sample moved with the head
   pose at its own time, then resampled; gaps longer than ``max_hand_gap_us`` masked), and in the camera
   frame at t for ``observation.ee_pos``.
4. Navigation: ground projection of the ego camera, retargeted to differential-drive base poses and
   commands (Eq. 1), or, with ``retarget=False``, the raw ground-projected head poses (the paper's
   "w/o action retargeting" ablation) with their finite-difference commands.
5. Waypoint history of the ground-projected head, phase labels (Alg. 1), validity flags.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lerobot_emma import schema
from lerobot_emma.aria import AriaRecording, read_closed_loop_trajectory, read_wrist_and_palm_poses, rgb_calibration
from lerobot_emma.aria.align import MAX_HAND_GAP_US, device_poses_at, palms_in_world
from lerobot_emma.aria.calibration import upright_T_device_camera
from lerobot_emma.aria.camera_models import PinholeCamera
from lerobot_emma.aria.mps import HandPoses, MPSFormatError, Trajectory
from lerobot_emma.aria.rectify import Rectifier
from lerobot_emma.datasets.episode import Episode, action_rows, check_frame_rate, zero_images
from lerobot_emma.datasets.frames import VideoFrames, VrsFrames
from lerobot_emma.embodiment.rig import RigGeometry
from lerobot_emma.geometry import ground_project, invert_pose, pose_to_position_quat, transform_points, wrap_angle
from lerobot_emma.phase import PhaseConfig, identify_phases
from lerobot_emma.retarget import RetargetConfig, retarget_navigation
from lerobot_emma.waypoints import D_THRESH, waypoint_history

logger = logging.getLogger(__name__)


@dataclass
class HumanConvertConfig:
    """Options of the human converter (the CLI flags of ``lerobot-emma-convert-human``)."""

    fps: int = schema.FPS  # output rate, the robot converter's too (datasets merge only at one rate)
    resample: bool = False  # an RGB stream at another rate than ``fps``: resample it (else refused)
    image_height: int = schema.IMAGE_SHAPE[0]
    image_width: int = schema.IMAGE_SHAPE[1]
    fovy_deg: float = 90.0  # rectified pinhole field of view (the sim robot's ego camera)
    upright: str = "auto"  # auto: rotate fisheye (Aria sensor) frames upright; "rotate" / "none" force it
    antialias: bool = True
    calibration: str = "auto"  # "auto": calibration file of the folder; "vrs": the VRS factory calibration
    retarget: bool = True  # False: raw ground-projected head poses (ablation)
    task: str = "human demonstration"
    # How far ahead of its base centre the robot's ego camera sits (the sim rig's): the base poses (labels, waypoints)
    # are the camera's ground projection moved back by this along its heading, so the robot's camera, not its base
    # centre, follows the person's eyes (0: the paper's head projection).
    camera_ahead_m: float = RigGeometry().ego_pos[0]
    # Spaced waypoints.D_THRESH apart, as the robot's own history (robot_observation): no flag, so the two agree.
    waypoint_history: int = schema.WAYPOINT_HISTORY
    max_hand_gap_us: int = MAX_HAND_GAP_US
    # Fewer RGB frames than this fraction within the trajectory's time span: refused as a wrong pairing of files or
    # clocks (RGB frames outside it are dropped, with a warning, whatever the fraction).
    min_rgb_overlap: float = 0.5
    retarget_config: RetargetConfig = field(default_factory=RetargetConfig)
    phase_config: PhaseConfig = field(default_factory=PhaseConfig)

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_rgb_overlap <= 1.0:
            raise ValueError(f"min_rgb_overlap must be a fraction in [0, 1], got {self.min_rgb_overlap!r}")

    @property
    def image_shape(self) -> tuple[int, int, int]:
        return (self.image_height, self.image_width, 3)

    def target_camera(self) -> PinholeCamera:
        return PinholeCamera.from_fov(self.image_width, self.image_height, self.fovy_deg)


def rgb_rate(timestamps_us: np.ndarray, source: Path) -> int:
    """The RGB frame rate (Hz, rounded) from the median frame interval."""
    if len(timestamps_us) < 2:
        raise MPSFormatError(f"{source}: {len(timestamps_us)} RGB frame(s); an episode needs at least 2")
    return max(1, int(round(1e6 / float(np.median(np.diff(timestamps_us))))))


def output_times(
    rgb_us: np.ndarray,
    span_us: tuple[int, int],
    fps: int,
    rgb_fps: int,
    rgb_source: Path,
    traj_source: Path,
    min_overlap: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Output frame times (us) and the RGB frame index shown at each, within the trajectory span.

    Fewer than ``min_overlap`` of the RGB frames inside the span is an error; dropped frames are logged.
    """
    lo, hi = max(rgb_us[0], span_us[0]), min(rgb_us[-1], span_us[1])
    inside = np.flatnonzero((rgb_us >= span_us[0]) & (rgb_us <= span_us[1]))
    if hi < lo or len(inside) == 0:
        raise MPSFormatError(
            f"{rgb_source}: RGB frames span [{rgb_us[0]}, {rgb_us[-1]}] us on the device clock and do not overlap "
            f"the trajectory {traj_source} [{span_us[0]}, {span_us[1]}] us (wrong recording or clock?)"
        )
    if len(inside) < min_overlap * len(rgb_us):
        raise MPSFormatError(
            f"{rgb_source}: only {len(inside)} frame(s) of its {len(rgb_us)} RGB frames lie within the trajectory "
            f"{traj_source} [{span_us[0]}, {span_us[1]}] us, fewer than --convert.min_rgb_overlap={min_overlap:g} of "
            "them (wrong trajectory file or clock?)"
        )
    if len(inside) < len(rgb_us):
        logger.warning(
            "%s: %d of %d RGB frames lie outside the trajectory's time span and are dropped (%d before, %d after)",
            rgb_source,
            len(rgb_us) - len(inside),
            len(rgb_us),
            int(inside[0]),
            len(rgb_us) - 1 - int(inside[-1]),
        )
    start = rgb_us[inside[0]]
    grid = start + np.round(np.arange(int(np.floor((hi - start) * fps / 1e6)) + 1) * 1e6 / fps).astype(np.int64)
    right = np.clip(np.searchsorted(rgb_us, grid), 1, len(rgb_us) - 1)
    nearest = np.where(np.abs(rgb_us[right - 1] - grid) <= np.abs(rgb_us[right] - grid), right - 1, right)
    nearest = np.clip(nearest, inside[0], inside[-1])
    if abs(fps - rgb_fps) <= 0.01 * rgb_fps:
        times = rgb_us[nearest]  # labels at each frame's own capture time
    else:
        times = grid
    return times, nearest


def check_hand_times(hands: HandPoses, trajectory: Trajectory) -> None:
    """Hand samples outside the trajectory's time span are dropped (said); none inside it is refused."""
    ts, span = hands.timestamps_us, (int(trajectory.timestamps_us[0]), int(trajectory.timestamps_us[-1]))
    outside = int(np.sum((ts < span[0]) | (ts > span[1])))
    if len(ts) and outside == len(ts):
        raise MPSFormatError(
            f"{hands.source}: hand-tracking timestamps [{ts[0]}, {ts[-1]}] us do not overlap the trajectory "
            f"{trajectory.source} [{span[0]}, {span[1]}] us (another clock or unit? both must be the device's "
            "tracking_timestamp_us)"
        )
    if outside:
        logger.warning(
            "%s: %d of %d hand samples lie outside the trajectory's time span and are dropped",
            hands.source,
            outside,
            len(ts),
        )


def raw_navigation(head_se2: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ground-projected head poses and their finite-difference unicycle commands (no Eq. 1)."""
    step = np.diff(head_se2[:, :2], axis=0)
    theta = head_se2[:-1, 2]
    v = (step[:, 0] * np.cos(theta) + step[:, 1] * np.sin(theta)) / dt
    omega = wrap_angle(np.diff(head_se2[:, 2])) / dt
    return head_se2, np.append(v, v[-1]), np.append(omega, omega[-1])


def build_human_episode(folder: str | Path, config: HumanConvertConfig | None = None) -> Episode:
    """Convert one Aria recording folder into a schema :class:`Episode` (images stream lazily)."""
    config = config or HumanConvertConfig()
    recording = AriaRecording.from_folder(folder)
    trajectory = read_closed_loop_trajectory(recording.closed_loop_trajectory)
    if recording.rgb_source == "video":
        frames: VideoFrames | VrsFrames = VideoFrames(recording.rgb_video, recording.rgb_timestamps)
        rgb_path = recording.rgb_video
    else:
        frames = VrsFrames(recording.vrs)
        rgb_path = recording.vrs
    if config.calibration == "vrs":
        if not isinstance(frames, VrsFrames):
            raise ValueError(f"{recording.root}: calibration='vrs' needs a .vrs recording, found {rgb_path}")
        calibration = frames.calibration()
    elif config.calibration == "auto":
        calibration = rgb_calibration(recording.calibration)
    else:
        raise ValueError(f"calibration must be 'auto' or 'vrs', got {config.calibration!r}")

    rgb_fps = rgb_rate(frames.timestamps_us, rgb_path)
    fps = int(config.fps)
    check_frame_rate(str(rgb_path), rgb_fps, fps, config.resample)
    span = (int(trajectory.timestamps_us[0]), int(trajectory.timestamps_us[-1]))
    times, image_index = output_times(
        frames.timestamps_us, span, fps, rgb_fps, rgb_path, recording.closed_loop_trajectory, config.min_rgb_overlap
    )
    n = len(times)
    if n < 2:
        raise MPSFormatError(f"{rgb_path}: only {n} frame(s) overlap the trajectory; an episode needs at least 2")

    T_world_camera = device_poses_at(trajectory, times) @ upright_T_device_camera(calibration, config.upright)
    if recording.wrist_and_palm_poses is not None:
        hands = read_wrist_and_palm_poses(recording.wrist_and_palm_poses)
        check_hand_times(hands, trajectory)
        palms_world = palms_in_world(hands, trajectory, times, config.max_hand_gap_us)
    else:
        logger.info("%s: no hand tracking file; hands are masked in every frame", recording.root)
        palms_world = np.full((n, 2, 3), np.nan)
    tracked = np.isfinite(palms_world).all(axis=2)  # (n, 2)
    palms_camera = transform_points(invert_pose(T_world_camera)[:, None], palms_world)
    ee_pos = np.where(tracked[:, :, None], np.nan_to_num(palms_camera), 0.0).reshape(n, 6)

    dt = 1.0 / fps
    head_se2 = ground_project(T_world_camera)
    heading = head_se2[:, 2]
    back = config.camera_ahead_m * np.stack([np.cos(heading), np.sin(heading), np.zeros_like(heading)], axis=1)
    base_se2 = head_se2 - back
    if config.retarget:
        result = retarget_navigation(base_se2, dt, config.retarget_config)
        if not result.success:
            logger.warning("%s: retargeting did not converge (%s)", recording.root, result.status)
        base_pose, v, omega = result.poses, result.v, result.omega
    else:
        base_pose, v, omega = raw_navigation(base_se2, dt)
    phases = identify_phases(T_world_camera[:, :3, 3], palms_world, fps, config.phase_config)
    waypoints = waypoint_history(base_se2, config.waypoint_history, D_THRESH)
    position, quat = pose_to_position_quat(T_world_camera)

    obs_valid = np.zeros((n, len(schema.OBS_VALID_NAMES)))
    obs_valid[:, 2:4] = tracked
    obs_valid[:, 4] = 1.0  # waypoints
    arrays = {
        schema.OBS_STATE: np.zeros((n, len(schema.JOINT_NAMES))),
        schema.OBS_EE_POS: ee_pos,
        schema.OBS_WAYPOINTS: waypoints.reshape(n, -1),
        schema.OBS_CAMERA_POSE: np.concatenate([position, quat], axis=1),
        schema.OBS_BASE_POSE: base_pose,
        schema.OBS_EMBODIMENT: np.full((n, 1), float(schema.Embodiment.HUMAN)),
        schema.OBS_VALID: obs_valid,
        schema.ACTION: action_rows(
            n,
            ee_world=palms_world,
            base_pose=base_pose,
            base_command=np.stack([v, omega], axis=1),
            phase=phases,
        ),
    }

    target = config.target_camera()
    upright, antialias = config.upright, config.antialias
    filler = zero_images(config.image_shape, (schema.OBS_IMAGE_WRIST_LEFT, schema.OBS_IMAGE_WRIST_RIGHT))

    def images() -> Iterator[dict[str, np.ndarray]]:
        rectifier = Rectifier(calibration, frames.size, target, upright=upright, antialias=antialias)
        for image in frames.iter_frames(image_index):
            yield {schema.OBS_IMAGE_EGO: rectifier(image), **filler}

    info = {
        "fps": fps,
        "rgb_fps": rgb_fps,
        "frames": n,
        "hands_tracked": tracked.sum(axis=0).tolist(),
        "navigation_frames": int(np.sum(phases == 1)),
        "retargeted": config.retarget,
    }
    return Episode(source=str(recording.root), task=config.task, arrays=arrays, images=images, info=info)

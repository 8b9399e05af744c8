"""One simulated demonstration written as a real-format Aria recording folder, plus its ground truth.

Output folder (:class:`lerobot_emma.aria.layout.AriaRecording` layout (B)), written through
:mod:`lerobot_emma.aria.writers`::

    <out>/mps/slam/closed_loop_trajectory.csv        1 kHz T_world_device, real MPS columns
    <out>/mps/slam/open_loop_trajectory.csv          the same poses as odometry
    <out>/mps/hand_tracking/wrist_and_palm_poses.csv v2 columns, at the RGB frame times, -1 = untracked
    <out>/rgb.mp4 + rgb_timestamps.csv               ego video (H.264) + device timestamp per frame
    <out>/calibration.json                           Pinhole or Fisheye624 intrinsics + T_device_camera
    <out>/ground_truth.json                          the scripted truth (sidecar)

Hand tracking model: a hand is tracked (confidence in [0.85, 1)) when its palm lies inside the RGB view (the
image circle for the fisheye) within 1.5 m, otherwise it is written as untracked (-1), as MPS does; tracked
positions get ``hand_noise_m`` of Gaussian jitter.

Ground truth (:data:`GROUND_TRUTH`; never read by the converters): per RGB frame (``frames``) the phase label
(0 manipulation, 1 navigation: the label of the scripted segment the frame falls in), body pose (x, y, torso
heading), walking direction (null when still), head yaw (optical-axis heading) and camera position, plus what
the task's motion script adds (e.g. ``handover_wine``: glass position and holder); ``segments`` (name, phase,
start/end in seconds and device microseconds), ``scene`` (the layout and the task's scene facts) and the
``config``.
"""

from __future__ import annotations

import json
import math
import uuid
from dataclasses import asdict, dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from lerobot_emma.aria import writers
from lerobot_emma.envs import scene as task_scene
from lerobot_emma.envs import tasks as task_defs
from lerobot_emma.geometry import invert_pose, transform_points
from lerobot_emma.human_sim import motions  # noqa: F401  (registers the built-in motion scripts)
from lerobot_emma.human_sim.body import human_scene_xml
from lerobot_emma.human_sim.camera import EgoCamera
from lerobot_emma.human_sim.config import HumanDemoConfig
from lerobot_emma.human_sim.motion import MANIPULATION, MotionScript, MotionState, SceneContext, Segment, motion_script
from lerobot_emma.human_sim.render import render_video
from lerobot_emma.outputs import (
    ARIA_RECORDING,
    check_output,
    staging_for,
    swap_into_place,
)

__all__ = ["GROUND_TRUTH", "TRACKING_RANGE", "EpisodeInfo", "record_episode"]

GROUND_TRUTH = "ground_truth.json"
TRACKING_RANGE = 1.5  # hands farther than this from the camera are not tracked (m)


@dataclass(frozen=True)
class EpisodeInfo:
    """What :func:`record_episode` wrote."""

    path: Path
    task: str
    seed: int
    frames: int
    duration_s: float
    manipulation_frames: int
    tracked_hand_frames: int
    segments: list[Segment] = field(default_factory=list)


def _tracking(state: MotionState, camera: EgoCamera, rng: np.random.Generator) -> np.ndarray:
    """Confidence (N, 2): in [0.85, 1) where the palm is inside the RGB view within range, else -1."""
    T_cam_world = invert_pose(state.T_world_camera)
    conf = np.full(state.palm.shape[:2], -1.0)
    for side in range(2):
        p = transform_points(T_cam_world, state.palm[:, side])
        uv, inside = camera.in_view(p)
        ok = inside & (p[:, 2] > 0.05) & (np.linalg.norm(p, axis=1) < TRACKING_RANGE)
        ok &= np.all((uv >= 0) & (uv <= camera.size - 1), axis=1)
        conf[ok, side] = rng.uniform(0.85, 0.999, size=int(ok.sum()))
    return conf


def record_episode(
    out: str | Path,
    task: str = "handover_wine",
    seed: int = 0,
    config: HumanDemoConfig | None = None,
    *,
    overwrite: bool = False,
) -> EpisodeInfo:
    """Simulate one demonstration and write it as an Aria recording folder ``out`` (atomically)."""
    cfg = config or HumanDemoConfig()
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"record_episode: seed must be an integer >= 0, got {seed!r}")
    script = motion_script(task)
    layout = task_defs.make_task(task).sample_layout(np.random.default_rng(int(seed)))
    out = Path(out)
    check_output(out, ARIA_RECORDING, overwrite, option="overwrite=True / --overwrite=true")
    camera = cfg.camera
    model = mujoco.MjModel.from_xml_string(human_scene_xml(layout, camera))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng([int(seed), 0x5A11])
    motion = script.from_scene(SceneContext(task, layout, model, data, cfg, rng))

    # time grids on the device clock
    n_traj = int(math.floor(motion.duration * cfg.trajectory_hz)) + 1
    t_traj_us = np.round(np.arange(n_traj) * (1e6 / cfg.trajectory_hz)).astype(np.int64)
    n_frames = int(math.floor(t_traj_us[-1] / 1e6 * cfg.fps)) + 1
    t_frame_us = np.round(np.arange(n_frames) * (1e6 / cfg.fps)).astype(np.int64)
    t_frame_us = t_frame_us[t_frame_us <= t_traj_us[-1]]
    t0 = int(cfg.device_start_us)

    T_world_device = camera.T_world_device(motion.person_at(t_traj_us / 1e6).T_world_camera)
    frames = motion.state(t_frame_us / 1e6)
    conf = _tracking(frames, camera, rng)
    T_device_world = invert_pose(camera.T_world_device(frames.T_world_camera))
    noise = rng.normal(0.0, cfg.hand_noise_m, size=(len(t_frame_us), 2, 2, 3)) if cfg.hand_noise_m > 0 else 0.0
    wrist_d = transform_points(T_device_world[:, None], frames.wrist) + (noise[:, 0] if cfg.hand_noise_m else 0)
    palm_d = transform_points(T_device_world[:, None], frames.palm) + (noise[:, 1] if cfg.hand_noise_m else 0)
    R_dw = T_device_world[:, None, :3, :3]
    normal_d = np.einsum("nkij,nkj->nki", np.broadcast_to(R_dw, (len(t_frame_us), 2, 3, 3)), frames.palm_normal)

    with staging_for(out) as staging:
        tmp = staging / "recording"
        slam = tmp / "mps" / "slam"
        hands = tmp / "mps" / "hand_tracking"
        slam.mkdir(parents=True)
        hands.mkdir(parents=True)
        graph_uid = str(uuid.UUID(bytes=np.random.default_rng([int(seed), 7]).bytes(16), version=4))
        utc_offset_ns = cfg.utc_start_ns - t0 * 1000
        writers.write_closed_loop_trajectory(
            slam / "closed_loop_trajectory.csv",
            t0 + t_traj_us,
            T_world_device,
            graph_uid=graph_uid,
            utc_offset_ns=utc_offset_ns,
        )
        writers.write_open_loop_trajectory(
            slam / "open_loop_trajectory.csv",
            t0 + t_traj_us,
            T_world_device,
            session_uid=graph_uid,
            utc_offset_ns=utc_offset_ns,
        )
        writers.write_wrist_and_palm_poses(
            hands / "wrist_and_palm_poses.csv", t0 + t_frame_us, conf, wrist_d, palm_d, normal_d, normal_d
        )
        writers.write_calibration_json(tmp / "calibration.json", camera.calibration)
        if cfg.render:
            render_video(model, data, frames, camera, t0 + t_frame_us, tmp, cfg.fps)
        _write_ground_truth(tmp / GROUND_TRUTH, task, int(seed), cfg, layout, motion, frames, t0 + t_frame_us)
        swap_into_place(tmp, out, staging)
    phase = motion.phase_at(t_frame_us / 1e6)
    return EpisodeInfo(
        path=out,
        task=task,
        seed=int(seed),
        frames=len(t_frame_us),
        duration_s=float(t_traj_us[-1] / 1e6),
        manipulation_frames=int((phase == MANIPULATION).sum()),
        tracked_hand_frames=int((conf > 0).any(axis=1).sum()),
        segments=list(motion.segments),
    )


def ground_truth_phases(recording_dir: str | Path, timestamps_us: np.ndarray) -> np.ndarray:
    """The scripted phase (0 manipulation, 1 navigation) of a simulated recording at device ``timestamps_us``.

    Read from the ``ground_truth.json`` sidecar, nearest recorded frame; only benchmarks and reports read it.
    """
    path = Path(recording_dir) / GROUND_TRUTH
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no ground truth (only the simulated person writes one)")
    frames = json.loads(path.read_text(encoding="utf-8"))["frames"]
    truth_t = np.asarray(frames["tracking_timestamp_us"], dtype=np.int64)
    nearest = np.clip(np.searchsorted(truth_t, np.asarray(timestamps_us, dtype=np.int64)), 0, len(truth_t) - 1)
    return np.asarray(frames["phase"])[nearest]


def _rounded(a: np.ndarray, decimals: int = 6) -> list | float | int:
    """JSON-ready values: floats rounded to ``decimals`` (NaN kept for the caller to reject), integers as is."""
    a = np.asarray(a)
    if np.issubdtype(a.dtype, np.integer):
        return a.tolist()
    return np.where(np.isfinite(a), np.round(a, decimals), np.nan).tolist()


def _write_ground_truth(
    path: Path,
    task: str,
    seed: int,
    cfg: HumanDemoConfig,
    layout: task_scene.SceneLayout,
    motion: MotionScript,
    frames: MotionState,
    timestamps_us: np.ndarray,
) -> None:
    """The sidecar with the scripted truth per RGB frame (never read by the converters)."""
    vel = np.gradient(frames.body[:, :2], frames.t, axis=0)
    speed = np.linalg.norm(vel, axis=1)
    walk_dir = np.where(speed > 0.1, np.arctan2(vel[:, 1], vel[:, 0]), np.nan)
    extra = motion.truth(frames)
    doc = {
        "format": "lerobot_emma.simulated_person/1",
        "task": task,
        "seed": seed,
        "fps": cfg.fps,
        "config": asdict(cfg),
        "labels": {"0": "manipulation", "1": "navigation"},
        "segments": [
            {
                **asdict(s),
                "start_us": int(timestamps_us[0] + round(s.start * 1e6)),
                "end_us": int(timestamps_us[0] + round(s.end * 1e6)),
            }
            for s in motion.segments
        ],
        "scene": {
            "tables": {k: list(v) for k, v in layout.tables.items()},
            "mats": {k: list(v) for k, v in layout.mats.items()},
            "objects": {k: list(v) for k, v in layout.objects.items()},
            "person": None if layout.person is None else list(layout.person),
            **{k: _rounded(v) for k, v in extra.scene.items()},
        },
        "frames": {
            "tracking_timestamp_us": [int(v) for v in timestamps_us],
            "phase": motion.phase_at(frames.t).tolist(),
            "body_pose": _rounded(frames.body),
            "walk_direction": [None if not np.isfinite(v) else round(float(v), 6) for v in walk_dir],
            "head_yaw": _rounded(frames.head_yaw),
            "camera_position": _rounded(frames.eye),
            **{k: _rounded(v) for k, v in extra.frames.items()},
        },
        **extra.legends,
    }
    path.write_text(json.dumps(doc, allow_nan=False) + "\n", encoding="utf-8")

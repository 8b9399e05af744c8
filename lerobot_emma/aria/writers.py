"""Writers of real-format Aria recordings: MPS CSVs, exported RGB video + timestamps, ``calibration.json``.

The simulated person and the fake recordings of tests and benchmarks write through these, so that what
they produce goes through exactly the readers (:mod:`lerobot_emma.aria.mps`, :mod:`.calibration`) used on
real recordings. Column layouts are those of :mod:`lerobot_emma.aria.columns` (the public sample's):

``closed_loop_trajectory.csv``
    With the ECEF block (``geo_available`` = 0, identity ECEF pose, as MPS writes without GPS); positions
    with 6 decimals, quaternions with 9 (as MPS). Velocities are the device's, expressed in the device frame.
``open_loop_trajectory.csv``
    The same for poses in the odometry frame (velocities in the odometry frame).
``wrist_and_palm_poses.csv``
    v2 (with palm / wrist normals) or v1 (without). An untracked hand is written as MPS does: confidence -1
    and zeros.
``rgb.mp4`` + ``rgb_timestamps.csv``
    The exported-video form of :mod:`lerobot_emma.aria.layout`: H.264 (PyAV/libx264), one row
    (``frame_index, tracking_timestamp_us``) per frame on the device clock.
``calibration.json``
    The single-camera calibration of :mod:`lerobot_emma.aria.calibration`.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from fractions import Fraction
from pathlib import Path

import numpy as np

from lerobot_emma.aria import columns as cols
from lerobot_emma.aria.calibration import CameraCalibration
from lerobot_emma.geometry import pose_to_position_quat

__all__ = [
    "GRAVITY",
    "RgbVideoWriter",
    "device_velocities",
    "write_calibration_json",
    "write_closed_loop_trajectory",
    "write_open_loop_trajectory",
    "write_wrist_and_palm_poses",
]

GRAVITY = 9.81


def _formatted(values: np.ndarray, spec: str) -> np.ndarray:
    """``values`` as strings formatted with the printf ``spec`` (vectorized)."""
    return np.char.mod(spec, np.asarray(values))


def _write_csv(path: str | Path, columns: Sequence[str], cells: Mapping[str, np.ndarray | str], n: int) -> Path:
    """A CSV with ``columns`` in order; each cell a per-row array of strings or one string for every row."""
    missing = [c for c in columns if c not in cells]
    if missing:
        raise KeyError(f"{path}: no values for column(s) {', '.join(missing)}")
    table = [np.broadcast_to(np.asarray(cells[c], dtype=str), (n,)) for c in columns]
    path = Path(path)
    with path.open("w", encoding="utf-8", newline="") as f:
        f.write(",".join(columns) + "\n")
        f.writelines(",".join(row) + "\n" for row in zip(*table, strict=True))
    return path


def _vee(skew: np.ndarray) -> np.ndarray:
    return (
        np.stack(
            [skew[..., 2, 1] - skew[..., 1, 2], skew[..., 0, 2] - skew[..., 2, 0], skew[..., 1, 0] - skew[..., 0, 1]],
            axis=-1,
        )
        / 2.0
    )


def device_velocities(timestamps_us: np.ndarray, T_frame_device: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(linear velocity in the pose frame, angular velocity in the device frame) by central differences."""
    t = np.asarray(timestamps_us, dtype=np.float64) / 1e6
    rot = T_frame_device[:, :3, :3]
    v_frame = np.gradient(T_frame_device[:, :3, 3], t, axis=0)
    omega_device = _vee(np.swapaxes(rot, -1, -2) @ np.gradient(rot, t, axis=0))  # R^T dR/dt = [omega_device]x
    return v_frame, omega_device


def _check_poses(timestamps_us: np.ndarray, T: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
    ts = np.asarray(timestamps_us)
    T = np.asarray(T, dtype=np.float64)
    if ts.ndim != 1 or T.shape != (ts.shape[0], 4, 4) or ts.shape[0] < 2:
        raise ValueError(f"{what}: need N >= 2 timestamps and (N, 4, 4) poses, got {ts.shape} and {T.shape}")
    if not np.issubdtype(ts.dtype, np.integer):
        raise ValueError(f"{what}: timestamps must be integer microseconds, got dtype {ts.dtype}")
    if np.any(np.diff(ts) <= 0):
        raise ValueError(f"{what}: timestamps must be strictly increasing")
    if not np.isfinite(T).all():
        raise ValueError(f"{what}: poses contain NaN/inf")
    return ts.astype(np.int64), T


def _continuous_quats(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pos, quat = pose_to_position_quat(T)
    flip = np.concatenate([[False], np.einsum("ij,ij->i", quat[1:], quat[:-1]) < 0])
    sign = np.where(np.logical_xor.accumulate(flip), -1.0, 1.0)  # keep the sign continuous along the track
    return pos, quat * sign[:, None]


def _write_trajectory(
    path: str | Path,
    frame: str,
    timestamps_us: np.ndarray,
    T_frame_device: np.ndarray,
    uid: str,
    utc_offset_ns: int,
    quality_score: float,
) -> Path:
    """A closed-loop (``frame`` "world") or open-loop ("odometry") trajectory file from (N, 4, 4) poses."""
    name = "closed_loop_trajectory" if frame == "world" else "open_loop_trajectory"
    ts, T = _check_poses(timestamps_us, T_frame_device, name)
    pos, quat = _continuous_quats(T)
    v_frame, omega_device = device_velocities(ts, T)
    velocity = np.einsum("nji,nj->ni", T[:, :3, :3], v_frame) if frame == "world" else v_frame  # world: R^T v
    cells: dict[str, np.ndarray | str] = {
        cols.UID[frame]: uid,
        cols.TIMESTAMP: _formatted(ts, "%d"),
        cols.UTC_TIMESTAMP: _formatted(int(utc_offset_ns) + ts * 1000, "%d"),
        cols.QUALITY: f"{quality_score:g}",
        "geo_available": "0",
    }
    for names, values, spec in (
        (cols.position_columns(frame), pos, "%.6f"),
        (cols.quaternion_columns(frame), quat, "%.9f"),
        (cols.LINEAR_VELOCITY[frame], velocity, "%.6f"),
        (cols.ANGULAR_VELOCITY, omega_device, "%.6f"),
    ):
        cells.update({c: _formatted(values[:, j], spec) for j, c in enumerate(names)})
    cells.update(zip(cols.gravity_columns(frame), (f"{0.0:.6f}", f"{0.0:.6f}", f"{-GRAVITY:.6f}"), strict=True))
    cells.update(dict.fromkeys(cols.position_columns("ecef"), f"{0.0:.6f}"))
    cells.update(zip(cols.quaternion_columns("ecef"), (f"{0.0:.9f}",) * 3 + (f"{1.0:.9f}",), strict=True))
    columns = cols.CLOSED_LOOP_COLUMNS if frame == "world" else cols.OPEN_LOOP_COLUMNS
    return _write_csv(path, columns, cells, len(ts))


def write_closed_loop_trajectory(
    path: str | Path,
    timestamps_us: np.ndarray,
    T_world_device: np.ndarray,
    *,
    graph_uid: str,
    utc_offset_ns: int,
    quality_score: float = 1.0,
) -> Path:
    """Write MPS ``closed_loop_trajectory.csv`` (real header incl. the ECEF block) from (N, 4, 4) poses."""
    return _write_trajectory(path, "world", timestamps_us, T_world_device, graph_uid, utc_offset_ns, quality_score)


def write_open_loop_trajectory(
    path: str | Path,
    timestamps_us: np.ndarray,
    T_odometry_device: np.ndarray,
    *,
    session_uid: str,
    utc_offset_ns: int,
    quality_score: float = 1.0,
) -> Path:
    """Write MPS ``open_loop_trajectory.csv`` (odometry frame; velocities in the odometry frame)."""
    return _write_trajectory(
        path, "odometry", timestamps_us, T_odometry_device, session_uid, utc_offset_ns, quality_score
    )


def write_wrist_and_palm_poses(
    path: str | Path,
    timestamps_us: np.ndarray,
    confidence: np.ndarray,
    wrist_device: np.ndarray,
    palm_device: np.ndarray,
    palm_normal_device: np.ndarray | None = None,
    wrist_normal_device: np.ndarray | None = None,
) -> Path:
    """Write MPS ``wrist_and_palm_poses.csv``: v2 with normals, v1 without; hand arrays (N, 2, 3), (left, right).

    ``confidence`` (N, 2): a hand with confidence <= 0 is written as MPS writes an untracked hand (-1, zeros).
    """
    ts = np.asarray(timestamps_us)
    n = ts.shape[0]
    conf = np.asarray(confidence, dtype=np.float64)
    if (palm_normal_device is None) != (wrist_normal_device is None):
        raise ValueError("wrist_and_palm_poses: give both palm and wrist normals (v2) or neither (v1)")
    parts = {"wrist": wrist_device, "palm": palm_device}
    if palm_normal_device is not None:
        parts.update(palm_normal=palm_normal_device, wrist_normal=wrist_normal_device)
    arrays = {k: np.asarray(a, dtype=np.float64) for k, a in parts.items()}
    if ts.ndim != 1 or not np.issubdtype(ts.dtype, np.integer) or np.any(np.diff(ts) <= 0) or n < 2:
        raise ValueError("wrist_and_palm_poses: need >= 2 strictly increasing integer timestamps (us)")
    if conf.shape != (n, 2) or any(a.shape != (n, 2, 3) for a in arrays.values()):
        raise ValueError(f"wrist_and_palm_poses: confidence must be ({n}, 2) and hand arrays ({n}, 2, 3)")
    tracked = conf > 0
    arrays = {k: np.where(tracked[..., None], a, 0.0) for k, a in arrays.items()}
    if not np.isfinite(np.stack(list(arrays.values()))).all():
        raise ValueError("wrist_and_palm_poses: NaN/inf in a tracked hand")
    cells: dict[str, np.ndarray | str] = {cols.TIMESTAMP: _formatted(ts.astype(np.int64), "%d")}
    for s, side in enumerate(cols.SIDES):
        cells[cols.confidence_column(side)] = np.where(tracked[:, s], _formatted(conf[:, s], "%.6f"), "-1")
        for part, a in arrays.items():
            names = (
                cols.hand_point_columns(side, part)
                if part in ("wrist", "palm")
                else cols.hand_normal_columns(side, part.removesuffix("_normal"))
            )
            for j, c in enumerate(names):
                cells[c] = np.where(tracked[:, s], _formatted(a[:, s, j], "%.6f"), "0")
    columns = cols.WRIST_AND_PALM_V2_COLUMNS if palm_normal_device is not None else cols.WRIST_AND_PALM_V1_COLUMNS
    return _write_csv(path, columns, cells, n)


def write_calibration_json(path: str | Path, calibration: CameraCalibration) -> Path:
    """Write ``calibration.json`` (format of :func:`lerobot_emma.aria.calibration.read_calibration_json`)."""
    if calibration.image_size is None:
        raise ValueError(f"{path}: calibration.json needs the image size of {calibration.label!r}")
    doc = {
        "label": calibration.label,
        "T_device_camera": np.round(calibration.T_device_camera, 12).tolist(),
        "model": calibration.model,
        "params": [float(p) for p in calibration.params],
        "image_size": [int(v) for v in calibration.image_size],
    }
    path = Path(path)
    path.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    return path


class RgbVideoWriter:
    """Exported-video form of an Aria RGB stream: ``rgb.mp4`` (H.264) + ``rgb_timestamps.csv``.

    Use as a context manager; ``write(frame, tracking_timestamp_us)`` appends one (H, W, 3) uint8 frame in
    the stored orientation. The timestamp file is written on a clean exit only.
    """

    def __init__(
        self,
        video_path: str | Path,
        timestamps_path: str | Path,
        fps: float,
        crf: int = 15,
        preset: str = "veryfast",
    ):
        import av  # PyAV: LeRobot's own video dependency

        if not fps > 0:
            raise ValueError(f"RgbVideoWriter: fps must be > 0, got {fps}")
        self.video_path = Path(video_path)
        self.timestamps_path = Path(timestamps_path)
        self._av = av
        self._fps = Fraction(fps).limit_denominator(1001)
        self._options = {"crf": str(int(crf)), "preset": preset, "g": "30"}
        self._container = None
        self._stream = None
        self._stamps: list[int] = []

    def __enter__(self) -> RgbVideoWriter:
        self._container = self._av.open(str(self.video_path), mode="w")
        return self

    def write(self, frame: np.ndarray, tracking_timestamp_us: int) -> None:
        """Encode one RGB frame and record its device timestamp (strictly increasing)."""
        frame = np.asarray(frame)
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise ValueError(f"RgbVideoWriter: frames must be (H, W, 3) uint8, got {frame.shape} {frame.dtype}")
        ts = int(tracking_timestamp_us)
        if self._stamps and ts <= self._stamps[-1]:
            raise ValueError(f"RgbVideoWriter: timestamp {ts} not after {self._stamps[-1]}")
        if self._stream is None:
            self._stream = self._container.add_stream("libx264", rate=self._fps)
            self._stream.width, self._stream.height = frame.shape[1], frame.shape[0]
            self._stream.pix_fmt = "yuv420p"
            self._stream.options = dict(self._options)
        elif (frame.shape[1], frame.shape[0]) != (self._stream.width, self._stream.height):
            raise ValueError(f"RgbVideoWriter: frame size changed to {frame.shape[1]}x{frame.shape[0]}")
        video_frame = self._av.VideoFrame.from_ndarray(frame, format="rgb24")
        video_frame.pts = len(self._stamps)
        for packet in self._stream.encode(video_frame):
            self._container.mux(packet)
        self._stamps.append(ts)

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if self._stream is not None:
                for packet in self._stream.encode():
                    self._container.mux(packet)
        finally:
            self._container.close()
        if exc_type is None:
            stamps = np.asarray(self._stamps, dtype=np.int64)
            cells = {"frame_index": _formatted(np.arange(len(stamps)), "%d"), cols.TIMESTAMP: _formatted(stamps, "%d")}
            _write_csv(self.timestamps_path, cols.FRAME_TIMESTAMPS_COLUMNS, cells, len(stamps))

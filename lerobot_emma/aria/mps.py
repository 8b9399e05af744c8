"""Validated pandas/numpy readers for Meta MPS outputs (no projectaria-tools needed).

Files read here (names as MPS writes them):

* ``closed_loop_trajectory.csv`` -- ~1 kHz device poses ``T_world_device`` in one gravity-aligned
  world frame (gravity along -z). Both header variants are accepted: with the ECEF block
  (``geo_available``, ``t*_ecef_device``, ``q*_ecef_device``) and without it. Extra columns are
  ignored, like the official reader does.
* ``open_loop_trajectory.csv`` -- the same poses in the drifting odometry frame.
* ``wrist_and_palm_poses.csv`` -- v1 (15 columns) or v2 (27 columns, adds palm/wrist normals).
* ``rgb_timestamps.csv`` -- our own per-frame timestamp file next to an exported ``rgb.mp4``
  (see :mod:`lerobot_emma.aria.layout`).

Every reader validates strictly and raises :class:`MPSFormatError` (a ``ValueError``) whose
message starts with the file path and says what is wrong and where (data row, 0-based, and the
1-based line number in the file): missing columns, a truncated last line, a row with the wrong
number of fields, NaN/inf/non-numeric values, non-increasing or duplicate timestamps, fewer
than 2 rows, or quaternions that are not unit-norm (renormalized silently when within 1e-3).

Hand-tracking convention (follows ``core/mps/HandTrackingReader.cpp`` in projectaria_tools):
columns are looked up *by header name*, and a hand is tracked in a row iff its
``*_tracking_confidence > 0``; otherwise its positions/normals are returned as NaN (MPS writes
untracked hands as confidence -1 and zero coordinates -- never read them as the origin).
Note on the public v2 sample (``wrist_and_palm_poses_v2.csv``): on the 116 rows where the right
hand is untracked, the -1 sits in column 14 (``tz_right_palm_device``) and
``right_tracking_confidence`` (column 8) holds 0, i.e. the untracked-right rows are not laid out
like the header, while the 6 tracked rows are. The official reader maps by header, reads
confidence 0, and drops the hand; we do the same, so v1 and v2 give identical masks/positions.

Multiple graphs: MPS may split a recording into disconnected SLAM graphs (``graph_uid``, or
``session_uid`` for open loop), each with its own unrelated world frame. Mixing them would glue
unrelated frames together, so by default a file with more than one uid is an error listing the
uids and their row counts; pass ``graph_uid=...`` to keep one of them.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from lerobot_emma.aria import columns as cols
from lerobot_emma.aria.columns import TIMESTAMP as TIMESTAMP_COLUMN

__all__ = [
    "HandPoses",
    "MPSFormatError",
    "Trajectory",
    "read_closed_loop_trajectory",
    "read_frame_timestamps",
    "read_open_loop_trajectory",
    "read_wrist_and_palm_poses",
]

QUAT_NORM_TOL = 1e-3


class MPSFormatError(ValueError):
    """A file exists but its content is not a valid MPS (or MPS-like) file; message names the file."""


@dataclass(frozen=True)
class Trajectory:
    """Device poses T_<frame>_device: positions (N,3) [m], quaternions (N,4) xyzw, gravity (N,3)."""

    timestamps_us: np.ndarray  # (N,) int64, device tracking clock
    positions: np.ndarray  # (N,3) t_<frame>_device
    quaternions: np.ndarray  # (N,4) xyzw, unit norm, R_<frame>_device
    gravity: np.ndarray  # (N,3) gravity in <frame> [m/s^2], ~(0,0,-9.81)
    quality_score: np.ndarray  # (N,) float
    graph_uid: str  # the single graph (closed loop) / session (open loop) kept
    frame: str  # "world" (closed loop) or "odometry" (open loop)
    utc_timestamps_ns: np.ndarray | None = None  # (N,) int64 when present
    linear_velocity: np.ndarray | None = None  # (N,3) as written (device frame / odometry frame)
    angular_velocity_device: np.ndarray | None = None  # (N,3) rad/s in device frame
    source: Path | None = None

    def __len__(self) -> int:
        return int(self.timestamps_us.shape[0])

    @property
    def gravity_world(self) -> np.ndarray:
        """Alias of ``gravity`` (closed-loop naming)."""
        return self.gravity


@dataclass(frozen=True)
class HandPoses:
    """Wrist/palm positions (N,3) in the Aria device frame; NaN where that hand is untracked."""

    timestamps_us: np.ndarray  # (N,) int64
    left_confidence: np.ndarray  # (N,) as written (-1 or 0 when untracked)
    right_confidence: np.ndarray
    left_wrist: np.ndarray  # (N,3)
    left_palm: np.ndarray
    right_wrist: np.ndarray
    right_palm: np.ndarray
    version: int  # 1 (no normals) or 2 (normals)
    left_palm_normal: np.ndarray | None = None  # (N,3), v2 only
    left_wrist_normal: np.ndarray | None = None
    right_palm_normal: np.ndarray | None = None
    right_wrist_normal: np.ndarray | None = None
    source: Path | None = None

    def __len__(self) -> int:
        return int(self.timestamps_us.shape[0])

    @property
    def left_tracked(self) -> np.ndarray:
        """(N,) bool, official rule: confidence > 0."""
        return self.left_confidence > 0

    @property
    def right_tracked(self) -> np.ndarray:
        """(N,) bool, official rule: confidence > 0."""
        return self.right_confidence > 0


# --------------------------------------------------------------------------------------------
# Generic validated CSV loading
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Csv:
    path: Path
    df: pd.DataFrame
    line_numbers: np.ndarray  # 1-based file line of each data row
    ends_with_newline: bool

    def where(self, row: int) -> str:
        return f"data row {row} (line {int(self.line_numbers[row])})"


def _err(path: Path, problem: str) -> MPSFormatError:
    return MPSFormatError(f"{path}: {problem}")


def _load_csv(
    path: str | Path,
    required: Sequence[str],
    *,
    string_columns: Sequence[str] = (),
    min_rows: int = 2,
) -> _Csv:
    """Read a header+rows CSV and check structure (header, field counts, row count) before parsing."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: file not found")
    text = path.read_text(encoding="utf-8", errors="replace")
    if not text.strip():
        raise _err(path, "file is empty (expected a CSV header and data rows; truncated or not written?)")
    lines = text.splitlines()
    header = [h.strip() for h in lines[0].split(",")]
    n_fields = len(header)
    missing = [c for c in required if c not in header]
    if missing:
        raise _err(path, f"missing required column(s): {', '.join(missing)}")
    dupes = sorted({h for h in header if header.count(h) > 1})
    if dupes:
        raise _err(path, f"duplicate column name(s) in header: {', '.join(dupes)}")

    data_idx = [i for i in range(1, len(lines)) if lines[i].strip()]
    if not data_idx:
        raise _err(path, "header only, no data rows (truncated or empty export?)")
    ends_with_newline = text.endswith(("\n", "\r"))
    for k, i in enumerate(data_idx):
        count = lines[i].count(",") + 1
        if count == n_fields:
            continue
        is_last = k == len(data_idx) - 1
        if is_last and count < n_fields:
            raise _err(
                path,
                f"truncated file: last line (line {i + 1}) has {count} of {n_fields} fields (cut off mid-row?)",
            )
        raise _err(
            path,
            f"wrong column count: data row {k} (line {i + 1}) has {count} fields, header has {n_fields}",
        )
    if len(data_idx) < min_rows:
        raise _err(path, f"only {len(data_idx)} data row(s); need at least {min_rows}")

    dtype = {c: str for c in string_columns if c in header}
    try:
        df = pd.read_csv(io.StringIO(text), dtype=dtype, skip_blank_lines=True, keep_default_na=True)
    except Exception as exc:  # pandas ParserError etc.
        raise _err(path, f"could not parse CSV: {exc}") from exc
    if len(df) != len(data_idx):  # defensive: pandas and our line scan must agree
        raise _err(path, f"parsed {len(df)} rows but found {len(data_idx)} data lines")
    return _Csv(path, df, np.asarray(data_idx) + 1, ends_with_newline)


def _numeric(csv: _Csv, columns: Sequence[str]) -> np.ndarray:
    """Columns as float64 (N, len(columns)); NaN/inf/non-numeric -> error naming the first bad row."""
    out = np.empty((len(csv.df), len(columns)), dtype=np.float64)
    for j, col in enumerate(columns):
        out[:, j] = pd.to_numeric(csv.df[col], errors="coerce").to_numpy(dtype=np.float64)
    bad = ~np.isfinite(out)
    if bad.any():
        row = int(np.argmax(bad.any(axis=1)))
        bad_columns = [columns[j] for j in np.flatnonzero(bad[row])]
        raw = ", ".join(f"{c}={csv.df[c].iloc[row]!r}" for c in bad_columns)
        hint = ""
        if row == len(csv.df) - 1 and not csv.ends_with_newline:
            hint = " (last line without newline: file truncated?)"
        raise _err(csv.path, f"NaN/inf or non-numeric value at {csv.where(row)}: {raw}{hint}")
    return out


def _timestamps(csv: _Csv, column: str = TIMESTAMP_COLUMN) -> np.ndarray:
    """Integer microsecond timestamps, finite, integral and strictly increasing (names the offender)."""
    values = _numeric(csv, [column])[:, 0]
    frac = np.flatnonzero(values != np.round(values))
    if frac.size:
        row = int(frac[0])
        raise _err(csv.path, f"non-integer {column} at {csv.where(row)}: {csv.df[column].iloc[row]!r}")
    ts = values.astype(np.int64)
    step = np.diff(ts)
    bad = np.flatnonzero(step <= 0)
    if bad.size:
        row = int(bad[0]) + 1
        kind = "duplicate timestamp" if step[bad[0]] == 0 else "timestamps not strictly increasing"
        raise _err(
            csv.path,
            f"{kind} in {column} at {csv.where(row)}: {ts[row]} after {ts[row - 1]} ({csv.where(row - 1)})",
        )
    return ts


def _unit_quaternions(csv: _Csv, columns: Sequence[str]) -> np.ndarray:
    """Quaternions from 4 columns; renormalize if |norm-1| <= 1e-3, else error naming the row."""
    q = _numeric(csv, columns)
    norm = np.linalg.norm(q, axis=1)
    bad = np.flatnonzero(np.abs(norm - 1.0) > QUAT_NORM_TOL)
    if bad.size:
        row = int(bad[0])
        raise _err(
            csv.path,
            f"quaternion ({', '.join(columns)}) not unit-norm at {csv.where(row)}: norm={norm[row]:.6g} "
            f"(tolerance {QUAT_NORM_TOL})",
        )
    return q / norm[:, None]


def _select_uid(csv: _Csv, column: str, graph_uid: str | None) -> np.ndarray:
    """Row mask of the single graph/session; several uids without a choice -> error listing them."""
    uids = csv.df[column].astype(str).str.strip()
    if (uids == "").any() or csv.df[column].isna().any():
        row = int(np.argmax(((uids == "") | csv.df[column].isna()).to_numpy()))
        raise _err(csv.path, f"empty {column} at {csv.where(row)}")
    counts = uids.value_counts(sort=True)
    if graph_uid is None:
        if len(counts) > 1:
            listing = ", ".join(f"{u} ({n} rows)" for u, n in counts.items())
            raise _err(
                csv.path,
                f"{len(counts)} disconnected SLAM graphs in {column}: {listing}; their world frames are "
                f"unrelated, pass graph_uid=... to read one of them",
            )
        return np.ones(len(uids), dtype=bool)
    if graph_uid not in counts.index:
        raise _err(csv.path, f"{column} {graph_uid!r} not found; present: {', '.join(counts.index)}")
    return (uids == graph_uid).to_numpy()


# --------------------------------------------------------------------------------------------
# Trajectories
# --------------------------------------------------------------------------------------------


def _read_trajectory(path: str | Path, frame: str, graph_uid: str | None) -> Trajectory:
    """T_<frame>_device of a closed-loop ("world") or open-loop ("odometry") trajectory file."""
    uid_column = cols.UID[frame]
    pos_cols = cols.position_columns(frame)
    quat_cols = cols.quaternion_columns(frame)
    grav_cols = cols.gravity_columns(frame)
    required = [uid_column, TIMESTAMP_COLUMN, *pos_cols, *quat_cols, *grav_cols, cols.QUALITY]
    csv = _load_csv(path, required, string_columns=[uid_column])
    # Validate the whole file (row numbers then refer to the file), then keep the chosen graph.
    ts = _timestamps(csv)
    pos = _numeric(csv, pos_cols)
    quat = _unit_quaternions(csv, quat_cols)
    grav = _numeric(csv, grav_cols)
    quality = _numeric(csv, [cols.QUALITY])[:, 0]
    header = set(csv.df.columns)
    utc = None
    if cols.UTC_TIMESTAMP in header:
        utc = pd.to_numeric(csv.df[cols.UTC_TIMESTAMP], errors="coerce").to_numpy()
        utc = utc.astype(np.int64) if np.isfinite(utc).all() else None
    velocity_columns = cols.LINEAR_VELOCITY[frame]
    lin = _numeric(csv, velocity_columns) if set(velocity_columns) <= header else None
    ang = _numeric(csv, cols.ANGULAR_VELOCITY) if set(cols.ANGULAR_VELOCITY) <= header else None

    keep = _select_uid(csv, uid_column, graph_uid)
    uid = str(csv.df[uid_column].astype(str).str.strip()[keep].iloc[0])
    if keep.sum() < 2:
        raise _err(csv.path, f"{uid_column} {uid!r} has only {int(keep.sum())} row(s); need at least 2")

    def sel(a: np.ndarray | None) -> np.ndarray | None:
        return None if a is None else np.ascontiguousarray(a[keep])

    return Trajectory(
        timestamps_us=ts[keep],
        positions=sel(pos),
        quaternions=sel(quat),
        gravity=sel(grav),
        quality_score=sel(quality),
        graph_uid=uid,
        frame=frame,
        utc_timestamps_ns=sel(utc),
        linear_velocity=sel(lin),
        angular_velocity_device=sel(ang),
        source=csv.path,
    )


def read_closed_loop_trajectory(path: str | Path, graph_uid: str | None = None) -> Trajectory:
    """Read ``closed_loop_trajectory.csv`` (with or without ECEF columns) as validated T_world_device.

    More than one ``graph_uid`` raises unless ``graph_uid`` selects one (see module docstring).
    """
    return _read_trajectory(path, "world", graph_uid)


def read_open_loop_trajectory(path: str | Path, session_uid: str | None = None) -> Trajectory:
    """Read ``open_loop_trajectory.csv`` as validated T_odometry_device (drifts; prefer closed loop)."""
    return _read_trajectory(path, "odometry", session_uid)


# --------------------------------------------------------------------------------------------
# Hand tracking
# --------------------------------------------------------------------------------------------


def read_wrist_and_palm_poses(path: str | Path) -> HandPoses:
    """Read MPS ``wrist_and_palm_poses.csv`` v1/v2; untracked hands (confidence <= 0) become NaN.

    Positions are in the Aria device frame (metres). Columns are matched by header name, as the
    official projectaria_tools reader does (see module docstring about the v2 sample).
    """
    csv = _load_csv(path, cols.WRIST_AND_PALM_V1_COLUMNS)
    header = set(csv.df.columns)
    present = [n for n in cols.HAND_NORMAL_COLUMNS if n in header]
    if present and len(present) != len(cols.HAND_NORMAL_COLUMNS):
        missing = [n for n in cols.HAND_NORMAL_COLUMNS if n not in header]
        raise _err(csv.path, f"v2 file with incomplete normal columns; missing: {', '.join(missing)}")
    version = 2 if present else 1

    ts = _timestamps(csv)
    out: dict[str, np.ndarray | None] = {}
    for side in cols.SIDES:
        conf = _numeric(csv, [cols.confidence_column(side)])[:, 0]
        untracked = ~(conf > 0)
        out[f"{side}_confidence"] = conf
        for part in ("wrist", "palm"):
            xyz = _numeric(csv, cols.hand_point_columns(side, part))
            xyz[untracked] = np.nan
            out[f"{side}_{part}"] = xyz
            if version == 2:
                normal = _numeric(csv, cols.hand_normal_columns(side, part))
                normal[untracked] = np.nan
                out[f"{side}_{part}_normal"] = normal
    return HandPoses(timestamps_us=ts, version=version, source=csv.path, **out)


# --------------------------------------------------------------------------------------------
# Exported-video frame timestamps
# --------------------------------------------------------------------------------------------


def read_frame_timestamps(path: str | Path, column: str = TIMESTAMP_COLUMN) -> np.ndarray:
    """Read ``rgb_timestamps.csv``: one row per video frame, strictly increasing int64 device-clock us."""
    csv = _load_csv(path, [column], min_rows=1)
    return _timestamps(csv, column)

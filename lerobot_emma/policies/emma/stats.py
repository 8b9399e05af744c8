"""Per-source normalization statistics of an EMMA dataset, in the frames the model sees (paper IV-A).

Statistics are computed from the dataset's own parquet files (``<root>/data/**/*.parquet``, read with pyarrow)
separately for each source (``observation.embodiment``: human, robot) and over *valid* values only: a
dimension enters a source's mean/std only at frames whose validity flag is set, and action targets are
first built exactly as the policy's processor builds them (:func:`.targets.build_targets`: chunks of
``chunk_size`` steps expressed in the camera / base frames at t, LeRobot's end-of-episode padding
excluded). Filler of absent modalities and padding therefore never reach the statistics. (The per-episode
stats in ``meta/episodes`` are in world frames and include filler, so they cannot serve here.)

:func:`resolve_source_stats` turns the raw moments into the mean/std the normalizer uses: a source with no
valid value in a dimension, or whose values do not vary there (std < ``min_std``: e.g. the waypoints of
static robot data), borrows the other source's statistics for that dimension (this is how the robot
decodes a navigation head trained on human data only); with neither, mean 0 and std 1.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import torch
from tqdm import tqdm

from lerobot_emma import schema

from .targets import (
    N_QUANTITIES,
    NORMALIZED_OBS_KEYS,
    SOURCES,
    STATS_KEYS,
    action_dim_mask,
    build_targets,
    observation_dim_masks,
)

_COLUMNS = (
    "episode_index",
    "frame_index",
    *NORMALIZED_OBS_KEYS,
    schema.OBS_CAMERA_POSE,
    schema.OBS_BASE_POSE,
    schema.OBS_EMBODIMENT,
    schema.OBS_VALID,
    schema.ACTION,
)
_BLOCK = 1024  # frames whose chunks are built at once


def _column_array(table: pa.Table, name: str, path: str) -> np.ndarray:
    """A parquet column as float64 (N, D) (list columns) or (N, 1) (scalar columns)."""
    if name not in table.column_names:
        raise KeyError(f"{path}: parquet data lacks column {name!r} (not an EMMA dataset: see schema.emma_features)")
    col = table.column(name).combine_chunks()
    n = len(col)
    if pa.types.is_list(col.type) or pa.types.is_fixed_size_list(col.type) or pa.types.is_large_list(col.type):
        values = col.flatten().to_numpy(zero_copy_only=False).astype(np.float64)
        if n and values.size % n:
            raise ValueError(f"{path}: column {name!r} has rows of different lengths")
        return values.reshape(n, -1)
    return col.to_numpy(zero_copy_only=False).astype(np.float64).reshape(n, 1)


def read_dataset_arrays(root: str | Path) -> dict[str, np.ndarray]:
    """The columns the statistics need, from every parquet file of ``<root>/data``, sorted by episode/frame."""
    root = Path(root)
    files = sorted((root / "data").glob("**/*.parquet"))
    if not files:
        raise FileNotFoundError(f"{root / 'data'}: no parquet files (is {root} a LeRobotDataset v3 root?)")
    parts: dict[str, list[np.ndarray]] = {name: [] for name in _COLUMNS}
    for path in files:
        table = pq.read_table(path, columns=[c for c in _COLUMNS if c in pq.read_schema(path).names])
        for name in _COLUMNS:
            parts[name].append(_column_array(table, name, str(path)))
    arrays = {name: np.concatenate(chunks) for name, chunks in parts.items()}
    order = np.lexsort((arrays["frame_index"][:, 0], arrays["episode_index"][:, 0]))
    return {name: value[order] for name, value in arrays.items()}


class _Moments:
    """Masked running sums per dimension (float64)."""

    def __init__(self, dim: int):
        self.n = np.zeros(dim)
        self.s = np.zeros(dim)
        self.ss = np.zeros(dim)

    def add(self, x: np.ndarray, mask: np.ndarray) -> None:
        x = x.reshape(-1, x.shape[-1])
        m = mask.reshape(-1, mask.shape[-1]).astype(np.float64)
        self.n += m.sum(0)
        self.s += (x * m).sum(0)
        self.ss += (x * x * m).sum(0)

    def result(self) -> dict[str, np.ndarray]:
        n = np.maximum(self.n, 1.0)
        mean = self.s / n
        var = np.maximum(self.ss / n - mean**2, 0.0)
        return {
            "mean": np.where(self.n > 0, mean, np.nan),
            "std": np.where(self.n > 0, np.sqrt(var), np.nan),
            "count": self.n,
        }


def compute_source_stats(root: str | Path, chunk_size: int) -> dict[str, dict[str, dict[str, np.ndarray]]]:
    """Raw per-source moments ``{source: {key: {"mean", "std", "count"}}}`` of an EMMA dataset (NaN: no data)."""
    arrays = read_dataset_arrays(root)
    n_wp = arrays[schema.OBS_WAYPOINTS].shape[1]
    dims = {
        schema.OBS_STATE: len(schema.JOINT_NAMES),
        schema.OBS_EE_POS: len(schema.EE_NAMES),
        schema.OBS_WAYPOINTS: n_wp,
    }
    for key, width in ((schema.ACTION, len(schema.ACTION_NAMES)), (schema.OBS_VALID, len(schema.OBS_VALID_NAMES))):
        if arrays[key].shape[1] != width:
            raise ValueError(f"{root}: {key} has {arrays[key].shape[1]} dims, the schema has {width}")
    moments = {
        source: {**{k: _Moments(d) for k, d in dims.items()}, schema.ACTION: _Moments(len(schema.ACTION_NAMES))}
        for source in SOURCES
    }
    emb = np.round(arrays[schema.OBS_EMBODIMENT][:, 0]).astype(int)
    if not np.isin(emb, [int(e) for e in schema.Embodiment]).all():
        raise ValueError(f"{root}: {schema.OBS_EMBODIMENT} holds values outside {[int(e) for e in schema.Embodiment]}")
    obs_masks = observation_dim_masks(torch.from_numpy(arrays[schema.OBS_VALID]), n_wp)
    for source_id, source in enumerate(SOURCES):
        rows = emb == source_id
        for key in NORMALIZED_OBS_KEYS:
            moments[source][key].add(arrays[key][rows], obs_masks[key].numpy()[rows])

    episodes = arrays["episode_index"][:, 0].astype(np.int64)
    boundaries = np.flatnonzero(np.diff(episodes)) + 1
    starts = np.concatenate([[0], boundaries])
    ends = np.concatenate([boundaries, [len(episodes)]])
    offsets = np.arange(chunk_size + 1)
    action = torch.from_numpy(arrays[schema.ACTION])
    cam = torch.from_numpy(arrays[schema.OBS_CAMERA_POSE])
    base = torch.from_numpy(arrays[schema.OBS_BASE_POSE])
    for start, end in tqdm(
        list(zip(starts, ends, strict=True)), desc="EMMA per-source stats", unit="episode", leave=False
    ):
        for b0 in range(start, end, _BLOCK):
            t = np.arange(b0, min(b0 + _BLOCK, end))
            idx = t[:, None] + offsets[None, :]
            pad = idx >= end
            idx = np.minimum(idx, end - 1)
            targets = build_targets(action[idx], cam[t], base[t], torch.from_numpy(pad)).numpy()
            mask = action_dim_mask(torch.from_numpy(targets)).numpy()
            flags = targets[..., N_QUANTITIES:]
            full = np.concatenate([mask, np.zeros_like(flags)], axis=-1)
            for source_id, source in enumerate(SOURCES):
                rows = emb[t] == source_id
                if rows.any():
                    moments[source][schema.ACTION].add(targets[rows], full[rows])
    return {source: {key: m.result() for key, m in per_key.items()} for source, per_key in moments.items()}


def resolve_source_stats(
    raw: dict[str, dict[str, dict[str, np.ndarray]]], min_std: float = 1e-3
) -> dict[str, dict[str, dict[str, np.ndarray]]]:
    """Mean/std per source and key, with the fallbacks of the module docstring; flags get mean 0, std 1."""
    out: dict[str, dict[str, dict[str, np.ndarray]]] = {source: {} for source in SOURCES}
    for key in STATS_KEYS:
        for source in SOURCES:
            own = raw[source][key]
            mean, std = np.array(own["mean"], dtype=np.float64), np.array(own["std"], dtype=np.float64)
            usable = np.isfinite(std) & (std >= min_std)
            for other in SOURCES:
                if other == source:
                    continue
                theirs = raw[other][key]
                borrow = ~usable & np.isfinite(theirs["std"]) & (np.asarray(theirs["std"]) >= min_std)
                mean = np.where(borrow, theirs["mean"], mean)
                std = np.where(borrow, theirs["std"], std)
                usable |= borrow
            mean = np.where(np.isfinite(mean), mean, 0.0)
            std = np.where(usable, std, 1.0)
            if key == schema.ACTION:
                mean[N_QUANTITIES:], std[N_QUANTITIES:] = 0.0, 1.0
            out[source][key] = {"mean": mean.astype(np.float32), "std": std.astype(np.float32)}
    return out

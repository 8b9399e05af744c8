"""An EMMA dataset at the training resolution: every camera decoded once, resized as the policy resizes.

``lerobot-train`` decodes three 224-px videos per sample, which on two CPU cores costs more than a small
model's update. This writes a copy of a dataset whose cameras are already at the policy's input height
(:func:`lerobot_emma.images.resize_to_height`, the function the policy applies), stored as PNG frames in
the parquet files (``use_videos=False``: random access without seeking) or as videos. Stock
``lerobot-train`` reads the copy as it reads any LeRobotDataset; the policy's own resize is then the
identity, so a sample differs from the original's resized sample only by rounding to uint8.

Frames are decoded with LeRobot's own ``decode_video_frames`` (the backend ``lerobot-train`` uses), a block
of consecutive timestamps per call, instead of one seek per frame.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import torch

from lerobot_emma import schema
from lerobot_emma.datasets.episode import Episode
from lerobot_emma.datasets.writer import Job, WriteOptions, convert_jobs
from lerobot_emma.images import resize_to_height, to_uint8_hwc

DECODE_BLOCK = 128  # frames decoded per call (bounds memory at 224 px: 128 x 3 x 224 x 224 float32 = 77 MB)
_META_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")


def _open(root: str, repo_id: str):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(repo_id, root=root)


def _camera_frames(dataset, episode_index: int, key: str, timestamps: np.ndarray) -> Iterator[torch.Tensor]:
    """(C, H, W) float frames in [0, 1] of one camera for the episode's timestamps, in order."""
    meta = dataset.meta
    if meta.features[key]["dtype"] == "video":
        from lerobot.datasets.video_utils import decode_video_frames, get_safe_default_video_backend

        ep = meta.episodes[episode_index]
        path = dataset.root / meta.get_video_file_path(episode_index, key)
        start = ep[f"videos/{key}/from_timestamp"]
        backend = get_safe_default_video_backend()  # what LeRobotDataset and lerobot-train pick by default
        for i in range(0, len(timestamps), DECODE_BLOCK):
            block = [start + float(t) for t in timestamps[i : i + DECODE_BLOCK]]
            yield from decode_video_frames(path, block, dataset.tolerance_s, backend)
    else:
        lo = int(meta.episodes[episode_index]["dataset_from_index"])
        for i in range(len(timestamps)):
            yield dataset[lo + i][key]


def resized_episode(root: str, repo_id: str, episode_index: int, height: int) -> Episode:
    """One episode of the dataset at ``root`` with every camera resized to ``height`` rows."""
    dataset = _open(root, repo_id)
    meta = dataset.meta
    ep = meta.episodes[episode_index]
    lo, hi = int(ep["dataset_from_index"]), int(ep["dataset_to_index"])
    rows = dataset.hf_dataset.select(range(lo, hi)).with_format("numpy")
    arrays = {
        key: np.asarray(rows[key], dtype=np.float32).reshape(hi - lo, -1)
        for key, spec in meta.features.items()
        if spec["dtype"] not in ("video", "image") and key not in _META_COLUMNS
    }
    timestamps = np.asarray(rows["timestamp"], dtype=np.float64)
    task = meta.tasks.index[int(rows["task_index"][0])]

    def images() -> Iterator[dict[str, np.ndarray]]:
        # One thread per job: these per-frame ops are tiny, and OpenMP threads of parallel jobs (and of the
        # decoder) contending for two cores made them 5x slower.
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            streams = {key: _camera_frames(dataset, episode_index, key, timestamps) for key in schema.IMAGE_KEYS}
            for _ in range(hi - lo):
                frames = {key: next(stream) for key, stream in streams.items()}
                yield {key: to_uint8_hwc(resize_to_height(f.float(), height)).numpy() for key, f in frames.items()}
        finally:
            torch.set_num_threads(threads)

    return Episode(source=f"{root} episode {episode_index}", task=task, arrays=arrays, images=images)


def resize_dataset(
    root: str | Path,
    repo_id: str,
    output: str | Path,
    output_repo_id: str,
    height: int,
    use_videos: bool = False,
    num_workers: int = 1,
    overwrite: bool = False,
) -> dict:
    """Write a copy of the EMMA dataset at ``root`` with cameras at ``height`` rows; returns a summary."""
    if height < 16:
        raise ValueError(f"image height must be >= 16 pixels, got {height}")
    dataset = _open(str(root), repo_id)
    meta = dataset.meta
    missing = [key for key in schema.emma_features() if key not in meta.features]
    if missing:
        raise ValueError(f"{root}: not an EMMA dataset (lacks {missing}; see schema.emma_features)")
    h, w = meta.features[schema.OBS_IMAGE_EGO]["shape"][:2]
    shape = (height, max(1, round(w * height / h)), 3)
    options = WriteOptions(
        fps=meta.fps,
        image_shape=shape,
        waypoint_history=meta.features[schema.OBS_WAYPOINTS]["shape"][0] // 3,
        use_videos=use_videos,
        streaming=use_videos,
    )
    jobs = [
        Job(resized_episode, (str(root), repo_id, i, height), f"{root} episode {i}") for i in range(meta.total_episodes)
    ]
    return convert_jobs(jobs, output, output_repo_id, options, num_workers=num_workers, overwrite=overwrite)

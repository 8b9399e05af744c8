"""Fake ALOHA act-plus-plus HDF5 episodes (raw or JPEG-compressed: padded bytes + ``compress_len``)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from lerobot_emma.datasets.aloha_hdf5 import CAMERAS
from lerobot_emma.testing.images import pattern_frame

__all__ = ["write_aloha_hdf5"]


def write_aloha_hdf5(
    path: Path,
    n: int = 50,
    image_hw: tuple[int, int] = (48, 64),
    compressed: bool = True,
    mobile: bool = False,
    seed: int = 0,
) -> Path:
    """An act-plus-plus episode: smooth in-limit joints, grippers in [0, 1], three cameras, optional base."""
    import h5py

    rng = np.random.default_rng(seed)
    t = np.arange(n) / 50.0
    qpos = np.zeros((n, 14))
    for arm in range(2):
        o = 7 * arm
        qpos[:, o + 0] = 0.3 * np.sin(0.8 * t + rng.uniform(0, 6))
        qpos[:, o + 1] = -0.4 + 0.2 * np.sin(1.1 * t)
        qpos[:, o + 2] = 0.5 + 0.2 * np.cos(0.9 * t)
        qpos[:, o + 3] = 0.1 * np.sin(t)
        qpos[:, o + 4] = 0.3 + 0.1 * np.sin(1.3 * t)
        qpos[:, o + 5] = 0.2 * np.cos(0.7 * t)
        qpos[:, o + 6] = 0.5 + 0.5 * np.sin(2.0 * t)
    action = qpos + 0.01
    action[:, [6, 13]] = np.clip(action[:, [6, 13]], 0, 1)
    h, w = image_hw
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as f:
        f.attrs["sim"] = False
        f.attrs["compress"] = compressed
        obs = f.create_group("observations")
        obs.create_dataset("qpos", data=qpos)
        obs.create_dataset("qvel", data=np.zeros_like(qpos))
        images = obs.create_group("images")
        lengths = np.zeros((len(CAMERAS), n), dtype=np.int64)
        for c, cam in enumerate(CAMERAS):
            frames = [np.roll(pattern_frame(i, w, h), 5 * c, axis=1) for i in range(n)]
            if compressed:
                encoded = [cv2.imencode(".jpg", im, [int(cv2.IMWRITE_JPEG_QUALITY), 90])[1] for im in frames]
                lengths[c] = [len(e) for e in encoded]
                pad = np.zeros((n, int(lengths.max()) + 16), dtype=np.uint8)
                for i, e in enumerate(encoded):
                    pad[i, : len(e)] = e
                images.create_dataset(cam, data=pad)
            else:
                images.create_dataset(cam, data=np.stack(frames))
        if compressed:
            f.create_dataset("compress_len", data=lengths)
        f.create_dataset("action", data=action)
        if mobile:
            v = np.where(t < t[-1] / 2, 0.0, 0.4)
            omega = np.where(t < t[-1] / 2, 0.0, 0.3)
            f.create_dataset("base_action", data=np.stack([v, omega], axis=1))
    return path

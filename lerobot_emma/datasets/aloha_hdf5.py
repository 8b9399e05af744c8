"""Strict reader of ALOHA / Mobile ALOHA episodes in the act-plus-plus HDF5 layout.

Layout (MarkFzp/act-plus-plus ``record_sim_episodes.py`` / mobile-aloha ``record_episodes.py``)::

    /observations/qpos                 (T, 14) float  left arm 6 + left gripper, right arm 6 + right gripper
    /observations/qvel                 (T, 14)        optional, unused
    /observations/images/<cam>         (T, H, W, 3) uint8 raw, or (T, L) uint8 padded JPEG bytes
    /action                            (T, 14)        leader-arm targets, same layout as qpos
    /base_action                       (T, 2)         optional (linear m/s, angular rad/s): Mobile ALOHA
    /compress_len                      (num_cams, T)  JPEG byte lengths when compressed (not needed)
    attrs: sim (bool), compress (bool) optional

ALOHA stores the grippers as a normalized opening (``PUPPET_GRIPPER_POSITION_NORMALIZE_FN``, 0 closed,
1 open), the schema's unit. Images are decoded with ``cv2.imdecode`` without a channel swap: ALOHA encodes
its RGB arrays with ``cv2.imencode``, so a decode round trip returns them in the stored RGB order.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

CAMERAS = ("cam_high", "cam_left_wrist", "cam_right_wrist")
ALOHA_FPS = 50  # act-plus-plus DT = 0.02 s


class AlohaFormatError(ValueError):
    """An HDF5 file that is not a valid act-plus-plus episode; the message names the file and key."""


@dataclass
class AlohaEpisode:
    """Arrays of one episode and a lazy JPEG/raw image accessor."""

    path: Path
    qpos: np.ndarray  # (T, 14)
    action: np.ndarray  # (T, 14)
    base_action: np.ndarray | None  # (T, 2) or None (static episode)
    cameras: tuple[str, ...]
    compressed: bool
    image_shape: dict[str, tuple[int, ...]]

    def __len__(self) -> int:
        return len(self.qpos)

    def images(self, camera: str, indices: np.ndarray, reduce: int = 1) -> list[np.ndarray] | np.ndarray:
        """Frames (H, W, 3) uint8 of ``camera`` at ``indices`` (decoded JPEG or raw).

        ``reduce`` (1, 2, 4 or 8) lets the JPEG decoder produce a 1/reduce-size image directly (DCT scaling,
        much faster than decoding at full size and shrinking); raw frames are returned at full size.
        """
        flag = {1: cv2.IMREAD_COLOR, 2: cv2.IMREAD_REDUCED_COLOR_2, 4: cv2.IMREAD_REDUCED_COLOR_4,
                8: cv2.IMREAD_REDUCED_COLOR_8}[reduce]  # fmt: skip
        import h5py

        with h5py.File(self.path, "r") as f:
            data = f[f"/observations/images/{camera}"]
            if not self.compressed:
                order = np.argsort(indices, kind="stable")
                unique, inverse = np.unique(np.asarray(indices)[order], return_inverse=True)
                block = data[unique]  # h5py needs increasing unique indices
                out = np.empty((len(indices), *block.shape[1:]), dtype=np.uint8)
                out[order] = block[inverse]
                return out
            indices = np.asarray(indices, dtype=np.int64)
            lo = int(indices.min()) if len(indices) else 0
            block = data[lo : int(indices.max()) + 1] if len(indices) else data[:0]  # one contiguous read
            frames = []
            for i in indices:
                # Padded JPEG bytes decode as they are (act-plus-plus utils.py does the same): the order of
                # /compress_len rows is the recording config's camera order, which the file does not store.
                image = cv2.imdecode(np.asarray(block[int(i) - lo], dtype=np.uint8), flag)
                if image is None:
                    raise AlohaFormatError(f"{self.path}: /observations/images/{camera}[{int(i)}] is not a JPEG")
                frames.append(image)
            return frames


def _dataset(f, path: Path, key: str, ndim: int, last: int | None = None):
    if key not in f:
        raise AlohaFormatError(f"{path}: missing {key}")
    data = f[key]
    if data.ndim != ndim or (last is not None and data.shape[-1] != last):
        want = f"(T, {last})" if last is not None else f"{ndim}-D"
        raise AlohaFormatError(f"{path}: {key} has shape {data.shape}, expected {want}")
    return data


def read_aloha_episode(path: str | Path) -> AlohaEpisode:
    """Open and validate an act-plus-plus HDF5 episode (shapes, lengths, NaNs, image encodings)."""
    import h5py

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: file not found")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise AlohaFormatError(f"{path}: not a readable HDF5 file ({exc})") from exc
    with f:
        qpos = np.asarray(_dataset(f, path, "/observations/qpos", 2, 14)[()], dtype=np.float64)
        action = np.asarray(_dataset(f, path, "/action", 2, 14)[()], dtype=np.float64)
        n = len(qpos)
        if n == 0:
            raise AlohaFormatError(f"{path}: empty episode (/observations/qpos has 0 rows)")
        if len(action) != n:
            raise AlohaFormatError(f"{path}: /action has {len(action)} rows, /observations/qpos has {n}")
        base = None
        if "/base_action" in f:
            base = np.asarray(_dataset(f, path, "/base_action", 2, 2)[()], dtype=np.float64)
            if len(base) != n:
                raise AlohaFormatError(f"{path}: /base_action has {len(base)} rows, /observations/qpos has {n}")
        for key, value in (("/observations/qpos", qpos), ("/action", action), ("/base_action", base)):
            if value is not None and not np.isfinite(value).all():
                row = int(np.argmax(~np.isfinite(value).all(axis=1)))
                raise AlohaFormatError(f"{path}: NaN/inf in {key} at row {row}")
        if "/observations/images" not in f:
            raise AlohaFormatError(f"{path}: missing /observations/images")
        group = f["/observations/images"]
        cameras = tuple(group.keys())
        missing = [c for c in CAMERAS if c not in cameras]
        if missing:
            raise AlohaFormatError(
                f"{path}: missing camera(s) {', '.join(f'/observations/images/{c}' for c in missing)}"
            )
        compressed = bool(f.attrs.get("compress", False)) or group[CAMERAS[0]].ndim == 2
        shapes = {}
        for cam in cameras:
            data = group[cam]
            if len(data) != n:
                raise AlohaFormatError(f"{path}: /observations/images/{cam} has {len(data)} frames, qpos has {n}")
            if compressed and data.ndim != 2:
                raise AlohaFormatError(
                    f"{path}: /observations/images/{cam} has shape {data.shape}, expected (T, bytes)"
                )
            if not compressed and (data.ndim != 4 or data.shape[-1] != 3):
                raise AlohaFormatError(
                    f"{path}: /observations/images/{cam} has shape {data.shape}, expected (T, H, W, 3) uint8"
                )
            if data.dtype != np.uint8:  # a float frame cast to uint8 is black: refuse instead of guessing its scale
                raise AlohaFormatError(
                    f"{path}: /observations/images/{cam} is {data.dtype}, expected uint8 (RGB 0-255, or JPEG bytes)"
                )
            shapes[cam] = data.shape[1:]
        if compressed and "/compress_len" in f:
            lengths = f["/compress_len"]
            if lengths.shape != (len(cameras), n):
                raise AlohaFormatError(
                    f"{path}: /compress_len has shape {lengths.shape}, expected ({len(cameras)}, {n})"
                )
    return AlohaEpisode(path, qpos, action, base, cameras, compressed, shapes)

"""RGB frame sources of an Aria recording: exported ``rgb.mp4`` + ``rgb_timestamps.csv`` (PyAV) or VRS.

Both give device timestamps (microseconds, the MPS tracking clock) up front and then stream the frames
at requested indices in increasing order, so a long recording is decoded once, sequentially.
VRS support needs projectaria-tools (the optional ``aria`` extra) and imports it only when used.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from lerobot_emma.aria import CameraCalibration, read_frame_timestamps
from lerobot_emma.aria.calibration import calibration_from_projectaria
from lerobot_emma.aria.mps import MPSFormatError

RGB_LABEL = "camera-rgb"


class VideoFrames:
    """Frames of an exported video whose per-frame device timestamps are in ``rgb_timestamps.csv``."""

    def __init__(self, video: Path, timestamps: Path):
        import av

        self.video, self.timestamps_path = Path(video), Path(timestamps)
        self.timestamps_us = read_frame_timestamps(self.timestamps_path)
        try:
            with av.open(str(self.video)) as container:
                if not container.streams.video:
                    raise MPSFormatError(f"{self.video}: no video stream")
                stream = container.streams.video[0]
                self.size = (int(stream.codec_context.width), int(stream.codec_context.height))
                declared = int(stream.frames or 0)
        except av.error.FFmpegError as exc:
            raise MPSFormatError(f"{self.video}: not a readable video ({exc})") from exc
        if declared and declared != len(self.timestamps_us):
            raise MPSFormatError(
                f"{self.video}: {declared} video frames but {self.timestamps_path.name} has "
                f"{len(self.timestamps_us)} timestamps (one row per frame expected)"
            )

    def iter_frames(self, indices: Sequence[int]) -> Iterator[np.ndarray]:
        """RGB uint8 (H, W, 3) frames at sorted ``indices`` (repeats allowed), decoded sequentially."""
        import av

        indices = np.asarray(indices, dtype=np.int64)
        if len(indices) and (np.any(np.diff(indices) < 0) or indices[0] < 0):
            raise ValueError("frame indices must be sorted and non-negative")
        pos = decoded = 0
        with av.open(str(self.video)) as container:
            stream = container.streams.video[0]
            stream.thread_type = "AUTO"
            for k, frame in enumerate(container.decode(stream)):
                decoded = k + 1
                if pos >= len(indices):
                    break
                if indices[pos] != k:
                    continue
                image = frame.to_ndarray(format="rgb24")
                while pos < len(indices) and indices[pos] == k:
                    yield image
                    pos += 1
        if pos < len(indices):
            raise MPSFormatError(
                f"{self.video}: video ended after {decoded} frames but "
                f"{self.timestamps_path.name} lists {len(self.timestamps_us)} (truncated video?)"
            )


def _require_projectaria():
    try:
        from projectaria_tools.core import data_provider
    except ImportError as exc:  # pragma: no cover - depends on the optional extra
        raise ImportError(
            "reading .vrs recordings needs projectaria-tools: pip install 'lerobot_policy_emma[aria]' "
            "(or export the RGB stream to rgb.mp4 + rgb_timestamps.csv, see lerobot_emma.aria.layout)"
        ) from exc
    return data_provider


class VrsFrames:
    """Frames of the ``camera-rgb`` stream of a VRS recording, read with projectaria-tools."""

    def __init__(self, vrs: Path, label: str = RGB_LABEL):
        data_provider = _require_projectaria()
        self.vrs = Path(vrs)
        self.provider = data_provider.create_vrs_data_provider(str(self.vrs))
        if self.provider is None:
            raise MPSFormatError(f"{self.vrs}: projectaria-tools cannot open this VRS file")
        self.stream = self.provider.get_stream_id_from_label(label)
        if self.stream is None:
            raise MPSFormatError(f"{self.vrs}: no {label!r} stream")
        n = self.provider.get_num_data(self.stream)
        if n < 1:
            raise MPSFormatError(f"{self.vrs}: the {label!r} stream has no frames")
        ts_ns = np.array(
            [self.provider.get_image_data_by_index(self.stream, i)[1].capture_timestamp_ns for i in range(n)]
        )
        self.timestamps_us = (ts_ns // 1000).astype(np.int64)
        if np.any(np.diff(self.timestamps_us) <= 0):
            raise MPSFormatError(f"{self.vrs}: {label!r} capture timestamps are not strictly increasing")
        first = self.provider.get_image_data_by_index(self.stream, 0)[0].to_numpy_array()
        self.size = (int(first.shape[1]), int(first.shape[0]))
        self.label = label

    def calibration(self) -> CameraCalibration:
        """The factory calibration of the stream stored in the VRS file (as a :class:`CameraCalibration`)."""
        return calibration_from_projectaria(self.provider.get_device_calibration().get_camera_calib(self.label))

    def iter_frames(self, indices: Sequence[int]) -> Iterator[np.ndarray]:
        """RGB uint8 (H, W, 3) frames at ``indices``."""
        last, image = -1, None
        for i in indices:
            if i != last:
                image = self.provider.get_image_data_by_index(self.stream, int(i))[0].to_numpy_array()
                if image.ndim == 2:
                    image = np.repeat(image[..., None], 3, axis=2)
                last = i
            yield image

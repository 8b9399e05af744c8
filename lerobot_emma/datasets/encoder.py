"""A faster, lossless-in-frames variant of LeRobot's streaming video encoder for offline conversion.

LeRobot's :class:`~lerobot.datasets.video_utils.StreamingVideoEncoder` (made for live recording) drops a frame
when its queue is full and updates running quantile statistics on every frame, which costs more than the
AV1 encoding itself at 224x224. For conversion we want the opposite trade-off:

* back-pressure instead of drops (a blocking ``put``): every frame reaches the video;
* image statistics on a subsample (every ``STATS_STRIDE``-th frame, at least the first two, and every
  ``STATS_PIXEL_STRIDE``-th pixel), as LeRobot's non-streaming path samples frames
  (``compute_stats.sample_images``), with the same ``RunningQuantileStats``, so the per-episode stats have
  LeRobot's format (per-channel min/max/mean/std/quantiles of a subsample);
* frames go to PyAV as ``rgb24`` arrays (no PIL round trip).

Codec settings are LeRobot's (:class:`lerobot.configs.RGBEncoderConfig`, default libsvtav1, yuv420p, g=2,
crf=30), so the videos decode exactly like ``lerobot-record``'s. :class:`EmmaWriteDataset` is a
``LeRobotDataset`` whose ``create(..., streaming_encoding=True)`` runs one :class:`CameraEncoder` per camera;
the hooks into LeRobot that this needs live in :mod:`lerobot_emma.lerobot_compat`.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
from fractions import Fraction
from pathlib import Path

import numpy as np
from lerobot.configs import RGBEncoderConfig

from lerobot_emma.lerobot_compat import BlockingStreamingDataset

logger = logging.getLogger(__name__)

STATS_STRIDE = 10  # image statistics from every 10th frame (3 Hz at 30 fps), at least the first two
STATS_PIXEL_STRIDE = 2  # ... on every 2nd pixel in each direction (after LeRobot's own downsampling)
POLL_S = 0.1  # how often a waiting encoder looks at its stop event


class CameraEncoder(threading.Thread):
    """Encodes one camera's frames from a queue into an MP4 with sampled image statistics.

    Frames arrive until ``None``; then ``("ok", stats or None)``, or ``("error", message)`` on a failure, goes
    to ``result_queue``. Once ``stop_event`` is set (``cancel_episode``) the thread closes the file and ends.
    """

    def __init__(
        self,
        video_path: Path,
        fps: int,
        video_encoder: RGBEncoderConfig,
        frame_queue: queue.Queue,
        result_queue: queue.Queue,
        stop_event: threading.Event,
        encoder_threads: int | None,
    ) -> None:
        super().__init__(daemon=True)
        self.video_path, self.fps, self.video_encoder = video_path, fps, video_encoder
        self.frame_queue, self.result_queue = frame_queue, result_queue
        self.stop_event, self.encoder_threads = stop_event, encoder_threads

    def next_frame(self) -> np.ndarray | None:
        """The next frame, ``None`` at the end of the episode or once the episode is cancelled."""
        while not self.stop_event.is_set():
            try:
                return self.frame_queue.get(timeout=POLL_S)
            except queue.Empty:
                continue
        return None

    def run(self) -> None:
        import av
        from lerobot.datasets.compute_stats import RunningQuantileStats, auto_downsample_height_width

        container = stream = None
        stats, sampled, count = RunningQuantileStats(), 0, 0
        try:
            while (image := self.next_frame()) is not None:
                if container is None:
                    height, width = image.shape[:2]
                    self.video_path.parent.mkdir(parents=True, exist_ok=True)
                    container = av.open(str(self.video_path), "w")
                    options = self.video_encoder.get_codec_options(self.encoder_threads, as_strings=True)
                    stream = container.add_stream(self.video_encoder.vcodec, self.fps, options=options)
                    stream.pix_fmt = self.video_encoder.pix_fmt
                    stream.width, stream.height = width, height
                    stream.time_base = Fraction(1, self.fps)
                frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="rgb24")
                frame.pts, frame.time_base = count, Fraction(1, self.fps)
                for packet in stream.encode(frame):
                    container.mux(packet)
                if count % STATS_STRIDE == 0 or count == 1:
                    small = auto_downsample_height_width(image.transpose(2, 0, 1))
                    small = small[:, ::STATS_PIXEL_STRIDE, ::STATS_PIXEL_STRIDE]
                    stats.update(small.transpose(1, 2, 0).reshape(-1, small.shape[0]))
                    sampled += 1
                count += 1
            if self.stop_event.is_set():  # cancelled: cancel_episode removes the file, nobody reads a result
                if container is not None:
                    container.close()
                return
            if stream is not None:
                for packet in stream.encode():
                    container.mux(packet)
            if container is not None:
                container.close()
            self.result_queue.put(("ok", stats.get_statistics() if sampled >= 2 else None))
        except Exception as exc:  # reported to the producer by finish_episode / feed_frame
            logger.error("encoder thread for %s failed: %s", self.video_path.name, exc)
            if container is not None:
                with contextlib.suppress(Exception):
                    container.close()
            self.result_queue.put(("error", f"{type(exc).__name__}: {exc}"))


class EmmaWriteDataset(BlockingStreamingDataset):
    """``LeRobotDataset`` for writing: streaming encoding with one :class:`CameraEncoder` per camera."""

    camera_thread = CameraEncoder

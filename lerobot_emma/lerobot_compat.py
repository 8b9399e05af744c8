"""Every use of LeRobot internals by ``lerobot_emma``, in one place, checked against the LeRobot it was written for.

The conversion writer (:mod:`lerobot_emma.datasets.writer`) encodes videos with LeRobot's streaming-encoder
interface but needs two things LeRobot 0.6.1 offers no public hook for:

* its own per-camera encoder threads and a ``feed_frame`` that waits for the encoder instead of dropping a
  frame: :class:`BlockingStreamingEncoder` subclasses :class:`~lerobot.datasets.video_utils.StreamingVideoEncoder`
  and fills its private per-episode state (``_frame_queues``, ``_result_queues``, ``_threads``,
  ``_stop_events``, ``_video_paths``, ``_dropped_frames``, ``_episode_active``) the way its own
  ``start_episode`` does, so LeRobot's ``finish_episode`` / ``cancel_episode`` work unchanged;
* a dataset built with that encoder: :class:`BlockingStreamingDataset` overrides the private
  ``LeRobotDataset._build_streaming_encoder``, and its ``save_episode`` replaces
  ``lerobot.datasets.dataset_writer.embed_images`` (a per-row pass inlining image files, ~4 ms a frame) by a
  no-op while no feature is stored as images.

Training reads a third internal: :func:`use_column_queries` replaces ``DatasetReader._query_hf_dataset`` (the
``action`` chunk query) by one that reads only the queried column, which the EMMA policy installs.

:func:`quiet_decoder_fallback` shortens a LeRobot log record: ``get_safe_default_video_backend`` warns with the whole
torchcodec loading traceback (about 100 lines, once per dataset opened) when FFmpeg's shared libraries are absent.

Importing this module checks the installed LeRobot version (:func:`check_lerobot_version`). Any further use of
LeRobot internals belongs here too, so that a LeRobot upgrade means reviewing this one file.
"""

from __future__ import annotations

import importlib.metadata
import logging
import queue
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import ClassVar, Protocol

import numpy as np
import torch
from lerobot.configs import RGBEncoderConfig
from lerobot.datasets import dataset_writer
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.datasets.video_utils import StreamingVideoEncoder

LEROBOT_VERSION = "0.6.1"  # the version whose internals this module was written against


DECODER_LOGGER = "lerobot.utils.import_utils"  # the logger of get_safe_default_video_backend
TORCHCODEC_HELP = "README, 'Video decoding', says how to enable torchcodec"


class _DecoderFallbackFilter(logging.Filter):
    """LeRobot's "falling back to 'pyav'" warning as one line, said once per process."""

    said = False

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        if "falling back to 'pyav'" not in message.lower():
            return True
        if _DecoderFallbackFilter.said:
            return False
        _DecoderFallbackFilter.said = True
        reason = "cannot load its FFmpeg libraries" if "cannot be loaded" in message else "is not installed"
        record.msg, record.args = f"video decoding with pyav: torchcodec {reason} ({TORCHCODEC_HELP})", ()
        return True


def quiet_decoder_fallback() -> None:
    """Install the one-line decoder-fallback message on LeRobot's logger (idempotent)."""
    logger = logging.getLogger(DECODER_LOGGER)
    if not any(isinstance(f, _DecoderFallbackFilter) for f in logger.filters):
        logger.addFilter(_DecoderFallbackFilter())


class LeRobotVersionError(RuntimeError):
    """The installed LeRobot is not the version this module's overrides were written for."""


def check_lerobot_version() -> None:
    """Raise :class:`LeRobotVersionError`, saying what to do, unless LeRobot ``LEROBOT_VERSION`` is installed."""
    installed = importlib.metadata.version("lerobot")
    if installed != LEROBOT_VERSION:
        raise LeRobotVersionError(
            f"lerobot_emma's streaming conversion encoder overrides internals of LeRobot {LEROBOT_VERSION} "
            f"(lerobot_emma/lerobot_compat.py), but LeRobot {installed} is installed. Install the supported "
            f"version (pip install 'lerobot[training,dataset]=={LEROBOT_VERSION}'), or convert through "
            "LeRobot's public encoding path instead (--streaming=false, WriteOptions(streaming=False))."
        )


check_lerobot_version()


class CameraThreadFactory(Protocol):
    """Makes one camera's encoder thread; the arguments are those of LeRobot's ``_CameraEncoderThread``.

    The thread reads frames from ``frame_queue`` until ``None``, writes ``video_path`` and then puts
    ``("ok", stats or None)`` or ``("error", message)`` on ``result_queue`` (what ``finish_episode`` reads);
    once ``stop_event`` is set it must end promptly without a result (what ``cancel_episode`` waits for).
    """

    def __call__(
        self,
        video_path: Path,
        fps: int,
        video_encoder: RGBEncoderConfig,
        frame_queue: queue.Queue,
        result_queue: queue.Queue,
        stop_event: threading.Event,
        encoder_threads: int | None,
    ) -> threading.Thread: ...


class BlockingStreamingEncoder(StreamingVideoEncoder):
    """LeRobot's streaming encoder with ``camera_thread`` threads and back-pressure instead of dropped frames."""

    def __init__(self, camera_thread: CameraThreadFactory, **kwargs) -> None:
        super().__init__(**kwargs)
        self.camera_thread = camera_thread

    def start_episode(self, video_keys: list[str], temp_dir: Path, depth_video_keys: list[str] | None = None) -> None:
        """Start one ``camera_thread`` per video key, as LeRobot's ``start_episode`` starts its own threads."""
        if depth_video_keys:
            raise ValueError("depth cameras are not supported by the blocking streaming encoder")
        if self._episode_active:
            self.cancel_episode()
        self._dropped_frames.clear()
        for key in video_keys:
            frames: queue.Queue = queue.Queue(maxsize=self.queue_maxsize)
            results: queue.Queue = queue.Queue(maxsize=1)
            stop = threading.Event()
            path = Path(tempfile.mkdtemp(dir=temp_dir)) / f"{key.replace('/', '_')}_streaming.mp4"
            thread = self.camera_thread(path, self.fps, self._rgb_encoder, frames, results, stop, self._encoder_threads)
            thread.start()
            self._frame_queues[key], self._result_queues[key], self._threads[key] = frames, results, thread
            self._stop_events[key], self._video_paths[key] = stop, path
        self._episode_active = True

    def feed_frame(self, video_key: str, image: np.ndarray) -> None:
        """Queue the frame, waiting while the encoder catches up (never drops).

        Unlike LeRobot's (made for camera drivers that reuse buffers) the frame is not copied: converters hand
        over fresh arrays, or shared read-only filler frames, and never write to them afterwards.
        """
        if not self._episode_active:
            raise RuntimeError("No active episode. Call start_episode() first.")
        thread = self._threads[video_key]
        while True:
            if not thread.is_alive():
                try:
                    _, message = self._result_queues[video_key].get(timeout=5)
                except queue.Empty:
                    message = "no result"
                raise RuntimeError(f"encoder thread for {video_key} stopped: {message}")
            try:
                self._frame_queues[video_key].put(image, timeout=0.5)
                return
            except queue.Full:
                continue


@contextmanager
def _image_embedding_skipped() -> Iterator[None]:
    """Within the block, LeRobot's episode writer does not run ``embed_images`` (nothing to inline)."""
    original = dataset_writer.embed_images
    dataset_writer.embed_images = lambda dataset: dataset
    try:
        yield
    finally:
        dataset_writer.embed_images = original


class BlockingStreamingDataset(LeRobotDataset):
    """``LeRobotDataset`` whose streaming encoding (``create(..., streaming_encoding=True)``) never drops frames.

    Subclasses set ``camera_thread``, the per-camera encoder thread of :class:`BlockingStreamingEncoder`.
    """

    camera_thread: ClassVar[CameraThreadFactory]

    @classmethod
    def _build_streaming_encoder(cls, fps, rgb_encoder, depth_encoder, encoder_queue_maxsize, encoder_threads):
        return BlockingStreamingEncoder(
            cls.camera_thread,
            fps=fps,
            rgb_encoder=rgb_encoder,
            depth_encoder=depth_encoder,
            queue_maxsize=encoder_queue_maxsize,
            encoder_threads=encoder_threads,
        )

    def save_episode(self, episode_data: dict | None = None, parallel_encoding: bool = True) -> None:
        """LeRobot's ``save_episode``; without image-dtype features its per-row image embedding is skipped."""
        if self.meta.image_keys:
            super().save_episode(episode_data, parallel_encoding)
            return
        with _image_embedding_skipped():
            super().save_episode(episode_data, parallel_encoding)


def use_column_queries() -> None:
    """Make LeRobot's chunk queries read only the queried columns (same values, far fewer image decodes).

    ``DatasetReader._query_hf_dataset`` fetches the K + 1 frames of an ``action`` chunk as whole rows of the
    HF dataset, which decodes every ``image`` column of every one of those rows (153 PNG decodes per EMMA
    sample) only to keep ``action``. This replaces it by the same query on a cached one-column view
    (``Dataset.select_columns``), so a dataset stored as images at the training resolution
    (:mod:`lerobot_emma.datasets.resize`) loads a sample in ~1/10 of the time. Idempotent.
    """
    from lerobot.datasets.dataset_reader import DatasetReader

    if getattr(DatasetReader._query_hf_dataset, "_emma_column_queries", False):
        return

    def _query_hf_dataset(self, query_indices: dict[str, list[int]]) -> dict:
        views = getattr(self, "_emma_column_views", None)
        if views is None or views[0] is not self.hf_dataset:
            views = self._emma_column_views = (self.hf_dataset, {})
        result: dict = {}
        for key, q_idx in query_indices.items():
            if key in self._meta.video_keys:
                continue
            relative = (
                q_idx if self._absolute_to_relative_idx is None else [self._absolute_to_relative_idx[i] for i in q_idx]
            )
            if key not in views[1]:
                views[1][key] = self.hf_dataset.select_columns([key])
            result[key] = torch.stack(views[1][key][relative][key])
        return result

    _query_hf_dataset._emma_column_queries = True
    _query_hf_dataset.__wrapped__ = DatasetReader._query_hf_dataset
    DatasetReader._query_hf_dataset = _query_hf_dataset

"""The conversion encoder: every frame reaches the video, cancellation ends its threads, LeRobot version guard."""

from __future__ import annotations

import importlib.metadata
import threading
import time
from pathlib import Path

import av
import numpy as np
import pytest
from lerobot.configs import RGBEncoderConfig

from lerobot_emma import lerobot_compat
from lerobot_emma.datasets.encoder import CameraEncoder
from lerobot_emma.lerobot_compat import BlockingStreamingEncoder, LeRobotVersionError, check_lerobot_version

KEY = "observation.images.ego"


def make_encoder(started: list[threading.Thread], queue_maxsize: int = 4) -> BlockingStreamingEncoder:
    """An encoder whose camera threads are recorded in ``started``."""

    def camera_thread(*args) -> threading.Thread:
        thread = CameraEncoder(*args)
        started.append(thread)
        return thread

    return BlockingStreamingEncoder(
        camera_thread, fps=30, rgb_encoder=RGBEncoderConfig(vcodec="h264"), queue_maxsize=queue_maxsize
    )


def frames(n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    return [rng.integers(0, 255, (32, 32, 3), dtype=np.uint8) for _ in range(n)]


def test_finish_episode_keeps_every_frame_and_samples_stats(tmp_path: Path) -> None:
    """With a queue far shorter than the episode, no frame is dropped; stats have LeRobot's per-channel format."""
    started: list[threading.Thread] = []
    encoder = make_encoder(started, queue_maxsize=2)
    encoder.start_episode([KEY], tmp_path)
    for image in frames(45):
        encoder.feed_frame(KEY, image)
    ((path, stats),) = encoder.finish_episode().values()
    with av.open(str(path)) as container:
        assert sum(1 for _ in container.decode(video=0)) == 45
    assert stats["mean"].shape == (3,) and stats["count"][0] > 0
    assert not started[0].is_alive()


def test_cancel_episode_returns_promptly_and_ends_the_threads(tmp_path: Path) -> None:
    """A thread waiting for frames notices the cancellation (LeRobot's cancel_episode waits 5 s per thread)."""
    started: list[threading.Thread] = []
    encoder = make_encoder(started)
    encoder.start_episode([KEY, "observation.images.wrist"], tmp_path)
    for image in frames(3):
        encoder.feed_frame(KEY, image)
    start = time.perf_counter()
    encoder.cancel_episode()
    assert time.perf_counter() - start < 2.0
    assert len(started) == 2 and not any(thread.is_alive() for thread in started)
    assert not list(tmp_path.rglob("*.mp4"))
    encoder.start_episode([KEY], tmp_path)  # the encoder is reusable after a cancellation
    encoder.feed_frame(KEY, frames(1)[0])
    ((path, _),) = encoder.finish_episode().values()
    assert path.is_file()


def test_feed_frame_reports_a_failed_encoder_thread(tmp_path: Path) -> None:
    encoder = make_encoder([])
    encoder.start_episode([KEY], tmp_path)
    with pytest.raises(RuntimeError, match=f"encoder thread for {KEY} stopped: .*"):
        for _ in range(20):
            encoder.feed_frame(KEY, np.zeros((32, 32), dtype=np.uint8))  # not RGB: PyAV rejects it
            time.sleep(0.05)
    encoder.cancel_episode()


def test_other_lerobot_version_fails_with_what_to_do(monkeypatch: pytest.MonkeyPatch) -> None:
    check_lerobot_version()  # the installed one is the supported one
    monkeypatch.setattr(importlib.metadata, "version", lambda name: "0.7.0")
    with pytest.raises(LeRobotVersionError, match=rf"LeRobot 0\.7\.0 is installed.*lerobot\[training,dataset\]=="
                       rf"{lerobot_compat.LEROBOT_VERSION}.*--streaming=false"):  # fmt: skip
        check_lerobot_version()

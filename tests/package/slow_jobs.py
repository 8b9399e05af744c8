"""Jobs for the worker tests: they write their process id where the test looks, then work for a long time."""

from __future__ import annotations

import os
import time
from pathlib import Path

from lerobot_emma.workers import exit_with_parent


def sleeping_episode(pid_dir: str, seconds: float):  # noqa: ANN201
    """A converter job that never finishes in time: records its worker's pid and sleeps."""
    (Path(pid_dir) / str(os.getpid())).touch()
    time.sleep(seconds)
    raise RuntimeError("not reached in the test")


def watched_sleeper(pid_dir: str, parent_pid: int, seconds: float) -> None:
    """A sim-recorder-style worker process: watches its parent, records its pid, sleeps."""
    exit_with_parent(parent_pid)
    (Path(pid_dir) / str(os.getpid())).touch()
    time.sleep(seconds)

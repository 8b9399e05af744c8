"""Waiting on simulated devices, which run in their own threads."""

from __future__ import annotations

import time
from collections.abc import Callable


def wait_for(pred: Callable[[], object], timeout: float, step: float = 0.005) -> bool:
    """Poll ``pred`` every ``step`` s until it holds or ``timeout`` s passed; whether it holds at the end."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(step)
    return bool(pred())

"""Fixtures of the driver tests, which run the real drivers against simulated devices in threads."""

from __future__ import annotations

import pytest


@pytest.fixture
def slow_dynamixel_host(monkeypatch: pytest.MonkeyPatch) -> None:
    """The SDK waits 2 x LATENCY_TIMER (16 ms, an FTDI adapter's) + 2 ms for a status packet; our simulated
    servos are a Python thread on a shared CI machine, so give them 30x the time (timeouts still fire). At 10x two
    fresh-clone runs at load 4 on 2 cores each lost one status packet."""
    dxl = pytest.importorskip("dynamixel_sdk")
    monkeypatch.setattr(dxl.port_handler, "LATENCY_TIMER", 500)

"""The README's task pictures: the expert's frame once a subtask is done, and clear errors for bad options."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from lerobot_emma.scripts import task_frames


def test_frame_is_taken_once_the_first_subtask_is_done() -> None:
    overview, ego, title = task_frames.task_frame("push_chair", seed=0, stage=1)
    assert overview.shape == (240, 320, 3) and ego.shape == (240, 240, 3)
    assert title == "push_chair (seed 0): grasp_chair done"
    assert float(ego.std()) > 10  # a rendered scene, not a blank image


def test_cli_writes_the_png_and_rejects_unknown_tasks(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "tasks.png"
    monkeypatch.setattr(sys, "argv", ["task_frames", f"--out={out}", "--tasks=[handover_wine]"])
    task_frames.cli()
    assert out.stat().st_size > 10_000
    monkeypatch.setattr(sys, "argv", ["task_frames", "--tasks=[grocery]"])
    with pytest.raises(SystemExit, match=r"unknown task\(s\) \['grocery'\]"):
        task_frames.cli()

"""End-to-end demo pipeline (issue 7) at tiny scale, every stage checked with LeRobot's own loaders.

Both tests run the real commands (simulated person, lerobot-record, converters, lerobot-edit-dataset,
lerobot-train, lerobot-eval) in subprocesses, as ``make demo`` does.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_emma import schema
from lerobot_emma.policies.emma.modeling_emma import EmmaPolicy
from lerobot_emma.scripts import demo

FIGURES = ("retarget.png", "phases.png", "human_preview.png", "loss.png", "success.png", "eval_frames.png")
TINY = ["--episodes=1", "--trials=1", "--steps=2", "--eval_episode_length=30", "--episode_seconds=6"]


def _embodiments(root: Path, repo_id: str) -> set[int]:
    dataset = LeRobotDataset(repo_id, root=root)
    assert dataset.meta.robot_type == schema.ROBOT_TYPE and dataset.fps == schema.FPS
    return {int(v) for v in dataset.hf_dataset[schema.OBS_EMBODIMENT]}


def _check_report(out: Path, variants: tuple[str, ...]) -> str:
    report = (out / "report.md").read_text()
    for figure in FIGURES:
        assert (out / figure).stat().st_size > 1000, figure
        assert f"({figure})" in report
    for variant in variants:
        assert f"**{variant}**" in report
    return report


def run_demo(monkeypatch: pytest.MonkeyPatch, *argv: str) -> Path:
    """Run ``lerobot-emma-demo`` on ``argv`` as its console script parses it; returns the report."""
    monkeypatch.setattr(sys, "argv", ["lerobot-emma-demo", *argv])
    return demo.main()


@pytest.mark.slow
def test_tiny_pipeline(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "demo"
    run_demo(monkeypatch, f"--out={out}", "--scale=tiny", *TINY)
    work = out / "work_tiny"
    assert _embodiments(work / "human", "local/emma_human") == {schema.Embodiment.HUMAN}
    assert _embodiments(work / "robot_static", "local/emma_robot_static") == {schema.Embodiment.ROBOT}
    assert _embodiments(work / "cotrain", "local/emma_cotrain") == {schema.Embodiment.HUMAN, schema.Embodiment.ROBOT}
    policy = EmmaPolicy.from_pretrained(work / "train_emma" / "checkpoints" / "last" / "pretrained_model")
    assert policy.config.type == "emma"
    info = json.loads((work / "eval_emma" / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 1
    _check_report(out, ("emma",))
    # A rerun reuses every finished stage and rewrites the same report.
    assert run_demo(monkeypatch, f"--out={out}", "--scale=tiny", *TINY) == out / "report.md"


@pytest.mark.slow
def test_full_protocol_code_path_at_one_trial(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "demo"
    run_demo(monkeypatch, f"--out={out}", "--scale=full", *TINY)
    report = _check_report(out, demo.SCALES["full"].variants)
    assert "Two-proportion z-tests" in report
    work = out / "work_full"
    assert _embodiments(work / "robot_mobile", "local/emma_robot_mobile") == {schema.Embodiment.ROBOT}
    for variant in demo.SCALES["full"].variants:
        assert json.loads((work / f"eval_{variant}" / "eval_info.json").read_text())["overall"]["n_episodes"] == 1


@pytest.mark.parametrize(
    ("argv", "message"), [(["--scale=huge"], "--scale must be one of tiny, default, full"), (["--steps=0"], ">= 1")]
)
def test_bad_options_are_one_line_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, argv, message) -> None:
    monkeypatch.setattr(sys, "argv", ["lerobot-emma-demo", f"--out={tmp_path / 'demo'}", *argv])
    with pytest.raises(SystemExit, match=message):
        demo.cli()
    assert not (tmp_path / "demo").exists()

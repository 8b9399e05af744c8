"""Every protocol of ``lerobot-emma-experiment`` end to end at the tiny scale, as a user runs them: into one
``--out``, the first killed during its conversions and resumed, the later ones reusing the stages they share."""

from __future__ import annotations

import json
import os
import signal
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_emma import schema
from lerobot_emma.envs.tasks import make_task
from lerobot_emma.experiments.configs import ExperimentConfig
from lerobot_emma.geometry import arc_velocities
from lerobot_emma.policies.emma.modeling_emma import EmmaPolicy
from tests.conftest import SUBPROCESS_ENV

RunCommand = Callable[..., subprocess.CompletedProcess[str]]
# H1 first (killed and resumed), then the protocols that reuse its stages; the other tasks' protocols in a second test.
HANDOVER = ("h1_handover", "h2_ablations", "h3_scaling", "unseen_scene")
OTHER_TASKS = ("push_chair", "h1_table_service", "h1_grocery")


def _kill_when(cmd: list[str], marker: str, timeout: float) -> str:
    """Start ``cmd``, SIGKILL its process group once a line of its output starts with ``marker``; returns the
    output up to then."""
    env = {**os.environ, **SUBPROCESS_ENV}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                            start_new_session=True)  # fmt: skip
    seen = []
    try:
        for line in proc.stdout:
            seen.append(line)
            if line.startswith(marker):
                break
        else:
            pytest.fail(f"{' '.join(cmd)} ended before {marker!r}:\n{''.join(seen)[-3000:]}")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=timeout)
    return "".join(seen)


def _check_report(results: Path, protocol: str) -> dict:
    """The note lists every variant with its staged test row and the comparisons; returns the JSON."""
    summary = json.loads((results / f"{protocol}_tiny.json").read_text())
    note = (results / f"{protocol}_tiny.md").read_text()
    config = ExperimentConfig.get_choice_class(protocol)()
    stages = make_task(config.task).stages
    assert "| variant | trained as | chosen step | " + " | ".join(stages) + " |" in note
    for variant in config.variants():
        assert f"| {variant.name} | " in note, (protocol, variant.name)
        assert len(summary["variants"][variant.name]["test"]) == 1
    for c in config.comparisons():
        assert f"| {c.a} vs {c.b} | " in note
    assert (results / f"{protocol}_tiny" / "stage_success.png").stat().st_size > 1000
    return summary


def _command(console_script: Callable[[str], str], tmp_path: Path) -> list[str]:
    out, results = tmp_path / "experiments", tmp_path / "results"
    return [console_script("lerobot-emma-experiment"), "--scale=tiny", f"--out={out}", f"--results_dir={results}"]


@pytest.mark.slow(seconds=265)
def test_handover_protocols_at_tiny_scale_killed_and_resumed(
    tmp_path: Path, console_script: Callable[[str], str], run_command: RunCommand
) -> None:
    base, out, results = _command(console_script, tmp_path), tmp_path / "experiments", tmp_path / "results"
    h1 = [*base, "--experiment.type=h1_handover"]
    # Kill-and-resume: killed while converting, after its recordings; the rerun reuses them and finishes.
    killed = _kill_when(h1, "[5] convert", timeout=60)
    assert "[3] record mobile_handover_wine_s3000 robot episodes with the sim recorder: done" in killed
    resumed = run_command(h1, timeout=600).stdout
    for stage in ("human_handover_wine_s0", "static_handover_wine_s1000", "mobile_handover_wine_s3000"):
        assert any(stage in line and ": reusing" in line for line in resumed.splitlines()), stage
    summaries = {"h1_handover": _check_report(results, "h1_handover")}
    work = out / "work_tiny"
    for protocol in HANDOVER[1:]:
        trainings = {p.name for p in work.glob("train_*") if p.is_dir()}
        run_command([*base, f"--experiment.type={protocol}"], timeout=600)
        summaries[protocol] = _check_report(results, protocol)
        if protocol == "h3_scaling":  # every point at the tiny scale is one episode per source: H1's two runs
            assert {p.name for p in work.glob("train_*") if p.is_dir()} == trainings
    # Shared stages: H2's EMMA is H1's training, its w/o-phase row EMMA's checkpoint without modulation.
    h1v, h2v = summaries["h1_handover"]["variants"], summaries["h2_ablations"]["variants"]
    assert h2v["emma"]["training"] == h1v["emma"]["training"]
    assert h2v["no_phase"]["checkpoint"] == h2v["emma"]["checkpoint"]
    assert h2v["no_phase"]["eval_flags"] == ["--policy.use_phase_modulation=false"]
    assert h2v["no_retarget"]["data"][0]["retarget"] is False
    # The baseline trains on the static demonstrations and the mobile ones, its base action the odometry's velocity.
    baseline = h1v["mobile_aloha"]
    assert [d["kind"] for d in baseline["data"]] == ["static", "mobile"]
    mix = baseline["training"].split("__", 1)[1]
    table = LeRobotDataset(f"local/emma_mix_{mix}", root=work / f"mix_{mix}").hf_dataset.with_format("numpy")
    action, episode = np.stack(table[schema.ACTION]), np.asarray(table["episode_index"])
    pose = np.stack(table[schema.OBS_BASE_POSE]).astype(np.float64)
    mobile = action[:, schema.ACTION_NAMES.index("valid.base")] == 1
    assert mobile.any() and not mobile.all()
    for index in np.unique(episode[mobile]):
        rows = episode == index
        velocity = action[rows][:, schema.ACTION_SLICES["base_command"]]
        np.testing.assert_allclose(velocity, arc_velocities(pose[rows], 1 / schema.FPS), atol=1e-4)
        assert np.abs(velocity).max() > 0.3  # it drove to the person
    policy = EmmaPolicy.from_pretrained(Path(baseline["checkpoint"]))
    assert (policy.config.navigation_target, policy.config.use_phase_modulation) == ("velocity", False)
    # The unseen scene: both tested in handover_wine_scene_gen, EMMA with human data from it, no robot data from it.
    scene = summaries["unseen_scene"]["variants"]
    assert {d["task"] for d in scene["emma"]["data"]} == {"handover_wine", "handover_wine_scene_gen"}
    assert all(d["task"] == "handover_wine" for v in scene.values() for d in v["data"] if d["kind"] != "human")
    for v in scene.values():
        assert v["eval_task"] == "handover_wine_scene_gen"
        [evaluation] = (work / f"eval_{v['training']}_handover_wine_scene_gen_test").glob("*/eval_info.json")
        assert json.loads(evaluation.read_text())["overall"]["n_episodes"] == 1


@pytest.mark.slow(seconds=425)
def test_push_chair_table_service_and_grocery_protocols_at_tiny_scale(
    tmp_path: Path, console_script: Callable[[str], str], run_command: RunCommand
) -> None:
    base = _command(console_script, tmp_path)
    for protocol in OTHER_TASKS:
        run_command([*base, f"--experiment.type={protocol}"], timeout=600)
        variants = _check_report(tmp_path / "results", protocol)["variants"]
        assert all(d["task"] == ExperimentConfig.get_choice_class(protocol)().task for v in variants.values()
                   for d in v["data"])  # fmt: skip
    push = json.loads((tmp_path / "results" / "push_chair_tiny.json").read_text())["variants"]
    assert [d["kind"] for d in push["emma"]["data"]] == ["mobile", "human"]  # no static demonstrations
    assert [d["kind"] for d in push["mobile_aloha"]["data"]] == ["mobile"]
    policy = EmmaPolicy.from_pretrained(Path(push["emma"]["checkpoint"]))
    assert not policy.config.use_phase_modulation  # the unified policy: no phase switching

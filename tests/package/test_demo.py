"""End-to-end demo pipeline (issue 7) at tiny scale, every stage checked with LeRobot's own loaders.

The slow tests run the real commands (simulated person, lerobot-record or the sim recorder, converters,
lerobot-edit-dataset, the resize tool, lerobot-train, lerobot-eval) in subprocesses, as ``make demo`` does.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import sys
from itertools import combinations
from pathlib import Path

import draccus
import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_emma import pipeline, schema
from lerobot_emma.learn_protocol import INFERENCE_CANDIDATES, CheckpointScore, choose_checkpoint
from lerobot_emma.policies.emma.configuration_emma import PRESETS
from lerobot_emma.policies.emma.modeling_emma import EmmaPolicy
from lerobot_emma.scripts import demo

FIGURES = ("retarget.png", "phases.png", "human_preview.png", "loss.png", "success.png", "eval_frames.png")
# Two training steps on two samples: a paper-size step on 32 samples took 15 s or more on one core.
TINY = ["--episodes=1", "--trials=1", "--steps=2", "--batch_size=2", "--eval_episode_length=30", "--episode_seconds=6"]
# The learn scale at its smallest: static seeds 1000..1003 are pick segments (the expert needs 5.6 s or more), 1004 a
# handover segment (done within 1 s), mobile seed 3000 takes 22 s: with 3-s static episodes the success filter keeps
# one of each.
# Cameras at 64 px and one process per stage keep it to a few minutes.
LEARN_TINY = [
    "--scale=learn",
    "--episodes=1",
    "--static_episodes=5",
    "--episode_seconds=3",
    "--mobile_episode_seconds=24",
    "--steps=2",
    "--batch_size=2",
    "--checkpoints=1",
    "--validation_trials=1",
    "--trials=1",
    "--eval_episode_length=30",
    "--workers=1",
    "--image_size=64",
    "--held_out_episodes=1",
    "--static_repeat=2",
]
LEARN_FIGURES = ("learning_curve.png", "test_success.png", "ego_pair.png", "loss_emma.png", "loss_control.png")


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


def test_stage_timings_are_this_runs_stages(tmp_path: Path) -> None:
    """A stage run or reused now is timed; a stage of an earlier protocol left in timings.json is not reported."""
    work = tmp_path / "work_tiny"
    work.mkdir()
    (work / "timings.json").write_text(json.dumps({"earlier stage": 60.0, "reused stage": 5.0}))
    (work / "reused").write_text("")
    pipe = demo.Pipeline(tmp_path, "tiny", demo.SCALES["tiny"], "cpu")
    pipe.echo = False
    pipe.run("reused stage", [sys.executable, "-c", "raise SystemExit(1)"], work / "reused")  # not run: done exists
    fresh = work / "fresh"
    pipe.run("fresh stage", [sys.executable, "-c", f"open({str(fresh)!r}, 'w')"], fresh)
    pipe.run("resumed stage", [sys.executable, "-c", f"open({str(fresh)!r} + '2', 'w')"], Path(f"{fresh}2"),
             continues="reused stage")  # fmt: skip
    timings = pipe.stage_timings()
    assert list(timings) == ["reused stage", "fresh stage"] and timings["reused stage"] > 5.0  # 5 s + the resumed run
    assert json.loads((work / "timings.json").read_text())["earlier stage"] == 60.0  # kept, only not reported


def test_training_resumes_up_to_the_scales_steps(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A run interrupted, or finished at fewer steps, resumes from its last checkpoint with this scale's steps and
    checkpoint interval: lerobot-train otherwise keeps the checkpoint's own (the CLI overrides its config)."""
    scale = dataclasses.replace(demo.SCALES["tiny"], steps=40, checkpoints=2)
    pipe = demo.Pipeline(tmp_path, "tiny", scale, "cpu")
    last = pipe.work / "train_emma" / "checkpoints" / "000020"
    (last / "pretrained_model").mkdir(parents=True)
    (last / "pretrained_model" / "train_config.json").write_text("{}")
    (last.parent / "last").symlink_to(last.name)
    ran = []
    monkeypatch.setattr(
        pipe, "run", lambda title, cmd, done, log=None, continues=None: ran.append((title, cmd, continues))
    )
    final = pipe.train("emma", tmp_path / "cotrain")
    [(title, cmd, continues)] = ran
    assert title == "train emma with lerobot-train (resumed from 000020)"
    assert continues == "train emma with lerobot-train"  # its wall time adds to the first run's
    assert final == pipe.work / "train_emma" / "checkpoints" / "000040" / "pretrained_model"
    assert cmd[1:] == [
        f"--config_path={last.parent / 'last' / 'pretrained_model' / 'train_config.json'}",
        "--resume=true",
        "--steps=40",
        "--save_freq=20",
    ]


def test_open_loop_errors_are_reused_only_for_the_same_checkpoint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A longer run chooses another checkpoint: the open-loop errors an earlier run left are measured again."""
    pipe = demo.Pipeline(tmp_path, "tiny", demo.SCALES["tiny"], "cpu")
    measured = []
    measure = lambda ckpt, root, repo_id: measured.append(ckpt) or {"human": {}}  # noqa: E731
    monkeypatch.setattr(pipeline, "open_loop_errors", measure)
    checkpoints = pipe.work / "train_emma" / "checkpoints"
    first, later = checkpoints / "000002" / "pretrained_model", checkpoints / "000004" / "pretrained_model"
    assert pipe.open_loop("emma", first, tmp_path / "held_out")["checkpoint_step"] == 2
    assert pipe.open_loop("emma", first, tmp_path / "held_out")["checkpoint_step"] == 2  # reused
    assert pipe.open_loop("emma", later, tmp_path / "held_out")["checkpoint_step"] == 4
    assert measured == [first, later]


@pytest.mark.slow(seconds=180)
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


@pytest.mark.slow(seconds=470)
def test_learn_protocol_code_path_at_tiny_size(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    results = tmp_path / "results"
    # Two of EMMA's candidate settings (its own config and the last): the code path is the same for any number, and
    # each candidate costs a lerobot-eval process per checkpoint.
    candidates = {**INFERENCE_CANDIDATES, "emma": (INFERENCE_CANDIDATES["emma"][0], INFERENCE_CANDIDATES["emma"][-1])}
    monkeypatch.setattr(demo, "INFERENCE_CANDIDATES", candidates)
    note = run_demo(monkeypatch, f"--out={tmp_path / 'demo'}", *LEARN_TINY, f"--results_dir={results}")
    recorders = [line for line in capsys.readouterr().out.splitlines() if "lerobot_emma.scripts.record_sim" in line]
    noisy = {seed: "--robot.joint_noise_rad=0.015" in line for line in recorders for seed in ("1000", "2000", "3000")
             if f"--robot.seed={seed} " in line}  # fmt: skip
    assert noisy == {"1000": True, "2000": False, "3000": False}  # DART on the training static demonstrations only
    assert note == results / "handover_wine_learn.md"
    summary = json.loads((results / "handover_wine_learn.json").read_text())
    seeds = {k: range(v["start"], v["stop"]) for k, v in summary["seeds"].items()}
    assert seeds == {
        "human": range(0, 1),
        "static": range(1000, 1005),
        "mobile": range(3000, 3001),
        "validation": range(5000, 5001),
        "test": range(9000, 9001),
        "held_out_human": range(500, 501),
        "held_out_static": range(2000, 2001),
    }
    assert all(not set(a) & set(b) for a, b in combinations(seeds.values(), 2))
    timeouts = {str(seed): "timeout" for seed in range(1000, 1004)}
    static = summary["demonstrations"]["static"]
    assert {k: static[k] for k in ("recorded", "kept", "not_kept")} == {"recorded": 5, "kept": 1, "not_kept": timeouts}
    assert summary["demonstrations"]["mobile"]["kept"] == 1
    work = tmp_path / "demo" / "work_learn"
    for source, folder in (("human", "human"), ("static", "robot_static"), ("mobile", "robot_mobile")):
        dataset = LeRobotDataset(f"local/emma_{folder}", root=work / folder)
        assert summary["demonstrations"][source]["minutes"] == pytest.approx(dataset.num_frames / dataset.fps / 60)
    assert f"| static | 5 | 1 | {static['minutes']:.1f} |" in note.read_text()
    cotrain = work / "cotrain_64_static_x2"
    assert _embodiments(cotrain, "local/emma_cotrain_64_static_x2") == {
        schema.Embodiment.HUMAN,
        schema.Embodiment.ROBOT,
    }
    assert _embodiments(work / "control_64", "local/emma_control_64") == {schema.Embodiment.ROBOT}
    # The kept static episode enters EMMA's merge twice (--static_repeat=2); it ended 0.5 s after its task was done.
    assert LeRobotDataset("local/emma_cotrain_64_static_x2", root=cotrain).num_episodes == 1 + 2
    assert "(the static ones 2 times: " in summary["variants"]["emma"]["training_data"]
    for recorded in ("raw_robot_static", "robot_static"):  # lossless video from the recorder through the converter
        ego = json.loads((work / recorded / "meta/info.json").read_text())["features"][schema.OBS_IMAGE_EGO]["info"]
        assert (ego["video.pix_fmt"], ego["video.crf"]) == ("yuv444p", 0), recorded
    kept = [o for o in json.loads((work / "raw_robot_static/meta/episode_outcomes.json").read_text()) if o["success"]]
    assert [o["frames"] < 3 * 30 for o in kept] == [True]
    # Its phase labels: manipulation until the segment was done, navigation on the frames recorded after.
    actions = np.stack(LeRobotDataset("local/emma_robot_static", root=work / "robot_static").hf_dataset["action"])
    phase, flag = actions[:, schema.ACTION_SLICES["phase"]][:, 0], actions[:, schema.ACTION_SLICES["valid"]][:, 4]
    assert flag.all() and np.flatnonzero(phase).tolist() == list(range(kept[0]["done_frame"], kept[0]["frames"]))

    stages = list(demo.stage_names())
    note_text = note.read_text()
    for variant in ("emma", "control"):
        v = summary["variants"][variant]
        settings = candidates[variant]  # every checkpoint validated under every candidate setting
        assert [(r["step"], tuple(r["eval_flags"])) for r in v["validation"]] == [(2, f) for f in settings]
        scores = [
            CheckpointScore(r["step"], r["successes"], r["trials"], r["mean_stages"], tuple(r["eval_flags"]))
            for r in v["validation"]
        ]
        pick = choose_checkpoint(scores)
        assert (v["chosen_step"], tuple(v["chosen_eval_flags"])) == (pick.step, pick.eval_flags)
        chosen = f"step {pick.step}" + (f" with `{' '.join(pick.eval_flags)}`" if pick.eval_flags else "")
        assert [r["stage"] for r in v["test"]["stages"]] == stages
        assert all(0 <= r["ci_low"] <= r["rate"] <= r["ci_high"] <= 1 and r["trials"] == 1 for r in v["test"]["stages"])
        assert [e["seed"] for e in v["test"]["episodes"]] == [9000]
        assert (
            sum(sum(c.values()) for c in v["test"]["failures_per_stage"].values())
            == 1 - v["test"]["stages"][-1]["successes"]
        )
        assert f"| {variant} | {v['training_data']} | {chosen} |" in note_text
        assert f"**{variant}** ({chosen})" in note_text
        open_loop = v["open_loop_held_out"]  # held-out human data: the hands and navigation heads' errors
        assert open_loop["checkpoint_step"] == v["chosen_step"] and open_loop["human"]["base_xy_m"] >= 0
        assert f"| {variant} | {v['chosen_step']} | human |" in note_text
    wall = summary["wall_time_s"]
    assert wall["training"] > 0 and wall["data"] < wall["total"]
    if wall["concurrent_variants"]:  # side by side: the longer configuration counts, not both
        assert wall["total"] < wall["data"] + wall["training"] + wall["evaluation"]
    else:
        assert wall["total"] == pytest.approx(wall["data"] + wall["training"] + wall["evaluation"])
    assert summary["command"].startswith("lerobot-emma-demo ") and "--scale=learn" in summary["command"]
    assert "--env.image_size=64" in summary["evaluation"]["flags"]  # the re-evaluation command is the protocol's
    assert summary["machine"]["cpu_count"] >= 1 and summary["machine"]["platform"]
    for stage in stages:
        assert f"| {stage} |" in note_text
    for figure in LEARN_FIGURES:
        assert (results / "handover_wine_learn" / figure).stat().st_size > 1000, figure
        assert f"(handover_wine_learn/{figure})" in note_text
    # The control is Mobile ALOHA-like: trained and evaluated without phase switching; EMMA with it.
    off = "--policy.use_phase_modulation=false"
    flags = {name: v["train_flags"] for name, v in summary["variants"].items()}
    assert off in flags["control"] and off not in flags["emma"]
    assert f"`control` adds `{off}`" in note_text
    control = EmmaPolicy.from_pretrained(work / "train_control/checkpoints/last/pretrained_model")
    assert not control.config.use_phase_modulation
    policy = EmmaPolicy.from_pretrained(results / "handover_wine_learn" / "pretrained_model")
    assert policy.config.use_phase_modulation
    assert policy.config.image_size == PRESETS["cpu"]["image_size"]
    assert summary["checkpoint"]["step"] == summary["variants"]["emma"]["chosen_step"]
    assert summary["checkpoint"]["size_mb"] < 50
    assert all(v["earlier_tests"] == [] for v in summary["variants"].values())

    # A test evaluation of another (step, setting) pair in the work folder, as an earlier run that validated fewer
    # settings leaves behind: the rerun reuses every stage, keeps its choice and reports that evaluation too.
    emma = summary["variants"]["emma"]
    other_step = emma["chosen_step"]
    other_flags = next(f for f in candidates["emma"] if f != tuple(emma["chosen_eval_flags"]))
    tests = work / "eval_emma_test"
    chosen_folder = f"{emma['chosen_step']:06d}{pipeline.setting_suffix(tuple(emma['chosen_eval_flags']))}"
    other = tests / f"{other_step:06d}{pipeline.setting_suffix(other_flags)}"
    shutil.copytree(tests / chosen_folder, other)
    shutil.copy(tests / f"{chosen_folder}.log", other.with_suffix(".log"))
    run_demo(monkeypatch, f"--out={tmp_path / 'demo'}", *LEARN_TINY, f"--results_dir={results}")
    again = json.loads((results / "handover_wine_learn.json").read_text())["variants"]["emma"]
    assert (again["chosen_step"], again["chosen_eval_flags"]) == (emma["chosen_step"], emma["chosen_eval_flags"])
    [earlier] = again["earlier_tests"]
    assert (earlier["step"], earlier["eval_flags"]) == (other_step, list(other_flags))
    assert earlier["stages"] == emma["test"]["stages"]
    setting = f" with `{' '.join(other_flags)}`" if other_flags else ""
    assert f"| emma | {emma['training_data']} | step {other_step}{setting} (earlier) |" in note.read_text()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--scale=huge"], "--scale must be one of tiny, default, learn, got 'huge'"),
        (["--steps=0"], ">= 1"),
        (["--batch_size=0"], ">= 1"),
        (["--scale=learn", "--validation_trials=11"], "at most 10 validation seeds"),
        (["--scale=learn", "--episodes=1001"], r"human seeds \[0, 1001\) overlap static seeds"),
        (["--scale=learn", "--human_episodes=501"], r"human seeds \[0, 501\) overlap held_out_human seeds"),
        (["--scale=learn", "--steps=10", "--checkpoints=3"], "a multiple of --checkpoints"),
        (["--scale=learn", "--variants=[emma,mobile_aloha]"], r"--variants must be a non-empty subset of \['emma', 'c"),
        (["--scale=tiny", "--variants=[no_phase]"], r"subset of \['emma'\] for --scale=tiny, got \['no_phase'\]"),
        (["--scale=learn", "--stop_after_done_s=-1"], "--stop_after_done_s must be >= 0, got -1.0"),
        (["--scale=learn", "--policy_args=[--steps=3]"], r"--policy_args takes --policy.\* flags"),
    ],
)
def test_bad_options_are_one_line_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, argv, message) -> None:
    monkeypatch.setattr(sys, "argv", ["lerobot-emma-demo", f"--out={tmp_path / 'demo'}", *argv])
    with pytest.raises(SystemExit, match=message):
        demo.cli()
    assert not (tmp_path / "demo").exists()


def test_stop_after_done_option_reaches_the_sim_recorder(tmp_path: Path) -> None:
    assert demo.DemoConfig(scale="learn").resolved_scale().stop_after_done_s == 0.5
    scale = demo.DemoConfig(scale="learn", stop_after_done_s=2.0).resolved_scale()
    pipe = demo.Pipeline(tmp_path, demo.LEARN, scale, "cpu")
    recorded: list[list[str]] = []
    pipe.run = lambda title, cmd, done: recorded.append(cmd)
    pipe.record_sim("static", 3, 20.0, seed=1000)
    assert "--stop_after_done_s=2.0" in recorded[0]


def test_human_episodes_option_sets_the_recordings_after_episodes(tmp_path: Path) -> None:
    scale = demo.DemoConfig(scale="learn", episodes=3, human_episodes=160).resolved_scale()
    assert (scale.human_episodes, scale.robot_episodes) == (160, 3)
    assert demo.learn_seeds(scale).human == range(0, 160)
    pipe = demo.Pipeline(tmp_path, demo.LEARN, scale, "cpu")
    recorded: list[list[str]] = []
    pipe.run = lambda title, cmd, done: recorded.append(cmd)
    pipe.record_human()
    assert "--episodes=160" in recorded[0]


def test_policy_args_option_replaces_the_scales_training_flags(tmp_path: Path) -> None:
    flags = "--policy_args=[--policy.preset=cpu,--policy.robot_sample_weight=4]"
    config = draccus.parse(demo.DemoConfig, args=["--scale=learn", flags])
    assert config.policy_args == ["--policy.preset=cpu", "--policy.robot_sample_weight=4"]
    train = demo.Pipeline(tmp_path, demo.LEARN, config.resolved_scale(), "cpu").train_flags()
    assert train[: len(config.policy_args)] == tuple(config.policy_args)
    assert demo.DemoConfig(scale="learn").resolved_scale().policy_args == ("--policy.preset=cpu",)


def test_variants_option_narrows_the_scales_configurations() -> None:
    assert demo.DemoConfig(scale="learn", variants=["emma"]).resolved_scale().variants == ("emma",)
    assert demo.DemoConfig(scale="learn").resolved_scale().variants == ("emma", "control")

"""The result files of ``make demo SCALE=learn``: ``<name>.md``, ``<name>.json``, ``<name>/`` (figures, checkpoint).

Everything is computed from what the pipeline's commands wrote (``lerobot-train`` logs, ``lerobot-eval``'s
``eval_info.json`` and logs, the sim recorder's episode outcomes), never typed in: the Markdown note and the JSON
carry the same numbers. The chosen EMMA checkpoint is copied to ``<name>/pretrained_model`` (at most
:data:`MAX_CHECKPOINT_MB`) so that anyone can evaluate it with ``lerobot-eval --policy.path=...``.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from lerobot_emma.learn_protocol import CHECKPOINT_RULE, CheckpointScore, SeedPlan
from lerobot_emma.report import (
    collision_counts,
    comparison_rows,
    ego_framing,
    failure_counts,
    parse_train_log,
    plot_image_pair,
    plot_learning_curve,
    plot_losses,
    plot_stage_success,
    stage_success_table,
    video_frames,
)

MAX_CHECKPOINT_MB = 50.0
TARGET_SUCCESS = 0.6  # the target: full-task success on the test seeds (point estimate)
#: Stage-title prefixes of each part of the wall-time split (the titles ``demo.Pipeline`` gives its stages).
TIME_SPLIT = {
    "data": ("record", "convert", "merge", "resize"),
    "training": ("train",),
    "evaluation": ("validate", "test", "evaluate"),
}


@dataclass
class VariantResult:
    """One trained configuration: its data, training logs, validation per checkpoint, choice and test."""

    name: str
    training_data: str  # what it was trained on, in words
    train_flags: tuple[str, ...]  # its lerobot-train flags (preset, steps, ..., then its own)
    train_logs: list[str]  # lerobot-train's output, one text per (resumed) run
    train_seconds: dict[int, float]  # step -> training wall time at that checkpoint
    validation: dict[tuple[int, tuple[str, ...]], list[dict]]  # (step, eval flags) -> outcomes on validation seeds
    chosen: CheckpointScore
    checkpoint: Path  # the chosen checkpoint's pretrained_model folder
    test: list[dict]  # report.episode_outcomes on the test seeds
    test_held: dict = field(default_factory=dict)  # report.held_commands of the test run
    test_video: Path | None = None  # one lerobot-eval video of the test run
    # (step, eval flags, outcomes) of this training's other test evaluations found in the work folder: chosen by an
    # earlier run of the command, before more inference settings were validated; reported, never re-chosen.
    earlier_tests: list[tuple[int, tuple[str, ...], list[dict]]] = field(default_factory=list)
    open_loop: dict = field(default_factory=dict)  # policies.emma.open_loop errors on the held-out demonstrations


@dataclass
class LearnRun:
    """Everything the result files report."""

    command: str
    device: str
    task: str
    stage_names: tuple[str, ...]
    eval_episode_length: int
    task_time_limit_s: float  # the task's own trial limit (envs/tasks.py)
    fps: int
    scale: dict
    seeds: SeedPlan
    demonstrations: dict[str, dict]  # source -> recorded, kept, minutes kept, failed seeds with reasons
    variants: list[VariantResult]
    timings: dict[str, float]  # stage title -> seconds
    concurrent_variants: bool = False  # variants trained and evaluated at the same time (their stages overlap)
    ego: dict = field(default_factory=dict)  # ego_pair's numbers


def machine() -> dict:
    """The machine the run used: platform, CPU model and count, Python and torch versions."""
    import torch

    model = ""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        model = next((ln.split(":", 1)[1].strip() for ln in cpuinfo.read_text().splitlines() if "model name" in ln), "")
    return {
        "platform": platform.platform(),
        "cpu": model or platform.processor(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
    }


def time_split(timings: Mapping[str, float], concurrent_variants: Sequence[str] = ()) -> dict[str, float]:
    """Seconds of data, training and evaluation stages (by title prefix, :data:`TIME_SPLIT`) and the wall total.

    With ``concurrent_variants`` (names that appear as the second word of their stages' titles) the variants' stages
    ran side by side: the total is the data stages plus the longest variant, not the sum.
    """
    split = {part: 0.0 for part in TIME_SPLIT}
    per_variant = dict.fromkeys(concurrent_variants, 0.0)
    for title, seconds in timings.items():
        part = next((p for p, prefixes in TIME_SPLIT.items() if title.startswith(prefixes)), None)
        if part is None:
            raise ValueError(f"stage {title!r} is in no part of the wall-time split {TIME_SPLIT}")
        split[part] += seconds
        words = title.split()
        if part != "data" and len(words) > 1 and words[1] in per_variant:
            per_variant[words[1]] += seconds
    total = sum(split.values())
    if per_variant:
        total = split["data"] + max(per_variant.values())
    split["total"] = total
    return split


def ego_pair(
    human_root: Path,
    human_repo_id: str,
    task: str,
    seed: int,
    image_size: int,
    out: Path,
    transfer_ego_crop: float = 1.0,
) -> dict:
    """Issue item (d): the human's ego image (converted dataset, frame 0) beside the robot's at evaluation.

    The robot's image is the first observation ``lerobot-eval`` gives the policy on ``seed`` (``EmmaEnv`` reset at
    the evaluation resolution). Returns camera height, pitch and field of view of both (human: over every frame of
    the dataset), and writes the figure to ``out``, with a line where the navigation and phase heads' crop ends
    (``EmmaConfig.transfer_ego_crop``) when they read only the top.
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_emma import schema
    from lerobot_emma.datasets.human import HumanConvertConfig
    from lerobot_emma.envs.env import EmmaEnv

    human = LeRobotDataset(human_repo_id, root=human_root)
    frame = human[0]
    human_image = (frame[schema.OBS_IMAGE_EGO].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
    heights, pitches = ego_framing(np.asarray(human.hf_dataset[schema.OBS_CAMERA_POSE], dtype=np.float64))
    env = EmmaEnv(task, image_size=image_size)
    try:
        obs, _ = env.reset(seed=seed)
        robot_fov = float(env.sim.model.cam_fovy[env.sim.model.camera("ego").id])
    finally:
        env.close()
    robot_height, robot_pitch = (float(v[0]) for v in ego_framing(obs["camera_pose"]))
    numbers = {
        "human": {
            "height_m_mean": float(heights.mean()),
            "height_m_std": float(heights.std()),
            "pitch_deg_mean": float(pitches.mean()),
            "pitch_deg_std": float(pitches.std()),
            "fovy_deg": HumanConvertConfig().fovy_deg,
            "frames": len(heights),
            "image": "frame 0 of episode 0 of the converted human dataset",
        },
        "robot": {
            "height_m": robot_height,
            "pitch_deg": robot_pitch,
            "fovy_deg": robot_fov,
            "image": f"EmmaEnv({task!r}) reset on test seed {seed}: the first image lerobot-eval gives the policy",
            "image_size": image_size,
        },
        "transfer_ego_crop": transfer_ego_crop,
    }
    h0, p0 = (float(v[0]) for v in ego_framing(np.asarray(frame[schema.OBS_CAMERA_POSE])))
    plot_image_pair(
        [
            (human_image, f"human (simulated person), converted dataset\nheight {h0:.2f} m, pitch {p0:.0f} deg"),
            (
                obs["pixels"]["ego"],
                f"robot at evaluation (test seed {seed})\nheight {robot_height:.2f} m, pitch {robot_pitch:.0f} deg",
            ),
        ],
        out,
        f"Ego camera: human data vs robot at evaluation (vertical field of view {robot_fov:.0f} deg)",
        line_at=transfer_ego_crop if transfer_ego_crop < 1.0 else None,
    )
    return numbers


def copy_checkpoint(checkpoint: Path, target: Path) -> float:
    """Copy a ``pretrained_model`` folder to ``target`` (replacing it); its size in MB, at most the limit."""
    size_mb = sum(p.stat().st_size for p in checkpoint.rglob("*") if p.is_file()) / 1e6
    if size_mb > MAX_CHECKPOINT_MB:
        raise ValueError(
            f"{checkpoint}: {size_mb:.1f} MB, more than the {MAX_CHECKPOINT_MB:.0f} MB a result may commit"
        )
    if target.exists():
        shutil.rmtree(target)
    shutil.copytree(checkpoint, target)
    return size_mb


def _validation_rows(variant: VariantResult, n_stages: int) -> list[dict]:
    rows = []
    for (step, flags), outcomes in sorted(variant.validation.items()):
        reached = [o["stages_reached"] for o in outcomes]
        rows.append(
            {
                "step": step,
                "eval_flags": list(flags),
                "train_s": variant.train_seconds.get(step, float("nan")),
                "successes": sum(r == n_stages for r in reached),
                "trials": len(reached),
                "rate": float(np.mean([r == n_stages for r in reached])),
                "mean_stages": float(np.mean(reached)),
            }
        )
    return rows


def _final_losses(logs: Sequence[str], last: int = 3) -> dict[str, float]:
    """Mean of the last ``last`` logged values of every loss term (the per-head errors at the end of training)."""
    series = parse_train_log("\n".join(logs))
    return {key: float(np.mean([v for _, v in points[-last:]])) for key, points in sorted(series.items())}


def _series(variant: str, eval_flags: Sequence[str]) -> str:
    """A learning-curve label: the configuration, and the inference setting when it is not its own config."""
    return f"{variant} {' '.join(eval_flags)}" if eval_flags else variant


def _chosen(v: Mapping) -> str:
    """The chosen checkpoint in words: its step and, when it has one, its inference setting."""
    flags = " ".join(v["chosen_eval_flags"])
    return f"step {v['chosen_step']}" + (f" with `{flags}`" if flags else "")


def _pct(row: Mapping) -> str:
    return f"{row['successes']}/{row['trials']} = {100 * row['successes'] / row['trials']:.0f}%"


def _ci(row: Mapping) -> str:
    return f"[{row['ci_low']:.2f}, {row['ci_high']:.2f}]"


def write_learn_results(run: LearnRun, results_dir: Path, name: str) -> Path:
    """Write ``<name>/`` (figures, chosen checkpoint), ``<name>.json`` and the note ``<name>.md``; returns the note."""
    figures = results_dir / name
    figures.mkdir(parents=True, exist_ok=True)
    names, n = run.stage_names, len(run.stage_names)
    reference = run.variants[0]
    val_rows = {v.name: _validation_rows(v, n) for v in run.variants}
    tests = {v.name: stage_success_table([o["stages_reached"] for o in v.test], names) for v in run.variants}
    final = {v.name: (tests[v.name][-1]["successes"], len(v.test)) for v in run.variants}

    curves, chosen = {}, {}
    for v in run.variants:
        for r in val_rows[v.name]:
            curves.setdefault(_series(v.name, r["eval_flags"]), []).append(r)
        chosen[_series(v.name, v.chosen.eval_flags)] = v.chosen.step
    plot_learning_curve(curves, chosen, n, figures / "learning_curve.png")
    plot_stage_success(tests, figures / "test_success.png")
    for v in run.variants:
        plot_losses(parse_train_log("\n".join(v.train_logs)), figures / f"loss_{v.name}.png")
    if reference.test_video is not None:
        video_frames(reference.test_video, figures / "test_frames.png")
    size_mb = copy_checkpoint(reference.checkpoint, figures / "pretrained_model")

    summary = {
        "name": name,
        "task": run.task,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": run.command,
        "device": run.device,
        "machine": machine(),
        "scale": run.scale,
        "seeds": run.seeds.as_dict(),
        "demonstrations": run.demonstrations,
        "evaluation": {
            "episode_length_steps": run.eval_episode_length,
            "episode_s": run.eval_episode_length / run.fps,
            "task_time_limit_s": run.task_time_limit_s,
            "flags": f"--env.type=emma --env.task={run.task} --env.image_size={run.scale['image_size']} "
            f"--env.episode_length={run.eval_episode_length} --eval.batch_size=1",
        },
        "checkpoint_rule": CHECKPOINT_RULE,
        "reference": reference.name,
        "target": {
            "full_task_success": TARGET_SUCCESS,
            "met": final[reference.name][0] / len(reference.test) >= TARGET_SUCCESS,
        },
        "variants": {
            v.name: {
                "training_data": v.training_data,
                "train_flags": list(v.train_flags),
                "final_losses": _final_losses(v.train_logs),
                "validation": val_rows[v.name],
                "chosen_step": v.chosen.step,
                "chosen_eval_flags": list(v.chosen.eval_flags),
                "open_loop_held_out": v.open_loop,
                "earlier_tests": [
                    {
                        "step": step,
                        "eval_flags": list(flags),
                        "stages": stage_success_table([o["stages_reached"] for o in outcomes], names),
                        "failures_per_stage": failure_counts(outcomes, names),
                    }
                    for step, flags, outcomes in v.earlier_tests
                ],
                "test": {
                    "stages": tests[v.name],
                    "failures_per_stage": failure_counts(v.test, names),
                    "collisions": collision_counts(v.test),
                    "held_on_non_finite_input": v.test_held,
                    "episodes": v.test,
                },
            }
            for v in run.variants
        },
        "comparison": comparison_rows(
            final, reference.name, {v.name: [o["result"] == "success" for o in v.test] for v in run.variants}
        ),
        "wall_time_s": {
            **time_split(run.timings, [v.name for v in run.variants] if run.concurrent_variants else ()),
            "concurrent_variants": run.concurrent_variants,
            "stages": run.timings,
        },
        "ego_framing": run.ego,
        "checkpoint": {"path": f"{name}/pretrained_model", "step": reference.chosen.step, "size_mb": size_mb},
        "figures": sorted(p.name for p in figures.glob("*.png")),
    }
    (results_dir / f"{name}.json").write_text(json.dumps(summary, indent=2) + "\n")
    note = results_dir / f"{name}.md"
    note.write_text("\n".join(render_note(summary, results_dir)) + "\n")
    return note


def _open_loop_lines(summary: Mapping) -> list[str]:
    """Table of each configuration's open-loop chunk error on the held-out demonstrations, per source."""
    rows = [(name, v["open_loop_held_out"]) for name, v in summary["variants"].items() if v.get("open_loop_held_out")]
    if not rows:
        return []
    names = ("arm_joints_rad", "gripper_opening", "hands_m", "base_xy_m", "base_heading_rad", "phase_accuracy")
    held_out = summary["seeds"]
    lines = [
        "## Open-loop chunk error on held-out demonstrations",
        "",
        f"Mean absolute error of every predicted chunk step against the demonstration, where the target is valid "
        f"(`lerobot_emma.policies.emma.open_loop`), on human seeds {held_out['held_out_human']['start']}.. and "
        f"static robot seeds {held_out['held_out_static']['start']}.. that no configuration was trained on; "
        "phase: fraction of steps whose predicted phase matches the Alg. 1 label.",
        "",
        f"| configuration | step | source | {' | '.join(names)} |",
        "|---|---|---|" + "---|" * len(names),
    ]
    for name, errors in rows:
        for source in ("human", "robot"):
            if source in errors:
                cells = [f"{errors[source][q]:.3f}" if q in errors[source] else "-" for q in names]
                lines.append(f"| {name} | {errors['checkpoint_step']} | {source} | {' | '.join(cells)} |")
    return [*lines, ""]


def render_note(summary: Mapping, results_dir: Path) -> list[str]:
    """The Markdown note's lines, from the JSON summary only (so both carry the same numbers)."""
    name, ref, variants = summary["name"], summary["reference"], summary["variants"]
    wall, m, ev = summary["wall_time_s"], summary["machine"], summary["evaluation"]
    n_stages = len(variants[ref]["test"]["stages"])
    lines = [
        f"# EMMA learns `{summary['task']}` on a CPU: `make demo SCALE=learn`",
        "",
        f"Written by this command ({summary['created']}); every number comes from what its stages wrote, "
        f"the same as in [{name}.json]({name}.json).",
        "",
        f"    {summary['command']}",
        "",
        f"Machine: {m['platform']}, {m['cpu']}, {m['cpu_count']} CPUs (device `{summary['device']}`), Python "
        f"{m['python']}, torch {m['torch']}. Wall time {wall['total'] / 3600:.2f} h: data {wall['data'] / 60:.0f} min, "
        f"training {wall['training'] / 60:.0f} min, evaluation {wall['evaluation'] / 60:.0f} min"
        + (
            " (the configurations trained and evaluated side by side, one core each: their minutes overlap)."
            if wall.get("concurrent_variants")
            else "."
        ),
        "",
        "## Result on the test seeds",
        "",
        "| configuration | trained on | chosen checkpoint | full-task success | 95% CI |",
        "|---|---|---|---|---|",
    ]
    for variant, v in variants.items():
        row = v["test"]["stages"][-1]
        lines.append(f"| {variant} | {v['training_data']} | {_chosen(v)} | {_pct(row)} | {_ci(row)} |")
        for e in v["earlier_tests"]:
            chosen = _chosen({"chosen_step": e["step"], "chosen_eval_flags": e["eval_flags"]})
            row = e["stages"][-1]
            lines.append(f"| {variant} | {v['training_data']} | {chosen} (earlier) | {_pct(row)} | {_ci(row)} |")
    target = summary["target"]
    lines += [
        "",
        f"Target, >= {100 * target['full_task_success']:.0f}% full-task success for `{ref}` (point estimate): "
        f"**{'met' if target['met'] else 'not met'}**. Every configuration evaluated on the test seeds is listed; "
        "each was evaluated there once.",
        "",
    ]
    if any(v["earlier_tests"] for v in variants.values()):
        lines += [
            "_(earlier)_: the same training tested by an earlier run of this command in the same work folder, when "
            "fewer inference settings were validated; the checkpoint rule now picks the other row.",
            "",
        ]
    lines += [
        f"Two-proportion z-test, `{ref}` vs `{c['variant']}`: z = {c['z']:.2f}, p = {c['p_value']:.3g} (its power to "
        f"detect the paper's 82% vs 52% at these trials: {c['power_at_paper_rates']:.2f}); McNemar's exact test on "
        f"the shared seeds: {c['mcnemar_only_reference']} seeds only `{ref}` solved, {c['mcnemar_only_variant']} only "
        f"`{c['variant']}`, p = {c['mcnemar_p_value']:.3g}."
        for c in summary["comparison"]
    ]
    lines += ["", "## Protocol", "", "| seeds | first | count |", "|---|---|---|"]
    lines += [f"| {k} | {r['start']} | {r['count']} |" for k, r in summary["seeds"].items()]
    lines += [
        "",
        "The seed ranges are disjoint (checked in code); `lerobot-eval --seed=S --eval.n_episodes=n` evaluates seeds "
        "S..S+n-1. Only the demonstrations the scripted expert completed are kept (standard practice for imitation "
        "data):",
        "",
        "| demonstrations | recorded | kept | minutes kept | not kept (seed: reason) |",
        "|---|---|---|---|---|",
    ]
    for source, d in summary["demonstrations"].items():
        dropped = ", ".join(f"{seed}: {reason}" for seed, reason in d["not_kept"].items()) or "-"
        minutes = f"{d['minutes']:.1f}" if "minutes" in d else "-"  # results written before minutes were counted
        lines.append(f"| {source} | {d['recorded']} | {d['kept']} | {minutes} | {dropped} |")
    shared = [f for f in variants[ref]["train_flags"] if all(f in v["train_flags"] for v in variants.values())]
    own = [
        f"`{k}` adds `{' '.join(extra)}`"
        for k, v in variants.items()
        if (extra := [f for f in v["train_flags"] if f not in shared])
    ]
    lines += [
        "",
        f"Training: `lerobot-train --policy.type=emma {' '.join(shared)}` on the 64-px copy "
        "of the merged dataset (`lerobot-emma-resize-dataset`), every checkpoint kept"
        f"{''.join(f'; {o}' for o in own)}. Evaluation: "
        f"`lerobot-eval {ev['flags']}` ({ev['episode_length_steps']} control steps = {ev['episode_s']:.0f} s per "
        f"trial, within the task's {ev['task_time_limit_s']:.0f} s limit: a shorter trial can only lower success). "
        f"Checkpoint choice, on the validation seeds only: {summary['checkpoint_rule']}; the chosen checkpoint is "
        "evaluated once on the test seeds.",
        "",
        "## Learning curve (validation seeds)",
        "",
        f"![learning curve]({name}/learning_curve.png)",
        "",
    ]
    for variant, v in variants.items():
        lines += [
            f"**{variant}**",
            "",
            "| step | lerobot-eval flags | training min | full-task success | mean stages |",
            "|---|---|---|---|---|",
        ]
        for r in v["validation"]:
            pick = r["step"] == v["chosen_step"] and r["eval_flags"] == v["chosen_eval_flags"]
            flags = " ".join(f"`{f}`" for f in r["eval_flags"]) or "-"
            lines.append(
                f"| {r['step']}{' (chosen)' if pick else ''} | {flags} | {r['train_s'] / 60:.1f} | {_pct(r)} "
                f"| {r['mean_stages']:.2f} / {n_stages} |"
            )
        lines.append("")
    lines += ["## Staged success on the test seeds", "", f"![test success]({name}/test_success.png)", ""]
    for variant, v in variants.items():
        lines += [f"**{variant}** ({_chosen(v)})", "", "| stage | success | 95% CI |", "|---|---|---|"]
        lines += [f"| {r['stage']} | {_pct(r)} | {_ci(r)} |" for r in v["test"]["stages"]]
        lines.append("")
    failures = {variant: v["test"]["failures_per_stage"] for variant, v in variants.items()}
    reasons = sorted({r for per_stage in failures.values() for counts in per_stage.values() for r in counts})
    lines += ["## Failure reasons per stage (test seeds)", ""]
    if reasons:
        lines += [f"| configuration | ended in stage | {' | '.join(reasons)} |", "|---|---|" + "---|" * len(reasons)]
        for variant, per_stage in failures.items():
            lines += [
                f"| {variant} | {stage} | {' | '.join(str(counts.get(r, 0)) for r in reasons)} |"
                for stage, counts in per_stage.items()
                if counts
            ]
        lines += [
            "",
            "`timeout`: the trial ran out of control steps; the others are the task's checks (`envs/tasks.py`).",
        ]
        collided = [(variant, r) for variant, v in variants.items() for r in v["test"].get("collisions", [])]
        if collided:
            lines += ["", "What touched in each collision:", ""]
            lines += ["| configuration | stage | robot geom | world geom | episodes |", "|---|---|---|---|---|"]
            lines += [
                f"| {variant} | {r['stage']} | `{r['robot_geom']}` | `{r['world_geom']}` | {r['episodes']} |"
                for variant, r in collided
            ]
    else:
        lines.append("No test trial failed.")
    for variant, v in variants.items():
        held = v["test"].get("held_on_non_finite_input") or {}
        if held.get("held_steps"):
            lines += [
                "",
                f"{variant}: the arms held and the base stopped on {held['held_steps']} control steps "
                f"of {held['episodes']} test trials (a non-finite policy input).",
            ]
    heads = list(variants[ref]["final_losses"])
    lines += [
        "",
        "## Training loss per head",
        "",
        f"| configuration | {' | '.join(heads)} |",
        "|---|" + "---|" * len(heads),
    ]
    for variant, v in variants.items():
        values = v["final_losses"]
        lines.append(f"| {variant} | " + " | ".join(f"{values.get(h, float('nan')):.4f}" for h in heads) + " |")
    lines += ["", "Mean of the last three logged values.", ""]
    lines += _open_loop_lines(summary)
    lines += [f"![loss {variant}]({name}/loss_{variant}.png)" for variant in variants]
    if summary["ego_framing"]:
        h, r = summary["ego_framing"]["human"], summary["ego_framing"]["robot"]
        lines += [
            "",
            "## Ego framing: human data and robot at evaluation",
            "",
            f"![ego pair]({name}/ego_pair.png)",
            "",
            "| ego camera | height (m) | pitch below horizon (deg) | vertical field of view (deg) |",
            "|---|---|---|---|",
            f"| human, {h['frames']} frames | {h['height_m_mean']:.2f} +- {h['height_m_std']:.2f} "
            f"| {h['pitch_deg_mean']:.1f} +- {h['pitch_deg_std']:.1f} | {h['fovy_deg']:.0f} |",
            f"| robot | {r['height_m']:.2f} | {r['pitch_deg']:.1f} | {r['fovy_deg']:.0f} |",
            "",
            f"Human image: {h['image']}. Robot image: {r['image']}.",
        ]
        crop = summary["ego_framing"].get("transfer_ego_crop", 1.0)
        if crop < 1.0:
            lines.append(
                f"Dashed line: the navigation and phase heads read the image above it only (`transfer_ego_crop={crop}`"
                "): below it the body shows, the robot's deck and grippers or the human's hands."
            )
    if "test_frames.png" in summary["figures"]:
        lines += [
            "",
            f"First test trial of `{ref}` (lerobot-eval's video):",
            "",
            f"![test frames]({name}/test_frames.png)",
        ]
    lines += ["", "## Wall time per stage", "", "| stage | minutes |", "|---|---|"]
    lines += [f"| {title} | {seconds / 60:.1f} |" for title, seconds in wall["stages"].items()]
    ckpt, test = summary["checkpoint"], summary["seeds"]["test"]
    eval_flags = " ".join([*variants[ref]["chosen_eval_flags"], ev["flags"]])  # the chosen setting first
    lines += [
        "",
        "## Evaluate the committed checkpoint",
        "",
        f"`{ckpt['path']}` ({ckpt['size_mb']:.1f} MB) is `{ref}` at step {ckpt['step']}:",
        "",
        f"    lerobot-eval --policy.path={results_dir / ckpt['path']} {eval_flags} \\",
        f"      --seed={test['start']} --eval.n_episodes={test['count']} --output_dir=outputs/eval_learn",
    ]
    return lines

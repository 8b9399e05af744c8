"""Figures and the Markdown report of the end-to-end demo, read from what LeRobot's own tools wrote.

Training losses come from ``lerobot-train``'s log lines (the policy's per-head loss terms are logged next to
``loss`` as ``<head>_loss``), evaluation results from ``lerobot-eval``'s ``eval_info.json``: the EMMA env
rewards the fraction of subtask stages reached, so ``max_reward * n_stages`` is the stage an episode got to
(paper Fig. 5). How each episode ended (success, the failure reason or a timeout) comes from the EMMA env's
outcome log line in lerobot-eval's output (:data:`lerobot_emma.envs.env.OUTCOME_LOG`), the commands the policy held on a
non-finite input from its own line (:data:`lerobot_emma.policies.emma.modeling_emma.HELD_LOG`), the training time of
each checkpoint from the timestamps of lerobot-train's log lines.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from datetime import datetime
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from lerobot_emma.envs.env import COLLISION_LOG, OUTCOME_LOG  # noqa: E402
from lerobot_emma.policies.emma.modeling_emma import HELD_LOG  # noqa: E402
from lerobot_emma.success_stats import (  # noqa: E402
    clopper_pearson,
    mcnemar_exact,
    two_proportion_power,
    two_proportion_z_test,
)

_TOKEN = re.compile(r"(?P<key>[A-Za-z_][\w/.]*):(?P<value>-?[\d.]+(?:e-?\d+)?)(?P<suffix>[KMBT]?)\b")
_SUFFIX = {"": 1, "K": 1e3, "M": 1e6, "B": 1e9, "T": 1e12}
_OUTCOME = re.compile(re.escape(OUTCOME_LOG).replace(re.escape("%s"), r"(\S+)"))
_COLLISION = re.compile(re.escape(COLLISION_LOG).replace(re.escape("%s"), r"(\S+)"))
_HELD = re.compile(re.escape(HELD_LOG).replace(re.escape("%d"), r"(\d+)"))
_STAMP = r"(?P<time>\d{4}-\d\d-\d\d \d\d:\d\d:\d\d)\s+\S+\s+"  # init_logging: "INFO <date> <file:line> msg"
_TRAIN_START = re.compile(_STAMP + r"Start offline training")
_CHECKPOINT = re.compile(_STAMP + r"Checkpoint policy after step (?P<step>\d+)")


def parse_train_log(text: str) -> dict[str, list[tuple[int, float]]]:
    """Per-metric (step, value) series from ``lerobot-train`` log lines (``step:1K ... loss:0.12 ...``)."""
    series: dict[str, list[tuple[int, float]]] = {}
    for line in text.splitlines():
        tokens = {m["key"]: float(m["value"]) * _SUFFIX[m["suffix"]] for m in _TOKEN.finditer(line)}
        if "step" not in tokens or "loss" not in tokens:
            continue
        step = int(round(tokens.pop("step")))
        for key, value in tokens.items():
            if key == "loss" or key.endswith("_loss"):
                series.setdefault(key, []).append((step, value))
    return series


def plot_losses(series: Mapping[str, Sequence[tuple[int, float]]], out: Path) -> Path:
    """Training loss per head over steps (log scale)."""
    if not series:
        raise ValueError("no training loss lines found in the lerobot-train log")
    fig, ax = plt.subplots(figsize=(7, 4))
    for key, points in sorted(series.items()):
        steps, values = zip(*points, strict=True)
        ax.plot(steps, values, marker="o" if len(points) < 20 else None, label=key, lw=2 if key == "loss" else 1)
    ax.set(xlabel="training step", ylabel="loss", title="lerobot-train: loss per head")
    if all(v > 0 for pts in series.values() for _, v in pts):
        ax.set_yscale("log")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def stages_reached(eval_info: Mapping, n_stages: int) -> list[int]:
    """Stage reached by each evaluation episode, from ``eval_info.json``'s per-task ``max_rewards``."""
    rewards = [r for task in eval_info.get("per_task", []) for r in task["metrics"]["max_rewards"]]
    if not rewards:
        raise ValueError("eval_info.json has no per-task max_rewards (was it written by lerobot-eval?)")
    return [int(round(float(r) * n_stages)) for r in rewards]


def stage_success_table(reached: Sequence[int], stage_names: Sequence[str]) -> list[dict]:
    """Rows (stage, successes, trials, rate, 95% Clopper-Pearson interval) of staged subtask success."""
    n = len(reached)
    rows = []
    for i, name in enumerate(stage_names):
        k = sum(r > i for r in reached)
        lo, hi = clopper_pearson(k, n)
        rows.append({"stage": name, "successes": k, "trials": n, "rate": k / n, "ci_low": lo, "ci_high": hi})
    return rows


def plot_stage_success(tables: Mapping[str, Sequence[dict]], out: Path) -> Path:
    """Grouped bars of staged success per variant with 95% Clopper-Pearson error bars."""
    variants = list(tables)
    stages = [row["stage"] for row in next(iter(tables.values()))]
    width = 0.8 / len(variants)
    fig, ax = plt.subplots(figsize=(max(6, 1.6 * len(stages) * len(variants)), 4))
    for j, variant in enumerate(variants):
        rows = tables[variant]
        x = np.arange(len(stages)) + (j - (len(variants) - 1) / 2) * width
        rate = np.array([r["rate"] for r in rows])
        err = np.array([[r["rate"] - r["ci_low"] for r in rows], [r["ci_high"] - r["rate"] for r in rows]])
        ax.bar(x, rate, width, yerr=err, capsize=3, label=f"{variant} (n={rows[0]['trials']})")
    ax.set_xticks(np.arange(len(stages)), stages)
    ax.set(ylim=(0, 1.05), ylabel="success rate", title="Evaluation: subtask success (95% Clopper-Pearson)")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def video_frames(video: Path, out: Path, count: int = 4) -> Path:
    """A strip of ``count`` evenly spaced frames of an evaluation video."""
    import av

    with av.open(str(video)) as container:
        frames = [frame.to_ndarray(format="rgb24") for frame in container.decode(video=0)]
    if not frames:
        raise ValueError(f"{video}: no frames")
    picks = np.linspace(0, len(frames) - 1, count).round().astype(int)
    fig, axes = plt.subplots(1, count, figsize=(3 * count, 3.2))
    for ax, i in zip(np.atleast_1d(axes), picks, strict=True):
        ax.imshow(frames[i])
        ax.set_title(f"frame {i}", fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


# The paper's handover_wine H1 result (Sec. V): EMMA 82% vs teleoperated mobile robot data 52%, 50 trials each.
PAPER_HANDOVER_RATES = (0.82, 0.52)


def comparison_rows(
    final_success: Mapping[str, tuple[int, int]],
    reference: str,
    paired: Mapping[str, Sequence[bool]] | None = None,
) -> list[dict]:
    """Two-proportion z-tests of every variant's task success against ``reference`` (the paper's test), with the
    z-test's power to detect the paper's gap (:data:`PAPER_HANDOVER_RATES`) at these trials; with ``paired`` (each
    variant's success per seed, the same seeds for all), McNemar's exact test beside it."""
    k_ref, n_ref = final_success[reference]
    rows = []
    for variant, (k, n) in final_success.items():
        if variant == reference:
            continue
        test = two_proportion_z_test(k_ref, n_ref, k, n)
        row = {"variant": variant, "successes": k, "trials": n, "z": test.z, "p_value": test.p_value}
        row["power_at_paper_rates"] = two_proportion_power(*PAPER_HANDOVER_RATES, n_ref, n)
        if paired is not None:
            mc = mcnemar_exact(paired[reference], paired[variant])
            row.update(mcnemar_only_reference=mc.only_a, mcnemar_only_variant=mc.only_b, mcnemar_p_value=mc.p_value)
        rows.append(row)
    return rows


def load_json(path: Path) -> dict:
    """Read a JSON file with an error that names it."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise ValueError(f"{path}: cannot read JSON ({err})") from err


def episode_outcomes(eval_info: Mapping, log_text: str, first_seed: int, stage_names: Sequence[str]) -> list[dict]:
    """Per evaluation episode (episode ``i`` on seed ``first_seed + i``): stages reached and how it ended.

    ``result`` is ``success``, the env's failure reason (``collision``, ``dropped``, ``unsafe``, ...) or ``timeout``
    (no outcome line: the episode ran out of ``--env.episode_length``); ``stage`` is the subtask it ended in; a
    collision also names the geoms that touched (``touched``: robot geom, world geom). The log's seeds and results
    must agree with ``eval_info.json``'s rewards: a mismatch is an error.
    """
    reached = stages_reached(eval_info, len(stage_names))
    seeds = range(first_seed, first_seed + len(reached))
    ended = {int(m[1]): m[2] for m in _OUTCOME.finditer(log_text) if m[1].isdigit()}
    touched = {int(m[1]): [m[2], m[3]] for m in _COLLISION.finditer(log_text) if m[1].isdigit()}
    stray = sorted(set(ended) - set(seeds))
    if stray:
        raise ValueError(f"lerobot-eval log: episodes on seeds {stray}, outside {seeds.start}..{seeds[-1]}")
    rows = []
    for seed, k in zip(seeds, reached, strict=True):
        result = ended.get(seed, "timeout")
        if (result == "success") != (k == len(stage_names)):
            raise ValueError(f"seed {seed}: the log says {result!r} but eval_info.json has {k} stages reached")
        stage = "done" if result == "success" else stage_names[k]
        rows.append({"seed": seed, "stages_reached": k, "result": result, "stage": stage})
        if seed in touched:
            rows[-1]["touched"] = touched[seed]
    return rows


def collision_counts(outcomes: Sequence[Mapping]) -> list[dict]:
    """(stage, robot geom, world geom, episodes) of the episodes that ended in a collision, most frequent first."""
    counts: dict[tuple[str, str, str], int] = {}
    for o in outcomes:
        if "touched" in o:
            key = (o["stage"], *o["touched"])
            counts[key] = counts.get(key, 0) + 1
    rows = [{"stage": s, "robot_geom": r, "world_geom": w, "episodes": n} for (s, r, w), n in counts.items()]
    return sorted(rows, key=lambda row: -row["episodes"])


def held_commands(log_text: str) -> dict[str, int]:
    """Control steps on which the policy held its arms and stopped its base because an input was not finite,
    summed over an evaluation's log, and the episodes that had any (lerobot-eval's ``eval_info.json`` has no
    place for them: its per-episode keys are LeRobot's)."""
    held = [int(m[1]) for m in _HELD.finditer(log_text)]
    return {"held_steps": sum(held), "episodes": len(held)}


def failure_counts(outcomes: Sequence[Mapping], stage_names: Sequence[str]) -> dict[str, dict[str, int]]:
    """Stage -> failure reason -> episodes that ended there for that reason (successes are not counted)."""
    counts: dict[str, dict[str, int]] = {name: {} for name in stage_names}
    for o in outcomes:
        if o["result"] != "success":
            counts[o["stage"]][o["result"]] = counts[o["stage"]].get(o["result"], 0) + 1
    return counts


def checkpoint_train_seconds(logs: Sequence[str]) -> dict[int, float]:
    """Step -> training wall time when lerobot-train saved that checkpoint, over resumed runs (one log each).

    Each run's time counts from its "Start offline training" line; a resumed run adds the time the previous runs
    took up to their last checkpoint (work after it was lost and redone).
    """
    times: dict[int, float] = {}
    offset = 0.0
    for text in logs:
        start = _TRAIN_START.search(text)
        if start is None:
            continue
        t0 = datetime.fromisoformat(start["time"])
        elapsed = 0.0
        for m in _CHECKPOINT.finditer(text):
            elapsed = (datetime.fromisoformat(m["time"]) - t0).total_seconds()
            times[int(m["step"])] = offset + elapsed
        offset += elapsed
    return times


def plot_learning_curve(
    curves: Mapping[str, Sequence[Mapping]], chosen: Mapping[str, int], n_stages: int, out: Path
) -> Path:
    """Validation success of every checkpoint against training step and training wall time, per variant.

    ``curves[series]`` rows: ``step``, ``train_s``, ``rate`` (full-task success), ``mean_stages``; ``chosen`` maps
    the series a variant's choice fell in to its step, circled.
    """
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for (ax, key, label), scale in zip(
        ((axes[0], "step", "training step"), (axes[1], "train_s", "training wall time (min)")), (1.0, 60.0), strict=True
    ):
        for j, (variant, rows) in enumerate(curves.items()):
            color = f"C{j}"
            x = np.array([r[key] for r in rows], dtype=float) / scale
            ax.plot(x, [r["rate"] for r in rows], "o-", color=color, label=f"{variant}: full-task success")
            stages = [r["mean_stages"] / n_stages for r in rows]
            ax.plot(x, stages, "s--", color=color, alpha=0.6, label=f"{variant}: mean stages reached / {n_stages}")
            if variant in chosen:
                pick = next(r for r in rows if r["step"] == chosen[variant])
                ax.plot(pick[key] / scale, pick["rate"], "o", ms=14, mfc="none", mec=color, mew=2)
        ax.set(xlabel=label, ylim=(-0.03, 1.03))
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("validation success")
    axes[0].legend(fontsize=7, loc="upper left")
    fig.suptitle("Learning curve on the validation seeds (circled: chosen checkpoint)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def ego_framing(camera_pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Height (m) and pitch below the horizon (deg) of the ego camera for rows of ``camera_pose`` (xyz + xyzw).

    The camera has OpenCV axes (z optical), the world z points up.
    """
    pose = np.atleast_2d(np.asarray(camera_pose, dtype=np.float64))
    optical = Rotation.from_quat(pose[:, 3:7]).apply([0.0, 0.0, 1.0])
    return pose[:, 2], np.degrees(-np.arcsin(np.clip(optical[:, 2], -1.0, 1.0)))


def plot_image_pair(
    images: Sequence[tuple[np.ndarray, str]], out: Path, title: str, line_at: float | None = None
) -> Path:
    """Images (HWC uint8) side by side, each with its caption; ``line_at``: a dashed line at that fraction of the
    height."""
    fig, axes = plt.subplots(1, len(images), figsize=(4.2 * len(images), 4.6))
    for ax, (image, caption) in zip(np.atleast_1d(axes), images, strict=True):
        ax.imshow(image)
        if line_at is not None:
            ax.axhline(line_at * image.shape[0] - 0.5, color="yellow", linestyle="--", linewidth=1.2)
        ax.set_title(caption, fontsize=8)
        ax.axis("off")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out

"""An experiment's result files: ``<name>.md``, ``<name>.json`` and ``<name>/`` (figures), from what its commands
wrote (the recorders' episode outcomes, ``lerobot-train`` logs, ``lerobot-eval``'s outputs), never typed in.

Per variant: its data (minutes and episodes kept per source, against the budget), its training run, the chosen
checkpoint, staged cumulative success on the test seeds with 95% Clopper-Pearson intervals and how each trial
ended. Per comparison: the two-proportion z-test the paper uses, McNemar's exact test on the shared test seeds,
the z-test's power to detect the paper's gap at the trials run, and the paper's numbers beside the measured ones.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict
from datetime import UTC, datetime
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from lerobot_emma.envs.tasks import make_task  # noqa: E402
from lerobot_emma.experiments.configs import Comparison, ExperimentConfig, ExperimentScale  # noqa: E402
from lerobot_emma.experiments.run import VariantRun  # noqa: E402
from lerobot_emma.learn_protocol import CHECKPOINT_RULE, SeedPlan  # noqa: E402
from lerobot_emma.learn_report import machine, time_split  # noqa: E402
from lerobot_emma.report import failure_counts, plot_stage_success, stage_success_table  # noqa: E402
from lerobot_emma.success_stats import mcnemar_exact, two_proportion_power, two_proportion_z_test  # noqa: E402


def variant_summary(run: VariantRun, stages: Sequence[str]) -> dict:
    """A variant's data, training, choice and test, as the JSON carries them."""
    test = run.test or []
    reached = [o["stages_reached"] for o in test]
    summary = {
        "name": run.variant.name,
        "recipe": run.variant.recipe if run.variant.checkpoint_of is None else None,
        "checkpoint_of": run.variant.checkpoint_of,
        "eval_flags": list(run.variant.eval_flags),
        "eval_task": run.variant.eval_task,
        "training": run.training,
        "data": [d.as_dict() for d in run.data],
        "checkpoint": str(run.checkpoint) if run.checkpoint else None,
        "test": test,
        "stage_success": stage_success_table(reached, stages),
        "failures": failure_counts(test, stages),
    }
    if run.result is not None:
        summary["train_flags"] = list(run.result.train_flags)
        summary["chosen_step"] = run.result.chosen.step
        summary["validation"] = {
            str(step): {"successes": sum(o["result"] == "success" for o in outcomes), "trials": len(outcomes)}
            for (step, _), outcomes in run.result.validation.items()
        }
    return summary


def comparison_summary(comparison: Comparison, variants: dict[str, dict]) -> dict:
    """z-test, McNemar and power of one comparison, with the paper's numbers beside the measured ones."""
    a, b = variants[comparison.a], variants[comparison.b]
    wins = [[o["result"] == "success" for o in v["test"]] for v in (a, b)]
    k_a, k_b, n_a, n_b = sum(wins[0]), sum(wins[1]), len(wins[0]), len(wins[1])
    z = two_proportion_z_test(k_a, n_a, k_b, n_b)
    row = {
        "a": comparison.a,
        "b": comparison.b,
        "successes_a": k_a,
        "successes_b": k_b,
        "trials": n_a,
        "z": z.z,
        "p_value": z.p_value,
        "paper_a": comparison.paper_a,
        "paper_b": comparison.paper_b,
    }
    mc = mcnemar_exact(*wins)
    row |= {"mcnemar_only_a": mc.only_a, "mcnemar_only_b": mc.only_b, "mcnemar_p_value": mc.p_value}
    if comparison.paper_a is not None and comparison.paper_b is not None:
        row["power_at_paper_rates"] = two_proportion_power(comparison.paper_a, comparison.paper_b, n_a, n_b)
    return row


def plot_scaling(variants: Sequence[dict], out: Path) -> Path | None:
    """Full-task success against the minutes of mobile data (human or robot) kept, per recipe, when a recipe's
    variants have different minutes budgets (H3); None otherwise."""
    series: dict[str, list[tuple[float, float, float]]] = {}  # recipe -> (budget, minutes kept, success)
    for v in variants:
        mobile = [d for d in v["data"] if d["kind"] in ("human", "mobile")]
        if v["recipe"] is None or len(mobile) != 1:
            continue
        point = (mobile[0]["budget_minutes"], mobile[0]["minutes_kept"], v["stage_success"][-1]["rate"])
        series.setdefault(v["recipe"], []).append(point)
    series = {recipe: points for recipe, points in series.items() if len({p[0] for p in points}) > 1}
    if not series:
        return None
    fig, ax = plt.subplots(figsize=(6, 4))
    for recipe, points in series.items():
        _, xs, ys = zip(*sorted(points), strict=True)
        ax.plot(xs, ys, "o-", label=recipe)
    ax.set(xlabel="minutes of mobile demonstration (human or robot)", ylabel="full-task success", ylim=(0, 1.05))
    ax.set_title("Scaling: test success against minutes of data")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _pct(rate: float | None) -> str:
    return "-" if rate is None else f"{100 * rate:.0f}%"


def write_experiment_results(
    config: ExperimentConfig,
    name: str,
    scale_name: str,
    scale: ExperimentScale,
    runs: Sequence[VariantRun],
    timings: dict[str, float],
    seeds: SeedPlan,
    results_dir: Path,
    command: str,
    device: str,
) -> Path:
    """Write the result files of ``config``'s run into ``results_dir`` as ``name``; returns the note's path."""
    figures = results_dir / name
    figures.mkdir(parents=True, exist_ok=True)
    stages = make_task(config.task).stages
    variants = {r.variant.name: variant_summary(r, stages) for r in runs}
    comparisons = [comparison_summary(c, variants) for c in config.comparisons()]
    split = time_split(timings)
    tables = {n: v["stage_success"] for n, v in variants.items()}
    stage_png = plot_stage_success(tables, figures / "stage_success.png")
    scaling_png = plot_scaling(list(variants.values()), figures / "scaling.png")
    summary = {
        "experiment": config.type,
        "config": asdict(config),
        "scale": scale_name,
        "scale_settings": asdict(scale),
        "command": command,
        "device": device,
        "machine": machine(),
        "finished": datetime.now(UTC).isoformat(timespec="seconds"),
        "seeds": {"validation": seeds.as_dict()["validation"], "test": seeds.as_dict()["test"]},
        "checkpoint_rule": CHECKPOINT_RULE,
        "variants": variants,
        "comparisons": comparisons,
        "timings_s": timings,
        "time_split_s": split,
    }
    (results_dir / f"{name}.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    lines = [
        f"# {config.type} ({scale_name} scale): {config.task}",
        "",
        f"{type(config).__doc__.strip()}",
        "",
        f"Command: `{command}` on {device} ({summary['machine']['cpu']}, {summary['machine']['cpu_count']} cores); "
        f"finished {summary['finished']}.",
        f"Wall time: data {split['data'] / 60:.1f} min, training {split['training'] / 60:.1f} min, evaluation "
        f"{split['evaluation'] / 60:.1f} min (stages reused from earlier runs count their first run's time).",
        f"Scale `{scale_name}`: minutes budgets x {scale.minutes_factor:g}, static episodes x {scale.static_factor:g}; "
        f"{scale.steps} training steps, batch {scale.batch_size}, {scale.checkpoints} checkpoint(s) validated on "
        f"{len(seeds.validation)} seed(s) ({CHECKPOINT_RULE}); {len(seeds.test)} test trials per variant on seeds "
        f"{seeds.test.start}..{seeds.test[-1]}, {scale.eval_episode_length} control steps each.",
        "",
        "## Data",
        "",
        "| variant | source | task | budget | kept | minutes | recorded |",
        "|---|---|---|---|---|---|---|",
    ]
    for n, v in variants.items():
        for d in v["data"] if v["checkpoint_of"] is None else []:
            kind = d["kind"] + ("" if d["retarget"] else " (no retargeting)")
            budget = d.get("budget_minutes", d.get("budget_episodes"))
            unit = "min" if "budget_minutes" in d else "episodes"
            lines.append(
                f"| {n} | {kind} | {d['task']} | {budget:.2f} {unit} | {d['episodes_kept']} | "
                f"{d['minutes_kept']:.2f} | {d['episodes_recorded']} |"
            )
    lines += ["", "## Test", "", "| variant | trained as | chosen step | " + " | ".join(stages) + " |"]
    lines.append("|---" * (3 + len(stages)) + "|")
    for n, v in variants.items():
        cells = [f"{r['successes']}/{r['trials']} [{r['ci_low']:.2f}, {r['ci_high']:.2f}]" for r in v["stage_success"]]
        trained = v["recipe"] or f"{v['checkpoint_of']}'s checkpoint, {' '.join(v['eval_flags'])}"
        step = v.get("chosen_step", "-")
        lines.append(f"| {n} | {trained} | {step} | " + " | ".join(cells) + " |")
    lines += ["", "How the test trials ended (stage: reason x trials):", ""]
    for n, v in variants.items():
        ended = [f"{s}: " + ", ".join(f"{r} x{k}" for r, k in c.items()) for s, c in v["failures"].items() if c]
        lines.append(f"- {n}: {'; '.join(ended) or 'every trial succeeded'}")
    if comparisons:
        lines += ["", "## Comparisons", ""]
        lines += ["| a vs b | a | b | z-test p | McNemar (only a / only b, p) | power at paper rates | paper a vs b |"]
        lines.append("|---|---|---|---|---|---|---|")
        for c in comparisons:
            n_trials = c["trials"]
            power = c.get("power_at_paper_rates")
            lines.append(
                f"| {c['a']} vs {c['b']} | {c['successes_a']}/{n_trials} | {c['successes_b']}/{n_trials} | "
                f"{c['p_value']:.3f} | {c['mcnemar_only_a']} / {c['mcnemar_only_b']}, {c['mcnemar_p_value']:.3f} | "
                f"{'-' if power is None else f'{power:.2f}'} | {_pct(c['paper_a'])} vs {_pct(c['paper_b'])} |"
            )
    lines += ["", f"![staged success]({name}/{stage_png.name})"]
    if scaling_png is not None:
        lines += ["", f"![scaling]({name}/{scaling_png.name})"]
    note = results_dir / f"{name}.md"
    note.write_text("\n".join(lines) + "\n")
    return note

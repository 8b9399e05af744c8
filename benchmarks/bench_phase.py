"""Benchmark: phase identification (Alg. 1, the paper's thresholds) on the simulated person's recordings, per task.

For every task the simulated person performs, ``--phase-episodes`` seeded recordings are written in the real Aria
MPS format (no RGB: Alg. 1 reads only the trajectory and the hand tracking) and labelled as the human converter
labels them; the table reports MoF against the scripted phases of ``ground_truth.json`` (mean and worst episode).
Baseline, in the same process on the same recordings: head speed alone (navigation where the head moves faster
than ``tau_head``), i.e. Alg. 1 without its hand-to-head ratio, manipulation zones and minimum duration.

Target from the issues: MoF >= 0.92 on each sequential task's human data, with the paper's values and no per-task
tuning (paper: 0.965 handover wine, 0.962 table service, 0.929 scene gen, 0.963 grocery). ``push_chair`` is shown but
has no target: the paper runs it without phase switching. PASS/MISS is printed; the benchmark never fails on it.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from lerobot_emma import schema
from lerobot_emma.datasets.ego import recording_phases
from lerobot_emma.human_sim import HUMAN_TASKS, HumanDemoConfig, ground_truth_phases, record_episode
from lerobot_emma.phase import PhaseConfig, mean_over_frames

NAME = "phase"
TARGET = 0.92
NO_PHASE_SWITCHING = ("push_chair",)  # the paper runs it without phase switching: no MoF target
PAPER_MOF = {
    "handover_wine": 0.965,
    "table_service": 0.962,
    "handover_wine_scene_gen": 0.929,
    "grocery_shopping": 0.963,
}
COLUMNS = ("task", "labeller", "episodes", "frames", "MoF mean", "MoF worst", "ratio vs baseline", "paper MoF")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--phase-episodes", type=int, default=10, help="recordings per task (default 10)")
    parser.add_argument("--phase-tasks", nargs="+", default=list(HUMAN_TASKS), choices=list(HUMAN_TASKS))


def head_speed_labels(v_head: np.ndarray, tau_head: float) -> np.ndarray:
    """The baseline labeller: navigation (1) where the head moves faster than ``tau_head`` m/s."""
    return (np.nan_to_num(v_head) > tau_head).astype(int)


def task_mof(task: str, episodes: int, quiet: bool) -> dict[str, list[float]]:
    """MoF per recording of Alg. 1 and of the head-speed baseline, plus frame counts."""
    out = {"alg1": [], "baseline": [], "frames": []}
    config = HumanDemoConfig(render=False)
    tau_head = PhaseConfig().tau_head
    with tempfile.TemporaryDirectory(prefix=f"bench_phase_{task}_") as tmp:
        for seed in tqdm(range(episodes), desc=f"phases {task}", disable=quiet, leave=False):
            folder = Path(tmp) / f"episode_{seed:06d}"
            record_episode(folder, task, seed, config)
            times, _, diag = recording_phases(folder, float(schema.FPS))
            truth = ground_truth_phases(folder, times)
            out["alg1"].append(mean_over_frames(diag.labels, truth))
            out["baseline"].append(mean_over_frames(head_speed_labels(diag.v_head, tau_head), truth))
            out["frames"].append(len(times))
    return out


def run(args: argparse.Namespace) -> dict:
    quiet = getattr(args, "quiet", False)
    episodes = getattr(args, "phase_episodes", 10)
    rows, notes = [], []
    for task in getattr(args, "phase_tasks", HUMAN_TASKS):
        res = task_mof(task, episodes, quiet)
        base = float(np.mean(res["baseline"]))
        paper = f"{PAPER_MOF[task]:.3f}" if task in PAPER_MOF else "-"
        for labeller, key in (("head speed only (baseline)", "baseline"), ("Alg. 1, paper values", "alg1")):
            mof = float(np.mean(res[key]))
            rows.append(
                {
                    "task": task,
                    "labeller": labeller,
                    "episodes": episodes,
                    "frames": int(np.sum(res["frames"])),
                    "MoF mean": f"{mof:.3f}",
                    "MoF worst": f"{min(res[key]):.3f}",
                    "ratio vs baseline": f"{mof / base:.2f}" if base > 0 else "-",
                    "paper MoF": paper,
                }
            )
        mof = float(np.mean(res["alg1"]))
        if task in NO_PHASE_SWITCHING:
            notes.append(f"{task}: MoF {mof:.3f}, no target (the paper runs it without phase switching)")
        else:
            verdict = "PASS" if mof >= TARGET else "MISS"
            notes.append(f"{verdict}: {task} MoF {mof:.3f} over {episodes} recordings (target >= {TARGET})")
    return {"title": "Phase identification (Alg. 1) vs the simulated person's phases", "columns": COLUMNS,
            "rows": rows, "notes": notes}  # fmt: skip


if __name__ == "__main__":
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from run import main

    sys.exit(main(["--only", NAME, *sys.argv[1:]]))

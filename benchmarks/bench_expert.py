"""Benchmark: success of the scripted ``emma_expert`` on the EMMA tasks (staged, paper Fig. 5 style).

For each task and expert mode (``mobile``: the whole task; ``static``: the arm-only segments of the static layouts,
the static robot demonstrations, each segment's stages counted apart), the expert runs ``--expert-seeds`` seeded
episodes (physics only, cameras off) and the table reports full-task success and the cumulative success per subtask
stage. Baseline measured in the same process on the same seeds: the robot holding its ready pose (zero command
change), which must score 0 %: it shows that success is detected from the scene, not granted.

Target from the issues: the expert succeeds on >= 90 % of 50 seeds of every task and mode. PASS/MISS is
printed; the benchmark never fails on it.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
from tqdm.auto import tqdm  # noqa: E402

from lerobot_emma.envs.env import EmmaEnv  # noqa: E402
from lerobot_emma.envs.expert import ScriptedExpert  # noqa: E402
from lerobot_emma.envs.sim import READY_JOINTS  # noqa: E402

NAME = "expert"
TARGET = 0.9
TASKS = ("handover_wine", "table_service", "push_chair", "grocery_shopping")
MOBILE_ONLY = ("push_chair",)  # no arm-only segment: no static demonstrations
MODES = ("mobile", "static")
COLUMNS = (
    "task",
    "mode",
    "policy",
    "seeds",
    "success %",
    "stages (cumulative %)",
    "failures",
    "sim s / ep",
    "wall s / ep",
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--expert-seeds", type=int, default=50, help="episodes per task (default 50)")
    parser.add_argument(
        "--expert-tasks", nargs="+", default=list(TASKS), choices=list(TASKS) + ["handover_wine_scene_gen"]
    )
    parser.add_argument("--expert-modes", nargs="+", default=list(MODES), choices=list(MODES))
    parser.add_argument("--baseline-seeds", type=int, default=5, help="episodes of the hold-still baseline per task")


def run_episodes(task: str, seeds: range, policy: str, quiet: bool = False, mode: str = "mobile") -> dict:
    """Run episodes with the expert (``policy='expert'``) or the hold-still baseline; aggregate stages."""
    env = EmmaEnv(task, static=mode == "static", render_cameras=False)
    reached: dict[tuple[str, ...], list[int]] = {}  # stage names (a static segment's own) -> stages reached
    successes, failures, steps, wall = [], {}, [], []
    hold = np.concatenate([READY_JOINTS, [0.0, 0.0]])
    max_steps = int(env.task_def.episode_seconds * env.fps)
    for seed in tqdm(seeds, desc=f"{task} {mode} {policy}", disable=quiet, leave=False):
        t0 = time.perf_counter()
        env.reset(seed=seed)
        expert = ScriptedExpert(env.task_def, env.sim, mode) if policy == "expert" else None
        info: dict = {}
        n_steps = 0
        for n_steps in range(1, max_steps + 1):  # noqa: B007  (the count is used after the loop)
            action = expert.act() if expert is not None else hold
            _, _, terminated, _, info = env.step(action)
            if terminated or (expert is not None and expert.done):
                break
        steps.append(n_steps)
        wall.append(time.perf_counter() - t0)
        reached.setdefault(tuple(info["stage_names"]), []).append(info["stages_reached"])
        successes.append(info["is_success"])
        if info["failure"]:
            failures[info["failure"]] = failures.get(info["failure"], 0) + 1
        elif not info["is_success"]:
            failures["timeout"] = failures.get("timeout", 0) + 1
    env.close()
    groups = []
    for stages, counts in reached.items():
        cumulative = [100.0 * float(np.mean(np.array(counts) > i)) for i in range(len(stages))]
        stage_text = ", ".join(f"{s} {c:.0f}" for s, c in zip(stages, cumulative, strict=True))
        groups.append(stage_text if len(reached) == 1 else f"[{len(counts)} seeds] {stage_text}")
    return {
        "task": task,
        "policy": policy,
        "seeds": len(seeds),
        "success": float(np.mean(successes)),
        "stages": "; ".join(groups),
        "failures": ", ".join(f"{k} {v}" for k, v in sorted(failures.items())) or "-",
        "sim_s": float(np.mean(steps)) / env.fps,
        "wall_s": float(np.mean(wall)),
    }


def run(args: argparse.Namespace) -> dict:
    quiet = getattr(args, "quiet", False)
    rows, notes = [], []
    policies = (("hold still (baseline)", getattr(args, "baseline_seeds", 5)), ("expert", args.expert_seeds))
    for task in getattr(args, "expert_tasks", TASKS):
        for mode in getattr(args, "expert_modes", MODES):
            if mode == "static" and task in MOBILE_ONLY:
                continue
            for policy, n in policies:
                res = run_episodes(task, range(n), "expert" if policy == "expert" else "hold", quiet, mode)
                rows.append(
                    {
                        "task": task,
                        "mode": mode,
                        "policy": policy,
                        "seeds": res["seeds"],
                        "success %": f"{100 * res['success']:.0f}",
                        "stages (cumulative %)": res["stages"],
                        "failures": res["failures"],
                        "sim s / ep": f"{res['sim_s']:.1f}",
                        "wall s / ep": f"{res['wall_s']:.1f}",
                    }
                )
            verdict = "PASS" if res["success"] >= TARGET else "MISS"
            notes.append(
                f"{verdict}: {task} {mode} expert success {100 * res['success']:.0f} % on {res['seeds']} seeds "
                f"(target >= {100 * TARGET:.0f} % on 50)"
            )
    notes.append("physics only (cameras off); wall time on a shared 2-core machine is contended")
    return {"title": "Scripted expert success", "columns": COLUMNS, "rows": rows, "notes": notes}


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from run import main

    sys.exit(main(["--only", NAME, *sys.argv[1:]]))

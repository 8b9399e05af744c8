"""Benchmark: EMMA env steps per second on one CPU core, with all three cameras and physics only.

One ``EmmaEnv`` step = one 30 Hz control period: 17 physics substeps, the task's success/collision checks,
the robot observations (FK, waypoints) and, with cameras, the ``ego``, ``wrist_left`` and ``wrist_right``
renders at the default 224 x 224. The process is pinned to one core (``os.sched_setaffinity``) and Mesa's
llvmpipe to one thread. Baseline measured in the same process: the same env rendering with MuJoCo's
default-style quality (4096 shadow map, 4x multisampling, 28 x 16 slices x stacks and 4 quads per face for the
built-in meshes), which the scenes turn off or coarsen.

Target from the issue: >= 50 env steps/s at 224 x 224 with three cameras on this machine.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "1")  # llvmpipe rasterizer threads

import numpy as np  # noqa: E402
from tqdm.auto import tqdm  # noqa: E402

from lerobot_emma.envs.env import EmmaEnv  # noqa: E402
from lerobot_emma.envs.sim import READY_JOINTS  # noqa: E402

NAME = "env"
TASKS = ("handover_wine", "table_service", "push_chair", "grocery_shopping")
TARGET = 50.0
COLUMNS = ("case", "task", "image", "steps", "steps/s", "ms/step", "ratio vs baseline")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env-steps", type=int, default=300, help="timed env steps per case (default 300)")


def _time_steps(env: EmmaEnv, steps: int, quiet: bool, label: str) -> float:
    env.reset(seed=0)
    command = np.concatenate([READY_JOINTS, [0.3, 0.2]])
    env.step(command)  # warm-up (renderer creation)
    t0 = time.perf_counter()
    for k in tqdm(range(steps), desc=label, disable=quiet, leave=False):
        if k % 90 == 0:
            command[14:] = -command[14:]  # drive back and forth: stay clear of the table
        env.step(command)
    return steps / (time.perf_counter() - t0)


def run(args: argparse.Namespace) -> dict:
    quiet = getattr(args, "quiet", False)
    steps = getattr(args, "env_steps", 300)
    try:
        core = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {core})
        pinned = f"pinned to core {core}"
    except (AttributeError, OSError):  # pragma: no cover - non-Linux
        pinned = "not pinned (no sched_setaffinity)"
    rows, results = [], {}
    cases = (
        ("baseline: MuJoCo default quality", True, True),
        ("3 cameras, the scenes' quality", True, False),
        ("physics only", False, False),
    )
    for task in TASKS:
        for label, render, fancy in cases:
            env = EmmaEnv(task, render_cameras=render)
            if fancy:
                env.sim.model.vis.quality.shadowsize = 4096
                env.sim.model.vis.quality.offsamples = 4
                env.sim.model.vis.quality.numslices, env.sim.model.vis.quality.numstacks = 28, 16
                env.sim.model.vis.quality.numquads = 4
            rate = _time_steps(env, steps, quiet, f"{task}: {label}")
            env.close()
            results[(task, label)] = rate
            base = results[(task, cases[0][0])]
            rows.append(
                {
                    "case": label,
                    "task": task,
                    "image": "224x224" if render else "-",
                    "steps": steps,
                    "steps/s": f"{rate:.1f}",
                    "ms/step": f"{1000 / rate:.1f}",
                    "ratio vs baseline": f"{rate / base:.2f}",
                }
            )
    notes = []
    for task in TASKS:
        rate = results[(task, cases[1][0])]
        verdict = "PASS" if rate >= TARGET else "MISS"
        notes.append(f"{verdict}: {task} {rate:.1f} env steps/s with 3 cameras at 224x224 (target >= {TARGET:.0f})")
    notes.append(f"one core ({pinned}), llvmpipe EGL; the machine is shared, so figures are contended")
    return {"title": "EMMA env step rate (one core)", "columns": COLUMNS, "rows": rows, "notes": notes}


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from run import main

    sys.exit(main(["--only", NAME, *sys.argv[1:]]))

"""One frame of every simulated task, as the scripted expert performs it: README's task pictures. Example::

python -m lerobot_emma.scripts.task_frames --out=docs/images/tasks.png

Each task runs the mobile ``emma_expert`` on ``--seed`` until it completes its ``--stage``-th subtask (or the
episode ends) and shows that moment from the overview camera and the robot's ego camera, titled with the task and
the stages reached.
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from lerobot.configs import parser
from tqdm.auto import tqdm

from lerobot_emma.envs.env import EmmaEnv
from lerobot_emma.envs.expert import ScriptedExpert
from lerobot_emma.envs.tasks import TASKS
from lerobot_emma.scripts import console_entry


@dataclass
class TaskFramesConfig:
    """Which tasks, which layout, which moment, and the PNG to write."""

    # PNG to write (one row per task: overview camera | ego camera).
    out: Path = Path("docs/images/tasks.png")
    # Tasks to show, any of lerobot_emma.envs.tasks.TASKS.
    tasks: list[str] = field(default_factory=lambda: list(TASKS))
    # Layout seed of every task.
    seed: int = 0
    # The frame is taken when the expert has completed this many subtasks (1 = the first).
    stage: int = 1

    def __post_init__(self) -> None:
        self.out = Path(self.out)
        unknown = sorted(set(self.tasks) - set(TASKS))
        if unknown:
            raise ValueError(f"--tasks: unknown task(s) {unknown}; choose from {sorted(TASKS)}")
        if self.stage < 1:
            raise ValueError(f"--stage must be >= 1, got {self.stage}")


def task_frame(task: str, seed: int, stage: int) -> tuple[np.ndarray, np.ndarray, str]:
    """Overview (240x320) and ego (240x240) frames once the expert has completed ``stage`` subtasks; a title."""
    env = EmmaEnv(task, render_cameras=False)
    try:
        env.reset(seed=seed)
        expert = ScriptedExpert(env.task_def, env.sim, "mobile")
        stages = env.task_def.stages
        info: dict = {"stages_reached": 0, "failure": ""}
        for _ in range(int(env.task_def.episode_seconds * env.fps)):
            _, _, terminated, _, info = env.step(expert.act())
            if terminated or expert.done or info["stages_reached"] >= min(stage, len(stages)):
                break
        done = stages[: info["stages_reached"]]
        title = f"{task} (seed {seed}): {', '.join(done) or 'no stage'} done" + (
            f", {info['failure']}" if info["failure"] else ""
        )
        return env.sim.render_view("overview", 240, 320), env.sim.render_view("ego", 240, 240), title
    finally:
        env.close()


@parser.wrap()
def main(cfg: TaskFramesConfig) -> Path:
    """Render every task's frame into ``cfg.out``; returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames = [task_frame(task, cfg.seed, cfg.stage) for task in tqdm(cfg.tasks, desc="task frames")]
    fig, axes = plt.subplots(
        len(frames), 2, figsize=(8.0, 2.9 * len(frames)), gridspec_kw={"width_ratios": [4, 3]}, squeeze=False
    )
    for row, (overview, ego, title) in zip(axes, frames, strict=True):
        row[0].imshow(overview)
        row[0].set_title(title, fontsize=8, loc="left")
        row[1].imshow(ego)
        row[1].set_title("ego camera", fontsize=8)
        for ax in row:
            ax.axis("off")
    fig.tight_layout()
    cfg.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(cfg.out, dpi=100)
    plt.close(fig)
    print(f"task frames: {cfg.out}")
    return cfg.out


cli = console_entry(main)

if __name__ == "__main__":
    cli()

"""``lerobot-emma-record-human``: record simulated-person demonstrations as real-format Aria recordings.

Each episode ``i`` is simulated with seed ``--seed`` + i and written to ``<out>/episode_<i:06d>/`` (one Aria
recording folder: ``mps/slam/*.csv``, ``mps/hand_tracking/wrist_and_palm_poses.csv``, ``rgb.mp4``,
``rgb_timestamps.csv``, ``calibration.json`` and the ``ground_truth.json`` sidecar), then
``<out>/episodes.json`` lists them. The folders go through ``lerobot-emma-convert-human`` like real ones.

Example::

    lerobot-emma-record-human --task=handover_wine --episodes=4 --seed=0 --out=outputs/human --sim.camera_model=fisheye
"""

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

from lerobot.configs import parser
from tqdm import tqdm

from lerobot_emma.human_sim import HUMAN_TASKS, HumanDemoConfig, record_episode
from lerobot_emma.scripts import console_entry

INDEX = "episodes.json"


@dataclass(kw_only=True)
class RecordHumanConfig:
    """Simulated-person demonstrations -> Aria recording folders."""

    # Output folder (one sub-folder per episode).
    out: Path
    # Simulated-person task, one of HUMAN_TASKS.
    task: str = "handover_wine"
    # Number of recordings.
    episodes: int = 1
    # Seed of the first episode (episode i: seed + i).
    seed: int = 0
    # Replace existing episode folders.
    overwrite: bool = False
    # The simulated person and its recording: --sim.fps, --sim.image_size, --sim.camera_model=fisheye (Aria-like,
    # stored rotated; the converter rectifies it), --sim.fov_deg, --sim.render=false (MPS files only), ...
    sim: HumanDemoConfig = field(default_factory=HumanDemoConfig)

    def __post_init__(self) -> None:
        self.out = Path(self.out)
        if self.task not in HUMAN_TASKS:
            raise ValueError(f"--task must be one of {', '.join(HUMAN_TASKS)}, got {self.task!r}")
        if self.episodes < 1:
            raise ValueError(f"--episodes must be >= 1, got {self.episodes}")
        if self.seed < 0:
            raise ValueError(f"--seed must be >= 0, got {self.seed}")
        if self.out.exists() and not self.out.is_dir():
            raise ValueError(f"--out {self.out} exists and is not a folder")


@parser.wrap()
def main(cfg: RecordHumanConfig) -> list[dict]:
    """Record ``cfg.episodes`` recordings; returns one summary dict per episode."""
    targets = [cfg.out / f"episode_{i:06d}" for i in range(cfg.episodes)]
    existing = [p for p in targets if p.exists()]
    if existing and not cfg.overwrite:
        sys.exit(
            f"error: {existing[0]} already exists ({len(existing)} of {len(targets)} episodes); pass --overwrite=true"
        )
    summaries = []
    for i, path in enumerate(tqdm(targets, desc=f"simulated person: {cfg.task}", unit="episode")):
        info = record_episode(path, cfg.task, cfg.seed + i, cfg.sim, overwrite=cfg.overwrite)
        summaries.append(
            {
                "path": str(path.resolve()),
                "episode": i,
                "seed": info.seed,
                "frames": info.frames,
                "duration_s": round(info.duration_s, 3),
                "manipulation_frames": info.manipulation_frames,
                "tracked_hand_frames": info.tracked_hand_frames,
            }
        )
    index = {"task": cfg.task, "fps": cfg.sim.fps, "episodes": summaries}
    (cfg.out / INDEX).write_text(json.dumps(index, indent=2) + "\n", encoding="utf-8")
    total = sum(s["duration_s"] for s in summaries)
    print(f"wrote {len(summaries)} recording(s), {total:.1f} s of human data, to {cfg.out.resolve()}", file=sys.stderr)
    return summaries


cli = console_entry(main)

if __name__ == "__main__":
    cli()

"""Benchmark: recording simulated demonstrations, ``lerobot-emma-record-sim`` against ``lerobot-record``.

Both commands run as subprocesses on the issue's case (static ``handover_wine`` with the static ``emma_expert``,
``--record-seconds`` episodes at 30 fps, three camera videos), for each ``--record-sizes`` camera resolution:

- baseline: ``lerobot-record``, measured in the same run on ``--record-baseline-episodes`` episode(s). It paces
  every frame to the control rate and encodes each episode's videos once it is over, so it stays below 1x;
- ``lerobot-emma-record-sim --num_workers=2`` on ``--record-episodes`` episodes, first with the baseline's flags
  (LeRobot's default video path: a PNG per frame, AV1-encoded when the episode is saved), then in its fast
  configuration: ``--dataset.streaming_encoding=true`` (encoded while recording, waiting for the encoder instead
  of dropping frames) with the converters' codec, H.264 "veryfast" (``--dataset.rgb_encoder.vcodec=h264
  --dataset.rgb_encoder.preset=veryfast``, a fifth of AV1's CPU time at 224 px; the raw dataset is re-encoded
  by ``lerobot-emma-convert-robot`` anyway).

Wall time covers each whole command (start-up, recording, encoding, merging, the move into place). "x real
time" = recorded seconds / wall seconds; "vs baseline" = that against the baseline's at the same resolution.
"CPU s" counts every process of the command; "x real time on 2 idle cores" = 2 x recorded seconds / CPU
seconds, the figure an uncontended machine approaches when the two workers keep both cores busy (the dev
machine is shared: its load average is printed with the numbers).

Target from the issue: >= 3x real time on 2 cores.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from lerobot_emma.recording import episode_frames

NAME = "record"
TARGET = 3.0
FPS = 30
BIN = Path(sys.executable).parent
FAST_FLAGS = (
    "--dataset.streaming_encoding=true",
    "--dataset.rgb_encoder.vcodec=h264",
    "--dataset.rgb_encoder.preset=veryfast",
)
COLUMNS = ("recorder", "image", "episodes", "recorded s", "wall s", "x real time", "vs baseline", "CPU s",
           "x real time on 2 idle cores")  # fmt: skip


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--record-episodes", type=int, default=4, help="episodes for the sim recorder (default 4)")
    parser.add_argument("--record-baseline-episodes", type=int, default=1, help="episodes for lerobot-record")
    parser.add_argument("--record-seconds", type=float, default=20.0, help="episode length, s (default 20)")
    parser.add_argument(
        "--record-sizes", type=int, nargs="+", default=[224, 64], help="camera image sizes, px (64: the learn protocol)"
    )


def _flags(root: Path, size: int, episodes: int, seconds: float) -> list[str]:
    """The flags both recorders receive."""
    return [
        "--robot.type=emma_sim",
        "--robot.task=handover_wine",
        "--robot.static=true",
        f"--robot.image_size={size}",
        f"--robot.episode_time_s={seconds}",
        "--robot.reset_time_s=0",
        "--teleop.type=emma_expert",
        "--teleop.mode=static",
        "--dataset.repo_id=local/bench_record",
        f"--dataset.root={root}",
        f"--dataset.num_episodes={episodes}",
        "--dataset.single_task=Hand over the wine glass",
        f"--dataset.episode_time_s={seconds}",
        "--dataset.reset_time_s=0",
        "--dataset.push_to_hub=false",
    ]


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _timed(cmd: list[str], work: Path) -> tuple[float, float]:
    """Wall and CPU seconds (the command and every process it waited for) of one command."""
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": "egl", "HF_LEROBOT_HOME": str(work / "home")}
    start, cpu = time.perf_counter(), _children_cpu_s()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall, cpu = time.perf_counter() - start, _children_cpu_s() - cpu
    if proc.returncode != 0:
        raise RuntimeError(f"{Path(cmd[0]).name} {' '.join(cmd[1:3])} failed:\n{proc.stderr[-3000:]}")
    return wall, cpu


def _recorded_s(root: Path) -> float:
    """Seconds of demonstration in the dataset at ``root``, as LeRobot reads it."""
    from lerobot.datasets import LeRobotDatasetMetadata

    return LeRobotDatasetMetadata("local/bench_record", root=root).total_frames / FPS


def run(args: argparse.Namespace) -> dict:
    seconds, episodes = args.record_seconds, args.record_episodes
    work = Path(tempfile.mkdtemp(prefix="bench_record_"))
    rows, notes = [], []
    cases = (
        ("sim recorder, 2 workers, same flags", ["--num_workers=2"]),
        ("sim recorder, 2 workers, streaming h264", ["--num_workers=2", *FAST_FLAGS]),
    )
    try:
        for size in args.record_sizes:
            n = args.record_baseline_episodes
            root = work / f"lerobot_record_{size}"
            record = [str(BIN / "lerobot-record"), *_flags(root, size, n, seconds), "--play_sounds=false"]
            wall, cpu = _timed(record, work)
            recorded = _recorded_s(root)
            baseline = recorded / wall
            rows.append(_row("baseline: lerobot-record", size, n, recorded, wall, cpu, baseline))
            for label, extra in cases:
                root = work / f"record_sim_{size}_{len(rows)}"
                cmd = [sys.executable, "-m", "lerobot_emma.scripts.record_sim", *_flags(root, size, episodes, seconds)]
                wall, cpu = _timed([*cmd, *extra], work)
                recorded = _recorded_s(root)
                if recorded != episodes * episode_frames(seconds, FPS) / FPS:
                    raise RuntimeError(f"{root}: {recorded} s recorded, expected {episodes} x {seconds} s")
                rows.append(_row(label, size, episodes, recorded, wall, cpu, baseline))
                x = recorded / wall
                verdict = "PASS" if x >= TARGET else "MISS"
                notes.append(f"{verdict}: {label} at {size}x{size}: {x:.1f}x real time (target >= {TARGET:.0f}x)")
        load = os.getloadavg()
        notes.append(
            f"machine: {os.cpu_count()} CPUs, load average {load[0]:.1f} / {load[1]:.1f} after the run "
            "(shared with other jobs: wall timings are contended)"
        )
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return {
        "title": f"Recording static handover_wine demonstrations ({seconds:g} s episodes, 3 cameras, 30 fps)",
        "columns": COLUMNS,
        "rows": rows,
        "notes": notes,
    }


def _row(label: str, size: int, episodes: int, recorded: float, wall: float, cpu: float, baseline: float) -> dict:
    """One table row; the paced baseline gets no idle-core figure (it runs at the control rate at best)."""
    paced = label.startswith("baseline")
    x = recorded / wall
    return {
        "recorder": label,
        "image": f"{size}x{size}",
        "episodes": episodes,
        "recorded s": f"{recorded:.0f}",
        "wall s": f"{wall:.1f}",
        "x real time": f"{x:.2f}",
        "vs baseline": f"{x / baseline:.2f}x",
        "CPU s": f"{cpu:.1f}",
        "x real time on 2 idle cores": "-" if paced else f"{2 * recorded / cpu:.2f}",
    }


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from run import main

    sys.exit(main(["--only", NAME, *sys.argv[1:]]))

"""Benchmark: dataset conversion throughput (output frames/s and x real time, video encoding included).

Cases, all written at 224x224 and 30 fps in the EMMA schema (three camera videos per frame, the converters'
default codec: H.264 "veryfast", GOP 2):

- ``human``: an Aria recording: the real MPS sample (trajectory, hands, online FISHEYE624 calibration) when
  ``../shared/data/aria_mps_sample`` exists, with a synthesized fisheye ``rgb.mp4`` at its device timestamps
  (``--human-size`` px square, default 704: Aria's 1408 px binned frames at half resolution); otherwise a
  synthetic walking recording. Includes reading, retargeting (Eq. 1), phases, fisheye->pinhole rectification.
- ``robot``: a three-camera ALOHA act-plus-plus HDF5 episode (JPEG-compressed 480x640 frames, 50 Hz,
  resampled to 30 fps) with base velocities (mobile: odometry, phases).

Each is converted by the library (streaming encoding with back-pressure, :mod:`lerobot_emma.datasets.encoder`)
and by a baseline measured in the same process: the same conversion through LeRobot's default recording path
(a PNG per frame, encoded when the episode is saved), same codec. Wall time covers the whole conversion into a
finished dataset (staging folder, metadata, atomic move). "x real time" = recording duration / wall time.
"x real time per CPU s" = recording duration / CPU seconds used (all threads of the process): what one
uncontended core would reach without the overlap of decoding and encoding threads, a figure that does not
depend on how busy the shared machine is.

Targets from the issue (2-core machine): >= 10x real time for human recordings, >= 5x for three-camera robot
episodes. The dev machine is shared by several parallel jobs; the load average is printed with the numbers.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import tempfile
import time
from pathlib import Path

from lerobot_emma import testing
from lerobot_emma.datasets.human import HumanConvertConfig, build_human_episode
from lerobot_emma.datasets.robot import RobotConvertConfig, build_aloha_episode
from lerobot_emma.datasets.writer import Job, WriteOptions, convert_jobs, quiet_lerobot_logs

NAME = "convert"
SAMPLE = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "aria_mps_sample"
TARGETS = {"human": 10.0, "robot": 5.0}
COLUMNS = ("case", "input", "frames", "duration s", "wall s", "frames/s", "x real time", "vs baseline", "CPU s",
           "x real time per CPU s")  # fmt: skip


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--human-size", type=int, default=704, help="synthesized fisheye video size (px)")
    parser.add_argument("--robot-seconds", type=float, default=20.0, help="ALOHA episode length (s)")
    parser.add_argument("--no-baseline", action="store_true", help="skip the LeRobot default-path baseline")


def _timed(jobs: list[Job], out: Path, options: WriteOptions) -> tuple[float, int, float]:
    """Wall seconds, frames and CPU seconds (this process, all threads) of one conversion."""
    shutil.rmtree(out, ignore_errors=True)
    start, cpu = time.perf_counter(), _cpu_seconds()
    with quiet_lerobot_logs():
        summary = convert_jobs(jobs, out, "local/bench", options, progress=False)
    return time.perf_counter() - start, summary["frames"], _cpu_seconds() - cpu


def _cpu_seconds() -> float:
    """CPU time of this process (all threads) and of its finished children (LeRobot's encoder processes)."""
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


def run(args: argparse.Namespace) -> dict:
    minutes = getattr(args, "minutes", None)
    robot_seconds = min(args.robot_seconds, 60 * minutes) if minutes else args.robot_seconds
    work = Path(tempfile.mkdtemp(prefix="bench_convert_"))
    rows, notes = [], []
    try:
        size = args.human_size
        if SAMPLE.is_dir():
            recording = testing.sample_recording(work / "human", SAMPLE, fps=30, size=(size, size))
            human_input = f"real MPS sample + {size}px fisheye video"
        else:
            recording = testing.walking_recording(work / "human", duration_s=10.0, image_size=(size, size))
            human_input = f"synthetic MPS + {size}px pinhole video"
        # Warm-up (not timed): imports, LeRobot's writer, the retargeting NLP, the codec.
        warm = testing.rotating_head_recording(work / "warm", duration_s=1.0, image_size=(64, 64))
        _timed([Job(build_human_episode, (warm,), "warm")], work / "out_warm", WriteOptions(fps=30))
        n_src = int(robot_seconds * 50)
        hdf5 = testing.write_aloha_hdf5(work / "robot.hdf5", n=n_src, image_hw=(480, 640), compressed=True, mobile=True)
        cases = {
            "human": ([Job(build_human_episode, (recording, HumanConvertConfig(fps=30)), "human")], human_input),
            "robot": (
                [Job(build_aloha_episode, (hdf5, RobotConvertConfig(resample=True)), "robot")],
                "ALOHA HDF5, 3x JPEG 480x640",
            ),
        }
        for case, (jobs, label) in cases.items():
            measured = {}
            for streaming in (True, False) if not args.no_baseline else (True,):
                options = WriteOptions(fps=30, streaming=streaming)
                measured[streaming] = _timed(jobs, work / f"out_{case}_{streaming}", options)
            duration = measured[True][1] / 30.0
            for streaming, (wall, frames, cpu) in measured.items():
                x = duration / wall
                ratio = measured[False][0] / wall if False in measured else float("nan")
                rows.append(
                    {
                        "case": f"{case} ({'library' if streaming else 'baseline: LeRobot PNG path'})",
                        "input": label,
                        "frames": frames,
                        "duration s": f"{duration:.1f}",
                        "wall s": f"{wall:.2f}",
                        "frames/s": f"{frames / wall:.0f}",
                        "x real time": f"{x:.1f}",
                        "vs baseline": f"{ratio:.2f}x" if streaming and False in measured else "1.00x",
                        "CPU s": f"{cpu:.2f}",
                        "x real time per CPU s": f"{duration / cpu:.1f}",
                    }
                )
            x = duration / measured[True][0]
            verdict = "PASS" if x >= TARGETS[case] else "MISS"
            notes.append(f"{verdict}: {case} conversion at {x:.1f}x real time (target >= {TARGETS[case]:.0f}x)")
        load = os.getloadavg()
        notes.append(
            f"machine: {os.cpu_count()} CPUs, load average {load[0]:.1f} / {load[1]:.1f} during the run "
            "(shared with other jobs: timings are contended)"
        )
    finally:
        shutil.rmtree(work, ignore_errors=True)
    codec = WriteOptions().vcodec
    return {"title": f"Dataset conversion throughput (224x224, 30 fps, 3 {codec} videos per frame)", "columns": COLUMNS,
            "rows": rows, "notes": notes}  # fmt: skip


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from run import main

    sys.exit(main(["--only", NAME, *sys.argv[1:]]))

"""Nothing lost: the staging swap survives a kill at every point, --overwrite replaces only its own kind of
output, and worker processes die with their command."""

from __future__ import annotations

import multiprocessing
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from lerobot_emma.datasets.writer import ConversionError, Job, WriteOptions, convert_jobs
from lerobot_emma.outputs import LEROBOT_DATASET, check_replaceable, new_staging_dir, swap_into_place
from lerobot_emma.workers import split_consecutive

REPO = Path(__file__).resolve().parents[2]


def test_work_is_split_in_consecutive_runs_of_nearly_equal_length() -> None:
    assert split_consecutive(5, 2) == [range(0, 2), range(2, 5)]
    for n, workers in ((60, 2), (7, 3), (2, 5), (1, 1), (50, 3)):
        runs = split_consecutive(n, workers)
        assert len(runs) == min(n, workers) and all(runs)
        assert [j for run in runs for j in run] == list(range(n))
        assert max(map(len, runs)) - min(map(len, runs)) <= 1


def _dataset(path: Path, label: str) -> Path:
    (path / "meta").mkdir(parents=True)
    (path / "meta" / "info.json").write_text("{}")
    (path / "label").write_text(label)
    return path


def _swap_killed_after(renames: int, output: Path) -> None:
    """Child: build a new output in staging, then swap it in, dying (SIGKILL-like) after ``renames`` renames."""
    staging = new_staging_dir(output)
    built = _dataset(staging / "dataset", "new")
    real_rename, done = os.rename, [0]

    def rename(src, dst):  # noqa: ANN001, ANN202
        if done[0] == renames:
            os._exit(9)
        real_rename(src, dst)
        done[0] += 1

    os.rename = rename
    swap_into_place(built, output, staging)
    os._exit(9)  # killed after the swap, before the caller removes its staging folder


@pytest.mark.parametrize(("renames", "expected"), [(0, "old"), (1, "old"), (2, "new")])
def test_a_kill_at_any_point_of_the_swap_never_loses_the_previous_output(
    tmp_path: Path, renames: int, expected: str
) -> None:
    output = _dataset(tmp_path / "out", "old")
    child = multiprocessing.get_context("forkserver").Process(target=_swap_killed_after, args=(renames, output))
    child.start()
    child.join(30)
    assert child.exitcode == 9
    if renames == 1:
        assert not output.exists()  # the previous dataset waits in the dead run's staging folder
    staging = new_staging_dir(output)  # what the next run on this output does first
    assert (output / "label").read_text() == expected
    assert [p.name for p in tmp_path.iterdir() if p.name != "out"] == [staging.name]  # the dead run's is gone


def test_overwrite_replaces_only_a_lerobot_dataset(tmp_path: Path) -> None:
    notes, plain_file = tmp_path / "notes", tmp_path / "file.txt"
    notes.mkdir()
    (notes / "todo.md").write_text("keep me")
    plain_file.write_text("keep me too")
    job = Job(build=int, args=(), label="never built")
    for output in (notes, plain_file):
        with pytest.raises(ConversionError, match="not a LeRobot dataset: --overwrite=true replaces only"):
            convert_jobs([job], output, "local/x", WriteOptions(), overwrite=True, progress=False)
    assert (notes / "todo.md").read_text() == "keep me" and plain_file.read_text() == "keep me too"
    check_replaceable(_dataset(tmp_path / "ds", "old"), LEROBOT_DATASET)  # a dataset may be replaced


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


def _kill_and_check_workers(script: str, pid_dir: Path, n_workers: int) -> None:
    proc = subprocess.Popen([sys.executable, "-c", textwrap.dedent(script)], cwd=REPO)
    try:
        deadline = time.monotonic() + 120
        while len(list(pid_dir.iterdir())) < n_workers:
            assert proc.poll() is None, "the command ended before its workers started"
            assert time.monotonic() < deadline, "workers did not start"
            time.sleep(0.1)
        workers = [int(p.name) for p in pid_dir.iterdir()]
        assert all(_alive(pid) for pid in workers)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        deadline = time.monotonic() + 5
        while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [pid for pid in workers if _alive(pid)], "workers outlived their killed command"
    finally:
        proc.kill()
        proc.wait()


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads process states from /proc")
def test_converter_workers_die_with_their_killed_command(tmp_path: Path) -> None:
    pid_dir = tmp_path / "pids"
    pid_dir.mkdir()
    script = f"""
        from lerobot_emma.datasets.writer import Job, WriteOptions, convert_jobs
        from tests.package.slow_jobs import sleeping_episode
        jobs = [Job(sleeping_episode, ({str(pid_dir)!r}, 60.0), f"job {{i}}") for i in range(4)]
        convert_jobs(jobs, {str(tmp_path / "out")!r}, "local/out", WriteOptions(), num_workers=2, progress=False)
    """
    _kill_and_check_workers(script, pid_dir, 2)


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads process states from /proc")
def test_spawned_recorder_workers_die_with_their_killed_command(tmp_path: Path) -> None:
    """The sim recorder's start method (spawn, the command's own children)."""
    pid_dir = tmp_path / "pids"
    pid_dir.mkdir()
    script = f"""
        import multiprocessing, os
        from tests.package.slow_jobs import watched_sleeper
        if __name__ == "__main__":
            ctx = multiprocessing.get_context("spawn")
            args = ({str(pid_dir)!r}, os.getpid(), 60.0)
            workers = [ctx.Process(target=watched_sleeper, args=args) for _ in range(2)]
            for w in workers:
                w.start()
            for w in workers:
                w.join()
    """
    _kill_and_check_workers(script, pid_dir, 2)


def test_recorders_and_demo_clean_replace_only_their_own_outputs(tmp_path: Path) -> None:
    from lerobot_emma.human_sim.config import HumanDemoConfig
    from lerobot_emma.human_sim.recorder import record_episode
    from lerobot_emma.scripts import demo

    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "todo.md").write_text("keep me")
    with pytest.raises(FileExistsError, match="not an Aria recording folder"):
        record_episode(notes, seed=0, config=HumanDemoConfig(render=False), overwrite=True)
    with pytest.raises(SystemExit, match="not a demo output"):
        demo.main(demo.DemoConfig(out=notes, scale="tiny", clean=True))
    assert (notes / "todo.md").read_text() == "keep me"
    recording = tmp_path / "rec"
    record_episode(recording, seed=0, config=HumanDemoConfig(render=False))
    first = (recording / "ground_truth.json").read_text()
    record_episode(recording, seed=1, config=HumanDemoConfig(render=False), overwrite=True)  # its own kind: replaced
    assert (recording / "ground_truth.json").read_text() != first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes", "rec"]  # no staging folder left

"""The fast sim recorder (``lerobot-emma-record-sim``) against the real ``lerobot-record`` CLI.

Both commands run in subprocesses with the same robot, teleoperator and dataset flags; the datasets are read
back with LeRobot's own ``LeRobotDataset`` and must agree on features, metadata and, for one seed, on every
recorded value (state, action, timestamps and the decoded camera frames).
"""

from __future__ import annotations

import sys
from pathlib import Path

import draccus
import numpy as np
import pytest
from lerobot.configs.dataset import DatasetRecordConfig
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_emma.datasets.outcomes import read_outcomes
from lerobot_emma.recording.sim_recorder import SimRecordConfig, episode_frames, record_sim
from lerobot_emma.robots.emma.config_emma import EmmaRobotConfig
from lerobot_emma.robots.emma_sim import EmmaSimConfig
from lerobot_emma.teleoperators.emma_expert import EmmaExpertConfig

# lerobot-record's episode 0; the sim recorder's episode 1 (first seed 3). Seeds 3 and 4 are static pick segments,
# which last longer than EPISODE_S (a handover segment can end in under a second).
SEED = 4
EPISODE_S = 2


def common_flags(root: Path, seed: int, episodes: int) -> list[str]:
    """The ``--robot.*``, ``--teleop.*`` and ``--dataset.*`` flags both recorders receive."""
    return [
        "--robot.type=emma_sim",
        "--robot.task=handover_wine",
        "--robot.static=true",
        "--robot.image_size=64",
        f"--robot.seed={seed}",
        "--teleop.type=emma_expert",
        "--teleop.mode=static",
        "--dataset.repo_id=local/emma_sim_record_test",
        f"--dataset.root={root}",
        f"--dataset.num_episodes={episodes}",
        "--dataset.single_task=Hand over the wine glass",
        f"--dataset.episode_time_s={EPISODE_S}",
        "--dataset.reset_time_s=0",
        "--dataset.fps=30",
        "--dataset.push_to_hub=false",
    ]


def episode(ds: LeRobotDataset, index: int) -> dict[str, np.ndarray]:
    """Every value of one episode, images decoded, stacked over its frames."""
    start, stop = (int(ds.meta.episodes[k][index]) for k in ("dataset_from_index", "dataset_to_index"))
    frames = [ds[i] for i in range(start, stop)]
    keys = [k for k in frames[0] if k != "task"]
    return {k: np.stack([np.asarray(f[k]) for f in frames]) for k in keys} | {"task": [f["task"] for f in frames]}


def test_episode_frames_counts_lerobot_record_control_periods() -> None:
    assert episode_frames(2, 30) == 60
    assert episode_frames(20, 30) == 600
    assert episode_frames(0.05, 30) == 2  # periods begun at t = 0 and t = 1/30 s


def test_config_rejects_what_the_sim_recorder_cannot_record(tmp_path: Path) -> None:
    dataset = DatasetRecordConfig(repo_id="local/x", root=tmp_path / "x")
    with pytest.raises(ValueError, match="emma_sim only"):
        SimRecordConfig(robot=EmmaRobotConfig(calibration_dir=tmp_path), dataset=dataset)
    with pytest.raises(ValueError, match="sim_id"):
        SimRecordConfig(robot=EmmaSimConfig(sim_id="a"), teleop=EmmaExpertConfig(sim_id="b"), dataset=dataset)
    with pytest.raises(ValueError, match="num_workers"):
        SimRecordConfig(dataset=dataset, num_workers=0)


def test_a_failing_worker_leaves_no_dataset_behind(tmp_path: Path) -> None:
    """A worker that dies leaves neither the dataset root nor the staging folder (here: its robot cannot start)."""
    not_a_folder = tmp_path / "calibration"
    not_a_folder.write_text("")  # the robot's calibration_dir: mkdir fails inside the workers
    out = tmp_path / "out"
    cfg = SimRecordConfig(
        robot=EmmaSimConfig(static=True, image_size=32, calibration_dir=not_a_folder),
        teleop=EmmaExpertConfig(mode="static"),
        dataset=DatasetRecordConfig(
            repo_id="local/x", root=out / "ds", num_episodes=2, episode_time_s=0.1, push_to_hub=False, no_stamp=True
        ),
        num_workers=2,
    )
    with pytest.raises(RuntimeError, match=r"sim-recorder-\d \(episodes \d\.\.\d\) exited with code 1"):
        record_sim(cfg)
    assert list(out.iterdir()) == []


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory, console_script, run_command) -> LeRobotDataset:
    """One episode on seed ``SEED`` recorded by the real ``lerobot-record`` CLI."""
    root = tmp_path_factory.mktemp("lerobot_record") / "ds"
    run_command([console_script("lerobot-record"), *common_flags(root, SEED, 1), "--play_sounds=false"], timeout=300)
    return LeRobotDataset("local/emma_sim_record_test", root=root)


def assert_same_recording(ds: LeRobotDataset, ref: LeRobotDataset) -> None:
    """``ds`` (seeds ``SEED - 1``, ``SEED``) has ``ref``'s features and metadata, and ``ref``'s episode as episode 1."""
    assert ds.meta.features == ref.meta.features
    assert (ds.meta.robot_type, ds.meta.fps) == (ref.meta.robot_type, ref.meta.fps) == ("emma_sim", 30)
    assert list(ds.meta.tasks.index) == list(ref.meta.tasks.index) == ["Hand over the wine glass"]
    assert ds.meta.info.codebase_version == ref.meta.info.codebase_version
    assert ds.num_episodes == 2 and ds.num_frames == 2 * episode_frames(EPISODE_S, 30)

    got, want = episode(ds, 1), episode(ref, 0)
    # lerobot-record drops frames when a control period overruns (41 of 60 kept with three busy processes on two
    # cores): the frames it kept are compared, at least a third of the episode.
    n = len(want["frame_index"])
    assert n >= episode_frames(EPISODE_S, 30) // 3 and len(got["frame_index"]) == episode_frames(EPISODE_S, 30)
    for key in ("observation.state", "action", "timestamp", "frame_index"):
        np.testing.assert_allclose(got[key][:n], want[key], rtol=0, atol=1e-6, err_msg=key)
    assert got["task"][:n] == want["task"]
    # Rendering and encoding are deterministic, so decoded frames agree; but when lerobot-record recorded fewer
    # frames, the encoder ended its shorter video differently: only that last frame may differ.
    same = n if n == len(got["frame_index"]) else n - 1
    for key in ref.meta.camera_keys:
        np.testing.assert_allclose(got[key][:same], want[key][:same], rtol=0, atol=1e-6, err_msg=key)
    other = episode(ds, 0)["observation.state"]  # episode 0 is another seed: another scene
    assert np.abs(other[-1] - got["observation.state"][-1]).max() > 1e-3


@pytest.mark.slow
def test_cli_with_two_workers_writes_lerobot_records_dataset(
    reference: LeRobotDataset, tmp_path: Path, run_command
) -> None:
    """The command line, two worker processes merged: lerobot-record's dataset, and no staging folder left."""
    root = tmp_path / "record_sim"
    flags = [*common_flags(root, SEED - 1, 2), "--num_workers=2"]
    run_command([sys.executable, "-m", "lerobot_emma.scripts.record_sim", *flags], timeout=300)
    assert [p.name for p in tmp_path.iterdir()] == ["record_sim"], "a staging folder was left behind"
    assert_same_recording(LeRobotDataset("local/emma_sim_record_test", root=root), reference)
    assert [(o["episode_index"], o["seed"]) for o in read_outcomes(root)] == [(0, SEED - 1), (1, SEED)]


@pytest.mark.slow
def test_streaming_encoding_records_the_same_episodes(reference: LeRobotDataset, tmp_path: Path) -> None:
    """``--dataset.streaming_encoding=true`` (encoding while recording, never dropping a frame), in-process."""
    root = tmp_path / "record_sim"
    flags = [*common_flags(root, SEED - 1, 2), f"--robot.calibration_dir={tmp_path / 'calibration'}"]
    cfg = draccus.parse(SimRecordConfig, args=[*flags, "--num_workers=1", "--dataset.streaming_encoding=true"])
    summary = record_sim(cfg)
    assert summary.root == root and summary.frames == 2 * episode_frames(EPISODE_S, 30)
    assert_same_recording(LeRobotDataset("local/emma_sim_record_test", root=root), reference)


@pytest.mark.slow
def test_stop_after_done_ends_each_episode_that_long_after_its_task_is_done(tmp_path: Path) -> None:
    """``--stop_after_done_s``: the episode is the full one's first frames, up to 0.2 s after the task's end.

    The task's end comes from the env and expert stepped directly, without the recorder (no cameras).
    """
    from lerobot_emma.envs.env import EmmaEnv
    from lerobot_emma.envs.expert import ScriptedExpert

    seed = 1001  # the static expert completes this pick segment (2 stages)
    env = EmmaEnv("handover_wine", static=True, image_size=32, render_cameras=False)
    env.reset(seed=seed)
    expert = ScriptedExpert(env.task_def, env.sim, "static")
    states = []
    terminated = False
    while not terminated:
        states.append(env._observation()["agent_pos"])
        _, _, terminated, _, info = env.step(expert.act())
    assert info["is_success"], "the reference episode must end in success"
    expected = len(states) + round(0.2 * 30)

    root = tmp_path / "ds"
    flags = common_flags(root, seed, 1)
    flags = [f.replace("image_size=64", "image_size=32").replace(f"time_s={EPISODE_S}", "time_s=20") for f in flags]
    flags += [f"--robot.calibration_dir={tmp_path / 'calibration'}", "--num_workers=1", "--stop_after_done_s=0.2"]
    cfg = draccus.parse(SimRecordConfig, args=flags)
    summary = record_sim(cfg)
    outcome = {"episode_index": 0, "seed": seed, "success": True, "stages_reached": 2, "failure": ""}
    outcome |= {"frames": expected, "done_frame": len(states)}  # done on the last step the reference took
    assert summary.frames == expected and read_outcomes(root) == [outcome]
    ds = LeRobotDataset("local/emma_sim_record_test", root=root)
    assert ds.num_frames == expected
    joints = len(states[0])  # the recorded state starts with the joint positions (robot_observation.STATE_LAYOUT)
    recorded = np.stack([np.asarray(ds.hf_dataset[i]["observation.state"][:joints]) for i in range(len(states))])
    np.testing.assert_allclose(recorded, np.stack(states), atol=1e-5)

    with pytest.raises(ValueError, match="stop_after_done_s must be >= 0"):
        SimRecordConfig(dataset=cfg.dataset, stop_after_done_s=-1.0)


def test_dart_noise_perturbs_the_executed_joints_and_records_the_experts_command(tmp_path: Path) -> None:
    """``--robot.joint_noise_rad``: the states move off the clean recording's, the recorded commands do not (the
    static expert follows its own plan, so its first second of commands is the same in both)."""
    recorded = {}
    for noise in (0.0, 0.05):
        root = tmp_path / f"noise_{noise}"
        flags = [f.replace(f"time_s={EPISODE_S}", "time_s=1") for f in common_flags(root, SEED, 1)]
        flags += [f"--robot.calibration_dir={tmp_path / 'calibration'}", f"--robot.joint_noise_rad={noise}"]
        record_sim(draccus.parse(SimRecordConfig, args=[*flags, "--num_workers=1"]))
        recorded[noise] = episode(LeRobotDataset("local/emma_sim_record_test", root=root), 0)
    clean, noisy = recorded[0.0], recorded[0.05]
    np.testing.assert_allclose(noisy["action"], clean["action"], rtol=0, atol=1e-6)
    arm = [i for i in range(14) if i not in (6, 13)]
    assert np.abs(noisy["observation.state"][:, arm] - clean["observation.state"][:, arm]).max() > 0.02

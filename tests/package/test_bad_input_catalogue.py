"""The bad-input catalogue: malformed or surprising inputs to the package's commands, one case each.

Each case builds its input in a fresh folder, runs a console script as a user would (``sys.argv``, in process),
and asserts the exit (a one-line ``error: ...``, no traceback), that the message names the file and the problem,
and what is on disk afterwards (no output, no staging folder, nothing of the user's removed). Add a case here for
every new class of bad input.
"""

from __future__ import annotations

import csv
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
import pytest

from lerobot_emma import testing
from lerobot_emma.scripts import convert_human, convert_robot, record_human


@dataclass(frozen=True)
class Case:
    """``setup(folder)`` writes the input and returns the command line; the message must hold ``fragments``."""

    name: str
    cli: Callable[[], None]
    setup: Callable[[Path], list[str]]
    fragments: tuple[str, ...]


def _aloha(folder: Path, edit: Callable[[h5py.File], None], mobile: bool = False) -> Path:
    path = testing.write_aloha_hdf5(folder / "episode_0.hdf5", n=20, compressed=False, mobile=mobile)
    with h5py.File(path, "r+") as f:
        edit(f)
    return path


def _replace(f: h5py.File, key: str, data: np.ndarray) -> None:
    del f[key]
    f.create_dataset(key, data=data)


def _robot(edit: Callable[[h5py.File], None], mobile: bool = False) -> Callable[[Path], list[str]]:
    def setup(folder: Path) -> list[str]:
        path = _aloha(folder, edit, mobile)
        return [f"--episodes={path}", f"--output={folder / 'out'}", "--convert.resample=true", "--quiet=true"]

    return setup


def _float_images(f: h5py.File) -> None:
    key = "/observations/images/cam_high"
    _replace(f, key, f[key][()].astype(np.float32) / 255.0)


def _degrees(f: h5py.File) -> None:
    qpos = f["/observations/qpos"][()]
    qpos[:, :6] = np.degrees(qpos[:, :6])
    f["/observations/qpos"][...] = qpos


def _gripper_0_100(f: h5py.File) -> None:
    action = f["/action"][()]
    action[:, [6, 13]] *= 100.0
    f["/action"][...] = action


def _runaway_base(f: h5py.File) -> None:
    base = f["/base_action"][()]
    base[5, 0] = 50.0
    f["/base_action"][...] = base


def _nan_qpos(f: h5py.File) -> None:
    f["/observations/qpos"][3, 2] = np.nan


def _short_action(f: h5py.File) -> None:
    _replace(f, "/action", f["/action"][:-2])


def _aloha_rate_not_the_datasets(folder: Path) -> list[str]:
    path = testing.write_aloha_hdf5(folder / "episode_0.hdf5", n=20, compressed=False)  # ALOHA's 50 Hz
    return [f"--episodes={path}", f"--output={folder / 'out'}", "--quiet=true"]


def _output_under_a_file(folder: Path) -> list[str]:
    (folder / "a_file").write_text("not a folder")
    path = testing.write_aloha_hdf5(folder / "episode_0.hdf5", n=20, compressed=False)
    return [f"--episodes={path}", f"--output={folder / 'a_file' / 'out'}", "--quiet=true"]


def _output_in_a_system_folder(folder: Path) -> list[str]:
    path = testing.write_aloha_hdf5(folder / "episode_0.hdf5", n=20, compressed=False)
    return [f"--episodes={path}", "--output=/proc/emma_out", "--convert.resample=true", "--quiet=true"]


def _overwrite_notes(folder: Path) -> list[str]:
    (folder / "out").mkdir()
    (folder / "out" / "notes.md").write_text("keep me")
    path = testing.write_aloha_hdf5(folder / "episode_0.hdf5", n=20, compressed=False)
    return [f"--episodes={path}", f"--output={folder / 'out'}", "--overwrite=true", "--quiet=true"]


def _missing_lerobot_root(folder: Path) -> list[str]:
    return [f"--lerobot_root={folder / 'no_dataset'}", f"--output={folder / 'out'}", "--quiet=true"]


def _human(edit: Callable[[Path], None]) -> Callable[[Path], list[str]]:
    def setup(folder: Path) -> list[str]:
        recording = testing.walking_recording(folder / "rec", duration_s=2.0, image_size=(64, 64))
        edit(recording)
        return [f"--recordings={recording}", f"--output={folder / 'out'}", "--quiet=true"]

    return setup


def _edit_csv(path: Path, edit: Callable[[list[list[str]]], list[list[str]]]) -> None:
    """Rewrite a CSV with ``edit`` applied to its data rows (the header kept)."""
    rows = list(csv.reader(path.open()))
    with path.open("w", newline="") as f:
        csv.writer(f).writerows([rows[0], *edit(rows[1:])])


def _truncated_timestamp(recording: Path) -> None:
    def cut(rows: list[list[str]]) -> list[list[str]]:
        rows[4][1] = rows[4][1][:3]
        return rows

    _edit_csv(recording / "rgb_timestamps.csv", cut)


def _decreasing_timestamps(recording: Path) -> None:
    def swap(rows: list[list[str]]) -> list[list[str]]:
        rows[9], rows[10] = rows[10], rows[9]
        return rows

    _edit_csv(recording / "rgb_timestamps.csv", swap)


def _trajectory_covers_a_tenth(recording: Path) -> None:
    _edit_csv(recording / "slam" / "closed_loop_trajectory.csv", lambda rows: rows[: len(rows) // 10])


def _hands_on_another_clock(recording: Path) -> None:
    def times_1000(rows: list[list[str]]) -> list[list[str]]:
        return [[str(int(r[0]) * 1000), *r[1:]] for r in rows]

    _edit_csv(recording / "hand_tracking" / "wrist_and_palm_poses.csv", times_1000)


def _calibration_of_another_camera(recording: Path) -> None:
    path = recording / "calibration.json"
    path.write_text(path.read_text().replace('"camera-rgb"', '"camera-slam-left"'))


def _missing_recording(folder: Path) -> list[str]:
    return [f"--recordings={folder / 'no_recording'}", f"--output={folder / 'out'}", "--quiet=true"]


def _record_into_a_file(folder: Path) -> list[str]:
    (folder / "out").write_text("not a folder")
    return [f"--out={folder / 'out'}", "--episodes=1", "--sim.render=false"]


CASES = [
    Case("hdf5 float images", convert_robot.cli, _robot(_float_images), ("cam_high is float32, expected uint8",)),
    Case(
        "hdf5 joints in degrees",
        convert_robot.cli,
        _robot(_degrees),
        ("/observations/qpos left_waist", "beyond its limits", "--convert.joint_unit=deg"),
    ),
    Case(
        "hdf5 grippers on a 0-100 scale",
        convert_robot.cli,
        _robot(_gripper_0_100),
        ("/action left_gripper", "beyond its limits", "--convert.gripper_unit="),
    ),
    Case(
        "hdf5 runaway base command",
        convert_robot.cli,
        _robot(_runaway_base, mobile=True),
        ("/base_action base_linear.vel = 50 at frame 5", "beyond its limits"),
    ),
    Case("hdf5 NaN joint", convert_robot.cli, _robot(_nan_qpos), ("NaN/inf in /observations/qpos at row 3",)),
    Case("hdf5 mismatched lengths", convert_robot.cli, _robot(_short_action), ("/action has 18 rows",)),
    Case(
        "hdf5 at 50 Hz, dataset at 30 fps",
        convert_robot.cli,
        _aloha_rate_not_the_datasets,
        ("recorded at 50 fps, the dataset is 30 fps", "--convert.resample=true", "--convert.fps=50"),
    ),
    Case(
        "output under a file",
        convert_robot.cli,
        _output_under_a_file,
        ("cannot create the output there", "a_file is a file, not a folder"),
    ),
    Case(
        "output in a read-only system folder",
        convert_robot.cli,
        _output_in_a_system_folder,
        ("/proc/emma_out: cannot create the output there (/proc:",),
    ),
    Case("--overwrite onto notes", convert_robot.cli, _overwrite_notes, ("not a LeRobot dataset",)),
    Case("missing --lerobot_root", convert_robot.cli, _missing_lerobot_root, ("no LeRobot dataset there",)),
    Case(
        "truncated rgb timestamp",
        convert_human.cli,
        _human(_truncated_timestamp),
        ("rgb_timestamps.csv", "not strictly increasing", "data row 4"),
    ),
    Case(
        "decreasing rgb timestamps",
        convert_human.cli,
        _human(_decreasing_timestamps),
        ("rgb_timestamps.csv", "not strictly increasing", "data row 10"),
    ),
    Case(
        "rgb overlaps a tenth of the trajectory",
        convert_human.cli,
        _human(_trajectory_covers_a_tenth),
        ("rgb.mp4", "RGB frames lie within the trajectory", "--convert.min_rgb_overlap=0.5"),
    ),
    Case(
        "hand tracking on another clock",
        convert_human.cli,
        _human(_hands_on_another_clock),
        ("wrist_and_palm_poses.csv: hand-tracking timestamps", "do not overlap the trajectory"),
    ),
    Case(
        "calibration of another camera",
        convert_human.cli,
        _human(_calibration_of_another_camera),
        ("calibration.json: label 'camera-slam-left' is not the RGB camera",),
    ),
    Case("missing recording folder", convert_human.cli, _missing_recording, ("recording folder does not exist",)),
    Case("record into a file", record_human.cli, _record_into_a_file, ("exists and is not a folder",)),
]


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_input_is_one_line_error_and_leaves_the_disk_as_it_was(
    case: Case, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    argv = case.setup(tmp_path)
    before = _files(tmp_path)
    monkeypatch.setattr(sys, "argv", ["lerobot-emma", *argv])
    with pytest.raises(SystemExit) as exit_info:
        case.cli()
    message = exit_info.value.code
    assert isinstance(message, str) and message.startswith("error: "), message  # exit status 1, one message
    assert "\n" not in message.strip() and "Traceback" not in capsys.readouterr().err
    named = [a.split("=", 1)[1] for a in argv if a.startswith(("--episodes=", "--recordings=", "--out", "--lerobot"))]
    assert any(str(Path(p)) in message or Path(p).name in message for p in named), message  # names the file
    for fragment in case.fragments:
        assert fragment in message, (fragment, message)
    assert _files(tmp_path) == before  # nothing written, nothing of the user's removed
    assert not list(tmp_path.rglob(".*partial*"))  # no staging folder left


def test_debug_shows_the_traceback(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sys, "argv", ["lerobot-emma-convert-robot", *_missing_lerobot_root(tmp_path), "--debug"])
    with pytest.raises(FileNotFoundError, match="no LeRobot dataset there"):
        convert_robot.cli()


def test_the_decoder_fallback_is_one_line_said_once(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    """Without FFmpeg's shared libraries LeRobot warns with torchcodec's ~100-line loading traceback per dataset."""
    from lerobot.utils import import_utils

    from lerobot_emma import lerobot_compat

    real_import = import_utils.importlib.import_module

    def no_ffmpeg(name: str, *args):  # noqa: ANN202
        if name == "torchcodec":
            raise RuntimeError("Could not load libtorchcodec.\n[start of libtorchcodec loading traceback]\n" * 20)
        return real_import(name, *args)

    monkeypatch.setattr(import_utils.importlib, "import_module", no_ffmpeg)
    monkeypatch.setattr(import_utils.importlib.util, "find_spec", lambda name: object())
    monkeypatch.setattr(lerobot_compat._DecoderFallbackFilter, "said", False)
    with caplog.at_level("WARNING", logger=lerobot_compat.DECODER_LOGGER):
        assert [import_utils.get_safe_default_video_backend() for _ in range(3)] == ["pyav"] * 3
    assert [r.getMessage() for r in caplog.records] == [
        f"video decoding with pyav: torchcodec cannot load its FFmpeg libraries ({lerobot_compat.TORCHCODEC_HELP})"
    ]

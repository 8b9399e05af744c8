"""Tests for lerobot_emma.retarget (paper Eq. 1, navigation retargeting) against independent facts.

Facts used: a path integrated from known in-bounds commands must be recovered; the returned commands must
honour the paper's bounds and, re-integrated step by step with :func:`unicycle_step`, give the returned
poses; headings are only defined modulo 2 pi; a differential-drive robot cannot sidestep, so for a
sidestepping human the objective must at least match a simple hand-made feasible strategy.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from lerobot_emma.geometry import unicycle_step, wrap_angle
from lerobot_emma.retarget import RetargetConfig, RetargetResult, retarget_navigation, retarget_objective
from lerobot_emma.testing.paths import feasible_unicycle_path, omnidirectional_human_path

FPS = 30.0
DT = 1.0 / FPS
TOL = 1e-6  # bounds and dynamics must hold to this
DEFAULT = RetargetConfig()


# ------------------------------------------------------------------------------------------- helpers
def rollout_loop(start: np.ndarray, v: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    """Explicit-Euler poses from ``start`` in a plain loop (independent of integrate_unicycle)."""
    poses = [np.asarray(start, dtype=np.float64)]
    for k in range(len(v) - 1):
        poses.append(unicycle_step(poses[-1], float(v[k]), float(omega[k]), dt))
    return np.array(poses)


def eq1_objective(poses, v, omega, waypoints, config: RetargetConfig) -> float:
    """Eq. 1 in a plain loop, with the library's smooth periodic yaw term 2 (1 - cos e) ~ wrap(e)^2."""
    total = 0.0
    for k in range(1, len(waypoints)):
        total += config.lambda_pos * ((poses[k, 0] - waypoints[k, 0]) ** 2 + (poses[k, 1] - waypoints[k, 1]) ** 2)
        total += config.lambda_yaw * 2.0 * (1.0 - np.cos(poses[k, 2] - waypoints[k, 2]))
    for k in range(1, len(v) - 1):  # the K-1 real commands; the repeated last one adds nothing
        total += config.lambda_smooth * ((v[k] - v[k - 1]) ** 2 + (omega[k] - omega[k - 1]) ** 2)
    return total


def assert_feasible(result: RetargetResult, waypoints: np.ndarray, config: RetargetConfig = DEFAULT) -> None:
    """Shapes, bounds, start pose, dynamics and the repeated last command: the output contract."""
    k = len(waypoints)
    assert result.v.shape == (k,) and result.omega.shape == (k,) and result.poses.shape == (k, 3)
    assert np.isfinite(result.v).all() and np.isfinite(result.omega).all() and np.isfinite(result.poses).all()
    assert np.abs(result.v).max() <= config.v_max + TOL, np.abs(result.v).max()
    assert np.abs(result.omega).max() <= config.omega_max + TOL, np.abs(result.omega).max()
    np.testing.assert_array_equal(result.poses[0], waypoints[0])
    np.testing.assert_allclose(result.poses, rollout_loop(waypoints[0], result.v, result.omega, DT), rtol=0, atol=TOL)
    assert result.v[-1] == result.v[-2] and result.omega[-1] == result.omega[-2]


def solve_case(cases: dict, case: str) -> tuple[np.ndarray, RetargetConfig, RetargetResult]:
    """Retarget a named case's waypoints (``cases[case]`` = (make waypoints, config)); the result is feasible."""
    make, config = cases[case]
    waypoints = make()
    result = retarget_navigation(waypoints, DT, config)
    assert_feasible(result, waypoints, config)
    return waypoints, config, result


def line(duration_s: float, velocity_xy: tuple[float, float], heading: np.ndarray | float = 0.0) -> np.ndarray:
    """Straight motion at a constant world velocity with the given heading(s), starting at the origin."""
    n = int(round(duration_s * FPS)) + 1
    t = np.arange(n) * DT
    heading = np.broadcast_to(np.asarray(heading, dtype=np.float64), (n,))
    return np.column_stack([velocity_xy[0] * t, velocity_xy[1] * t, heading])


# --------------------------------------------------------------------------------- recovery & contract
@pytest.mark.parametrize("seed", [0, 1])
def test_recovers_feasible_path(seed):
    """60 s of a path integrated from known smooth in-bounds commands: the commands come back."""
    waypoints, v_true, omega_true = feasible_unicycle_path(60.0, FPS, seed=seed)
    result = retarget_navigation(waypoints, DT)
    assert result.success, result.status
    assert_feasible(result, waypoints)
    error = np.linalg.norm(result.poses[:, :2] - waypoints[:, :2], axis=1)
    assert error.mean() < 0.01 and error.max() < 0.01, (error.mean(), error.max())
    # The smoothness term trades a little tracking for smaller command jumps, most visibly in the first and
    # last half second (fewer neighbours); away from the ends the generating commands come back closely.
    dv, domega = np.abs(result.v - v_true), np.abs(result.omega - omega_true)
    inner = slice(int(FPS / 2), -int(FPS / 2))
    assert dv[inner].max() < 0.005, dv[inner].max()  # m/s (v up to 1.4 m/s)
    assert domega[inner].max() < 0.03, domega[inner].max()  # rad/s (2 % of omega_max)
    assert np.sqrt(np.mean(dv**2)) < 0.005 and np.sqrt(np.mean(domega**2)) < 0.02


def _circle(loops: float = 4, radius: float = 1.0, speed: float = 0.8) -> np.ndarray:
    n = int(round(loops * 2 * np.pi * radius / speed * FPS)) + 1
    phase = speed / radius * np.arange(n) * DT
    return np.column_stack([radius * np.sin(phase), radius * (1 - np.cos(phase)), phase])


CONTRACT_CASES = {
    "feasible_20s": (lambda: feasible_unicycle_path(20.0, FPS, seed=3)[0], DEFAULT),
    "human_20s": (lambda: omnidirectional_human_path(20.0, FPS, seed=3), DEFAULT),
    "human_small_windows": (
        lambda: omnidirectional_human_path(137 / FPS, FPS, seed=4),
        RetargetConfig(window=50, overlap=10),
    ),
    "no_overlap": (lambda: feasible_unicycle_path(10.0, FPS)[0], RetargetConfig(window=64, overlap=0)),
    "full_horizon": (lambda: omnidirectional_human_path(8.0, FPS, seed=5), RetargetConfig(window=None)),
    "two_waypoints": (lambda: np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.01]]), DEFAULT),
    "three_waypoints": (lambda: np.array([[1.0, 2.0, 3.0], [1.02, 2.0, 3.0], [1.04, 2.01, 3.02]]), DEFAULT),
}


@pytest.mark.parametrize("case", list(CONTRACT_CASES))
def test_output_contract(case):
    """poses[0] == waypoints[0], step-by-step dynamics, lengths K, repeated last command; stats and objective."""
    waypoints, config, result = solve_case(CONTRACT_CASES, case)
    assert result.n_windows >= 1 and result.iterations >= 1
    error = np.linalg.norm(result.poses[:, :2] - waypoints[:, :2], axis=1)
    yaw = wrap_angle(result.poses[:, 2] - waypoints[:, 2])
    stats = result.stats
    assert stats["mean_position_error_m"] == pytest.approx(error.mean(), rel=1e-9, abs=1e-12)
    assert stats["max_position_error_m"] == pytest.approx(error.max(), rel=1e-9, abs=1e-12)
    assert stats["rms_yaw_error_rad"] == pytest.approx(np.sqrt(np.mean(yaw**2)), rel=1e-9, abs=1e-12)
    assert stats["max_yaw_error_rad"] == pytest.approx(np.abs(yaw).max(), rel=1e-9, abs=1e-12)
    expected = eq1_objective(result.poses, result.v, result.omega, waypoints, config)
    assert result.objective == pytest.approx(expected, rel=1e-9, abs=1e-12)
    assert stats["objective"] == result.objective


# ------------------------------------------------------------------------------------------- bounds
BOUND_CASES = {
    # A human sprinting at 3 m/s while spinning at 4 rad/s: beyond both of the paper's limits.
    "sprint_spin": (lambda: line(5.0, (3.0, 0.0), 4.0 * np.arange(151) * DT), DEFAULT),
    "sprint_spin_low_bounds": (
        lambda: line(5.0, (3.0, 0.0), 4.0 * np.arange(151) * DT),
        RetargetConfig(v_max=0.5, omega_max=0.3),
    ),
    "human_low_bounds": (
        lambda: omnidirectional_human_path(20.0, FPS, seed=1),
        RetargetConfig(v_max=0.5, omega_max=0.3),
    ),
    "sprint_low_bounds_windows": (lambda: line(15.0, (3.0, 0.0)), RetargetConfig(v_max=0.8, omega_max=0.5, window=120)),
}


@pytest.mark.parametrize("case", list(BOUND_CASES))
def test_bounds_hold_when_human_demands_more(case):
    waypoints, config, result = solve_case(BOUND_CASES, case)
    # The demand exceeds the limits, so the limits are actually reached (the clipping is not vacuous).
    assert np.abs(result.v).max() > config.v_max - 1e-3


def test_sprint_saturates_speed():
    """Running at 3 m/s in a straight line: the best a 1.6 m/s robot can do is to drive at v_max along it."""
    waypoints = line(5.0, (3.0, 0.0))
    result = retarget_navigation(waypoints, DT)
    assert result.success, result.status
    assert_feasible(result, waypoints)
    assert np.median(result.v) > DEFAULT.v_max - 1e-3
    assert np.abs(result.poses[:, 1]).max() < 1e-6 and np.abs(result.omega).max() < 1e-6


# ------------------------------------------------------------------------------ omnidirectional human
def test_omnidirectional_human_path_is_feasible():
    """Sidesteps, walking backwards, head turning while walking: feasible output, converged windows."""
    waypoints = omnidirectional_human_path(60.0, FPS, seed=0)
    result = retarget_navigation(waypoints, DT)
    assert result.success, result.status
    assert result.n_windows > 1
    assert_feasible(result, waypoints)
    # The head yaw wanders +-1.4 rad from the walking direction, so the robot cannot follow both exactly;
    # but it should stay close to the path (the position weight is 12.5x the yaw weight).
    assert result.stats["mean_position_error_m"] < 0.15, result.stats
    assert result.stats["max_position_error_m"] < 0.5, result.stats


@pytest.mark.slow
def test_windowed_objective_close_to_full_horizon():
    """2 min human path: the default windows attain the objective of one full-horizon solve within 1 %."""
    waypoints = omnidirectional_human_path(120.0, FPS, seed=0)
    windowed = retarget_navigation(waypoints, DT)
    full = retarget_navigation(waypoints, DT, RetargetConfig(window=None, tol=1e-10))
    assert windowed.success and full.success, (windowed.status, full.status)
    assert windowed.n_windows > 10 and full.n_windows == 1
    assert_feasible(full, waypoints)
    assert abs(windowed.objective / full.objective - 1.0) < 0.01, (windowed.objective, full.objective)


def test_parallel_chunks_join_exactly():
    """Two worker processes: the seam keeps the dynamics exact and the objective matches the sequential solve."""
    waypoints = omnidirectional_human_path(100.0, FPS, seed=2)
    serial = retarget_navigation(waypoints, DT)
    parallel = retarget_navigation(waypoints, DT, RetargetConfig(workers=2))
    assert serial.success and parallel.success, (serial.status, parallel.status)
    assert_feasible(parallel, waypoints)
    assert parallel.n_windows == serial.n_windows + 1  # the same windows plus one seam window
    assert not np.allclose(parallel.v, serial.v, atol=1e-4)  # the second chunk really was solved on its own
    assert parallel.objective == pytest.approx(serial.objective, rel=0.005)
    # On a feasible path the parallel solve still recovers the path (< 1 cm everywhere).
    feasible = feasible_unicycle_path(100.0, FPS, seed=1)[0]
    joined = retarget_navigation(feasible, DT, RetargetConfig(workers=2))
    assert joined.success and joined.n_windows > serial.n_windows
    assert_feasible(joined, feasible)
    assert joined.stats["max_position_error_m"] < 0.01, joined.stats


def test_unconverged_windows_are_reported(caplog):
    """Two iterations cannot solve a sidestep: Fatrop fails, its IPOPT fallback fails, and the result says so."""
    waypoints = _sidestep(duration_s=3.0)
    with caplog.at_level("WARNING", logger="lerobot_emma.retarget"):
        result = retarget_navigation(waypoints, DT, RetargetConfig(max_iter=2))
    assert not result.success and result.status == "Maximum_Iterations_Exceeded", result.status
    assert "did not converge" in caplog.text
    assert result.n_windows == 1 and result.iterations >= 4  # Fatrop's, then IPOPT's from the same guess
    assert_feasible(result, waypoints)  # the contract holds even for an unconverged solve


@pytest.mark.parametrize("make", [lambda: feasible_unicycle_path(20.0, FPS, seed=5)[0], lambda: _circle(loops=1)])
def test_fatrop_and_ipopt_agree(make):
    """Two independent interior-point codes (Riccati-based Fatrop, MUMPS-based IPOPT) reach the same optimum."""
    waypoints = make()
    fatrop = retarget_navigation(waypoints, DT)
    ipopt = retarget_navigation(waypoints, DT, RetargetConfig(solver="ipopt"))
    assert fatrop.success and ipopt.success, (fatrop.status, ipopt.status)
    np.testing.assert_allclose(fatrop.v, ipopt.v, atol=1e-5)
    np.testing.assert_allclose(fatrop.omega, ipopt.omega, atol=1e-5)
    assert fatrop.objective == pytest.approx(ipopt.objective, rel=1e-6, abs=1e-9)


# ---------------------------------------------------------------------------------------- heading wrap
def test_circling_path_heading_wrap():
    """4 loops of a 1 m circle at 0.8 m/s: tracked, omega smooth, unwrapped and wrapped headings agree."""
    waypoints = _circle()
    result = retarget_navigation(waypoints, DT)
    assert result.success, result.status
    assert_feasible(result, waypoints)
    assert result.stats["mean_position_error_m"] < 0.005 and result.stats["max_position_error_m"] < 0.01
    assert result.stats["rms_yaw_error_rad"] < 0.05
    assert np.abs(np.diff(result.omega)).max() < 0.05  # rad/s per step: no jump at any +-pi crossing
    assert np.median(result.omega) == pytest.approx(0.8, abs=0.01)  # v / r
    assert np.median(result.v) == pytest.approx(0.8, abs=0.01)
    assert result.poses[-1, 2] - result.poses[0, 2] == pytest.approx(8 * np.pi, abs=0.05)  # really turned 4x

    wrapped = waypoints.copy()
    wrapped[:, 2] = wrap_angle(waypoints[:, 2])
    assert np.abs(np.diff(wrapped[:, 2])).max() > 6.0  # the input really jumps at +-pi
    same = retarget_navigation(wrapped, DT)
    np.testing.assert_allclose(same.v, result.v, atol=1e-9)
    np.testing.assert_allclose(same.omega, result.omega, atol=1e-9)
    np.testing.assert_allclose(same.poses, result.poses, atol=1e-9)
    assert same.objective == pytest.approx(result.objective, rel=1e-9)

    shifted = waypoints + [0.0, 0.0, 10 * np.pi]  # a heading is only defined modulo 2 pi
    turned = retarget_navigation(shifted, DT)
    np.testing.assert_allclose(turned.v, result.v, atol=1e-9)
    np.testing.assert_allclose(turned.omega, result.omega, atol=1e-9)
    np.testing.assert_allclose(turned.poses[:, :2], result.poses[:, :2], atol=1e-9)


# -------------------------------------------------------------------------------------------- sidestep
def turn_then_drive(waypoints: np.ndarray, direction: float, config: RetargetConfig = DEFAULT):
    """A simple feasible strategy: turn in place at omega_max to ``direction``, then drive, greedily closing the gap."""
    k = len(waypoints)
    v, omega = np.zeros(k), np.zeros(k)
    pose = waypoints[0].astype(np.float64)
    for i in range(k - 1):
        remaining = wrap_angle(direction - pose[2])
        if abs(remaining) > 1e-12:
            omega[i] = np.clip(remaining / DT, -config.omega_max, config.omega_max)
        else:
            heading = np.array([np.cos(pose[2]), np.sin(pose[2])])
            v[i] = np.clip((waypoints[i + 1, :2] - pose[:2]) @ heading / DT, -config.v_max, config.v_max)
        pose = unicycle_step(pose, v[i], omega[i], DT)
    v[-1], omega[-1] = v[-2], omega[-2]
    poses = rollout_loop(waypoints[0], v, omega, DT)
    return retarget_objective(poses, v, omega, waypoints, config)


def _sidestep(duration_s: float = 10.0, heading: float = 0.0, sway_m: float = 0.0) -> np.ndarray:
    """Sidestepping left at 0.4 m/s (perpendicular to the facing direction), optionally with a head bob."""
    waypoints = line(duration_s, (-0.4 * np.sin(heading), 0.4 * np.cos(heading)), heading)
    t = np.arange(len(waypoints)) * DT
    bob = sway_m * np.sin(2 * np.pi * 1.8 * t)
    waypoints[:, 0] += bob * np.cos(heading)
    waypoints[:, 1] += bob * np.sin(heading)
    return waypoints


def _check_sidestep(waypoints: np.ndarray) -> RetargetResult:
    result = retarget_navigation(waypoints, DT)
    assert_feasible(result, waypoints)
    # Standing still costs lambda_pos * sum (0.4 t)^2 (~40 000 for 10 s, growing like T^3); turning 90 deg and
    # driving costs at most lambda_yaw * 2 per step (~1 200). A solution must be at least as good as that
    # strategy, and then lambda_pos * sum e^2 <= objective bounds the rms position error.
    candidate = turn_then_drive(waypoints, waypoints[0, 2] + np.pi / 2)
    stand_still = retarget_objective(
        np.repeat(waypoints[:1], len(waypoints), 0),
        np.zeros(len(waypoints)),
        np.zeros(len(waypoints)),
        waypoints,
        DEFAULT,
    )
    assert candidate < stand_still / 10
    assert result.objective <= candidate, (result.objective, candidate)
    error = np.linalg.norm(result.poses[:, :2] - waypoints[:, :2], axis=1)
    bound = np.sqrt(candidate / (DEFAULT.lambda_pos * (len(waypoints) - 1)))
    assert np.sqrt(np.mean(error[1:] ** 2)) <= bound
    assert error[-1] < 0.5  # the robot is still with the human after 4 m of sidestepping
    return result


@pytest.mark.parametrize(("heading", "sway_m"), [(0.0, 0.01), (-2.5, 0.001)], ids=["head_bob", "facing_-2.5"])
def test_sidestep_trades_yaw_for_position(heading, sway_m):
    """A robot cannot move sideways: the output stays feasible and follows the human at bounded error."""
    _check_sidestep(_sidestep(heading=heading, sway_m=sway_m))


@pytest.mark.parametrize("heading", [0.0, 0.3])
def test_exact_sidestep_is_not_left_standing(heading):
    _check_sidestep(_sidestep(heading=heading))


def test_sidestep_converges():
    result = _check_sidestep(_sidestep(sway_m=0.01))
    assert result.success, result.status


def test_walk_with_spinning_head_tracks_position():
    """Walking at 1 m/s while the head spins at 4 rad/s: driving straight (feasible) costs at most ~8 per step."""
    waypoints = line(10.0, (1.0, 0.0), 4.0 * np.arange(301) * DT)
    result = retarget_navigation(waypoints, DT)
    assert_feasible(result, waypoints)
    straight_v, straight_omega = np.ones(len(waypoints)), np.zeros(len(waypoints))
    straight = retarget_objective(
        rollout_loop(waypoints[0], straight_v, straight_omega, DT), straight_v, straight_omega, waypoints, DEFAULT
    )
    assert result.objective <= straight, (result.objective, straight)


# ------------------------------------------------------------------------------------ real MPS sample
def test_cli_on_real_mps_sample(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, mps_sample: Path) -> None:
    from lerobot_emma.scripts.retarget_cli import main

    trajectory = mps_sample / "trajectory" / "closed_loop_trajectory.csv"
    out = tmp_path / "out"
    monkeypatch.setattr(sys, "argv", ["lerobot-emma-retarget", f"--trajectory={trajectory}", f"--out={out}"])
    summary = main()
    png, summary_json = out / "retarget.png", out / "retarget_summary.json"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert summary_json.is_file()
    written = json.loads(summary_json.read_text())
    assert written == json.loads(json.dumps(summary))
    print({k: written[k] for k in written if "error" in k or k in ("frames", "duration_s", "solve_time_s")})
    assert written["solver_success"] is True, written["solver_status"]
    assert written["frames"] > 100 and written["duration_s"] > 5
    assert written["max_abs_v"] <= DEFAULT.v_max + TOL and written["max_abs_omega"] <= DEFAULT.omega_max + TOL
    for key in ("mean_position_error_m", "max_position_error_m", "rms_yaw_error_rad", "max_yaw_error_rad", "objective"):
        assert np.isfinite(written[key]) and written[key] >= 0, key
    assert written["mean_position_error_m"] <= written["max_position_error_m"]
    assert written["rms_yaw_error_rad"] <= written["max_yaw_error_rad"] <= np.pi + TOL
    # The person walked ~7 m with the gaze far off the walking direction; the robot still follows the path.
    assert written["mean_position_error_m"] < 0.25


def test_cli_missing_calibration_is_a_clear_error(tmp_path: Path, mps_sample: Path) -> None:
    from lerobot_emma.scripts.retarget_cli import RetargetCLIConfig, main

    lonely = tmp_path / "closed_loop_trajectory.csv"
    shutil.copy(mps_sample / "trajectory" / "closed_loop_trajectory.csv", lonely)
    with pytest.raises(FileNotFoundError, match=r"online_calibration\.jsonl.*--calibration"):
        main(RetargetCLIConfig(trajectory=lonely, out=tmp_path / "out"))
    missing = tmp_path / "nowhere" / "online_calibration.jsonl"
    with pytest.raises(FileNotFoundError, match="nowhere"):
        main(RetargetCLIConfig(trajectory=lonely, out=tmp_path / "out", calibration=missing))
    assert not (tmp_path / "out" / "retarget_summary.json").exists()


# ------------------------------------------------------------------------------------------ bad input
def _with_nan(row: int, col: int, value: float = np.nan) -> np.ndarray:
    waypoints = feasible_unicycle_path(1.0, FPS)[0]
    waypoints[row, col] = value
    return waypoints


@pytest.mark.parametrize(
    ("waypoints", "dt", "match"),
    [
        (_with_nan(5, 1), DT, r"NaN/inf at rows \[5\]"),
        (_with_nan(0, 2, np.inf), DT, r"NaN/inf at rows \[0\]"),
        (np.zeros((1, 3)), DT, "at least 2 waypoints, got 1"),
        (np.zeros((0, 3)), DT, "at least 2 waypoints, got 0"),
        (np.zeros((10, 2)), DT, r"shape \(K, 3\).*\(10, 2\)"),
        (np.zeros((10, 3, 1)), DT, r"shape \(K, 3\).*\(10, 3, 1\)"),
        (np.zeros(3), DT, r"shape \(K, 3\).*\(3,\)"),
        (np.zeros((10, 3)), 0.0, "dt must be a positive"),
        (np.zeros((10, 3)), -DT, "dt must be a positive"),
        (np.zeros((10, 3)), np.nan, "dt must be a positive"),
        (np.zeros((10, 3)), np.inf, "dt must be a positive"),
    ],
    ids=["nan", "inf", "one", "empty", "k2", "k31", "1d", "dt0", "dtneg", "dtnan", "dtinf"],
)
def test_bad_input_raises(waypoints, dt, match):
    with pytest.raises(ValueError, match=match):
        retarget_navigation(waypoints, dt)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"lambda_pos": -1.0}, "lambda_pos must be a positive number"),
        ({"lambda_yaw": np.nan}, "lambda_yaw must be a positive number"),
        ({"lambda_smooth": -0.5}, "lambda_smooth must be a positive number"),
        ({"v_max": 0.0}, "v_max must be a positive number"),
        ({"omega_max": -1.5}, "omega_max must be a positive number"),
        ({"tol": 0.0}, "tol must be a positive number"),
        ({"window": 300, "overlap": 300}, r"0 <= overlap < window.*overlap=300"),
        ({"window": 100, "overlap": 150}, r"0 <= overlap < window.*window=100"),
        ({"overlap": -1}, "0 <= overlap < window"),
        ({"window": 1, "overlap": 0}, "window >= 2"),
        ({"max_iter": 0}, "max_iter must be >= 1"),
        ({"solver": "snopt"}, r"solver must be one of \('fatrop', 'ipopt'\), got 'snopt'"),
        ({"workers": 0}, "workers must be >= 1, got 0"),
    ],
)
def test_invalid_config_raises(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RetargetConfig(**kwargs)

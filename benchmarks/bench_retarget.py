"""Benchmark: navigation retargeting (paper Eq. 1) speed and tracking on one hour of 30 Hz trajectory.

Cases (all at 30 Hz, default :class:`RetargetConfig`, i.e. the paper's weights and limits):

- ``human``: :func:`omnidirectional_human_path` (sidesteps, walking backwards, free-looking head);
- ``feasible``: :func:`feasible_unicycle_path`, which a unicycle can follow exactly (target: < 1 cm error).

Each is solved by the library (:func:`retarget_navigation`: windowed multiple shooting in stage order, solved by
Fatrop, NLP built once per process, warm start from finite differences) for the full duration, once in this
process and once with ``--workers`` processes (default 2: contiguous chunks joined exactly by one seam window),
and on a short slice next to a naive baseline measured in the same process: the same windows and objective with
the library's IPOPT options (its fallback solver), but the NLP rebuilt per window with ``casadi.Opti`` as a
single-shooting problem (commands only, states by forward recursion) from a
zero initial guess. The baseline is slow (about a minute per 10 s window, mostly CasADi building derivatives of
the deep single-shooting graph), so it runs on the first ``--baseline-seconds`` only; "ratio vs baseline" is
the ratio of the x-real-time figures of the same path family.

Target from the issue: >= 500x real time on the 2-core dev machine with mean tracking error < 1 cm on
feasible paths. PASS/MISS is printed; the benchmark never fails on it.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import casadi as ca
import numpy as np
from tqdm.auto import tqdm

from lerobot_emma.geometry import integrate_unicycle, wrap_angle
from lerobot_emma.retarget import RetargetConfig, _window_solver, retarget_navigation, retarget_objective
from lerobot_emma.testing.paths import feasible_unicycle_path, omnidirectional_human_path

NAME = "retarget"
FPS = 30.0
TARGET_X_REAL_TIME = 500.0
TARGET_FEASIBLE_ERROR_M = 0.01
COLUMNS = (
    "case",
    "duration",
    "wall s",
    "x real time",
    "CPU s",
    "mean pos err cm",
    "rms yaw err deg",
    "objective",
    "ratio vs baseline",
)


@dataclass
class Solution:
    v: np.ndarray
    omega: np.ndarray
    poses: np.ndarray
    windows: int
    converged_windows: int
    iterations: int
    ipopt_s: float = float("nan")  # baseline only: time inside IPOPT (the rest is building the NLP)


# ------------------------------------------------------------------------------------------- baseline
def _baseline_window(
    state: np.ndarray,
    u_prev: np.ndarray,
    w_prev: float,
    targets: np.ndarray,
    dt: float,
    config: RetargetConfig,
) -> tuple[np.ndarray, bool, int, float]:
    """One window of Eq. 1 as a fresh casadi.Opti single-shooting NLP from a zero guess.

    Returns ``(commands (n, 2), converged, IPOPT iterations, seconds inside IPOPT)``.
    """
    n = len(targets)
    opti = ca.Opti()
    u = opti.variable(2, n)
    x = ca.MX(ca.DM(state))
    cost = 0
    for k in range(n):
        x = x + dt * ca.vertcat(u[0, k] * ca.cos(x[2]), u[0, k] * ca.sin(x[2]), u[1, k])
        cost += config.lambda_pos * ca.sumsqr(x[:2] - targets[k, :2])
        cost += config.lambda_yaw * 2.0 * (1.0 - ca.cos(x[2] - targets[k, 2]))
    smooth = ca.sumsqr(u[:, 1:] - u[:, :-1]) + w_prev * ca.sumsqr(u[:, 0] - ca.DM(u_prev))
    opti.minimize(cost + config.lambda_smooth * smooth)
    opti.subject_to(opti.bounded(-config.v_max, u[0, :], config.v_max))
    opti.subject_to(opti.bounded(-config.omega_max, u[1, :], config.omega_max))
    opti.set_initial(u, 0.0)
    ipopt = {"print_level": 0, "sb": "yes", "tol": config.tol, "max_iter": config.max_iter}
    ipopt |= {"mu_strategy": "monotone", "mu_init": 1e-2}  # the library's IPOPT options
    opti.solver("ipopt", {"print_time": False, "record_time": True}, ipopt)
    try:
        sol = opti.solve()
        values, stats, ok = sol.value(u), sol.stats(), True
    except RuntimeError:  # not converged (e.g. max_iter): take the last iterate, like the library does
        values, stats, ok = opti.debug.value(u), opti.stats(), False
    commands = np.asarray(values, dtype=np.float64).reshape(2, n).T
    return commands, ok, int(stats["iter_count"]), float(stats.get("t_wall_total", float("nan")))


def baseline_retarget(waypoints: np.ndarray, dt: float, config: RetargetConfig, progress: bool = True) -> Solution:
    """The library's windowing (same window, overlap, seam handling) around :func:`_baseline_window`."""
    waypoints = np.column_stack([waypoints[:, :2], np.unwrap(waypoints[:, 2])])
    n_cmd = len(waypoints) - 1
    window = n_cmd if config.window is None else min(config.window, n_cmd)
    stride = window if window == n_cmd else window - config.overlap
    commands = np.zeros((n_cmd, 2))
    state, u_prev = waypoints[0].copy(), np.zeros(2)
    windows = converged = iterations = 0
    ipopt_s = 0.0
    start = 0
    with tqdm(total=n_cmd, desc="baseline (Opti, single shooting)", unit="step", disable=not progress) as bar:
        while start < n_cmd:
            n_real = min(window, n_cmd - start)
            last = start + window >= n_cmd
            u, ok, iters, t_ipopt = _baseline_window(
                state, u_prev, float(start > 0), waypoints[start + 1 : start + 1 + n_real], dt, config
            )
            keep = n_real if last else stride
            kept = np.clip(u[:keep], [-config.v_max, -config.omega_max], [config.v_max, config.omega_max])
            commands[start : start + keep] = kept
            state = integrate_unicycle(state, np.append(kept[:, 0], 0.0), np.append(kept[:, 1], 0.0), dt)[-1]
            u_prev = kept[-1]
            windows, converged, iterations = windows + 1, converged + ok, iterations + iters
            ipopt_s += t_ipopt
            start += keep
            bar.update(keep)
    v, omega = np.append(commands[:, 0], commands[-1, 0]), np.append(commands[:, 1], commands[-1, 1])
    poses = integrate_unicycle(waypoints[0], v, omega, dt)
    return Solution(v, omega, poses, windows, converged, iterations, ipopt_s)


class _FailedWindows(logging.Handler):
    """Reads the library's "retargeting: %d of %d windows did not converge" warning (no per-window statuses)."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.failed = 0

    def emit(self, record: logging.LogRecord) -> None:
        if "did not converge" in record.msg and isinstance(record.args, tuple) and record.args:
            self.failed += int(record.args[0])


def library_retarget(waypoints: np.ndarray, dt: float, config: RetargetConfig, progress: bool = True) -> Solution:
    """The library as shipped, counting the windows it reports as not converged."""
    logger = logging.getLogger(retarget_navigation.__module__)
    handler = _FailedWindows()
    logger.addHandler(handler)
    try:
        result = retarget_navigation(waypoints, dt, config, progress=progress)
    finally:
        logger.removeHandler(handler)
    failed = handler.failed if handler.failed or result.success else result.n_windows  # fallback: unknown -> all
    return Solution(
        result.v, result.omega, result.poses, result.n_windows, result.n_windows - failed, result.iterations
    )


# --------------------------------------------------------------------------------------------- runner
def _measure(solve, label: str, waypoints: np.ndarray, config: RetargetConfig, progress: bool) -> dict:
    dt = 1.0 / FPS
    cpu = _cpu_seconds()
    start = time.perf_counter()
    sol = solve(waypoints, dt, config, progress)
    wall = time.perf_counter() - start
    cpu = _cpu_seconds() - cpu
    duration = (len(waypoints) - 1) * dt
    unwrapped = np.column_stack([waypoints[:, :2], np.unwrap(waypoints[:, 2])])
    pos_err = np.linalg.norm(sol.poses[:, :2] - waypoints[:, :2], axis=1)
    yaw_err = wrap_angle(sol.poses[:, 2] - unwrapped[:, 2])
    bounds_ok = np.abs(sol.v).max() <= config.v_max + 1e-6 and np.abs(sol.omega).max() <= config.omega_max + 1e-6
    return {
        "case": label,
        "duration_s": duration,
        "wall_s": wall,
        "x_real_time": duration / wall,
        "cpu_s": cpu,
        "mean_pos_err_m": float(pos_err.mean()),
        "rms_yaw_err_rad": float(np.sqrt(np.mean(yaw_err**2))),
        "objective": retarget_objective(sol.poses, sol.v, sol.omega, unwrapped, config),
        "windows": sol.windows,
        "converged": sol.converged_windows,
        "iterations": sol.iterations,
        "ipopt_s": sol.ipopt_s,
        "bounds_ok": bool(bounds_ok),
    }


def _fmt_duration(seconds: float) -> str:
    return f"{seconds / 60:.1f} min" if seconds >= 120 else f"{seconds:.1f} s"


def _converged(row: dict) -> str:
    return f"{row['converged']}/{row['windows']} windows converged"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--workers",
        type=int,
        default=2,
        help="also time the library with this many worker processes (RetargetConfig.workers; default 2, 1 skips)",
    )
    parser.add_argument(
        "--baseline-seconds",
        type=float,
        default=10.0,
        help="length of the slice solved by the naive baseline and, for comparison, the library (default 10 s = one "
        "300-command window; about a minute per path family); 0 skips the baseline",
    )


def run(args: argparse.Namespace) -> dict:
    minutes = 60.0 if args.minutes is None else float(args.minutes)
    config = RetargetConfig()
    progress = not getattr(args, "quiet", False)
    log = print if progress else (lambda *a, **k: None)

    start = time.perf_counter()
    _window_solver(config.window, config, config.solver)  # built once per process; timed separately, not in the rows
    build_s = time.perf_counter() - start

    paths = {}
    log(f"[retarget] generating {minutes:g} min of each path at {FPS:g} Hz ...", file=sys.stderr, flush=True)
    paths["human"] = omnidirectional_human_path(60.0 * minutes, FPS, seed=0)
    paths["feasible"] = feasible_unicycle_path(60.0 * minutes, FPS, seed=0)[0]

    results: dict[tuple[str, str], dict] = {}
    for family, waypoints in paths.items():
        log(f"[retarget] library, {family}, {minutes:g} min", file=sys.stderr, flush=True)
        results[family, "full"] = _measure(library_retarget, f"{family}: library", waypoints, config, progress)
        if args.workers > 1:
            log(f"[retarget] library, {family}, {minutes:g} min, {args.workers} workers", file=sys.stderr, flush=True)
            label = f"{family}: library, {args.workers} workers"
            parallel = replace(config, workers=args.workers)
            results[family, "parallel"] = _measure(library_retarget, label, waypoints, parallel, progress)
        if args.baseline_seconds > 0:
            # One frame more than the slice so that the slice is exactly baseline_seconds of commands.
            n = min(len(waypoints), int(round(args.baseline_seconds * FPS)) + 1)
            sliced = waypoints[:n]
            label = f"{family}: library, first {_fmt_duration((n - 1) / FPS)}"
            results[family, "slice"] = _measure(library_retarget, label, sliced, config, False)
            log(f"[retarget] naive baseline, {family}, first {(n - 1) / FPS:g} s", file=sys.stderr, flush=True)
            label = f"{family}: BASELINE Opti/single-shoot/zero guess, first {_fmt_duration((n - 1) / FPS)}"
            results[family, "baseline"] = _measure(baseline_retarget, label, sliced, config, progress)

    rows = []
    for (family, _), row in results.items():
        base = results.get((family, "baseline"))
        ratio = f"{row['x_real_time'] / base['x_real_time']:.0f}x" if base else "n/a"
        rows.append(
            {
                "case": row["case"],
                "duration": _fmt_duration(row["duration_s"]),
                "wall s": f"{row['wall_s']:.2f}",
                "x real time": f"{row['x_real_time']:.1f}",
                "CPU s": f"{row['cpu_s']:.2f}",
                "mean pos err cm": f"{100 * row['mean_pos_err_m']:.4f}",
                "rms yaw err deg": f"{np.degrees(row['rms_yaw_err_rad']):.3f}",
                "objective": f"{row['objective']:.6g}",
                "ratio vs baseline": "1x (baseline)" if row is base else ratio,
            }
        )

    notes = [
        f"machine: {_cpu_count()} CPU cores, load average {_load():.1f} at the end (timings are wall clock); "
        f"solver={config.solver}, window={config.window}, overlap={config.overlap}, tol={config.tol:g}; "
        f"library NLP build {build_s:.2f} s once per process (excluded above)",
        "ratio vs baseline = (x real time) / (x real time of the naive baseline on the same path family's slice); "
        "CPU s = CPU time of this process and its workers: on a busy machine wall s exceeds it, and "
        "duration / CPU s is what one free core would give",
    ]
    for row in results.values():
        extra = ""
        if np.isfinite(row["ipopt_s"]):
            extra = f", {row['ipopt_s']:.1f} s of {row['wall_s']:.1f} s inside IPOPT (rest: building the NLP)"
        bounds = "bounds hold" if row["bounds_ok"] else "BOUNDS VIOLATED"
        notes.append(f"{row['case']}: {_converged(row)}, {row['iterations']} solver iterations, {bounds}{extra}")
    human, feasible = results["human", "full"], results["feasible", "full"]
    scope = _fmt_duration(human["duration_s"])
    for family, name in (("human", "human-like"), ("feasible", "feasible")):
        for kind, how in (("full", "1 process"), ("parallel", f"{args.workers} workers")):
            if (family, kind) not in results:
                continue
            row = results[family, kind]
            verdict = "PASS" if row["x_real_time"] >= TARGET_X_REAL_TIME else "MISS"
            notes.append(
                f"target >= {TARGET_X_REAL_TIME:.0f}x real time ({scope} {name} path, {how}): "
                f"{row['x_real_time']:.0f}x -> {verdict}"
            )
    verdict = "PASS" if feasible["mean_pos_err_m"] < TARGET_FEASIBLE_ERROR_M else "MISS"
    notes.append(
        f"target mean tracking error < {100 * TARGET_FEASIBLE_ERROR_M:.0f} cm ({scope} feasible path): "
        f"{100 * feasible['mean_pos_err_m']:.4f} cm -> {verdict}"
    )
    if minutes != 60.0:
        notes.append(f"NOTE: shortened run (--minutes {minutes:g}); the targets refer to one hour")
    return {
        "title": f"Navigation retargeting (Eq. 1), {minutes:g} min at {FPS:g} Hz",
        "columns": COLUMNS,
        "rows": rows,
        "notes": notes,
    }


def _cpu_seconds() -> float:
    """User + system CPU time of this process and of its finished child processes (the parallel workers)."""
    import resource

    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _load() -> float:
    import os

    try:
        return os.getloadavg()[0]
    except OSError:
        return float("nan")


def _cpu_count() -> int:
    import os

    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from run import main

    sys.exit(main(["--only", NAME, *sys.argv[1:]]))

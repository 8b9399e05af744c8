"""Navigation retargeting, paper Eq. 1: human ground-plane waypoints -> differential-drive commands.

Given waypoints ``(x_k, y_k, theta_k)`` (the ground projection of the human head), find commands
``(v_k, omega_k)`` whose unicycle roll-out tracks them:

    min  sum_k  l_pos ||p_k - p_k^d||^2 + l_yaw * 2 (1 - cos(theta_k - theta_k^d))
              + l_smooth ((v_k - v_{k-1})^2 + (omega_k - omega_{k-1})^2)
    s.t. x_{k+1} = x_k + v_k cos(theta_k) dt,  y_{k+1} = y_k + v_k sin(theta_k) dt,
         theta_{k+1} = theta_k + omega_k dt,   |v_k| <= v_max,  |omega_k| <= omega_max.

The yaw term ``2 (1 - cos e)`` equals ``wrap(e)^2`` up to fourth order (both ~ e^2 near 0) but is
smooth and 2*pi-periodic, so a path that circles several times has no jumps for the solver.

The NLP is a multiple-shooting transcription (states and commands are both decision variables,
warm-started from finite differences of the waypoints) in optimal-control stage order, solved by
CasADi's Fatrop interface (an interior-point method like IPOPT whose KKT systems are factorised by a
Riccati recursion over the stages; IPOPT is the fallback and the choice for horizons beyond
:data:`FATROP_MAX_STAGES`). Long recordings are solved in overlapping windows: each window starts from
the exact state and previous command where the last one stopped, and only its first
``window - overlap`` commands are kept. The NLP of one window size is built once per process and
reused (:func:`_window_solver`), with the time step, targets and start state as parameters. With
``workers > 1`` a long recording is cut into contiguous chunks solved by forked processes and joined
exactly by one terminal-constrained seam window each (:func:`_solve_parallel`). Returned poses are the
exact explicit-Euler roll-out of the returned commands.

Cost: the interior-point iterations a window needs grow with its length (sidesteps, where the optimum
wiggles, dominate), so the default 200-command windows with a 60-command overlap are about 1.4x as fast per
recorded second as 300-command ones, at an objective within ~0.4 % of a full-horizon solve (0.3 % for 300).
"""

from __future__ import annotations

import functools
import logging
import warnings
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from tqdm.auto import tqdm

from lerobot_emma.embodiment.base import MAX_ANGULAR_VELOCITY, MAX_LINEAR_VELOCITY
from lerobot_emma.geometry import integrate_unicycle, unicycle_step, wrap_angle

logger = logging.getLogger(__name__)

STATE = 5  # stage state z_k = (x, y, theta, v_{k-1}, omega_{k-1}): the previous command makes smoothing stage-wise
CONTROL = 2  # u_k = (v_k, omega_k)
SOLVERS = ("fatrop", "ipopt")
# CasADi's Fatrop interface costs super-linearly in the horizon (about 1 ms per iteration at 300 stages but 0.2 s
# at 3600), IPOPT/MUMPS linearly: longer windows (e.g. a full-horizon solve) go to IPOPT.
FATROP_MAX_STAGES = 600
MIN_CHUNK_WINDOWS = 8  # a parallel chunk spans at least this many windows' strides
OK_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass(frozen=True)
class RetargetConfig:
    """Weights, limits and solver settings of the retargeting problem (defaults: the paper's)."""

    lambda_pos: float = 25.0
    lambda_yaw: float = 2.0
    lambda_smooth: float = 1.0
    v_max: float = MAX_LINEAR_VELOCITY  # m/s
    omega_max: float = MAX_ANGULAR_VELOCITY  # rad/s
    # Commands per NLP; None solves the whole recording at once (exact but slow beyond ~1 min).
    window: int | None = 200
    # Commands solved past each seam and then discarded, so a window's end effects do not leak.
    overlap: int = 60
    tol: float = 1e-8
    max_iter: int = 3000  # a long pure sidestep (ill-conditioned) takes ~1500 iterations
    # "fatrop" (default; a window it does not solve is re-solved by IPOPT) or "ipopt".
    solver: str = "fatrop"
    # Processes solving contiguous chunks of a long recording at once (Linux, fork), joined exactly at the seams.
    workers: int = 1

    def __post_init__(self) -> None:
        for name in ("lambda_pos", "lambda_yaw", "lambda_smooth", "v_max", "omega_max", "tol"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"RetargetConfig.{name} must be a positive number, got {value!r}")
        if self.window is not None and (self.window < 2 or not 0 <= self.overlap < self.window):
            raise ValueError(
                f"RetargetConfig needs window >= 2 and 0 <= overlap < window, got window={self.window}, "
                f"overlap={self.overlap}"
            )
        if self.solver not in SOLVERS:
            raise ValueError(f"RetargetConfig.solver must be one of {SOLVERS}, got {self.solver!r}")
        if self.workers < 1:
            raise ValueError(f"RetargetConfig.workers must be >= 1, got {self.workers}")
        if self.max_iter < 1:
            raise ValueError(f"RetargetConfig.max_iter must be >= 1, got {self.max_iter}")


@dataclass
class RetargetResult:
    """Commands and poses of length K (the last command repeats the one before it), plus diagnostics."""

    v: np.ndarray
    omega: np.ndarray
    poses: np.ndarray
    success: bool
    status: str
    n_windows: int
    iterations: int
    objective: float
    position_error: np.ndarray = field(repr=False)
    yaw_error: np.ndarray = field(repr=False)

    @property
    def stats(self) -> dict[str, float]:
        """Tracking-error summary: metres for positions, radians for headings."""
        return {
            "mean_position_error_m": float(self.position_error.mean()),
            "max_position_error_m": float(self.position_error.max()),
            "rms_yaw_error_rad": float(np.sqrt(np.mean(self.yaw_error**2))),
            "max_yaw_error_rad": float(np.abs(self.yaw_error).max()),
            "objective": self.objective,
        }


def validate_waypoints(waypoints: np.ndarray, dt: float) -> np.ndarray:
    """Check a (K, 3) waypoint array and time step; return the waypoints as float64."""
    waypoints = np.asarray(waypoints, dtype=np.float64)
    if waypoints.ndim != 2 or waypoints.shape[1] != 3:
        raise ValueError(f"waypoints must have shape (K, 3) = (x, y, theta), got {waypoints.shape}")
    if len(waypoints) < 2:
        raise ValueError(f"retargeting needs at least 2 waypoints, got {len(waypoints)}")
    bad = ~np.isfinite(waypoints).all(axis=1)
    if bad.any():
        raise ValueError(f"waypoints contain NaN/inf at rows {np.flatnonzero(bad)[:10].tolist()}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive time step in seconds, got {dt!r}")
    return waypoints


def retarget_objective(
    poses: np.ndarray, v: np.ndarray, omega: np.ndarray, waypoints: np.ndarray, config: RetargetConfig
) -> float:
    """Eq. 1's objective for a full solution (the quantity every window size must approximately attain)."""
    pos = np.sum((poses[1:, :2] - waypoints[1:, :2]) ** 2)
    yaw = np.sum(2.0 * (1.0 - np.cos(poses[1:, 2] - waypoints[1:, 2])))
    smooth = np.sum(np.diff(v[:-1]) ** 2 + np.diff(omega[:-1]) ** 2)
    return float(config.lambda_pos * pos + config.lambda_yaw * yaw + config.lambda_smooth * smooth)


@functools.lru_cache(maxsize=8)
def _window_nlp(n: int, config: RetargetConfig) -> dict:
    """Eq. 1 for ``n`` commands as an optimal-control NLP in stage order (what Fatrop's Riccati solver needs).

    Decision vector ``[z_0, u_0, z_1, u_1, ..., z_{n-1}, u_{n-1}, z_n]``; ``z_0`` is fixed through its bounds to the
    start state and previous command, so ``(u_k - u_{k-1})^2`` becomes the stage cost ``(u_k - z_k[3:])^2``.
    Constraints: the gaps ``z_{k+1} - F(z_k, u_k)`` (explicit Euler). Parameters: ``[w_prev, dt, targets, weights]``
    where ``w_prev`` weighs the smoothness towards the previous window's last command.
    """
    z = ca.SX.sym("z", STATE, n + 1)
    u = ca.SX.sym("u", CONTROL, n)
    w_prev = ca.SX.sym("w_prev")
    dt = ca.SX.sym("dt")
    target = ca.SX.sym("target", 3, n)
    weight = ca.SX.sym("weight", 1, n)

    theta = z[2, :n]
    step = ca.vertcat(
        z[0, :n] + dt * u[0, :] * ca.cos(theta), z[1, :n] + dt * u[0, :] * ca.sin(theta), z[2, :n] + dt * u[1, :], u
    )
    gaps = z[:, 1:] - step
    reached = z[:, 1:]
    track = config.lambda_pos * ca.sum1((reached[:2, :] - target[:2, :]) ** 2) + config.lambda_yaw * 2.0 * (
        1.0 - ca.cos(reached[2, :] - target[2, :])
    )
    smooth_weight = ca.horzcat(w_prev, ca.DM.ones(1, n - 1))
    smooth = ca.sum1((u - z[3:, :n]) ** 2)
    objective = ca.sum2(weight * track) + config.lambda_smooth * ca.sum2(smooth_weight * smooth)
    stages = ca.vertcat(z[:, :n], u)
    return {
        "x": ca.veccat(stages, z[:, n]),
        "p": ca.veccat(w_prev, dt, target, weight),
        "f": objective,
        "g": ca.vec(gaps),
    }


@functools.lru_cache(maxsize=8)
def _window_solver(n: int, config: RetargetConfig, solver: str) -> ca.Function:
    """Solver for ``n`` commands, built once per process: Fatrop (structure-exploiting interior point) or IPOPT.

    Both run the same primal-dual interior-point method with a filter line search on the same NLP
    (:func:`_window_nlp`) to the same tolerance; Fatrop factorises the KKT system by a Riccati recursion over
    the stages instead of a general sparse LDL^T (MUMPS), about 3x cheaper per iteration here.
    """
    nlp = _window_nlp(n, config)
    if solver == "fatrop":
        options = {
            "print_time": False,
            "structure_detection": "auto",
            "equality": [True] * (STATE * n),
            "fatrop": {"print_level": 0, "tol": config.tol, "max_iter": config.max_iter, "mu_init": 1e-2},
        }
    else:
        options = {
            "print_time": False,
            "ipopt": {
                "print_level": 0,
                "sb": "yes",
                "tol": config.tol,
                "max_iter": config.max_iter,
                "mu_strategy": "monotone",
                "mu_init": 1e-2,
            },
        }
    return ca.nlpsol(f"retarget_window_{n}_{solver}", solver, nlp, options)


def _initial_guess(waypoints: np.ndarray, dt: float, config: RetargetConfig) -> tuple[np.ndarray, np.ndarray]:
    """States (K, 3) and commands (K-1, 2) guessed from finite differences of the waypoints.

    Positions are the waypoints themselves (multiple shooting accepts an infeasible guess). The heading
    aims halfway between the head yaw and the direction of travel (or its reverse, whichever is nearer
    the head yaw) while the human moves, and turns towards that aim no faster than ``omega_max``. Aiming
    off the head yaw breaks the symmetry of a pure sidestep, where a guess facing the head yaw has zero
    gradient and IPOPT would stop with the robot standing still; the rate limit keeps a spinning head
    from dragging the guess into a poor local minimum.
    """
    step = np.diff(waypoints[:, :2], axis=0)
    velocity = np.vstack([step[:1], 0.5 * (step[1:] + step[:-1]), step[-1:]]) / dt
    travel = np.arctan2(velocity[:, 1], velocity[:, 0])
    travel = np.where(np.abs(wrap_angle(travel - waypoints[:, 2])) > np.pi / 2, travel + np.pi, travel)
    moving = np.clip((np.linalg.norm(velocity, axis=1) - 0.05) / 0.2, 0.0, 1.0)  # 0 below 5 cm/s, 1 above 25
    aim = waypoints[:, 2] + 0.5 * moving * wrap_angle(travel - waypoints[:, 2])
    heading = np.empty(len(waypoints))
    heading[0] = waypoints[0, 2]
    max_turn = config.omega_max * dt
    for k in range(1, len(waypoints)):
        heading[k] = heading[k - 1] + np.clip(wrap_angle(aim[k] - heading[k - 1]), -max_turn, max_turn)
    v = (step[:, 0] * np.cos(heading[:-1]) + step[:, 1] * np.sin(heading[:-1])) / dt
    commands = np.column_stack([np.clip(v, -config.v_max, config.v_max), np.diff(heading) / dt])
    return np.column_stack([waypoints[:, :2], heading]), commands


def _solve_window(
    config: RetargetConfig,
    dt: float,
    state: np.ndarray,
    u_prev: np.ndarray,
    w_prev: float,
    target: np.ndarray,
    weight: np.ndarray,
    u_guess: np.ndarray,
    x_guess: np.ndarray,
    terminal: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, str, int]:
    """One window of ``n = len(target)`` commands from ``state``: ``(commands (n, 2), states (n, 3), status, iters)``.

    A window the configured solver does not solve (Fatrop's restoration can stall on a very poor guess) is solved
    again from the same guess by IPOPT; both iteration counts are reported. ``terminal`` (5,), when given, fixes
    the final state and last command (used to join two independently solved chunks exactly).
    """
    n = len(target)
    z_guess = np.column_stack([np.vstack([state, x_guess]), np.vstack([u_prev, u_guess])])
    x0 = np.concatenate([np.column_stack([z_guess[:n], u_guess]).ravel(), z_guess[n]])
    free = np.full(STATE, np.inf)
    ub = np.concatenate([np.tile(np.concatenate([free, [config.v_max, config.omega_max]]), n), free])
    lb = -ub
    lb[:STATE] = ub[:STATE] = np.concatenate([state, u_prev])
    if terminal is not None:
        lb[-STATE:] = ub[-STATE:] = terminal
    params = np.concatenate([[w_prev, dt], target.ravel(), weight])
    iterations = 0
    first = config.solver if n <= FATROP_MAX_STAGES else "ipopt"
    for name in dict.fromkeys((first, "ipopt")):
        solver = _window_solver(n, config, name)
        sol = solver(x0=x0, p=params, lbx=lb, ubx=ub, lbg=0.0, ubg=0.0)
        stats = solver.stats()
        iterations += int(stats["iter_count"])
        if stats["success"]:
            status = "Solve_Succeeded" if name == "fatrop" else stats["return_status"]
            break
        status = str(stats["return_status"]) if name == "ipopt" else f"fatrop status {stats['return_status']}"
        logger.debug("retargeting: %s did not solve a window (%s)", name, status)
    solution = np.asarray(sol["x"]).ravel()
    stages = solution[:-STATE].reshape(n, STATE + CONTROL)
    reached = np.vstack([stages[1:, :3], solution[-STATE:][None, :3]])
    return stages[:, STATE:], reached, status, iterations


def _usable_workers(workers: int) -> int:
    """``workers``, or 1 where forking is unavailable (not Linux/macOS) or not allowed (inside a daemon worker)."""
    import multiprocessing

    if workers > 1 and (
        "fork" not in multiprocessing.get_all_start_methods() or multiprocessing.current_process().daemon
    ):
        logger.info(
            "retargeting: %d workers requested but forking is unavailable here; solving in one process", workers
        )
        return 1
    return workers


def _chunks(n_cmd: int, window: int, stride: int, workers: int) -> list[tuple[int, int]]:
    """Contiguous command ranges, one per worker, each at least ``MIN_CHUNK_WINDOWS`` strides and 2 windows long."""
    count = min(workers, n_cmd // max(MIN_CHUNK_WINDOWS * stride, 2 * window)) if window < n_cmd else 1
    count = max(1, count)
    bounds = [0] + [int(round(n_cmd * j / count / stride)) * stride for j in range(1, count)] + [n_cmd]
    return list(zip(bounds[:-1], bounds[1:], strict=True))


def _solve_span(
    waypoints: np.ndarray,
    dt: float,
    config: RetargetConfig,
    window: int,
    stride: int,
    x_guess_all: np.ndarray,
    guess: np.ndarray,
    commands: np.ndarray,
    begin: int,
    end: int,
    start_state: tuple[np.ndarray, np.ndarray, float] | None,
    bar=None,
) -> tuple[list[str], int]:
    """Solve commands ``[begin, end)`` window by window into ``commands``; return ``(statuses, iterations)``.

    Windows look ahead past ``end`` like any other window (only the last window of the recording is short).
    ``start_state`` is ``(state, previous command, its smoothness weight)`` at ``begin``; None starts at the first
    waypoint, at rest.
    """
    n_cmd = len(waypoints) - 1
    if start_state is None:
        state, u_prev, w_prev = waypoints[0].copy(), np.zeros(2), 0.0
    else:
        state, u_prev, w_prev = start_state
    statuses: list[str] = []
    iterations = 0
    start = begin
    while start < end:
        n_real = min(window, n_cmd - start)
        last = start + window >= n_cmd
        target = waypoints[start + 1 : start + 1 + window]
        u0 = guess[start : start + window]
        x_guess = x_guess_all[start + 1 : start + 1 + window]
        weight = np.ones(window)
        if n_real < window:  # tail: pad with zero-weight copies, which cost nothing once commands settle
            target, u0, x_guess = (
                np.vstack([a, np.repeat(a[-1:], window - n_real, axis=0)]) for a in (target, u0, x_guess)
            )
            weight[n_real:] = 0.0
        # Keep the guess on the heading branch the solution is on (multiples of 2 pi are free).
        x_guess = x_guess + [0.0, 0.0, 2 * np.pi * np.round((state[2] - x_guess_all[start, 2]) / (2 * np.pi))]
        solved, _, status, iters = _solve_window(config, dt, state, u_prev, w_prev, target, weight, u0, x_guess)
        statuses.append(status)
        iterations += iters
        keep = min(n_real if last else stride, end - start)
        kept = solved[:keep]
        commands[start : start + keep] = kept
        # Continue from the exact roll-out of the kept commands, not the solver's (tolerance-level) states.
        state = integrate_unicycle(state, np.append(kept[:, 0], 0.0), np.append(kept[:, 1], 0.0), dt)[-1]
        u_prev, w_prev = kept[-1], 1.0
        start += keep
        if bar is not None:
            bar.update(keep)
    return statuses, iterations


def _solve_chunk(args: tuple) -> tuple[np.ndarray, list[str], int]:
    """Worker process: one chunk from a guessed start state (see :func:`_solve_parallel`)."""
    waypoints, dt, config, window, stride, x_guess_all, guess, begin, end = args
    commands = np.zeros((len(waypoints) - 1, 2))
    start_state = (np.array([*waypoints[begin, :2], x_guess_all[begin, 2]]), guess[begin - 1].copy(), 0.0)
    statuses, iterations = _solve_span(
        waypoints, dt, config, window, stride, x_guess_all, guess, commands, begin, end, start_state
    )
    return commands[begin:end], statuses, iterations


def _solve_parallel(
    waypoints: np.ndarray,
    dt: float,
    config: RetargetConfig,
    window: int,
    stride: int,
    x_guess_all: np.ndarray,
    guess: np.ndarray,
    commands: np.ndarray,
    spans: list[tuple[int, int]],
    bar=None,
) -> tuple[list[str], int]:
    """Solve chunks in parallel processes, then join them exactly, one seam window per chunk boundary.

    Chunk ``j > 0`` is solved from a guessed start (the waypoint position and guessed heading, free previous
    command). Once the chunks before it are final, the true state at its start is known: one window of commands
    from that state is solved with its final state and last command fixed to where chunk ``j`` is at that step
    (its heading shifted by a multiple of 2 pi to the true branch), so the rest of chunk ``j`` continues exactly.
    If that seam does not converge, the rest of chunk ``j`` is re-solved sequentially from the true state.
    """
    import multiprocessing

    for name in dict.fromkeys((config.solver, "ipopt")):
        _window_solver(window, config, name)  # build before forking so every worker inherits it
    jobs = [(waypoints, dt, config, window, stride, x_guess_all, guess, b, e) for b, e in spans[1:]]
    with warnings.catch_warnings():
        # NumPy's BLAS threads make every process "multi-threaded"; the forked workers only run NumPy/CasADi code.
        warnings.filterwarnings(
            "ignore", message=r".*use of fork\(\) may lead to deadlocks", category=DeprecationWarning
        )
        pool = multiprocessing.get_context("fork").Pool(len(jobs))
    with pool:
        pending = pool.map_async(_solve_chunk, jobs)
        statuses, iterations = _solve_span(
            waypoints, dt, config, window, stride, x_guess_all, guess, commands, *spans[0], None, bar
        )
        results = pending.get()
    for (begin, end), (chunk, chunk_statuses, chunk_iterations) in zip(spans[1:], results, strict=True):
        commands[begin:end] = chunk
        statuses += chunk_statuses
        iterations += chunk_iterations
        if bar is not None:
            bar.update(end - begin)
        # True state at the chunk start: the exact roll-out of everything before it.
        v, omega = np.append(commands[:begin, 0], 0.0), np.append(commands[:begin, 1], 0.0)
        state = integrate_unicycle(waypoints[0], v, omega, dt)[-1]
        u_prev = commands[begin - 1].copy()
        guessed = np.array([*waypoints[begin, :2], x_guess_all[begin, 2]])
        n = window
        planned = integrate_unicycle(guessed, chunk[:n, 0], chunk[:n, 1], dt)  # chunk poses at begin .. begin+n-1
        planned = np.vstack([planned, unicycle_step(planned[-1], chunk[n - 1, 0], chunk[n - 1, 1], dt)])
        planned[:, 2] += 2 * np.pi * np.round((state[2] - guessed[2]) / (2 * np.pi))
        terminal = np.concatenate([planned[n], chunk[n - 1]])
        target = waypoints[begin + 1 : begin + 1 + n]
        solved, _, status, iters = _solve_window(
            config, dt, state, u_prev, 1.0, target, np.ones(n), chunk[:n], planned[1:], terminal
        )
        iterations += iters
        if status in OK_STATUSES:
            statuses.append(status)
            commands[begin : begin + n] = solved
            continue
        logger.info("retargeting: seam at command %d did not converge (%s); re-solving its chunk", begin, status)
        redo, redo_iterations = _solve_span(
            waypoints, dt, config, window, stride, x_guess_all, guess, commands, begin, end, (state, u_prev, 1.0)
        )
        statuses += redo
        iterations += redo_iterations
    return statuses, iterations


def retarget_navigation(
    waypoints: np.ndarray, dt: float, config: RetargetConfig | None = None, progress: bool = False
) -> RetargetResult:
    """Retarget (K, 3) human ground-plane waypoints to unicycle commands and the poses they reach (Eq. 1).

    ``poses[0] == waypoints[0]`` and ``poses[k+1] == unicycle_step(poses[k], v[k], omega[k], dt)``; the last
    command repeats the one before it so that ``v``, ``omega`` and ``poses`` all have length K.
    """
    config = config or RetargetConfig()
    waypoints = validate_waypoints(waypoints, dt)
    # Continuous headings make the finite-difference guess sane; the objective itself is periodic.
    waypoints = np.column_stack([waypoints[:, :2], np.unwrap(waypoints[:, 2])])
    n_cmd = len(waypoints) - 1
    window = n_cmd if config.window is None else min(config.window, n_cmd)
    stride = window if window == n_cmd else window - config.overlap
    x_guess_all, guess = _initial_guess(waypoints, dt, config)

    commands = np.zeros((n_cmd, 2))
    bar = tqdm(total=n_cmd, desc="retarget", unit="step", disable=not progress or window == n_cmd)
    spans = _chunks(n_cmd, window, stride, _usable_workers(config.workers))
    if len(spans) == 1:
        statuses, iterations = _solve_span(
            waypoints, dt, config, window, stride, x_guess_all, guess, commands, 0, n_cmd, None, bar
        )
    else:
        statuses, iterations = _solve_parallel(
            waypoints, dt, config, window, stride, x_guess_all, guess, commands, spans, bar
        )
    bar.close()

    # Bounds are honoured by IPOPT up to round-off; clip so they hold exactly for every consumer.
    commands[:, 0] = np.clip(commands[:, 0], -config.v_max, config.v_max)
    commands[:, 1] = np.clip(commands[:, 1], -config.omega_max, config.omega_max)
    v = np.append(commands[:, 0], commands[-1, 0])
    omega = np.append(commands[:, 1], commands[-1, 1])
    poses = integrate_unicycle(waypoints[0], v, omega, dt)
    failed = [s for s in statuses if s not in OK_STATUSES]
    if failed:
        logger.warning("retargeting: %d of %d windows did not converge (%s)", len(failed), len(statuses), failed[0])
    return RetargetResult(
        v=v,
        omega=omega,
        poses=poses,
        success=not failed,
        status=failed[0] if failed else statuses[-1],
        n_windows=len(statuses),
        iterations=iterations,
        objective=retarget_objective(poses, v, omega, waypoints, config),
        position_error=np.linalg.norm(poses[:, :2] - waypoints[:, :2], axis=1),
        yaw_error=wrap_angle(poses[:, 2] - waypoints[:, 2]),
    )


def plot_retargeting(
    waypoints: np.ndarray, result: RetargetResult, dt: float, path: str, config: RetargetConfig | None = None
) -> str:
    """Write a PNG like paper Fig. 3: human ground path vs retargeted robot path, and v, omega with bounds."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    config = config or RetargetConfig()
    t = np.arange(len(result.v)) * dt
    fig = Figure(figsize=(13, 5.5), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.15, 1))
    ax = fig.add_subplot(grid[:, 0])
    ax.plot(waypoints[:, 0], waypoints[:, 1], color="tab:orange", lw=2, label="human (ground-projected head)")
    ax.plot(result.poses[:, 0], result.poses[:, 1], color="tab:blue", lw=1.5, ls="--", label="robot (retargeted)")
    every = max(1, len(waypoints) // 25)
    for poses, color in ((waypoints, "tab:orange"), (result.poses, "tab:blue")):
        p = poses[::every]
        ax.quiver(p[:, 0], p[:, 1], np.cos(p[:, 2]), np.sin(p[:, 2]), color=color, width=0.003, scale=14, alpha=0.8)
    ax.plot(*waypoints[0, :2], "ko", ms=6, label="start")
    ax.set(xlabel="x [m]", ylabel="y [m]", aspect="equal", title="Ground paths (arrows: heading)")
    ax.legend(loc="best", fontsize=8)
    stats = result.stats
    ax.text(
        0.01,
        0.01,
        f"mean pos err {100 * stats['mean_position_error_m']:.1f} cm, "
        f"max {100 * stats['max_position_error_m']:.1f} cm\n"
        f"rms yaw err {np.degrees(stats['rms_yaw_error_rad']):.1f} deg",
        transform=ax.transAxes,
        fontsize=8,
        va="bottom",
    )
    for row, (values, bound, label) in enumerate(
        ((result.v, config.v_max, "v [m/s]"), (result.omega, config.omega_max, "omega [rad/s]"))
    ):
        axis = fig.add_subplot(grid[row, 1])
        axis.plot(t, values, color="tab:blue")
        for b in (bound, -bound):
            axis.axhline(b, color="tab:red", ls=":", lw=1)
        axis.set(ylabel=label, ylim=(-1.15 * bound, 1.15 * bound))
        axis.grid(alpha=0.3)
    axis.set_xlabel("time [s]")
    fig.suptitle(
        f"Navigation retargeting (Eq. 1): {'converged' if result.success else 'NOT converged: ' + result.status}"
    )
    fig.savefig(path, dpi=110)
    return path

"""``lerobot-emma-retarget``: retarget a real Aria MPS trajectory to differential-drive commands (Eq. 1).

Reads ``closed_loop_trajectory.csv`` and the RGB camera calibration, samples the ego camera pose at
``--fps``, projects it onto the ground, retargets, and writes ``retarget.png`` (paper Fig. 3 style) and
``retarget_summary.json`` into ``--out``. Example::

    lerobot-emma-retarget --trajectory=mps/slam/closed_loop_trajectory.csv --out=outputs/retarget --retarget.window=300
"""

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from lerobot.configs import parser

from lerobot_emma.datasets.ego import ego_waypoints
from lerobot_emma.retarget import RetargetConfig, plot_retargeting, retarget_navigation
from lerobot_emma.scripts import console_entry


@dataclass(kw_only=True)
class RetargetCLIConfig:
    """An MPS trajectory -> retargeted base commands, a plot and a summary."""

    # MPS closed_loop_trajectory.csv.
    trajectory: Path
    # Output folder for retarget.png and retarget_summary.json.
    out: Path
    # online_calibration.jsonl or calibration.json (default: online_calibration.jsonl beside the trajectory).
    calibration: Path | None = None
    # Rate of the retargeted commands (Hz).
    fps: float = 30.0
    # Weights, limits and solver of the retargeting problem: --retarget.window, --retarget.v_max, ...
    retarget: RetargetConfig = field(default_factory=RetargetConfig)

    def __post_init__(self) -> None:
        self.trajectory, self.out = Path(self.trajectory), Path(self.out)
        if not self.fps > 0:
            raise ValueError(f"--fps must be positive, got {self.fps}")


def find_calibration(trajectory_csv: Path) -> Path:
    """The MPS ``online_calibration.jsonl`` beside the trajectory, or a clear error."""
    candidate = trajectory_csv.parent / "online_calibration.jsonl"
    if not candidate.is_file():
        raise FileNotFoundError(
            f"no online_calibration.jsonl beside {trajectory_csv}: pass --calibration (online_calibration.jsonl "
            "or calibration.json) so the heading can be taken from the RGB camera's optical axis"
        )
    return candidate


@parser.wrap()
def main(cfg: RetargetCLIConfig) -> dict:
    """Retarget ``cfg.trajectory``, write the plot and the summary; returns the summary."""
    calibration = cfg.calibration or find_calibration(cfg.trajectory)
    times_us, waypoints = ego_waypoints(cfg.trajectory, calibration, cfg.fps)
    dt = 1.0 / cfg.fps
    start = time.perf_counter()
    result = retarget_navigation(waypoints, dt, cfg.retarget, progress=True)
    elapsed = time.perf_counter() - start

    cfg.out.mkdir(parents=True, exist_ok=True)
    png = plot_retargeting(waypoints, result, dt, str(cfg.out / "retarget.png"), cfg.retarget)
    path_length = float(np.sum(np.linalg.norm(np.diff(waypoints[:, :2], axis=0), axis=1)))
    summary = {
        "trajectory": str(cfg.trajectory),
        "frames": len(waypoints),
        "duration_s": float((times_us[-1] - times_us[0]) / 1e6),
        "human_path_length_m": path_length,
        "solver_success": result.success,
        "solver_status": result.status,
        "windows": result.n_windows,
        "solver_iterations": result.iterations,
        "solve_time_s": elapsed,
        "max_abs_v": float(np.abs(result.v).max()),
        "max_abs_omega": float(np.abs(result.omega).max()),
        **result.stats,
    }
    (cfg.out / "retarget_summary.json").write_text(json.dumps(summary, indent=2))
    print(
        f"retargeted {summary['frames']} frames ({summary['duration_s']:.1f} s, {path_length:.2f} m walked) in "
        f"{elapsed:.2f} s: mean position error {100 * result.stats['mean_position_error_m']:.2f} cm, "
        f"rms yaw error {np.degrees(result.stats['rms_yaw_error_rad']):.1f} deg -> {png}"
    )
    return summary


cli = console_entry(main)

if __name__ == "__main__":
    cli()

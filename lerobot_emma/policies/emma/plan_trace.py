"""Trace EMMA's plans inside ``lerobot-eval``: what every re-plan saw and decided, as JSON lines and a figure.

    python -m lerobot_emma.policies.emma.plan_trace --trace=trace.jsonl --policy.path=... --env.type=emma ...

Every argument but ``--trace`` goes to ``lerobot-eval`` unchanged. Each line holds one re-plan of sample 0 (run
with ``--eval.batch_size=1``): the episode and re-plan index, the base pose (odometry, x y heading), P(navigation)
of steps 1, 10 and 20 of the chunk, the navigation head's base poses at those steps (in the base frame at t), the
newest and oldest waypoints of the history (ego frame at t), and the mean (v, omega) of the executed steps.
The figure beside it (the same name, ``.png``) plots the base path coloured by P(navigation) and the commands over
time: where a policy stops, turns or drives off shows at a glance, and which head decided it in the numbers.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from lerobot_emma import schema

from .modeling_emma import EmmaPolicy, navigation_poses
from .processor_emma import DECODE_MEAN, DECODE_STD, WAYPOINT_MEAN, WAYPOINT_STD

TRACE_STEPS = (0, 9, 19)  # chunk steps reported (0-based)


def trace_row(policy: EmmaPolicy, batch: dict[str, Tensor], pred: dict[str, Tensor], commands: Tensor) -> dict:
    """What one re-plan of sample 0 saw and decided (see the module docstring): its preprocessed ``batch``, the heads'
    raw outputs ``pred`` and the (B, K, 16) command chunk."""
    mean, std = batch[DECODE_MEAN].float(), batch[DECODE_STD].float()
    nav = navigation_poses(pred["nav"].float(), mean, std, policy.config.navigation_target, policy.config.fps)
    waypoints = batch[schema.OBS_WAYPOINTS].float() * batch[WAYPOINT_STD] + batch[WAYPOINT_MEAN]
    executed = commands[0, : policy.config.n_action_steps, 14:].float().mean(dim=0)
    steps = [k for k in TRACE_STEPS if k < policy.config.chunk_size]
    return {
        "base_pose": batch[schema.OBS_BASE_POSE][0].tolist(),
        "p_nav": torch.sigmoid(pred["phase"][0, steps].float()).tolist(),
        "nav": nav[0, steps].tolist(),
        "waypoint_newest": waypoints[0, :3].tolist(),
        "waypoint_oldest": waypoints[0, -3:].tolist(),
        "command_mean": executed.tolist(),
    }


class PlanTracer:
    """While active (``with PlanTracer(path) as tracer``), every ``EmmaPolicy`` re-plan adds a :func:`trace_row` to
    ``tracer.rows`` and, as it happens, a line to ``path`` (a trace cut short by a kill keeps every re-plan before it).
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.rows: list[dict] = []
        self._episode = 0
        self._replan = 0
        self._heads: tuple[dict[str, Tensor], dict[str, Tensor]] | None = None  # the re-plan's (batch, outputs)
        self._originals = (EmmaPolicy.predict_action_chunk, EmmaPolicy.reset, EmmaPolicy.head_outputs)

    def __enter__(self) -> PlanTracer:
        predict, reset, head_outputs = self._originals
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.path.write_text("")
        tracer = self

        def kept_head_outputs(policy: EmmaPolicy, batch: dict[str, Tensor]) -> dict[str, Tensor]:
            tracer._heads = (batch, head_outputs(policy, batch))
            return tracer._heads[1]

        def traced_predict(policy: EmmaPolicy, batch: dict[str, Tensor]) -> Tensor:
            commands = predict(policy, batch)
            seen, pred = tracer._heads
            row = {"episode": tracer._episode, "replan": tracer._replan, **trace_row(policy, seen, pred, commands)}
            tracer.rows.append(row)
            with tracer.path.open("a") as f:
                f.write(json.dumps(row) + "\n")
            tracer._replan += 1
            return commands

        def traced_reset(policy: EmmaPolicy) -> None:
            reset(policy)
            if tracer._replan:  # the policy also resets when it is built: count episodes that planned
                tracer._episode += 1
            tracer._replan = 0

        EmmaPolicy.predict_action_chunk = traced_predict  # type: ignore[method-assign]
        EmmaPolicy.reset = traced_reset  # type: ignore[method-assign]
        EmmaPolicy.head_outputs = kept_head_outputs  # type: ignore[method-assign]
        return self

    def __exit__(self, *exc: object) -> None:
        predict, reset, head_outputs = self._originals
        EmmaPolicy.predict_action_chunk = predict  # type: ignore[method-assign]
        EmmaPolicy.reset = reset  # type: ignore[method-assign]
        EmmaPolicy.head_outputs = head_outputs  # type: ignore[method-assign]


def plot_trace(rows: list[dict], path: Path) -> None:
    """Base path coloured by P(navigation) of the current step, and the executed (v, omega), per episode."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    episodes = sorted({row["episode"] for row in rows})
    fig, axes = plt.subplots(len(episodes) or 1, 2, figsize=(10, 4 * max(1, len(episodes))), squeeze=False)
    for (path_ax, cmd_ax), episode in zip(axes, episodes, strict=False):
        ep = [row for row in rows if row["episode"] == episode]
        pose = np.array([row["base_pose"] for row in ep])
        p_nav = np.array([row["p_nav"][0] for row in ep])
        points = path_ax.scatter(pose[:, 0], pose[:, 1], c=p_nav, cmap="coolwarm", vmin=0, vmax=1, s=12)
        path_ax.plot(pose[:, 0], pose[:, 1], color="0.7", lw=0.8, zorder=0)
        path_ax.set(title=f"episode {episode}: base path (odometry)", xlabel="x (m)", ylabel="y (m)")
        path_ax.set_aspect("equal", adjustable="datalim")
        fig.colorbar(points, ax=path_ax, label="P(navigation), current step")
        command = np.array([row["command_mean"] for row in ep])
        cmd_ax.plot(command[:, 0], label="v (m/s)")
        cmd_ax.plot(command[:, 1], label="omega (rad/s)")
        cmd_ax.plot(p_nav, label="P(navigation)", color="k", lw=0.8)
        cmd_ax.set(title="executed base command per re-plan", xlabel="re-plan")
        cmd_ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> Path:
    """Run ``lerobot-eval`` with the tracer installed; returns the trace's path."""
    args = list(sys.argv[1:] if argv is None else argv)
    traces = [a for a in args if a.startswith("--trace=")]
    if len(traces) != 1:
        raise SystemExit("plan_trace: give exactly one --trace=PATH.jsonl (the other arguments go to lerobot-eval)")
    path = Path(traces[0].removeprefix("--trace="))
    from lerobot.scripts.lerobot_eval import main as lerobot_eval_main

    argv_before, sys.argv = sys.argv, ["lerobot-eval", *(a for a in args if a not in traces)]
    try:
        with PlanTracer(path) as tracer:
            lerobot_eval_main()
    finally:
        sys.argv = argv_before
    plot_trace(tracer.rows, path.with_suffix(".png"))
    print(f"plan_trace: {len(tracer.rows)} re-plans into {path} and {path.with_suffix('.png')}")
    return path


if __name__ == "__main__":
    main()

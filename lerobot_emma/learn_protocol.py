"""The rules of ``make demo SCALE=learn``: seed lists, which demonstrations are kept, which checkpoint is tested.

Seeds (one scene layout per seed; every list disjoint from every other, checked by :class:`SeedPlan`):

==============================  ===================================  =====================================
data                            seeds                                 command
==============================  ===================================  =====================================
simulated-person recordings     ``[0, N_h)``                          ``lerobot-emma-record-human --seed=0``
static robot demonstrations     ``[1000, 1000 + N_r)``                the sim recorder, ``--robot.seed=1000``
mobile robot demonstrations     ``[3000, 3000 + N_m)`` (control)      the sim recorder, ``--robot.seed=3000``
held-out human recordings       ``[500, 500 + N_o)``                  ``lerobot-emma-record-human --seed=500``
held-out static demonstrations  ``[2000, 2000 + N_o)``                the sim recorder, ``--robot.seed=2000``
validation                      ``[5000, 5000 + n_val)``, n_val <= 10  ``lerobot-eval --seed=5000``
test                            ``[9000, 9050)``                      ``lerobot-eval --seed=9000``
==============================  ===================================  =====================================

``lerobot-eval --seed=S --eval.n_episodes=n --eval.batch_size=1`` runs episode ``i`` on seed ``S + i``
(``lerobot_eval.eval_policy``: ``start_seed + batch_ix * num_envs``; ``EmmaEnv.reset(seed)`` samples the layout
from ``numpy.random.default_rng(seed)``). Note that lerobot-eval's default ``--seed`` is 1000: always pass it.

The held-out demonstrations are never trained on: they measure each head's open-loop chunk error
(:mod:`lerobot_emma.policies.emma.open_loop`). Only demonstrations the scripted expert completed are converted
(standard practice for imitation data: a dropped glass is not a behaviour to imitate). Checkpoints are chosen on
the validation seeds only (:data:`CHECKPOINT_RULE`), together with an inference setting where a configuration
has candidates (:data:`INFERENCE_CANDIDATES`), and the chosen pair is evaluated once on the test seeds.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import combinations

HUMAN_SEED = 0
STATIC_SEED = 1000
MOBILE_SEED = 3000
HELD_OUT_HUMAN_SEED = 500
HELD_OUT_STATIC_SEED = 2000
VALIDATION_SEED = 5000
MAX_VALIDATION_SEEDS = 10
TEST_SEED = 9000
TEST_SEEDS = 50

CHECKPOINT_RULE = (
    "highest full-task success on the validation seeds over every checkpoint and candidate inference setting; "
    "ties broken by the mean number of stages reached, then by the later training step, then by the default "
    "setting"
)

# Inference settings each configuration's checkpoints are validated with, besides its own config (the first).
# EMMA: whether a predicted navigation phase latches until the navigation head's chunk comes to rest
# (``--policy.navigation_latch``; run 12's phase head predicted navigation for one chunk after the pick, then
# manipulation at every re-plan with the glass in hand). Its base leaves a manipulation phase by the CPU preset's
# ``phase_switch=wait``: the paper's ramp turned run 8's base during the reach, and ``wait`` was chosen over it on
# validation in runs 9 to 12. The expert's acceleration limits, a candidate in runs 10 to 12, were chosen once (run
# 10: 21/50 picks, run 9 without them 20/50) and tied ``wait`` alone on validation after that. Whether the arms finish
# their motion before the base moves (``--policy.arm_settle_speed``): run 13's phase head predicted navigation while
# the arm was still lifting the glass (its joints head moving it at 0.57 rad/s, 0.24 once at the carry pose, on
# validation seed 5000), so the arm held out over the table while the base turned into it.
_SETTLE = "--policy.arm_settle_speed=0.3"
INFERENCE_CANDIDATES: dict[str, tuple[tuple[str, ...], ...]] = {
    "emma": ((), ("--policy.navigation_latch=true",), (_SETTLE,), ("--policy.navigation_latch=true", _SETTLE)),
    "control": ((),),
}


@dataclass(frozen=True)
class SeedPlan:
    """The seed range of every data source and evaluation split; construction fails when two overlap."""

    human: range
    static: range
    mobile: range
    validation: range
    test: range
    held_out_human: range = range(0)
    held_out_static: range = range(0)

    def __post_init__(self) -> None:
        if len(self.validation) > MAX_VALIDATION_SEEDS:
            raise ValueError(f"at most {MAX_VALIDATION_SEEDS} validation seeds, got {len(self.validation)}")
        for (a, ra), (b, rb) in combinations(self.ranges().items(), 2):
            if ra and rb and ra.start < rb.stop and rb.start < ra.stop:
                raise ValueError(
                    f"{a} seeds [{ra.start}, {ra.stop}) overlap {b} seeds [{rb.start}, {rb.stop}): lower the counts"
                )

    @classmethod
    def for_counts(
        cls, human: int, static: int, mobile: int, validation: int, test: int, held_out: int = 0
    ) -> SeedPlan:
        """The learn protocol's ranges for these counts (each from its fixed first seed)."""
        return cls(
            human=range(HUMAN_SEED, HUMAN_SEED + human),
            static=range(STATIC_SEED, STATIC_SEED + static),
            mobile=range(MOBILE_SEED, MOBILE_SEED + mobile),
            validation=range(VALIDATION_SEED, VALIDATION_SEED + validation),
            test=range(TEST_SEED, TEST_SEED + test),
            held_out_human=range(HELD_OUT_HUMAN_SEED, HELD_OUT_HUMAN_SEED + held_out),
            held_out_static=range(HELD_OUT_STATIC_SEED, HELD_OUT_STATIC_SEED + held_out),
        )

    def ranges(self) -> dict[str, range]:
        """Name -> range, in table order."""
        return {
            "human": self.human,
            "static": self.static,
            "mobile": self.mobile,
            "validation": self.validation,
            "test": self.test,
            "held_out_human": self.held_out_human,
            "held_out_static": self.held_out_static,
        }

    def as_dict(self) -> dict[str, dict[str, int]]:
        """JSON form: first seed, end (exclusive) and count of every range."""
        return {k: {"start": r.start, "stop": r.stop, "count": len(r)} for k, r in self.ranges().items()}


def successful_episodes(outcomes: Sequence[Mapping]) -> list[int]:
    """Episode indices of the demonstrations the expert completed (``success`` in the recorder's outcomes)."""
    return [int(o["episode_index"]) for o in outcomes if o["success"]]


@dataclass(frozen=True)
class CheckpointScore:
    """Validation result of one saved checkpoint under one inference setting."""

    step: int
    successes: int  # full-task successes on the validation seeds
    trials: int
    mean_stages: float  # mean number of subtask stages reached
    eval_flags: tuple[str, ...] = ()  # the setting's lerobot-eval flags; () is the checkpoint's own config

    @property
    def rate(self) -> float:
        return self.successes / self.trials


def choose_checkpoint(scores: Sequence[CheckpointScore]) -> CheckpointScore:
    """The checkpoint :data:`CHECKPOINT_RULE` picks."""
    if not scores:
        raise ValueError("no checkpoint was evaluated on the validation seeds")
    if len({s.trials for s in scores}) != 1:
        raise ValueError(f"checkpoints were validated on different numbers of seeds: {[s.trials for s in scores]}")
    return max(scores, key=lambda s: (s.successes, s.mean_stages, s.step, not s.eval_flags))

"""The paper's experiments (Sec. V) as configs of ``lerobot-emma-experiment``: what data each variant trains on,
how it is trained and evaluated, and which pairs are compared with which of the paper's numbers.

A protocol is an :class:`ExperimentConfig` registered under its name (``--experiment.type=h1_handover``); its
fields are the paper's data budgets (minutes of human or mobile robot demonstration, static robot episodes), each
overridable on the command line. The :class:`ExperimentScale` (``--scale=paper|cpu|tiny``) sets training and
evaluation for every variant alike and shrinks every minutes budget by one stated factor.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass

import draccus

from lerobot_emma.pipeline import VARIED_PERSON_ARGS

# The Mobile ALOHA baseline's training flags (paper Sec. V): no phase modulation, its navigation action the base
# velocity the robot measured (its mobile demonstrations are converted with ``--convert.base_velocity=odometry``).
# With the CPU preset its navigation pass has no yaw augmentation (that turns pose targets; it has no human samples to
# turn anyway), so it reads the ego image's full width where EMMA's reads the central 44 of 64 columns.
MOBILE_ALOHA_FLAGS = ("--policy.use_phase_modulation=false", "--policy.navigation_target=velocity")
NO_PHASE_FLAGS = ("--policy.use_phase_modulation=false",)
# Training recipes by name: a training run is named by its recipe and its data, so that two variants (of the same
# or of another protocol in the same --out) with the same recipe and data share one training run.
RECIPES: dict[str, tuple[str, ...]] = {
    "emma": (),
    "mobile_aloha": MOBILE_ALOHA_FLAGS,
    "emma_unified": NO_PHASE_FLAGS,  # push chair: EMMA without phase switching (arm and base move together)
}
KINDS = ("human", "static", "mobile")  # data sources: simulated-person recordings, static / mobile robot episodes


@dataclass(frozen=True)
class Source:
    """Demonstrations of one kind in one task: ``amount`` minutes (human, mobile) or episodes (static), at paper
    scale; ``retarget=False`` converts human recordings with the raw head motion as navigation labels."""

    kind: str
    amount: float
    task: str
    retarget: bool = True

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"source kind must be one of {KINDS}, got {self.kind!r}")
        if self.amount <= 0:
            raise ValueError(f"{self.kind} source: the amount must be > 0, got {self.amount}")
        if not self.retarget and self.kind != "human":
            raise ValueError(f"retarget=False applies to human recordings only, not {self.kind}")

    @property
    def unit(self) -> str:
        return "episodes" if self.kind == "static" else "minutes"


@dataclass(frozen=True)
class Variant:
    """One row of a protocol: trained with ``recipe`` on ``sources`` and tested on ``eval_task``, or (with
    ``checkpoint_of``) the chosen checkpoint of another variant tested under ``eval_flags`` (an inference ablation)."""

    name: str
    sources: tuple[Source, ...] = ()
    recipe: str = "emma"
    eval_task: str | None = None  # default: the protocol's task
    checkpoint_of: str | None = None
    eval_flags: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.recipe not in RECIPES:
            raise ValueError(f"variant {self.name}: recipe must be one of {sorted(RECIPES)}, got {self.recipe!r}")
        if (self.checkpoint_of is None) == (not self.sources):
            raise ValueError(f"variant {self.name}: give either sources to train on or checkpoint_of, not both")


@dataclass(frozen=True)
class Comparison:
    """Variant ``a`` against ``b`` on the same test seeds, beside the paper's full-task success of each."""

    a: str
    b: str
    paper_a: float | None = None
    paper_b: float | None = None


@dataclass(frozen=True)
class ExperimentScale:
    """Training and evaluation every variant of a protocol shares, and the factor on its minutes budgets."""

    minutes_factor: float  # every minutes budget (human, mobile) is the paper's times this
    static_factor: float  # and every static episode count (rounded up)
    steps: int
    batch_size: int
    checkpoints: int  # saved per training run, each validated
    validation_trials: int
    test_trials: int
    eval_episode_length: int  # control steps per trial (the paper's 2-minute limit is 3600 at 30 fps)
    policy_args: tuple[str, ...]
    image_size: int  # cameras of the recordings, datasets and evaluation env
    workers: int  # processes of the recorders and converters
    resize: int | None = None  # store the training datasets as images of this height (the policy's input; CPU)
    lossless_video: bool = False
    # Robot recordings end this long after their task (or static segment) is done, at the task's trial limit at the
    # latest: what the expert does after a handover, retreating to where it started, is not a behaviour to imitate.
    stop_after_done_s: float = 0.5
    static_joint_noise_rad: float = 0.0  # DART noise on the static demonstrations
    round_episodes: int = 10  # episodes recorded per round until a source's budget is met
    human_sim_args: tuple[str, ...] = ()  # --sim.* flags of the simulated person (how its recordings vary)

    def budget(self, source: Source) -> float:
        """``source``'s amount at this scale (static episodes rounded up)."""
        if source.kind == "static":
            return float(math.ceil(source.amount * self.static_factor))
        return source.amount * self.minutes_factor


_SMALL = ("--policy.dim_model=64", "--policy.n_layers=1", "--policy.dim_feedforward=128", "--policy.image_size=32")
_SMALL += ("--policy.backbone_stages=1", "--policy.chunk_size=8", "--policy.n_action_steps=4")
SCALES: dict[str, ExperimentScale] = {
    # The paper's: full budgets, 50 test trials, 2-minute trials, the default policy at 224 px (a GPU's work).
    "paper": ExperimentScale(
        *(1.0, 1.0, 30_000, 32, 5, 10, 50, 3600, (), 224, 8),
        round_episodes=20,
        human_sim_args=VARIED_PERSON_ARGS,
    ),
    # This 2-core machine: a quarter of every minutes budget, the paper's static episodes, and the learn protocol's
    # settings (CPU preset at 64 px, lossless video decoded to images, DART noise 0.015 rad, the demonstrations varied).
    "cpu": ExperimentScale(
        *(0.25, 1.0, 6000, 32, 3, 5, 30, 1200, ("--policy.preset=cpu",), 64, 2),
        resize=64,  # the CPU preset's image_size
        lossless_video=True,
        static_joint_noise_rad=0.015,
        human_sim_args=VARIED_PERSON_ARGS,
    ),
    # The tests': one demonstration per source, 2 training steps, one validation and one test trial.
    "tiny": ExperimentScale(
        *(0.004, 0.02, 2, 2, 1, 1, 1, 30, _SMALL, 64, 1),
        round_episodes=1,
    ),
}


@dataclass
class ExperimentConfig(draccus.ChoiceRegistry, abc.ABC):
    """A protocol of the paper's Sec. V: its variants and comparisons, from its data budgets."""

    task: str = "handover_wine"  # the task every variant is trained for and tested on (envs/tasks.py)
    static_episodes: int = 50  # the static robot demonstrations every variant shares (paper scale)

    @property
    def type(self) -> str:
        return self.get_choice_name(self.__class__)

    @abc.abstractmethod
    def variants(self) -> list[Variant]:
        """The variants, trained ones before the inference ablations that reuse their checkpoints."""

    def comparisons(self) -> list[Comparison]:
        return []

    def static(self) -> Source:
        return Source("static", self.static_episodes, self.task)


@ExperimentConfig.register_subclass("h1_handover")
@dataclass
class H1Config(ExperimentConfig):
    """H1: EMMA (static demos + human minutes) against Mobile ALOHA (the same static demos + the same minutes of
    mobile teleoperation, its measured base velocity, no phase modulation). Paper, handover_wine: 82% vs 52%."""

    minutes: float = 60.0  # human minutes (EMMA) = mobile teleoperation minutes (Mobile ALOHA), paper scale
    paper_emma: float | None = 0.82  # the paper's full-task success, beside the measured one
    paper_mobile_aloha: float | None = 0.52

    def variants(self) -> list[Variant]:
        return [
            Variant("emma", (Source("human", self.minutes, self.task), self.static())),
            Variant("mobile_aloha", (self.static(), Source("mobile", self.minutes, self.task)), "mobile_aloha"),
        ]

    def comparisons(self) -> list[Comparison]:
        return [Comparison("emma", "mobile_aloha", self.paper_emma, self.paper_mobile_aloha)]


@ExperimentConfig.register_subclass("h1_table_service")
@dataclass
class H1TableServiceConfig(H1Config):
    """H1 on table_service (the paper: comparable success, no significant difference; no number in the text)."""

    task: str = "table_service"
    paper_emma: float | None = None
    paper_mobile_aloha: float | None = None


@ExperimentConfig.register_subclass("h1_grocery")
@dataclass
class H1GroceryConfig(H1Config):
    """H1 on grocery_shopping (the paper: EMMA significantly better, p < 0.05; no number in the text)."""

    task: str = "grocery_shopping"
    paper_emma: float | None = None
    paper_mobile_aloha: float | None = None


@ExperimentConfig.register_subclass("h2_ablations")
@dataclass
class H2Config(ExperimentConfig):
    """H2 on handover_wine: EMMA against w/o retargeting (raw human head motion as navigation labels; the paper: 30
    points lower) and w/o phase identification (EMMA's checkpoint without phase modulation; the paper: 0%)."""

    minutes: float = 60.0  # human minutes of every variant, paper scale

    def variants(self) -> list[Variant]:
        human = Source("human", self.minutes, self.task)
        raw = Source("human", self.minutes, self.task, retarget=False)
        return [
            Variant("emma", (human, self.static())),
            Variant("no_retarget", (raw, self.static())),
            Variant("no_phase", checkpoint_of="emma", eval_flags=NO_PHASE_FLAGS),
        ]

    def comparisons(self) -> list[Comparison]:
        return [Comparison("emma", "no_retarget", 0.82, 0.52), Comparison("emma", "no_phase", 0.82, 0.0)]


@ExperimentConfig.register_subclass("h3_scaling")
@dataclass
class H3Config(ExperimentConfig):
    """H3: fixed static demos, human minutes (EMMA) against mobile teleoperation minutes (Mobile ALOHA) at four
    points. Paper: EMMA 0.36 -> 0.82, Mobile ALOHA 0.26 -> 0.52 from 15 to 60 minutes (the ends in the text)."""

    points: tuple[float, ...] = (15.0, 30.0, 45.0, 60.0)  # minutes of human / mobile teleoperation data, paper scale

    def variants(self) -> list[Variant]:
        rows = []
        for minutes in self.points:
            rows.append(Variant(f"emma_{minutes:g}min", (Source("human", minutes, self.task), self.static())))
            mobile = (self.static(), Source("mobile", minutes, self.task))
            rows.append(Variant(f"mobile_aloha_{minutes:g}min", mobile, "mobile_aloha"))
        return rows

    def comparisons(self) -> list[Comparison]:
        paper = {15.0: (0.36, 0.26), 60.0: (0.82, 0.52)}
        return [
            Comparison(f"emma_{m:g}min", f"mobile_aloha_{m:g}min", *paper.get(m, (None, None))) for m in self.points
        ]


@ExperimentConfig.register_subclass("unseen_scene")
@dataclass
class UnseenSceneConfig(ExperimentConfig):
    """EMMA trained on H1's data plus human minutes in handover_wine_scene_gen (the person anywhere in 5 m x 2 m; no
    robot data from it), against H1's Mobile ALOHA, both tested in the new scene. Paper: 54% vs unable to grasp."""

    minutes: float = 60.0  # H1's minutes (human for EMMA, mobile teleoperation for Mobile ALOHA), paper scale
    scene_minutes: float = 30.0  # EMMA's human minutes in the new scene
    scene_task: str = "handover_wine_scene_gen"  # the new scene, where both are tested

    def variants(self) -> list[Variant]:
        human = Source("human", self.minutes, self.task)
        scene = Source("human", self.scene_minutes, self.scene_task)
        mobile = (self.static(), Source("mobile", self.minutes, self.task))
        return [
            Variant("emma", (human, scene, self.static()), eval_task=self.scene_task),
            Variant("mobile_aloha", mobile, "mobile_aloha", eval_task=self.scene_task),
        ]

    def comparisons(self) -> list[Comparison]:
        return [Comparison("emma", "mobile_aloha", 0.54, 0.0)]


@ExperimentConfig.register_subclass("push_chair")
@dataclass
class PushChairConfig(ExperimentConfig):
    """Push chair, without phase switching: EMMA on mobile robot + human minutes against Mobile ALOHA on mobile
    robot minutes only (paper: 10 + 20 against 30 minutes, comparable). No static demonstrations."""

    task: str = "push_chair"
    robot_minutes: float = 10.0  # EMMA's mobile robot minutes, paper scale
    human_minutes: float = 20.0  # EMMA's human minutes
    baseline_minutes: float = 30.0  # Mobile ALOHA's mobile robot minutes

    def variants(self) -> list[Variant]:
        emma = (Source("mobile", self.robot_minutes, self.task), Source("human", self.human_minutes, self.task))
        baseline = (Source("mobile", self.baseline_minutes, self.task),)
        return [Variant("emma", emma, "emma_unified"), Variant("mobile_aloha", baseline, "mobile_aloha")]

    def comparisons(self) -> list[Comparison]:
        return [Comparison("emma", "mobile_aloha")]

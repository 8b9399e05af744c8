"""Unsupervised phase identification (EMMA, Sec. IV-C, Alg. 1); phase-aware control is :mod:`.phase_control`.

Labels: ``0`` = manipulation, ``1`` = navigation (the paper's convention, ``phi_i = pdf_i < tau_pdf``).

Pipeline of :func:`identify_phases` (Alg. 1 plus the paper's ``tau_duration``):

1. Speeds. Head and each hand's position track are smoothed with a centred, NaN-aware moving average of
   ``smooth_window`` frames (default 5 = 0.17 s at 30 Hz; Aria hand tracking jitters by a few mm, which a
   raw 1/30 s finite difference turns into ~0.3 m/s of fake speed). Speeds are the norm of the central
   difference of the smoothed positions over ``dt = 1 / fps`` (one-sided at the ends and next to tracking
   gaps).
2. Hand speed = max over the hands tracked at that frame (``hand_reduce="max"``, default: manipulation is
   often one-handed and a mean would halve the ratio of the active hand), or their mean. Frames where no
   hand is tracked have an undefined ratio and are never candidates.
3. ``r = v_hand / (v_head + eps)``; candidates ``M = {r > tau_ratio and v_head < tau_head}``. ``eps``
   (default 0.05 m/s) is a speed floor, not just a zero guard: with the head still, the hands must move
   faster than ``tau_ratio * eps = 0.1 m/s`` -- above the residual tracking-noise speed -- to count.
4. A ``GaussianMixture`` with ``n_components`` components is fitted to the candidates' head positions
   (3-D, world frame): the manipulation zones (tables, shelves). Components wider than ``max_zone_std``
   (0.5 m) are not zones and are dropped (addition to Alg. 1, against spurious, scattered candidates).
5. Every frame whose head position has mixture density (over the zones) ``> tau_pdf`` is manipulation (0),
   else navigation. Default ``tau_pdf`` is derived from the fitted model, so it is scale-free: the density
   on the 0.99 chi-square Mahalanobis ellipsoid of the components (see :func:`gmm_density_threshold`).
6. Runs shorter than ``tau_duration`` frames are relabelled (see :func:`enforce_min_duration`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.special import logsumexp
from scipy.stats import chi2, multivariate_normal
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture

MANIPULATION = 0
NAVIGATION = 1

__all__ = [
    "MANIPULATION",
    "NAVIGATION",
    "PhaseConfig",
    "PhaseDiagnostics",
    "enforce_min_duration",
    "gmm_density_threshold",
    "identify_phases",
    "identify_phases_with_diagnostics",
    "mean_over_frames",
    "plot_phases",
    "zone_log_density",
]


@dataclass(frozen=True)
class PhaseConfig:
    """Thresholds of Alg. 1. Paper values: ``tau_ratio=2.0``, ``tau_head=0.4`` m/s, ``tau_duration=30``, K=2.

    ``tau_pdf``: absolute density threshold (m^-3) overriding the default. When ``None`` the threshold is the
    density at Mahalanobis radius ``sqrt(chi2.ppf(pdf_quantile, 3))`` of the fitted components (scale-free).
    ``min_candidates_per_component``: the GMM gets ``min(n_components, n_candidates // this)`` components;
    with zero components possible (too few candidates) every frame is navigation.
    ``reg_covar``: added to covariance diagonals (m^2); 1e-4 = a 1 cm floor on a zone's standard deviation.
    ``max_zone_std``: components whose largest standard deviation (m) exceeds this are not manipulation zones
    and are dropped from the density (spurious candidates, e.g. hands sweeping while turning on the spot,
    scattered over the room; with K=2 they otherwise merge into one room-sized "zone"). ``None`` disables.
    """

    tau_ratio: float = 2.0
    tau_head: float = 0.4
    tau_duration: int = 30
    n_components: int = 2
    eps: float = 0.05
    smooth_window: int = 5
    hand_reduce: str = "max"
    tau_pdf: float | None = None
    pdf_quantile: float = 0.99
    covariance_type: str = "full"
    reg_covar: float = 1e-4
    max_zone_std: float | None = 0.5
    min_candidates_per_component: int = 5
    seed: int = 0

    def __post_init__(self) -> None:
        def positive(name: str) -> None:
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"PhaseConfig.{name} must be a finite number > 0, got {value!r}")

        for name in ("tau_ratio", "tau_head", "eps", "reg_covar"):
            positive(name)
        for name in ("tau_duration", "n_components", "smooth_window", "min_candidates_per_component"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise ValueError(f"PhaseConfig.{name} must be an integer >= 1, got {value!r}")
        if self.smooth_window % 2 == 0:
            raise ValueError(f"PhaseConfig.smooth_window must be odd (centred window), got {self.smooth_window}")
        if self.hand_reduce not in ("max", "mean"):
            raise ValueError(f"PhaseConfig.hand_reduce must be 'max' or 'mean', got {self.hand_reduce!r}")
        if self.tau_pdf is not None:
            positive("tau_pdf")
        if self.max_zone_std is not None:
            positive("max_zone_std")
        if not 0.0 < self.pdf_quantile < 1.0:
            raise ValueError(f"PhaseConfig.pdf_quantile must be in (0, 1), got {self.pdf_quantile!r}")
        if self.covariance_type not in ("full", "tied", "diag", "spherical"):
            raise ValueError(f"PhaseConfig.covariance_type {self.covariance_type!r} is not a sklearn type")


@dataclass
class PhaseDiagnostics:
    """Intermediate quantities of :func:`identify_phases_with_diagnostics` (for plots, CLIs, debugging).

    Per-frame arrays have length N. ``v_hand`` / ``ratio`` are NaN where no hand is tracked. ``gmm`` is
    ``None`` (and ``tau_pdf`` / ``log_density`` NaN) when there were too few candidates to fit one.
    ``zones`` (bool per fitted component) marks the components kept as manipulation zones (``max_zone_std``);
    ``log_density`` is the log mixture density over those zones.
    ``raw_labels`` are the density labels before the minimum-duration filter.
    """

    labels: np.ndarray
    raw_labels: np.ndarray
    v_head: np.ndarray
    v_hand: np.ndarray
    ratio: np.ndarray
    candidates: np.ndarray
    log_density: np.ndarray
    gmm: GaussianMixture | None
    zones: np.ndarray
    tau_pdf: float
    log_tau_pdf: float
    n_components_fit: int
    fps: float
    config: PhaseConfig

    @property
    def times(self) -> np.ndarray:
        """Frame times in seconds (frame 0 at t = 0)."""
        return np.arange(len(self.labels)) / self.fps


# ----------------------------------------------------------------------------------------------- speeds
def _smooth(x: np.ndarray, window: int) -> np.ndarray:
    """Centred NaN-aware moving average along axis 0; frames NaN on input stay NaN (gaps are not filled)."""
    if window == 1:
        return x.copy()
    valid = np.all(np.isfinite(x), axis=-1)
    filled = np.where(valid[:, None], x, 0.0)
    kernel = np.ones(window)
    n, half = x.shape[0], window // 2

    def box(v: np.ndarray) -> np.ndarray:  # centred box sum, also for N < window
        return np.convolve(v, kernel, mode="full")[half : half + n]

    sums = np.stack([box(filled[:, d]) for d in range(x.shape[1])], axis=1)
    counts = box(valid.astype(float))
    out = np.full_like(x, np.nan, dtype=float)
    out[valid] = sums[valid] / counts[valid, None]
    return out


def _speed(pos: np.ndarray, dt: float) -> np.ndarray:
    """Speed (N,) from central differences; one-sided next to ends/gaps; NaN where no neighbour is valid."""
    fwd = np.full_like(pos, np.nan)
    bwd = np.full_like(pos, np.nan)
    fwd[:-1] = (pos[1:] - pos[:-1]) / dt
    bwd[1:] = (pos[1:] - pos[:-1]) / dt
    fwd_ok = np.all(np.isfinite(fwd), axis=-1)
    bwd_ok = np.all(np.isfinite(bwd), axis=-1)
    vel = np.full_like(pos, np.nan)
    both = fwd_ok & bwd_ok
    vel[both] = 0.5 * (fwd[both] + bwd[both])
    only_f = fwd_ok & ~bwd_ok
    vel[only_f] = fwd[only_f]
    only_b = bwd_ok & ~fwd_ok
    vel[only_b] = bwd[only_b]
    return np.linalg.norm(vel, axis=-1)


# ------------------------------------------------------------------------------------------- validation
def _validate_inputs(head: np.ndarray, hands: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    head = np.asarray(head, dtype=float)
    hands = np.asarray(hands, dtype=float)
    if head.ndim != 2 or head.shape[1] != 3:
        raise ValueError(f"head_positions must have shape (N, 3), got {head.shape}")
    n = head.shape[0]
    if n < 2:
        raise ValueError(f"need at least 2 frames to compute speeds, got N={n}")
    if hands.shape != (n, 2, 3):
        raise ValueError(f"hand_positions must have shape (N, 2, 3) = ({n}, 2, 3) (left, right), got {hands.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(head), axis=1))
    if bad.size:
        shown = ", ".join(str(i) for i in bad[:5]) + (", ..." if bad.size > 5 else "")
        raise ValueError(
            f"head_positions must be finite; {bad.size} frame(s) are NaN/inf, first at frame {bad[0]} "
            f"(frames {shown}); interpolate or drop them before phase identification"
        )
    try:
        fps_ok = float(fps) > 0 and np.isfinite(float(fps))
    except (TypeError, ValueError):
        fps_ok = False
    if not fps_ok:
        raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
    return head, hands


# -------------------------------------------------------------------------------------------------- GMM
def gmm_density_threshold(gmm: GaussianMixture, quantile: float = 0.99, keep: np.ndarray | None = None) -> float:
    """Log of the default ``tau_pdf``: ``min_k log(w_k N_k(x_k))`` on component k's ``quantile`` ellipsoid.

    ``x_k`` is any point at squared Mahalanobis distance ``chi2.ppf(quantile, d)`` from component k's mean,
    which encloses ``quantile`` of that Gaussian's mass. Because the mixture density is at least
    ``w_k N_k(x)``, every point inside any component's ellipsoid passes ``pdf > tau_pdf``. Derived from the
    fit, the threshold scales with the zones (no absolute m^-3 constant to tune per dataset). ``keep``
    (bool per component) restricts the minimum to the retained manipulation zones.
    """
    d = gmm.means_.shape[1]
    r2 = float(chi2.ppf(quantile, d))
    _, logdets = np.linalg.slogdet(_full_covariances(gmm))
    log_peak = np.log(gmm.weights_) - 0.5 * d * np.log(2.0 * np.pi) - 0.5 * logdets
    if keep is not None:
        log_peak = log_peak[np.asarray(keep, dtype=bool)]
    return float(np.min(log_peak - 0.5 * r2))


def zone_log_density(gmm: GaussianMixture, x: np.ndarray, keep: np.ndarray | None = None) -> np.ndarray:
    """``log sum_k w_k N_k(x)`` over the retained components ``keep`` (all: equals ``gmm.score_samples``)."""
    covs = _full_covariances(gmm)
    keep = np.ones(len(covs), dtype=bool) if keep is None else np.asarray(keep, dtype=bool)
    terms = [
        np.log(gmm.weights_[k]) + multivariate_normal(gmm.means_[k], covs[k], allow_singular=True).logpdf(x)
        for k in np.flatnonzero(keep)
    ]
    return logsumexp(np.stack(terms, axis=-1), axis=-1).reshape(len(x))


def _full_covariances(gmm: GaussianMixture) -> np.ndarray:
    """Covariances as (K, d, d) whatever ``covariance_type``."""
    k, d = gmm.means_.shape
    cov = gmm.covariances_
    if gmm.covariance_type == "full":
        return np.asarray(cov)
    if gmm.covariance_type == "tied":
        return np.broadcast_to(cov, (k, d, d)).copy()
    if gmm.covariance_type == "diag":
        return np.stack([np.diag(c) for c in cov])
    return np.stack([np.eye(d) * c for c in cov])  # spherical


# ------------------------------------------------------------------------------------------- durations
def enforce_min_duration(labels: np.ndarray, min_len: int) -> np.ndarray:
    """Relabel runs shorter than ``min_len`` frames so that none remains (binary labels).

    Rule: repeatedly take the shortest remaining run shorter than ``min_len`` and give it the label of its
    neighbours -- with two labels both neighbours share the same label, so the run merges with them. Runs at
    the start/end of the recording follow the same rule with their single neighbour; on equal length
    interior runs go first (edge runs are truncated by the recording), then the earliest.
    Afterwards every run is ``>= min_len`` frames, unless the whole recording is shorter than ``min_len``
    (a single run, left as is). Shortest-first keeps the result independent of scanning direction.
    """
    import heapq

    labels = np.asarray(labels).astype(int)
    n = labels.size
    if n == 0 or min_len <= 1:
        return labels.copy()
    change = np.flatnonzero(np.diff(labels)) + 1
    starts = np.concatenate([[0], change])
    lengths = np.diff(np.concatenate([starts, [n]]))
    run_labels = labels[starts].copy()
    r = starts.size
    prev = np.arange(r) - 1
    nxt = np.arange(r) + 1
    nxt[-1] = -1
    alive = np.ones(r, dtype=bool)
    lengths = lengths.astype(int)

    def key(i: int) -> tuple[int, int, int, int]:
        return int(lengths[i]), int(prev[i] < 0 or nxt[i] < 0), int(starts[i]), int(i)

    heap = [key(i) for i in range(r) if lengths[i] < min_len]
    heapq.heapify(heap)
    n_alive = r
    while heap and n_alive > 1:
        length, _, start, i = heapq.heappop(heap)
        if not alive[i] or lengths[i] != length or starts[i] != start or length >= min_len:
            continue
        p, q = prev[i], nxt[i]
        # merge i (and its neighbours, which carry the other label) into one run owned by `keep`
        keep = p if p >= 0 else q
        run_labels[i] = run_labels[keep]
        members = [m for m in (p, i, q) if m >= 0]
        new_start = min(starts[m] for m in members)
        new_len = sum(lengths[m] for m in members)
        first, last = members[0], members[-1]
        for m in members:
            if m != keep:
                alive[m] = False
                n_alive -= 1
        starts[keep], lengths[keep] = new_start, new_len
        prev[keep] = prev[first]
        nxt[keep] = nxt[last]
        if prev[keep] >= 0:
            nxt[prev[keep]] = keep
        if nxt[keep] >= 0:
            prev[nxt[keep]] = keep
        if new_len < min_len:
            heapq.heappush(heap, key(keep))
    out = np.empty(n, dtype=int)
    for i in np.flatnonzero(alive):
        out[starts[i] : starts[i] + lengths[i]] = run_labels[i]
    return out


# ------------------------------------------------------------------------------------------ main entry
def identify_phases_with_diagnostics(
    head_positions: np.ndarray,
    hand_positions: np.ndarray,
    fps: float,
    config: PhaseConfig | None = None,
) -> PhaseDiagnostics:
    """Alg. 1 with its intermediates. See the module docstring for each step and :func:`identify_phases`.

    Edge cases: no hand tracked in any frame -> all navigation plus a ``UserWarning`` (likely a data
    problem); fewer candidates than ``min_candidates_per_component`` -> no GMM, all navigation (e.g. a
    walk-only recording); otherwise ``min(K, n_candidates // min_candidates_per_component)`` components,
    of which those wider than ``max_zone_std`` are dropped (none left -> all navigation).
    A recording where the person only stands and manipulates yields one candidate cluster covering the
    whole track -> all manipulation.
    """
    cfg = config or PhaseConfig()
    head, hands = _validate_inputs(head_positions, hand_positions, fps)
    n = head.shape[0]
    dt = 1.0 / float(fps)

    v_head = _speed(_smooth(head, cfg.smooth_window), dt)
    hand_speeds = np.stack([_speed(_smooth(hands[:, h], cfg.smooth_window), dt) for h in range(2)], axis=1)
    tracked = np.isfinite(hand_speeds)
    any_tracked = tracked.any(axis=1)
    v_hand = np.full(n, np.nan)
    if any_tracked.any():
        reduce = np.nanmax if cfg.hand_reduce == "max" else np.nanmean
        v_hand[any_tracked] = reduce(hand_speeds[any_tracked], axis=1)
    ratio = v_hand / (v_head + cfg.eps)
    candidates = any_tracked & (np.nan_to_num(ratio, nan=-np.inf) > cfg.tau_ratio) & (v_head < cfg.tau_head)

    if not np.all(np.isfinite(hands), axis=2).any():
        warnings.warn(
            "identify_phases: no hand is tracked in any frame; the hand/head speed ratio is undefined, "
            "labelling all frames navigation",
            UserWarning,
            stacklevel=2,
        )

    n_cand = int(candidates.sum())
    k_fit = min(cfg.n_components, n_cand // cfg.min_candidates_per_component)
    gmm: GaussianMixture | None = None
    zones = np.zeros(0, dtype=bool)
    log_density = np.full(n, np.nan)
    log_tau = float("nan")
    if k_fit == 0:
        raw = np.full(n, NAVIGATION, dtype=int)
    else:
        gmm = GaussianMixture(
            n_components=k_fit,
            covariance_type=cfg.covariance_type,
            reg_covar=cfg.reg_covar,
            random_state=cfg.seed,
            n_init=1,
        )
        with warnings.catch_warnings():
            # near-identical candidate positions (a perfectly still head) can trip sklearn's convergence check
            warnings.simplefilter("ignore", category=ConvergenceWarning)
            gmm.fit(head[candidates])
        zones = np.ones(k_fit, dtype=bool)
        if cfg.max_zone_std is not None:
            max_std = np.sqrt(np.linalg.eigvalsh(_full_covariances(gmm))[:, -1])
            zones = max_std <= cfg.max_zone_std
        if zones.any():
            log_density = zone_log_density(gmm, head, zones)
            if cfg.tau_pdf is not None:
                log_tau = float(np.log(cfg.tau_pdf))
            else:
                log_tau = gmm_density_threshold(gmm, cfg.pdf_quantile, zones)
            raw = np.where(log_density > log_tau, MANIPULATION, NAVIGATION).astype(int)
        else:
            raw = np.full(n, NAVIGATION, dtype=int)

    labels = enforce_min_duration(raw, cfg.tau_duration)
    return PhaseDiagnostics(
        labels=labels,
        raw_labels=raw,
        v_head=v_head,
        v_hand=v_hand,
        ratio=ratio,
        candidates=candidates,
        log_density=log_density,
        gmm=gmm,
        zones=zones,
        tau_pdf=float(np.exp(log_tau)) if np.isfinite(log_tau) else float("nan"),
        log_tau_pdf=log_tau,
        n_components_fit=k_fit,
        fps=float(fps),
        config=cfg,
    )


def identify_phases(
    head_positions: np.ndarray,
    hand_positions: np.ndarray,
    fps: float,
    config: PhaseConfig | None = None,
) -> np.ndarray:
    """Per-frame phase labels (N,) int: 0 = manipulation, 1 = navigation (EMMA Alg. 1 + tau_duration).

    ``head_positions`` (N, 3) and ``hand_positions`` (N, 2, 3) (left, right) are world-frame metres; a hand
    that is not tracked is NaN (whole hand or stretches of frames). Raises ``ValueError`` for wrong shapes,
    non-finite head positions (naming the first bad frame), ``fps <= 0`` or ``N < 2``.
    """
    return identify_phases_with_diagnostics(head_positions, hand_positions, fps, config).labels


# ---------------------------------------------------------------------------------------------- metric
def mean_over_frames(pred: np.ndarray, truth: np.ndarray) -> float:
    """MoF (the paper's metric): fraction of frames whose predicted label equals the ground truth."""
    pred = np.asarray(pred).ravel()
    truth = np.asarray(truth).ravel()
    if pred.shape != truth.shape:
        raise ValueError(f"pred and truth must have the same length, got {pred.size} and {truth.size}")
    if pred.size == 0:
        raise ValueError("mean_over_frames needs at least one frame")
    return float(np.mean(pred == truth))


# ------------------------------------------------------------------------------------------------ plot
def plot_phases(
    times: np.ndarray,
    labels: np.ndarray,
    head_speed: np.ndarray,
    hand_speed: np.ndarray,
    path: str | Path,
    truth: np.ndarray | None = None,
    *,
    config: PhaseConfig | None = None,
    candidates: np.ndarray | None = None,
    title: str | None = None,
) -> Path:
    """Write a PNG: speeds with ``tau_head``, the ratio with ``tau_ratio``, and phase bands (+ truth).

    Manipulation is shaded orange, navigation blue. Pass ``candidates`` (from :class:`PhaseDiagnostics`) to
    mark Alg. 1's set M. Renders with the Agg canvas (no pyplot); never opens a window. Returns the path written.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    cfg = config or PhaseConfig()
    times = np.asarray(times, dtype=float)
    labels = np.asarray(labels).astype(int)
    head_speed = np.asarray(head_speed, dtype=float)
    hand_speed = np.asarray(hand_speed, dtype=float)
    n = times.size
    for name, arr in (("labels", labels), ("head_speed", head_speed), ("hand_speed", hand_speed)):
        if arr.shape != (n,):
            raise ValueError(f"{name} must have shape ({n},) like times, got {arr.shape}")
    if truth is not None:
        truth = np.asarray(truth).astype(int)
        if truth.shape != (n,):
            raise ValueError(f"truth must have shape ({n},) like times, got {truth.shape}")
    colors = {MANIPULATION: "tab:orange", NAVIGATION: "tab:blue"}
    edges = np.concatenate([times, [times[-1] + (times[-1] - times[-2] if n > 1 else 1.0)]])

    def bands(ax, lab: np.ndarray, y0: float = 0.0, y1: float = 1.0, alpha: float = 0.25) -> None:
        change = np.flatnonzero(np.diff(lab)) + 1
        starts = np.concatenate([[0], change])
        ends = np.concatenate([change, [n]])
        for s, e in zip(starts, ends, strict=True):
            ax.axvspan(edges[s], edges[e], ymin=y0, ymax=y1, color=colors[int(lab[s])], alpha=alpha, lw=0)

    fig = Figure(figsize=(12, 7))
    FigureCanvasAgg(fig)  # Agg canvas attached directly: no pyplot state, never opens a window
    axes = fig.subplots(3, 1, sharex=True, height_ratios=[3, 2, 1])
    ax = axes[0]
    bands(ax, labels, alpha=0.15)
    ax.plot(times, head_speed, color="k", lw=1.0, label="head speed")
    ax.plot(times, hand_speed, color="tab:green", lw=0.8, label="hand speed")
    ax.axhline(cfg.tau_head, color="r", ls="--", lw=1.0, label=f"tau_head = {cfg.tau_head:g} m/s")
    if candidates is not None:
        cand = np.asarray(candidates, dtype=bool)
        ax.plot(times[cand], np.zeros(cand.sum()), "|", color="m", ms=8, label="candidates M")
    ax.set_ylabel("speed [m/s]")
    ax.legend(loc="upper right", fontsize=8, ncol=4)
    ax.set_title(title or "Phase identification (orange = manipulation, blue = navigation)")

    ax = axes[1]
    bands(ax, labels, alpha=0.15)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = hand_speed / (head_speed + cfg.eps)
    ax.semilogy(times, ratio, color="tab:purple", lw=0.8, label="v_hand / (v_head + eps)")
    ax.axhline(cfg.tau_ratio, color="r", ls="--", lw=1.0, label=f"tau_ratio = {cfg.tau_ratio:g}")
    ax.set_ylabel("ratio")
    ax.legend(loc="upper right", fontsize=8)

    ax = axes[2]
    if truth is None:
        bands(ax, labels, alpha=0.8)
        ax.set_yticks([0.5], ["predicted"])
    else:
        bands(ax, labels, 0.5, 1.0, alpha=0.8)
        bands(ax, truth, 0.0, 0.5, alpha=0.8)
        ax.set_yticks([0.25, 0.75], [f"truth (MoF {mean_over_frames(labels, truth):.3f})", "predicted"])
    ax.set_ylim(0, 1)
    ax.set_xlabel("time [s]")
    ax.legend(
        handles=[
            Patch(color=colors[MANIPULATION], label="manipulation (0)"),
            Patch(color=colors[NAVIGATION], label="navigation (1)"),
        ],
        loc="upper right",
        fontsize=8,
        ncol=2,
    )
    ax.set_xlim(edges[0], edges[-1])
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    return path

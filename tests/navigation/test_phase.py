"""Tests for lerobot_emma.phase (EMMA Sec. IV-C, Alg. 1) against synthetic recordings with known phases."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.stats import chi2, multivariate_normal

from lerobot_emma.phase import (
    MANIPULATION,
    NAVIGATION,
    PhaseConfig,
    enforce_min_duration,
    identify_phases,
    identify_phases_with_diagnostics,
    mean_over_frames,
    plot_phases,
    zone_log_density,
)
from lerobot_emma.phase_control import arm_hold_mask, arms_moving, modulate_navigation

FPS = 30.0


# ------------------------------------------------------------------------------ synthetic recordings
def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _walk(p0: np.ndarray, p1: np.ndarray, vmax: float, ramp_s: float, fps: float):
    """Straight walk p0 -> p1 with smooth speed ramps; returns xy (T, 2), w = v / vmax (T,), direction."""
    dist = float(np.linalg.norm(p1 - p0))
    duration = dist / vmax + ramp_s  # each smoothstep ramp covers ramp_s / 2 at vmax
    t = np.arange(int(round(duration * fps))) / fps
    w = _smoothstep(t / ramp_s) * _smoothstep((duration - t) / ramp_s)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) / fps)])
    s = s / s[-1] * dist
    direction = (p1 - p0) / dist
    return p0 + s[:, None] * direction, w, float(np.arctan2(direction[1], direction[0]))


def synth_recording(
    plan: list[tuple],
    fps: float = FPS,
    seed: int = 0,
    hand_noise: float = 0.005,
    head_noise: float = 0.001,
    vmax: float = 1.0,
    ramp_s: float = 0.6,
):
    """Person wearing Aria glasses: ``plan`` items ``("manip", seconds, (x, y), yaw)`` / ``("walk", (x, y))``.

    Manipulation: head at the standing spot with sway (~1.5 cm, < 0.1 m/s), hands reaching in front of the
    body (right 0.3-0.6 m/s, left slower). Walking: ~1 m/s with smooth 0.6 s speed ramps, head bob, hands
    swinging with the body; heading and arm posture blend between table-facing and walking during ramps.
    Ground truth: walk frames (ramps included) are navigation, the rest manipulation.
    Returns head (N, 3), hands (N, 2, 3) (left, right), truth (N,).
    """
    rng = np.random.default_rng(seed)
    xy, yaw, w, truth = [], [], [], []
    pos, face = None, 0.0
    for idx, item in enumerate(plan):
        if item[0] == "manip":
            _, secs, where, face = item
            pos = np.asarray(where, dtype=float)
            n = int(round(secs * fps))
            xy.append(np.repeat(pos[None], n, 0))
            yaw.append(np.full(n, face))
            w.append(np.zeros(n))
            truth.append(np.full(n, MANIPULATION))
        else:
            _, target = item
            target = np.asarray(target, dtype=float)
            path, ww, heading = _walk(pos, target, vmax, ramp_s, fps)
            half = np.arange(len(ww)) < len(ww) // 2
            # turn from the table we leave to the walking direction, then to face the next spot's table
            next_face = next((it[3] for it in plan[idx + 1 :] if it[0] == "manip"), heading)
            start = face + ww * (np.angle(np.exp(1j * (heading - face))))
            end = next_face + ww * (np.angle(np.exp(1j * (heading - next_face))))
            yaw.append(np.where(half, start, end))
            xy.append(path)
            w.append(ww)
            truth.append(np.full(len(ww), NAVIGATION))
            pos, face = target, next_face
    xy, yaw, w, truth = map(np.concatenate, (xy, yaw, w, truth))
    n = len(w)
    t = np.arange(n) / fps
    ph = rng.uniform(0, 2 * np.pi, size=12)

    # head: standing spot + sway when still, bob / lateral sway when walking
    fwd = np.stack([np.cos(yaw), np.sin(yaw)], 1)
    left = np.stack([-np.sin(yaw), np.cos(yaw)], 1)
    sway = 0.015 * np.stack(
        [
            np.sin(2 * np.pi * 0.3 * t + ph[0]),
            np.sin(2 * np.pi * 0.23 * t + ph[1]),
            0.5 * np.sin(2 * np.pi * 0.4 * t + ph[2]),
        ],
        1,
    )
    head = np.concatenate([xy, np.full((n, 1), 1.6)], 1) + (1 - w)[:, None] * sway
    head[:, :2] += (w * 0.02 * np.sin(2 * np.pi * 1.0 * t))[:, None] * left
    head[:, 2] += w * 0.02 * np.sin(2 * np.pi * 2.0 * t)

    hands = np.empty((n, 2, 3))
    for h, side in ((0, 1.0), (1, -1.0)):  # left, right
        a = 1.0 if h == 1 else 0.5  # right hand does most of the work
        f = 0.9 if h == 1 else 0.6
        manip = np.stack(
            [
                0.45 + a * 0.08 * np.sin(2 * np.pi * f * t + ph[3 + h]),
                side * 0.2 + a * 0.06 * np.sin(2 * np.pi * 1.3 * f * t + ph[5 + h]),
                -0.3 + a * 0.04 * np.sin(2 * np.pi * 0.7 * f * t + ph[7 + h]),
            ],
            1,
        )
        swing = side * 0.12 * np.sin(2 * np.pi * 0.9 * t)
        walk = np.stack([0.05 + swing, np.full(n, side * 0.25), np.full(n, -0.75)], 1)
        off = (1 - w)[:, None] * manip + w[:, None] * walk
        hands[:, h, :2] = head[:, :2] + off[:, :1] * fwd + off[:, 1:2] * left
        hands[:, h, 2] = head[:, 2] + off[:, 2]
    head = head + rng.normal(0, head_noise, head.shape)
    hands = hands + rng.normal(0, hand_noise, hands.shape)
    return head, hands, truth


A, B = (0.0, 0.0), (3.0, 0.0)
TABLE_SERVICE = [
    ("manip", 8, A, np.pi / 2),
    ("walk", B),
    ("manip", 8, B, np.pi / 2),
    ("walk", A),
    ("manip", 6, A, np.pi / 2),
    ("walk", B),
    ("manip", 8, B, np.pi / 2),
]


def _runs(labels: np.ndarray) -> list[tuple[int, int, int]]:
    change = np.flatnonzero(np.diff(labels)) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [len(labels)]])
    return [(int(s), int(e - s), int(labels[s])) for s, e in zip(starts, ends, strict=True)]


# --------------------------------------------------------------------------------------- generator
def test_generator_matches_its_spec():
    head, hands, truth = synth_recording(TABLE_SERVICE)
    d = identify_phases_with_diagnostics(head, hands, FPS)
    manip, nav = truth == MANIPULATION, truth == NAVIGATION
    assert np.percentile(d.v_head[manip], 99) < 0.1
    cruise = nav & (d.v_head > 0.9)
    assert cruise.sum() > 0.5 * nav.sum()
    assert np.median(d.v_head[cruise]) == pytest.approx(1.0, abs=0.1)
    assert 0.3 < np.median(d.v_hand[manip]) < 0.6


# ------------------------------------------------------------------------------------ identify_phases
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_table_service_mof(seed):
    head, hands, truth = synth_recording(TABLE_SERVICE, seed=seed)
    labels = identify_phases(head, hands, FPS)
    assert labels.dtype.kind == "i" and labels.shape == truth.shape
    assert set(np.unique(labels)) <= {0, 1}
    assert mean_over_frames(labels, truth) >= 0.92


def test_diagnostics_are_consistent():
    head, hands, truth = synth_recording(TABLE_SERVICE)
    d = identify_phases_with_diagnostics(head, hands, FPS)
    np.testing.assert_array_equal(d.labels, identify_phases(head, hands, FPS))
    assert d.gmm is not None and d.n_components_fit == 2
    means = np.sort(d.gmm.means_[:, 0])  # one zone per table
    np.testing.assert_allclose(means, [A[0], B[0]], atol=0.1)
    assert d.tau_pdf > 0 and np.isclose(np.log(d.tau_pdf), d.log_tau_pdf)
    np.testing.assert_array_equal(d.raw_labels, np.where(d.log_density > d.log_tau_pdf, 0, 1))
    assert not d.candidates[d.v_head >= 0.4].any()
    assert np.all(d.ratio[d.candidates] > 2.0)
    assert d.times[1] == pytest.approx(1 / FPS)


def test_default_tau_pdf_is_the_chi2_ellipsoid_density():
    head, hands, _ = synth_recording(TABLE_SERVICE)
    d = identify_phases_with_diagnostics(head, hands, FPS)
    np.testing.assert_allclose(zone_log_density(d.gmm, head), d.gmm.score_samples(head), rtol=1e-9)
    r = np.sqrt(chi2.ppf(0.99, 3))
    on_ellipsoid = []
    for k in range(d.gmm.n_components):  # point on each component's 99% ellipsoid, along its major axis
        vals, vecs = np.linalg.eigh(d.gmm.covariances_[k])
        x = d.gmm.means_[k] + r * np.sqrt(vals[-1]) * vecs[:, -1]
        w_n = np.log(d.gmm.weights_[k]) + multivariate_normal(d.gmm.means_[k], d.gmm.covariances_[k]).logpdf(x)
        on_ellipsoid.append(w_n)
    assert d.log_tau_pdf == pytest.approx(min(on_ellipsoid))
    # scale-free: the same recording in centimetres gives the same labels
    cm = identify_phases(
        head * 100, hands * 100, FPS, PhaseConfig(tau_head=40.0, eps=5.0, reg_covar=1.0, max_zone_std=50.0)
    )
    np.testing.assert_array_equal(cm, d.labels)


def test_wide_components_are_not_zones():
    plan = [("manip", 0.0, A, 0.0)] + [("walk", p) for p in [B, (3.0, 3.0), A, B, A, (0.0, 3.0), A]]
    head, hands, _ = synth_recording(plan)
    d = identify_phases_with_diagnostics(head, hands, FPS)
    assert d.candidates.sum() > 50  # turning on the spot sweeps the hands: spurious candidates at corners
    assert d.zones.shape == (d.n_components_fit,) and not d.zones.all()
    loose = identify_phases(head, hands, FPS, PhaseConfig(max_zone_std=None))
    assert np.mean(loose == MANIPULATION) > np.mean(d.labels == MANIPULATION)


def test_absolute_tau_pdf_override():
    head, hands, truth = synth_recording(TABLE_SERVICE)
    default = identify_phases_with_diagnostics(head, hands, FPS)
    low = identify_phases_with_diagnostics(head, hands, FPS, PhaseConfig(tau_pdf=1e-6 * default.tau_pdf))
    assert low.tau_pdf == pytest.approx(1e-6 * default.tau_pdf)
    np.testing.assert_array_equal(low.raw_labels, np.where(low.log_density > np.log(low.tau_pdf), 0, 1))
    assert (low.raw_labels == MANIPULATION).sum() > (default.raw_labels == MANIPULATION).sum()
    huge = identify_phases(head, hands, FPS, PhaseConfig(tau_pdf=1e12))
    assert np.all(huge == NAVIGATION)


def test_minimum_segment_duration_holds():
    head, hands, truth = synth_recording(TABLE_SERVICE, seed=3, hand_noise=0.015)
    for cfg in (PhaseConfig(), PhaseConfig(tau_duration=45)):
        d = identify_phases_with_diagnostics(head, hands, FPS, cfg)
        runs = _runs(d.labels)
        assert all(length >= cfg.tau_duration for _, length, _ in runs), runs
    assert mean_over_frames(d.labels, truth) >= 0.9


def test_all_hands_untracked_is_all_navigation_with_warning():
    head, hands, _ = synth_recording(TABLE_SERVICE)
    with pytest.warns(UserWarning, match="no hand is tracked"):
        labels = identify_phases(head, np.full_like(hands, np.nan), FPS)
    assert np.all(labels == NAVIGATION)


def test_partially_untracked_hands_still_work():
    head, hands, truth = synth_recording(TABLE_SERVICE, seed=4)
    rng = np.random.default_rng(0)
    hands = hands.copy()
    hands[:, 0] = np.nan  # left hand never tracked
    n = len(truth)
    for _ in range(25):  # right hand drops out in stretches of 5-40 frames (~25% of frames)
        s = rng.integers(0, n - 40)
        hands[s : s + rng.integers(5, 40), 1] = np.nan
    hands[rng.random(n) < 0.05, 1, 2] = np.nan  # plus isolated single-coordinate glitches
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        d = identify_phases_with_diagnostics(head, hands, FPS)
    no_hand = ~np.all(np.isfinite(hands[:, 1]), axis=1)
    assert not d.candidates[no_hand].any()
    assert np.all(np.isnan(d.ratio[no_hand]))
    assert mean_over_frames(d.labels, truth) >= 0.92


def test_walk_only_is_navigation():
    plan = [("manip", 0.0, A, 0.0)] + [("walk", p) for p in [B, (3.0, 3.0), A, B, A, (0.0, 3.0), A]]
    head, hands, truth = synth_recording(plan)
    assert np.all(truth == NAVIGATION)
    labels = identify_phases(head, hands, FPS)
    assert np.mean(labels == NAVIGATION) >= 0.95


def test_stand_only_is_manipulation():
    head, hands, truth = synth_recording([("manip", 40, A, np.pi / 2)])
    labels = identify_phases(head, hands, FPS)
    assert np.mean(labels == MANIPULATION) >= 0.95


def test_still_person_with_still_hands_is_not_a_candidate():
    """With the head still, hand tracking noise alone (5 mm) must not pass the ratio test (eps floor)."""
    rng = np.random.default_rng(0)
    n = 300
    head = np.array([1.0, 2.0, 1.6]) + rng.normal(0, 0.001, (n, 3))
    hands = np.array([[0.4, 0.2, -0.3], [0.4, -0.2, -0.3]]) + head[:, None] + rng.normal(0, 0.005, (n, 2, 3))
    d = identify_phases_with_diagnostics(head, hands, FPS)
    assert d.candidates.mean() < 0.05
    assert np.all(d.labels == NAVIGATION)


def test_few_candidates_fit_fewer_components():
    head, hands, _ = synth_recording(TABLE_SERVICE)
    base = identify_phases_with_diagnostics(head, hands, FPS)
    n_cand = int(base.candidates.sum())
    cfg = PhaseConfig(min_candidates_per_component=n_cand // 2 + 1)
    one = identify_phases_with_diagnostics(head, hands, FPS, cfg)
    assert one.n_components_fit == 1 and one.gmm.n_components == 1
    none = identify_phases_with_diagnostics(head, hands, FPS, PhaseConfig(min_candidates_per_component=n_cand + 1))
    assert none.gmm is None and none.n_components_fit == 0 and np.isnan(none.tau_pdf)
    assert np.all(none.labels == NAVIGATION)


def test_deterministic():
    head, hands, _ = synth_recording(TABLE_SERVICE)
    np.testing.assert_array_equal(identify_phases(head, hands, FPS), identify_phases(head, hands, FPS))


def test_two_frames_minimum():
    head = np.array([[0.0, 0.0, 1.6], [0.03, 0.0, 1.6]])
    hands = np.zeros((2, 2, 3))
    labels = identify_phases(head, hands, FPS)
    assert labels.shape == (2,)


@pytest.mark.parametrize(
    "head, hands, fps, match",
    [
        (np.zeros((10, 2)), np.zeros((10, 2, 3)), 30, r"head_positions must have shape \(N, 3\)"),
        (np.zeros((10, 3)), np.zeros((10, 3)), 30, r"hand_positions must have shape \(N, 2, 3\)"),
        (np.zeros((10, 3)), np.zeros((9, 2, 3)), 30, r"hand_positions must have shape"),
        (np.zeros((1, 3)), np.zeros((1, 2, 3)), 30, r"at least 2 frames"),
        (np.zeros((10, 3)), np.zeros((10, 2, 3)), 0, r"fps must be a finite number > 0"),
        (np.zeros((10, 3)), np.zeros((10, 2, 3)), -30, r"fps"),
        (np.zeros((10, 3)), np.zeros((10, 2, 3)), float("nan"), r"fps"),
    ],
)
def test_invalid_inputs(head, hands, fps, match):
    with pytest.raises(ValueError, match=match):
        identify_phases(head, hands, fps)


def test_nan_head_names_the_frame():
    head, hands, _ = synth_recording(TABLE_SERVICE)
    head = head.copy()
    head[137, 1] = np.nan
    head[400] = np.inf
    with pytest.raises(ValueError, match=r"first at frame 137"):
        identify_phases(head, hands, FPS)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(tau_ratio=0),
        dict(tau_head=-1),
        dict(tau_duration=0),
        dict(n_components=0),
        dict(eps=0),
        dict(smooth_window=4),
        dict(hand_reduce="median"),
        dict(tau_pdf=0.0),
        dict(pdf_quantile=1.0),
        dict(covariance_type="banana"),
        dict(tau_duration=2.5),
        dict(max_zone_std=0.0),
    ],
)
def test_invalid_config(kwargs):
    with pytest.raises(ValueError, match="PhaseConfig"):
        PhaseConfig(**kwargs)


def test_config_is_frozen_with_paper_defaults():
    cfg = PhaseConfig()
    assert (cfg.tau_ratio, cfg.tau_head, cfg.tau_duration, cfg.n_components) == (2.0, 0.4, 30, 2)
    with pytest.raises(AttributeError):
        cfg.tau_ratio = 3.0  # type: ignore[misc]


# ------------------------------------------------------------------------------- enforce_min_duration
def test_enforce_min_duration_hand_worked():
    lab = np.array([0] * 5 + [1] * 2 + [0] * 5 + [1] * 6)
    # the 2-frame run goes first (shortest), joining 12 zeros; then runs are 12 and 6 -> fine for min 4
    np.testing.assert_array_equal(enforce_min_duration(lab, 4), [0] * 12 + [1] * 6)
    # min 7: 6-frame run at the end (only one neighbour) takes the neighbour's label
    np.testing.assert_array_equal(enforce_min_duration(lab, 7), [0] * 18)
    short = np.array([0, 1, 0])
    np.testing.assert_array_equal(enforce_min_duration(short, 30), [0, 0, 0])
    np.testing.assert_array_equal(enforce_min_duration(np.array([1, 1]), 30), [1, 1])  # single run kept


def test_enforce_min_duration_random_property():
    rng = np.random.default_rng(0)
    for _ in range(50):
        lab = (rng.random(rng.integers(1, 400)) < rng.uniform(0.1, 0.9)).astype(int)
        out = enforce_min_duration(lab, 30)
        runs = _runs(out)
        assert len(runs) == 1 or all(length >= 30 for _, length, _ in runs)
        long_runs = [r for r in _runs(lab) if r[1] >= 200]
        for s, length, label in long_runs:  # a run already longer than any merge is never flipped
            assert np.all(out[s : s + length] == label)


# ------------------------------------------------------------------------------------------- MoF
def test_mean_over_frames():
    assert mean_over_frames([0, 1, 1, 0], [0, 1, 0, 0]) == pytest.approx(0.75)
    assert mean_over_frames(np.ones(5), np.ones(5)) == 1.0
    with pytest.raises(ValueError, match="same length"):
        mean_over_frames([0, 1], [0, 1, 1])
    with pytest.raises(ValueError, match="at least one frame"):
        mean_over_frames([], [])


# ------------------------------------------------------------------------------------------ modulation
def test_arms_moving_compares_the_executed_targets_speed_with_the_limit():
    # Sample 0: one joint 0.1 rad off the reference after 10 steps at 30 fps = 0.3 rad/s; sample 1 at rest.
    reference = np.zeros((2, 14))
    joints = np.zeros((2, 50, 14))
    joints[0, :, 3] = np.linspace(0.0, 0.5, 50)
    joints[0, 9, 3] = 0.1  # only the last executed step counts (0.5 at the chunk's end is beyond it)
    assert arms_moving(joints, reference, 10, 30.0, 0.29).tolist() == [True, False]
    assert arms_moving(joints, reference, 10, 30.0, 0.31).tolist() == [False, False]
    with pytest.raises(ValueError, match="1 <= steps <= K"):
        arms_moving(joints, reference, 51, 30.0, 0.3)


def test_modulate_manipulation_ramps_to_first_navigation_waypoint():
    nav = np.array([[0.3, 0.1, 0.2], [0.1, -0.2, 0.0], [0.4, 0.8, 0.6], [0.9, 1.0, 0.9], [1.5, 1.1, 1.0]])
    out = modulate_navigation(nav, np.array([0, 0, 1, 1, 0]))
    expected = np.array(
        [
            [0.4 / 3, 0.8 / 3, 0.2],  # k=0: (0+1)/(2+1) * nav[2]
            [0.8 / 3, 1.6 / 3, 0.4],  # k=1: 2/3 * nav[2]
            [0.4, 0.8, 0.6],  # k>=j unchanged, even the later manipulation step
            [0.9, 1.0, 0.9],
            [1.5, 1.1, 1.0],
        ]
    )
    np.testing.assert_allclose(out, expected)
    np.testing.assert_array_equal(nav[0], [0.3, 0.1, 0.2])  # input untouched


def test_modulate_manipulation_waits_for_the_switch_then_follows_the_predicted_motion():
    # switch at j = 2, heading there pi/2: the motion after it is "1 m forward", then "1.5 forward, 1 right, turn right"
    nav = np.array([[0.3, 0.1, 0.2], [0.1, -0.2, 0.0], [1.0, 0.5, np.pi / 2], [1.0, 1.5, np.pi / 2], [2.0, 2.0, 0.0]])
    out = modulate_navigation(nav, np.array([0, 0, 1, 1, 0]), switch="wait")
    expected = np.array([[0, 0, 0], [0, 0, 0], [0, 0, 0], [1.0, 0, 0], [1.5, -1.0, -np.pi / 2]])
    np.testing.assert_allclose(out, expected, atol=1e-12)
    np.testing.assert_array_equal(modulate_navigation(nav, np.zeros(5), switch="wait"), np.zeros((5, 3)))
    current_nav = np.array([1, 1, 0, 0, 1])  # in navigation both switches hold the endpoint over manipulation steps
    np.testing.assert_array_equal(
        modulate_navigation(nav, current_nav, switch="wait"), modulate_navigation(nav, current_nav)
    )
    with pytest.raises(ValueError, match=r"switch must be one of \('ramp', 'wait'\), got 'jump'"):
        modulate_navigation(nav, current_nav, switch="jump")


def test_modulate_manipulation_without_navigation_holds_still():
    nav = np.array([[0.05, 0.01, 0.1], [0.02, -0.03, -0.1], [0.07, 0.0, 0.05]])
    np.testing.assert_array_equal(modulate_navigation(nav, np.zeros(3)), np.zeros((3, 3)))
    np.testing.assert_array_equal(modulate_navigation(nav, [0.1, 0.5, 0.49]), np.zeros((3, 3)))  # 0.5 = manip


def test_modulate_manipulation_heading_wraps():
    # target heading 3*pi/2 == -pi/2: ramp along the short arc through -pi/4, not 3*pi/4
    nav = np.array([[9.0, 9.0, 9.0], [1.0, 0.0, 1.5 * np.pi]])
    out = modulate_navigation(nav, np.array([0.2, 0.9]))
    np.testing.assert_allclose(out[0], [0.5, 0.0, -0.25 * np.pi])
    np.testing.assert_allclose(out[1], nav[1])


def test_modulate_navigation_holds_endpoint_over_manipulation_steps():
    nav = np.array(
        [[0.2, 0.0, 0.0], [0.4, 0.1, 0.1], [0.6, 0.2, 0.2], [0.7, 0.2, 0.3], [0.9, 0.3, 0.3], [1.0, 0.4, 0.5]]
    )
    out = modulate_navigation(nav, np.array([1, 1, 0, 0, 1, 0]))
    expected = np.array(
        [[0.2, 0.0, 0.0], [0.4, 0.1, 0.1], [0.4, 0.1, 0.1], [0.4, 0.1, 0.1], [0.9, 0.3, 0.3], [0.9, 0.3, 0.3]]
    )
    np.testing.assert_allclose(out, expected)
    np.testing.assert_array_equal(modulate_navigation(nav, np.ones(6)), nav)


def test_modulate_probabilities_and_validation():
    nav = np.array([[0.1, 0.0, 0.0], [0.2, 0.0, 0.0]])
    np.testing.assert_allclose(modulate_navigation(nav, [0.9, 0.2]), [[0.1, 0, 0], [0.1, 0, 0]])
    with pytest.raises(ValueError, match=r"nav_chunk must have shape \(K, 3\)"):
        modulate_navigation(np.zeros((4, 2)), np.zeros(4))
    with pytest.raises(ValueError, match=r"phases must have shape \(K,\)"):
        modulate_navigation(np.zeros((4, 3)), np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        modulate_navigation(np.full((2, 3), np.nan), np.zeros(2))
    with pytest.raises(ValueError, match="finite"):
        modulate_navigation(np.zeros((2, 3)), [np.nan, 1.0])
    np.testing.assert_array_equal(arm_hold_mask([0, 0.7, 1, 0.5]), [False, True, True, False])


# ------------------------------------------------------------------------------------------------ plot
def test_plot_phases_writes_png(tmp_path):
    head, hands, truth = synth_recording(TABLE_SERVICE)
    d = identify_phases_with_diagnostics(head, hands, FPS)
    path = plot_phases(
        d.times, d.labels, d.v_head, d.v_hand, tmp_path / "sub" / "phases.png", truth=truth, candidates=d.candidates
    )
    data = path.read_bytes()
    assert path.stat().st_size > 10_000 and data[:8] == b"\x89PNG\r\n\x1a\n"
    plain = plot_phases(d.times, d.labels, d.v_head, d.v_hand, tmp_path / "plain.png")
    assert plain.stat().st_size > 0
    with pytest.raises(ValueError, match="labels must have shape"):
        plot_phases(d.times, d.labels[:-1], d.v_head, d.v_hand, tmp_path / "bad.png")

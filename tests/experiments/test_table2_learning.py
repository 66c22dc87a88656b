"""Stopping rules of the Table II ablation and the LQR-FLM update of a local controller."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers PointMass-v0)
from sb3_mdgps.experiments.chain import sample_chain
from sb3_mdgps.experiments.criteria import Stabilisation, settling_iteration
from sb3_mdgps.experiments.trajopt import (
    NEW_MULT_BOUNDS,
    SegmentLearner,
    TrajOptConfig,
    adjusted_step_mult,
)
from sb3_mdgps.local import LinearDynamics, QuadraticCost, lqr


# ---------------------------------------------------------------- convergence criterion
def test_settling_iteration_of_a_step_curve():
    # Final level 1.0, band max(0.15, 0.15) = 0.15: index 3 (0.8) is the last one outside.
    curve = [0.0, 0.2, 0.5, 0.8, 0.9, 1.0, 1.1, 1.0, 1.0, 1.0]
    assert settling_iteration(curve) == 4


def test_settling_iteration_of_a_flat_curve_is_zero():
    assert settling_iteration([2.0] * 5) == 0


def test_settling_iteration_is_none_when_still_rising():
    assert settling_iteration([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]) is None


def test_settling_uses_the_relative_band_for_large_levels():
    # Final 10: the band is 1.5, so 8.4 (diff 1.6) is outside and 8.6 inside.
    assert settling_iteration([8.4, 8.6, 10.0, 10.0, 10.0]) == 1


def test_settling_rejects_short_curves():
    with pytest.raises(ValueError, match="tail=3"):
        settling_iteration([1.0, 2.0])


# ---------------------------------------------------------------- stabilisation criterion
def test_stabilisation_needs_a_plateau_and_tight_end_states():
    rule = Stabilisation(
        window=3, rel_tol=0.1, abs_tol=0.05, max_end_spread=0.1, min_updates=3, max_wait=8
    )
    assert not rule([0.5, 0.52], end_spread=0.0)  # fewer than `window` updates
    assert rule([0.1, 0.5, 0.52, 0.51], end_spread=0.05)  # ptp 0.02 <= 0.05
    assert not rule([0.1, 0.5, 0.52, 0.51], end_spread=0.2)  # scattered end states
    assert not rule([0.3, 0.4, 0.5], end_spread=0.0)  # still rising by 0.2 > 0.05
    assert rule([2.0, 2.1, 2.15], end_spread=0.0)  # relative band 0.215 >= ptp 0.15
    assert rule([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0], end_spread=9.0)  # max_wait


def test_stabilisation_rejects_bad_settings():
    with pytest.raises(ValueError, match="window"):
        Stabilisation(window=1)
    with pytest.raises(ValueError, match="max_wait"):
        Stabilisation(window=4, min_updates=2, max_wait=3)


# ---------------------------------------------------------------- step-size rule
def test_step_rule_grows_when_the_prediction_holds():
    # predicted 1, actual 1: 1 / (2 * 1e-4) clips to the largest change (5x).
    assert adjusted_step_mult(1.0, 1.0, 1.0, 0.1, 10.0) == NEW_MULT_BOUNDS[1]
    # predicted 1, actual 0.5: 1 / (2 * 0.5) = 1, unchanged.
    assert adjusted_step_mult(2.0, 1.0, 0.5, 0.1, 10.0) == pytest.approx(2.0)


def test_step_rule_shrinks_when_the_cost_got_worse():
    # predicted 1, actual -1: 1 / (2 * 2) = 0.25.
    assert adjusted_step_mult(1.0, 1.0, -1.0, 0.1, 10.0) == pytest.approx(0.25)
    # ... bounded below by the minimum multiplier.
    assert adjusted_step_mult(0.2, 1.0, -1.0, 0.1, 10.0) == pytest.approx(0.1)


def test_trajopt_config_names_bad_values():
    with pytest.raises(ValueError, match="init_var"):
        TrajOptConfig(init_var=0.0)
    with pytest.raises(ValueError, match="max_step_mult"):
        TrajOptConfig(min_step_mult=2.0, max_step_mult=1.0)


# ---------------------------------------------------------------- learning on a known system
def test_segment_learner_reaches_the_lqr_optimum_of_a_point_mass():
    """On exactly linear dynamics with a quadratic cost, a few sample-fit-KL-LQR iterations
    from a zero controller reach the cost of the LQR controller of the true model."""
    T = 20
    env = gym.make("PointMass-v0", obs_noise=0.0)
    raw = env.unwrapped
    _, info = env.reset(seed=0, options={"condition": 0})
    start = raw.snapshot()
    x0 = info["state"]
    Fm = np.broadcast_to(np.hstack([raw.A, raw.B]), (T, 4, 6))
    tiny = 1e-9 * np.eye(4)
    truth = LinearDynamics(Fm, np.zeros((T, 4)), np.broadcast_to(tiny, (T, 4, 4)), x0, tiny)
    cost_model = QuadraticCost.from_samples(np.zeros((1, T, 4)), np.zeros((1, T, 2)), raw.cost)
    optimum = lqr(truth, cost_model)

    def mean_cost(ctrl) -> float:
        s = sample_chain(env, start, [ctrl], 1, None, mean_only=True)[0]
        return float(raw.cost(s.X[0, :T], s.U[0])[0].sum())

    prior = {"max_clusters": 4, "min_samples_per_cluster": 20, "max_samples": 20}
    learner = SegmentLearner(T, 4, 2, TrajOptConfig(init_var=1.0, base_kl_step=1.0, prior=prior))
    rng = np.random.default_rng(0)
    initial = mean_cost(learner.controller)
    for _ in range(4):
        s = sample_chain(env, start, [learner.controller], 5, rng)[0]
        stats = learner.update(s.X, s.U, raw.cost)
        assert stats.kl <= stats.kl_bound * 1.1
    best = mean_cost(optimum)
    assert initial > 2 * best
    assert mean_cost(learner.controller) == pytest.approx(best, rel=1e-3)
    env.close()


def test_segment_learner_checks_the_horizon():
    learner = SegmentLearner(5, 4, 2, TrajOptConfig())
    with pytest.raises(ValueError, match="T=5"):
        learner.update(np.zeros((2, 4, 4)), np.zeros((2, 3, 2)), lambda X, U: None)

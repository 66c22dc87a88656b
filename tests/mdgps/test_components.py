"""Building blocks of MDGPS: policy linearisation, the S-step loss and weights, the step rule."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from torch import nn

from sb3_mdgps.mdgps.linearize import linearize_policy
from sb3_mdgps.mdgps.policies import MDGPSPolicy
from sb3_mdgps.mdgps.supervised import (
    MIN_VAR_FRACTION,
    mlp_gradients,
    mlp_layers,
    normalise_weights,
    policy_action_var,
    precision_loss,
    train_global_policy,
)


def test_linearisation_recovers_a_linear_policy() -> None:
    rng = np.random.default_rng(0)
    N, T, dX, dU = 6, 5, 4, 2
    K, k = rng.normal(size=(dU, dX)), rng.normal(size=dU)
    X = rng.normal(size=(N, T, dX)) + np.arange(T)[None, :, None]  # moves over time
    U = X @ K.T + k
    var = np.array([0.1, 0.2])
    lin = linearize_policy(X, U, var)
    np.testing.assert_allclose(lin.K, np.broadcast_to(K, (T, dU, dX)), atol=1e-4)
    np.testing.assert_allclose(lin.k, np.broadcast_to(k, (T, dU)), atol=1e-3)
    # A deterministic function leaves only the network's own variance.
    np.testing.assert_allclose(lin.cov, np.broadcast_to(np.diag(var), (T, dU, dU)), atol=1e-4)


def test_linearisation_with_fewer_samples_than_dimensions_is_defined() -> None:
    rng = np.random.default_rng(1)
    X, U = rng.normal(size=(2, 10, 30)), rng.normal(size=(2, 10, 3))
    lin = linearize_policy(X, U, np.ones(3))
    assert np.all(np.isfinite(lin.K)) and np.all(np.linalg.eigvalsh(lin.cov) > 0)


def test_precision_loss_is_the_weighted_mahalanobis_distance() -> None:
    pred = th.tensor([[1.0, 0.0], [0.0, 2.0]])
    target = th.zeros(2, 2)
    prec = th.stack([th.eye(2) * 4.0, th.tensor([[1.0, 0.5], [0.5, 1.0]])])
    w = th.tensor([1.0, 3.0])
    # 1/2 mean(w d^T P d) = 1/2 * (1 * 4 + 3 * 4) / 2
    assert float(precision_loss(pred, target, prec, w)) == pytest.approx(4.0)


def test_weights_normalised_and_capped() -> None:
    w = normalise_weights(np.array([1.0, 1.0, 1.0, 100.0]))
    assert w[0] == pytest.approx(4 / 103) and w[3] == pytest.approx(2 * np.median(w))
    with pytest.raises(ValueError, match="weights"):
        normalise_weights(np.array([-1.0, 1.0]))


def test_s_step_fits_precise_targets_first_and_freezes_normaliser() -> None:
    env = gym.make("PointMass-v0")
    th.manual_seed(0)
    policy = MDGPSPolicy(env.observation_space, env.action_space, lambda _: 3e-3)
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(400, 4)).astype(np.float32) * [1, 2, 3, 4]
    target = obs[:, :2] * 2.0 - obs[:, 2:] * 0.5  # a linear target
    prec = np.broadcast_to(np.diag([100.0, 1.0]), (400, 2, 2))
    loss = train_global_policy(policy, obs, target, prec, np.ones(400), 800, 32, rng)
    err = policy.mean_actions_numpy(obs) - target
    rms = np.sqrt(np.mean(err**2, axis=0))
    assert rms[0] < rms[1] and rms[0] < 0.1  # the precise dimension is fitted better
    assert loss == pytest.approx(0.5 * np.mean(100 * err[:, 0] ** 2 + err[:, 1] ** 2), rel=1e-3)
    np.testing.assert_allclose(policy.obs_std.numpy(), obs.std(axis=0), rtol=1e-5)
    np.testing.assert_allclose(policy.action_var.numpy(), [0.01, 1.0])  # 1 / mean precision
    mean_before = policy.obs_mean.clone()
    train_global_policy(policy, obs + 10, target, prec, np.ones(400), 1, 32, rng)
    th.testing.assert_close(policy.obs_mean, mean_before)  # frozen after the first S-step


def test_s_step_lr_decay_damps_minibatch_noise_and_restores_the_rate() -> None:
    """Regressing noisy targets with small batches, a constant learning rate leaves the
    network at the last minibatch's whim; decayed to 0 over the steps it ends nearer the
    noiseless function the data average to.  The optimiser's rate comes back unchanged."""
    env = gym.make("PointMass-v0")
    rng = np.random.default_rng(3)
    obs = rng.normal(size=(2000, 4)).astype(np.float32)
    clean = obs[:, :2] * 0.8 - obs[:, 2:] * 0.3
    target = clean + rng.normal(scale=0.5, size=clean.shape)
    prec = np.broadcast_to(np.eye(2), (2000, 2, 2))
    errors = {}
    for decay in (False, True):
        th.manual_seed(0)
        policy = MDGPSPolicy(env.observation_space, env.action_space, lambda _: 1e-2)
        train_global_policy(policy, obs, target, prec, np.ones(2000), 1500, 8,
                            np.random.default_rng(1), lr_decay=decay)
        errors[decay] = np.sqrt(np.mean((policy.mean_actions_numpy(obs) - clean) ** 2))
        assert policy.optimizer.param_groups[0]["lr"] == pytest.approx(1e-2)
    assert errors[True] < 0.7 * errors[False]


def _fit_after_imitating_zeros(optimizer_class: type[th.optim.Optimizer] | None) -> float:
    """RMS miss of a linear target after an S-step on zero targets (iteration 0's imitation
    of the zero-mean initial controllers), over the target's spread."""
    env = gym.make("PointMass-v0")
    th.manual_seed(0)
    kwargs = {} if optimizer_class is None else {
        "optimizer_class": optimizer_class, "optimizer_kwargs": {"weight_decay": 0.005}}
    policy = MDGPSPolicy(env.observation_space, env.action_space, lambda _: 1e-3, **kwargs)
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(600, 4)).astype(np.float32)
    prec = np.broadcast_to(np.eye(2), (600, 2, 2))
    train_global_policy(policy, obs, np.zeros((600, 2)), prec, np.ones(600), 3000, 25, rng,
                        lr_decay=True)
    target = obs[:, :2] * 1.5 - obs[:, 2:] * 0.5
    train_global_policy(policy, obs, target, prec, np.ones(600), 3000, 25, rng, lr_decay=True)
    return float(np.sqrt(np.mean((policy.mean_actions_numpy(obs) - target) ** 2))
                 / target.std())


def test_s_step_on_zero_targets_leaves_a_network_that_still_learns() -> None:
    """With the weight decay added to Adam's gradient, a zero data gradient leaves the decay
    alone, which Adam normalises into full-rate steps towards 0: the network dies (a
    constant output the next S-step cannot move).  The default (decoupled) decay does not."""
    assert _fit_after_imitating_zeros(None) < 0.2
    assert _fit_after_imitating_zeros(th.optim.Adam) > 0.9  # the coupled decay's dead network


@pytest.mark.parametrize(
    ("net_arch", "activation"), [([64, 64, 64], nn.ReLU), ([16], nn.Tanh), ([], nn.ReLU)]
)
def test_written_out_backpropagation_matches_autograd(
    net_arch: list[int], activation: type
) -> None:
    """The S-step's gradients of the precision loss for a plain MLP equal autograd's."""
    env = gym.make("PointMass-v0")
    th.manual_seed(0)
    policy = MDGPSPolicy(env.observation_space, env.action_space, lambda _: 1e-3,
                         net_arch=net_arch, activation_fn=activation)
    layers = mlp_layers(policy)
    assert layers is not None and len(layers) == len(net_arch) + 1
    gen = th.Generator().manual_seed(1)
    x = th.randn(25, 4, generator=gen) * 2.0  # wide enough for some ReLUs to be off
    mu = th.randn(25, 2, generator=gen)
    a = th.randn(25, 2, 2, generator=gen)
    lam = a @ a.transpose(1, 2) + th.eye(2)
    w = th.rand(25, generator=gen) + 0.5
    loss = precision_loss(policy.mu_net(x), mu, lam, w)
    expected = th.autograd.grad(loss, list(policy.mu_net.parameters()))
    got = mlp_gradients(layers, x, mu, w[:, None, None] * lam)
    assert len(got) == len(expected)
    for g, e in zip(got, expected, strict=True):
        th.testing.assert_close(g, e, rtol=1e-4, atol=1e-6)


def test_s_step_of_other_networks_falls_back_to_autograd() -> None:
    """An activation without a written-out derivative trains through autograd, and a plain
    MLP's S-step lands where autograd's does from the same start and minibatches."""
    env = gym.make("PointMass-v0")
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(300, 4)).astype(np.float32)
    target = obs[:, :2] - 0.5 * obs[:, 2:]
    prec = np.broadcast_to(np.eye(2), (300, 2, 2))
    th.manual_seed(0)
    elu = MDGPSPolicy(env.observation_space, env.action_space, lambda _: 3e-3,
                      activation_fn=nn.ELU)
    assert mlp_layers(elu) is None
    loss0 = train_global_policy(elu, obs, target, prec, np.ones(300), 0, 32, rng)
    loss = train_global_policy(elu, obs, target, prec, np.ones(300), 400, 32, rng)
    assert loss < 0.2 * loss0

    weights = {}
    for written_out in (True, False):
        th.manual_seed(0)
        policy = MDGPSPolicy(env.observation_space, env.action_space, lambda _: 3e-3)
        if not written_out:
            policy.mu_net.append(nn.Identity())  # same function, no longer a plain MLP
            assert mlp_layers(policy) is None
        train_global_policy(policy, obs, target, prec, np.ones(300), 200, 32,
                            np.random.default_rng(5), lr_decay=True)
        weights[written_out] = th.cat([p.detach().flatten() for p in policy.parameters()])
    th.testing.assert_close(weights[True], weights[False], rtol=1e-3, atol=1e-4)


@pytest.mark.parametrize(
    ("predicted", "actual", "expected"),
    [
        (1.0, 0.5, 1.0),  # half the predicted gain: quadratic optimum at the current step
        (1.0, 0.75, 2.0),  # 3/4 of it: 1 / (2 * 0.25) doubles the step
        (1.0, 1.0, 5.0),  # as predicted: grow by the maximum factor 5
        (1.0, -3.0, 0.125),  # worse than before: 1 / (2 * 4)
        (1.0, -100.0, 0.1),  # much worse: shrink by the maximum factor 10
    ],
)
def test_step_rule(predicted: float, actual: float, expected: float) -> None:
    from sb3_mdgps.mdgps.mdgps import next_step_mult

    assert next_step_mult(1.0, predicted, actual, (0.01, 10.0)) == pytest.approx(expected)
    assert next_step_mult(4.0, 1.0, 1.0, (0.01, 10.0)) == 10.0  # clipped to the bounds


def test_overflowing_model_measures_nothing_and_keeps_the_step() -> None:
    """A fitted closed loop that grows 10x per step overflows the Laplace estimate's forward
    pass in 400 steps: the estimate is NaN instead of an error, and the step rule keeps the
    multiplier where it was."""
    from sb3_mdgps.local import LinearDynamics, LinearGaussianPolicy, QuadraticCost
    from sb3_mdgps.mdgps.local_ops import expected_cost
    from sb3_mdgps.mdgps.mdgps import next_step_mult

    T = 400
    dyn = LinearDynamics(
        np.broadcast_to(np.array([[10.0, 1.0]]), (T, 1, 2)), np.zeros((T, 1)),
        np.full((T, 1, 1), 1e-2), np.ones(1), np.eye(1),
    )
    cost = QuadraticCost(np.zeros((T, 2, 2)), np.broadcast_to([1.0, 0.0], (T, 2)), np.zeros(T))
    policy = LinearGaussianPolicy.constant(T, 1, 1, 1.0)
    assert np.isnan(expected_cost(policy, dyn, cost))
    short = LinearDynamics(dyn.Fm[:5], dyn.fv[:5], dyn.cov[:5], np.ones(1), np.eye(1))
    cost5 = QuadraticCost(cost.Cm[:5], cost.cv[:5], cost.cc[:5])
    assert expected_cost(LinearGaussianPolicy.constant(5, 1, 1, 1.0), short, cost5) == (
        pytest.approx(1 + 10 + 100 + 1000 + 10000)
    )
    for predicted, actual in ((np.nan, 1.0), (1.0, np.nan), (np.inf, 0.5)):
        assert next_step_mult(3.0, predicted, actual, (0.01, 10.0)) == 3.0


class _HalvingProjection(gym.Wrapper):
    """Applies half of each action and says so, as SuperBall's safe-action projection does."""

    def step(self, action):
        applied = 0.5 * np.asarray(action)
        obs, reward, terminated, truncated, info = self.env.step(applied)
        return obs, reward, terminated, truncated, {**info, "action_projected": applied}


def test_samples_record_the_action_the_env_applied() -> None:
    from envs.point_mass import PointMassEnv
    from sb3_mdgps.mdgps.sampling import run_segment

    env = _HalvingProjection(PointMassEnv())
    obs, info = env.reset(seed=0, options={"condition": 1})
    T, dU = 6, env.action_space.shape[0]
    noise = np.random.default_rng(0).normal(size=(T, dU))
    rollout = run_segment(env, obs, info, lambda t, x, o, n: 0.4 * n, noise, None,
                          lambda _: True, done_at_end=True)
    np.testing.assert_allclose(rollout.U, 0.5 * 0.4 * noise)
    # the recorded transitions are those of the applied actions: x' = A x + B u
    A, B = env.unwrapped.linear_model()
    np.testing.assert_allclose(rollout.X[1:], rollout.X[:-1] @ A.T + rollout.U @ B.T,
                               atol=1e-10)


def test_samples_step_rule_measures_the_sampled_cost_change() -> None:
    """With step_rule="samples" the multiplier moves by the predicted improvement against the
    change in the global policy's mean sampled cost, once two iterations sampled it; with
    the default rule it moves by the Laplace estimates instead, so the two runs differ."""
    import copy

    from sb3_mdgps import MDGPS
    from sb3_mdgps.mdgps.mdgps import next_step_mult

    kwargs = dict(
        n_samples=3, segment_steps=6, n_segments=1, policy_train_steps=20, batch_size=8,
        on_policy_from=1, min_step_mult=0.01, max_step_mult=10.0, seed=3,
    )
    mults = {}
    for rule in ("laplace", "samples"):
        model = MDGPS("PointMass-v0", step_rule=rule, **kwargs)
        model.learn(total_timesteps=2 * model.steps_per_iteration(0))  # iterations 0 and 1
        prev = copy.deepcopy(model._state["prev"])
        before = model.step_mult.copy()
        model.learn(total_timesteps=model.steps_per_iteration(2), reset_num_timesteps=False)
        assert model.iteration == 3
        if rule == "samples":
            for c in range(model._state["n_conditions"]):
                p, cur = prev[c][0], model._state["prev"][c][0]
                expected = next_step_mult(
                    before[c, 0], p["laplace"] - p["predicted"],
                    p["sample_cost"] - cur["sample_cost"], (0.01, 10.0),
                )
                assert model.step_mult[c, 0] == pytest.approx(expected, rel=1e-12)
        mults[rule] = model.step_mult[:, 0].copy()
    assert not np.allclose(mults["laplace"], mults["samples"])


def test_residual_variance_rule_does_not_hand_the_residual_on() -> None:
    """Controllers that copy the linearised policy, covariance residual + network variance:
    the paper's rule gives the network that whole sum (so it grows by the residual every
    iteration), the residual rule gives back the network's own variance; and it never goes
    below a tenth of the controllers' variance."""
    residual = np.array([0.3, 0.05, 0.6])
    var = np.array([1.0, 0.5, 0.2])
    T = 7
    precision = np.broadcast_to(np.diag(1.0 / (residual + var)), (T, 3, 3))
    np.testing.assert_allclose(policy_action_var(precision), residual + var)
    np.testing.assert_allclose(policy_action_var(precision, residual), var)
    tight = np.broadcast_to(np.diag(1.0 / (0.5 * residual)), (T, 3, 3))  # below the residual
    floor = MIN_VAR_FRACTION * 0.5 * residual
    np.testing.assert_allclose(policy_action_var(tight, residual), floor)


def test_absolute_variance_floor_holds_under_both_rules() -> None:
    """min_var bounds the variance from below whatever the controllers' precision says, and
    leaves a larger variance alone."""
    T = 5
    tight = np.broadcast_to(np.diag([1e4, 1e2, 1.0]), (T, 3, 3))  # variances 1e-4, 1e-2, 1
    np.testing.assert_allclose(policy_action_var(tight, min_var=0.1), [0.1, 0.1, 1.0])
    residual = np.array([0.0, 0.0, 0.5])
    np.testing.assert_allclose(
        policy_action_var(tight, residual, min_var=0.1), [0.1, 0.1, 0.5]
    )
    np.testing.assert_allclose(policy_action_var(tight), [1e-4, 1e-2, 1.0])
    with pytest.raises(ValueError, match="min_var"):
        policy_action_var(tight, min_var=-1.0)


#: One short point-mass iteration, for the tests that look at what its S-step was given.
ONE_ITERATION = dict(n_samples=3, segment_steps=6, n_segments=1, policy_train_steps=20,
                     batch_size=8)


def first_s_step_inputs(model) -> tuple[dict, list]:
    """Run ``model``'s first iteration; the (data, controllers) of its final S-step."""
    seen = {}
    original = model._s_step

    def s_step(data, controllers, **kwargs):
        seen["data"], seen["controllers"] = data, controllers
        return original(data, controllers, **kwargs)

    model._s_step = s_step
    model.learn(total_timesteps=model.steps_per_iteration(0))
    return seen["data"], seen["controllers"]


def test_residual_rule_sets_the_policy_variance_from_the_linearisation() -> None:
    """One MDGPS iteration with policy_var_rule="residual": the network's new variance is the
    controllers' 1 / diag(mean precision) less the mean residual its linearisations added."""
    from sb3_mdgps import MDGPS

    kwargs = dict(ONE_ITERATION, seed=3)
    model = MDGPS("PointMass-v0", policy_var_rule="residual", **kwargs)
    data, ctrls = first_s_step_inputs(model)
    assert all("residual_var" in d for d in data.values())
    N, T, dU = model.n_samples, model.segment_steps, model.action_space.shape[0]
    prec = np.concatenate([
        np.broadcast_to(ctrls[c][seg].precision, (N, T, dU, dU)).reshape(N * T, dU, dU)
        for c, seg in sorted(data)
    ])
    residual = np.mean([d["residual_var"] for d in data.values()], axis=0)
    assert (residual > 0).all()
    np.testing.assert_allclose(
        model.policy.action_var.numpy(), policy_action_var(prec, residual), rtol=1e-6
    )

    # The same iteration under a floor above what the rule gives: the floor is the variance.
    floored = MDGPS("PointMass-v0", policy_var_rule="residual", min_policy_var=4.0, **kwargs)
    floored.learn(total_timesteps=floored.steps_per_iteration(0))
    assert policy_action_var(prec, residual).max() < 4.0
    np.testing.assert_allclose(floored.policy.action_var.numpy(), 4.0)


@pytest.mark.parametrize("fit_applied", [False, True])
def test_fit_applied_actions_clips_what_the_linearisation_and_s_step_fit(
    fit_applied: bool, monkeypatch
) -> None:
    """A network whose mean actions leave the action space (bounded to 0.1; the sampler
    clips): fit_applied_actions fits the linearisation to its actions clipped to the bounds
    and clips the S-step's targets; without it both see actions the env never runs."""
    import gymnasium as gym

    import sb3_mdgps.mdgps.mdgps as mdgps_module
    from sb3_mdgps import MDGPS

    env = gym.make("PointMass-v0", max_action=0.1)
    model = MDGPS(env, fit_applied_actions=fit_applied, **ONE_ITERATION, seed=5)
    network = model.policy.mean_actions_numpy
    model.policy.mean_actions_numpy = lambda obs: 100.0 * network(obs) + 1.0
    data, ctrls = first_s_step_inputs(model)
    targets = []
    monkeypatch.setattr(mdgps_module, "train_global_policy",
                        lambda policy, obs, target, *a, **k: targets.append(target) or 0.0)
    model._s_step(data, ctrls)
    own = np.concatenate([d["policy_actions"].ravel() for d in data.values()])
    if fit_applied:
        assert np.abs(own).max() <= 0.1 + 1e-7
        assert np.mean(np.isclose(own, 0.1)) > 0.5  # clipped
        assert np.abs(targets[-1]).max() <= 0.1 + 1e-7
    else:
        assert np.mean(np.abs(own) > 0.1) > 0.5  # mostly outside the bounds
        assert np.abs(targets[-1]).max() > 0.1


@pytest.mark.parametrize("history", [0, 1, 2])
def test_s_step_history_trains_on_earlier_iterations_samples(history: int, monkeypatch) -> None:
    """s_step_history=h: each final S-step trains on this iteration's samples after those of
    up to h earlier iterations (their own targets and precisions, oldest first); the first
    iteration's imitation of the initial controllers is not kept; the action variance
    follows this iteration's precisions alone."""
    import sb3_mdgps.mdgps.mdgps as mdgps_module
    from sb3_mdgps import MDGPS

    calls = []
    original = mdgps_module.train_global_policy

    def recording(policy, obs, target, precision, *args, **kwargs):
        calls.append((obs.copy(), target.copy(), precision.copy(), kwargs["var_precision"]))
        return original(policy, obs, target, precision, *args, **kwargs)

    monkeypatch.setattr(mdgps_module, "train_global_policy", recording)
    model = MDGPS("PointMass-v0", s_step_history=history, n_iterations=4, **ONE_ITERATION,
                  seed=2)
    model.learn()
    final = [calls[1], *calls[2:]]  # iteration 0 runs two S-steps; the first is not kept
    rows = len(calls[0][0])
    for it, (obs, target, precision, var_precision) in enumerate(final):
        kept = min(it, history)
        assert len(obs) == len(target) == len(precision) == (kept + 1) * rows
        np.testing.assert_array_equal(var_precision, precision[-rows:])
        for j in range(kept):  # the earlier iterations' own data, oldest first
            earlier = final[it - kept + j]
            np.testing.assert_array_equal(obs[j * rows:(j + 1) * rows], earlier[0][-rows:])
            np.testing.assert_array_equal(target[j * rows:(j + 1) * rows], earlier[1][-rows:])
    assert len(model._train_state["s_step_history"]) == min(4, history)


@pytest.mark.parametrize("weight", [0.0, 0.5, 1.0])
def test_c_step_anchor_weight_sets_how_much_the_network_moves_the_controllers(weight) -> None:
    """With the C-step anchored to the last controller alone (weight 0), off-policy samples
    and a fixed step, the controllers are the same whatever the network learns; with any
    weight of the global policy in the anchor they follow the network."""
    from sb3_mdgps import MDGPS

    def controllers(learning_rate: float) -> list:
        model = MDGPS("PointMass-v0", c_step_policy_weight=weight, on_policy_from=None,
                      min_step_mult=1.0, max_step_mult=1.0, n_iterations=3,
                      learning_rate=learning_rate, seed=0, **ONE_ITERATION)
        model.learn()
        return [ctrl for segs in model._train_state["controllers"] for ctrl in segs]

    slow, fast = controllers(1e-4), controllers(3e-2)
    same = all(np.allclose(a.K, b.K) and np.allclose(a.k, b.k) and np.allclose(a.cov, b.cov)
               for a, b in zip(slow, fast, strict=True))
    assert same == (weight == 0.0)

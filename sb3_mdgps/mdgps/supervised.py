"""The S-step: supervised training of the global policy on the local controllers' actions.

With the new local controllers p_i(u | x) = N(K_t x + k_t, S_t), the policy minimises the
precision-weighted loss  1/2 sum_n w_n (pi(o_n) - mu_n)^T Lambda_n (pi(o_n) - mu_n),
Lambda_n = S_t^{-1} (the KL divergence between the policies up to the policy's own covariance
term; paper Algorithm 2, line 16, after Montgomery & Levine 2016).
"""

from __future__ import annotations

import numpy as np
import torch as th

from sb3_mdgps.mdgps.policies import MDGPSPolicy

#: Least share of the controllers' action variance the global policy keeps under
#: :func:`policy_action_var`'s residual rule, so its samples still explore.
MIN_VAR_FRACTION = 0.1


def normalise_weights(weights: np.ndarray) -> np.ndarray:
    """Scale sample weights to sum to their count and cap them at twice the median of the
    non-negligible ones, so a few very confident time steps cannot dominate the loss."""
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim != 1 or len(w) == 0 or np.any(w < 0) or not np.any(w > 0):
        raise ValueError(f"weights must be 1-D, >= 0, with a positive entry; got {w}")
    w = w * (len(w) / w.sum())
    w = np.minimum(w, 2.0 * np.median(w[w > 1e-2]))
    return w


def precision_loss(
    pred: th.Tensor, target: th.Tensor, precision: th.Tensor, weights: th.Tensor
) -> th.Tensor:
    """Mean of 1/2 w (pred - target)^T Lambda (pred - target) over the batch."""
    d = pred - target
    return 0.5 * th.mean(weights * th.einsum("bi,bij,bj->b", d, precision, d))


def train_global_policy(
    policy: MDGPSPolicy,
    obs: np.ndarray,
    target: np.ndarray,
    precision: np.ndarray,
    weights: np.ndarray,
    n_steps: int,
    batch_size: int,
    rng: np.random.Generator,
    residual_var: np.ndarray | None = None,
    min_var: float = 0.0,
    lr_decay: bool = False,
) -> float:
    """Run ``n_steps`` minibatch steps of the policy's optimiser; return the full-data loss.

    :param obs: observations (M, *obs_shape).
    :param target: local controllers' mean actions (M, dU).
    :param precision: their precisions (M, dU, dU).
    :param weights: per-sample weights (M,), see :func:`normalise_weights`.
    :param rng: draws the minibatch indices (numpy, so a saved run resumes identically).
    :param residual_var: (dU,) action variance the policy's linearisation adds on top of the
        network's own (see :func:`policy_action_var`); None: the paper's rule.
    :param min_var: floor of the policy's action variance (see :func:`policy_action_var`).
    :param lr_decay: scale the optimiser's learning rate linearly from its value down to 0
        over the ``n_steps`` (restored afterwards), which damps the minibatch noise of the
        network handed on.
    """
    M = len(obs)
    if not (len(target) == len(precision) == len(weights) == M) or M == 0:
        raise ValueError(
            f"obs, target, precision, weights need one equal non-zero length, got "
            f"{len(obs)}, {len(target)}, {len(precision)}, {len(weights)}"
        )
    if n_steps < 0 or batch_size < 1:
        raise ValueError(f"need n_steps >= 0 and batch_size >= 1, got {n_steps}, {batch_size}")
    policy.fit_obs_normalization(obs.reshape(M, -1))
    dev = policy.device
    o = th.as_tensor(obs, dtype=th.float32, device=dev)
    mu = th.as_tensor(target, dtype=th.float32, device=dev)
    lam = th.tensor(np.asarray(precision), dtype=th.float32, device=dev)
    w = th.as_tensor(normalise_weights(weights), dtype=th.float32, device=dev)
    policy.set_training_mode(True)
    batch = min(batch_size, M)
    base_lr = [group["lr"] for group in policy.optimizer.param_groups]
    for i in range(n_steps):
        if lr_decay:
            for group, lr in zip(policy.optimizer.param_groups, base_lr, strict=True):
                group["lr"] = lr * (1.0 - i / n_steps)
        idx = th.as_tensor(rng.choice(M, size=batch, replace=False), device=dev)
        loss = precision_loss(policy.mean_actions(o[idx]), mu[idx], lam[idx], w[idx])
        policy.optimizer.zero_grad()
        loss.backward()
        policy.optimizer.step()
    for group, lr in zip(policy.optimizer.param_groups, base_lr, strict=True):
        group["lr"] = lr
    policy.set_training_mode(False)
    with th.no_grad():
        full = precision_loss(policy.mean_actions(o), mu, lam, w)
    policy.action_var.copy_(th.as_tensor(policy_action_var(precision, residual_var, min_var)))
    return float(full)


def policy_action_var(
    precision: np.ndarray, residual_var: np.ndarray | None = None, min_var: float = 0.0
) -> np.ndarray:
    """The global policy's state-independent action variance after an S-step.

    The paper's code sets it to 1 / diag(mean precision) of the new controllers.  But the
    controllers were fitted against the linearised policy, whose covariance is the network's
    variance *plus* the residual of the linear fit of its actions on the state (what the
    observation cannot tell apart), so each iteration hands that residual on again: on
    SuperBall-v0 the variance grew every iteration, 1.0 -> 2.4 in 19 (the action range is
    [-1, 1]).  Given ``residual_var``, the network keeps only what the controllers' variance
    exceeds the residual by, at least a tenth of it: policy and controllers then agree on
    the action variance given the state, and it no longer ratchets up.

    It ratchets down instead: the KL-constrained LQR makes each controller a little more
    certain than the linearised policy it is held to, so the residual rule shrinks the
    variance every iteration (SuperBall-v0: 0.7 at 148,500 steps, 1e-5 at 292,500), the
    samples stop exploring and the dynamics fit loses its handle on the actions.  (That was
    an earlier configuration; with today's defaults, the clipped linearisation among them,
    it stays at 0.99 through 292,500 steps.)  ``min_var`` > 0 is an absolute floor under
    either rule.
    """
    if not min_var >= 0.0:
        raise ValueError(f"min_var must be >= 0, got {min_var!r}")
    var = 1.0 / np.mean(np.diagonal(precision, axis1=1, axis2=2), axis=0)
    if residual_var is not None:
        var = np.maximum(var - np.asarray(residual_var, dtype=np.float64), MIN_VAR_FRACTION * var)
    return np.maximum(var, min_var)

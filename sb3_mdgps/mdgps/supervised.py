"""The S-step: supervised training of the global policy on the local controllers' actions.

With the new local controllers p_i(u | x) = N(K_t x + k_t, S_t), the policy minimises the
precision-weighted loss  1/2 sum_n w_n (pi(o_n) - mu_n)^T Lambda_n (pi(o_n) - mu_n),
Lambda_n = S_t^{-1} (the KL divergence between the policies up to the policy's own covariance
term; paper Algorithm 2, line 16, after Montgomery & Levine 2016).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch as th
from stable_baselines3.common.torch_layers import FlattenExtractor
from torch import nn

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
    var_precision: np.ndarray | None = None,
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
    :param var_precision: the precisions (M', dU, dU) the action variance is set from
        (:func:`policy_action_var`); None: ``precision``.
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
    batch = min(batch_size, M)
    # every minibatch's indices up front: the same draws, in the same order, as one per step
    indices = th.as_tensor(
        np.stack([rng.choice(M, size=batch, replace=False) for _ in range(n_steps)])
        if n_steps else np.zeros((0, batch), dtype=np.int64),
        device=dev,
    )
    layers = mlp_layers(policy)
    gradients = (_written_out_gradients(policy, layers, o, mu, lam, w) if layers is not None
                 else _autograd_gradients(policy, o, mu, lam, w))
    policy.set_training_mode(True)
    base_lr = [group["lr"] for group in policy.optimizer.param_groups]
    for i, idx in enumerate(indices):
        if lr_decay:
            _decay_lr(policy.optimizer, base_lr, i, n_steps)
        gradients(idx)
        policy.optimizer.step()
    policy.optimizer.zero_grad()
    for group, lr in zip(policy.optimizer.param_groups, base_lr, strict=True):
        group["lr"] = lr
    policy.set_training_mode(False)
    with th.no_grad():
        full = precision_loss(policy.mean_actions(o), mu, lam, w)
    var_from = precision if var_precision is None else var_precision
    policy.action_var.copy_(th.as_tensor(policy_action_var(var_from, residual_var, min_var)))
    return float(full)


def _decay_lr(optimizer: th.optim.Optimizer, base_lr: list[float], i: int, n: int) -> None:
    for group, lr in zip(optimizer.param_groups, base_lr, strict=True):
        group["lr"] = lr * (1.0 - i / n)


#: Activations whose derivative :func:`mlp_gradients` knows from the layer's output h.
_ACTIVATION_GRADS = {
    nn.ReLU: lambda g, h: g * (h > 0),
    nn.Tanh: lambda g, h: g * (1.0 - h * h),
}


def mlp_layers(policy: MDGPSPolicy) -> list[tuple[nn.Linear, type[nn.Module] | None]] | None:
    """The policy's network as (linear layer, activation after it) pairs, when it is a plain
    MLP of :class:`nn.Linear` layers and ReLU or tanh activations on flat observations (the
    paper's 3 x 64 ReLU network, and ``create_mlp``'s output for any ``net_arch``), else
    None.  Such a network's S-step runs :func:`mlp_gradients` instead of autograd."""
    if type(policy.features_extractor) is not FlattenExtractor:
        return None
    modules = list(policy.mu_net)
    layers: list[tuple[nn.Linear, type[nn.Module] | None]] = []
    i = 0
    while i < len(modules):
        lin = modules[i]
        if type(lin) is not nn.Linear:
            return None
        act = type(modules[i + 1]) if i + 1 < len(modules) else None
        if act is not None and act not in _ACTIVATION_GRADS:
            return None
        layers.append((lin, act))
        i += 2
    return layers if layers and layers[-1][1] is None else None


def mlp_gradients(
    layers: list[tuple[nn.Linear, type[nn.Module] | None]],
    x: th.Tensor,
    mu: th.Tensor,
    lam_w: th.Tensor,
) -> list[th.Tensor]:
    """Gradients of :func:`precision_loss` with respect to the layers' (weight, bias), in
    the order of ``nn.Sequential.parameters()``, by backpropagation written out.

    With weights folded into the precisions (``lam_w = w Lambda``), the loss
    1/(2B) sum_n d_n^T lam_w_n d_n, d = pi(x) - mu, has gradient lam_w d / B at the output;
    each layer then takes two matrix products.  On the 2-core machine a minibatch of the
    paper's network takes 0.80 ms of CPU this way against 1.32 ms through autograd (both
    with Adam's multi-tensor update; benchmarks/s_step.py).
    """
    with th.no_grad():
        hs = [x]
        h = x
        for lin, act in layers:
            h = th.addmm(lin.bias, h, lin.weight.t())
            if act is nn.ReLU:
                h = h.clamp_min_(0.0)
            elif act is nn.Tanh:
                h = h.tanh_()
            hs.append(h)
        d = hs.pop() - mu
        g = th.bmm(lam_w, d.unsqueeze(2)).squeeze(2).div_(len(x))
        grads: list[th.Tensor] = []
        for j in range(len(layers) - 1, -1, -1):
            lin = layers[j][0]
            h_in = hs[j]
            grads.append(g.sum(0))
            grads.append(g.t().mm(h_in))
            if j > 0:
                g = _ACTIVATION_GRADS[layers[j - 1][1]](g.mm(lin.weight), h_in)
        grads.reverse()
        return grads


def _autograd_gradients(
    policy: MDGPSPolicy, o: th.Tensor, mu: th.Tensor, lam: th.Tensor, w: th.Tensor
) -> Callable[[th.Tensor], None]:
    """Sets the policy's gradients of :func:`precision_loss` on minibatch ``idx`` by autograd
    (any network)."""

    def gradients(idx: th.Tensor) -> None:
        loss = precision_loss(policy.mean_actions(o[idx]), mu[idx], lam[idx], w[idx])
        policy.optimizer.zero_grad()
        loss.backward()

    return gradients


def _written_out_gradients(
    policy: MDGPSPolicy,
    layers: list[tuple[nn.Linear, type[nn.Module] | None]],
    o: th.Tensor,
    mu: th.Tensor,
    lam: th.Tensor,
    w: th.Tensor,
) -> Callable[[th.Tensor], None]:
    """Sets the gradients of a plain MLP on minibatch ``idx`` by :func:`mlp_gradients`: the
    normalised inputs, targets and weighted precisions are stacked once, so a minibatch is
    one index."""
    with th.no_grad():
        x = (policy.extract_features(o, policy.features_extractor) - policy.obs_mean)
        x = x / policy.obs_std
    dX, dU = x.shape[1], mu.shape[1]
    rows = th.cat([x, mu, (w[:, None, None] * lam).reshape(len(x), dU * dU)], dim=1)
    params = [p for lin, _ in layers for p in (lin.weight, lin.bias)]

    def gradients(idx: th.Tensor) -> None:
        b = rows[idx]
        grads = mlp_gradients(layers, b[:, :dX], b[:, dX:dX + dU],
                              b[:, dX + dU:].view(-1, dU, dU))
        for p, g in zip(params, grads, strict=True):
            p.grad = g

    return gradients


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

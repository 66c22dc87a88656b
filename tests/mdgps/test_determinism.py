"""Seeded runs are reproducible; predict is deterministic when asked."""

from __future__ import annotations

import numpy as np
import torch as th

from sb3_mdgps.mdgps import MDGPS


def _params(model: MDGPS) -> list[th.Tensor]:
    return [p.detach().clone() for p in model.policy.parameters()]


def test_same_seed_same_run(fast_kwargs: dict) -> None:
    a = MDGPS("PointMass-v0", **fast_kwargs).learn()
    b = MDGPS("PointMass-v0", **fast_kwargs).learn()
    for pa, pb in zip(_params(a), _params(b), strict=True):
        th.testing.assert_close(pa, pb, rtol=0, atol=0)
    ka = a.controllers[2][1].K
    np.testing.assert_array_equal(ka, b.controllers[2][1].K)
    assert np.any(ka != 0)  # the controllers were updated, not left at their zero init


def test_different_seed_different_run(fast_kwargs: dict) -> None:
    a = MDGPS("PointMass-v0", **fast_kwargs).learn()
    fast_kwargs["seed"] += 1
    b = MDGPS("PointMass-v0", **fast_kwargs).learn()
    assert any(not th.equal(pa, pb) for pa, pb in zip(_params(a), _params(b), strict=True))


def test_predict_deterministic_and_stochastic(fast_kwargs: dict) -> None:
    model = MDGPS("PointMass-v0", **fast_kwargs).learn()
    obs = np.tile(np.array([0.5, -0.5, 0.0, 0.1], dtype=np.float32), (4000, 1))
    det1, _ = model.predict(obs, deterministic=True)
    det2, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(det1, det2)
    np.testing.assert_allclose(det1, model.policy.mean_actions_numpy(obs), atol=1e-6)
    sto, _ = model.predict(obs, deterministic=False)
    std = np.sqrt(model.policy.action_var.numpy())
    # Sampling N(mean, diag(action_var)): mean and spread match (4000 draws).
    np.testing.assert_allclose(sto.mean(axis=0), det1[0], atol=5 * std.max() / np.sqrt(4000))
    np.testing.assert_allclose(sto.std(axis=0), std, rtol=0.1)

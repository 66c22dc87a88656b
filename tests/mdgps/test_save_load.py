"""save/load keep the whole training state, and learning after load continues exactly like an
uninterrupted run."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import torch as th

from sb3_mdgps.mdgps import MDGPS


def _assert_same_training_state(a: MDGPS, b: MDGPS) -> None:
    assert a.iteration == b.iteration
    for key, value in a.policy.state_dict().items():
        th.testing.assert_close(value, b.policy.state_dict()[key], rtol=0, atol=0, msg=key)
    sa, sb = a._train_state, b._train_state
    np.testing.assert_array_equal(sa["step_mult"], sb["step_mult"])
    np.testing.assert_array_equal(sa["eta"], sb["eta"])
    for row_a, row_b in zip(sa["controllers"], sb["controllers"], strict=True):
        for ca, cb in zip(row_a, row_b, strict=True):
            for attr in ("K", "k", "cov"):
                np.testing.assert_array_equal(getattr(ca, attr), getattr(cb, attr))
    for row_a, row_b in zip(sa["dynamics_priors"], sb["dynamics_priors"], strict=True):
        for pa, pb in zip(row_a, row_b, strict=True):
            assert pa.n_trajectories == pb.n_trajectories
            if pa.means is not None:
                np.testing.assert_array_equal(pa.means, pb.means)
    assert sa["rng"].bit_generator.state == sb["rng"].bit_generator.state
    assert len(sa["s_step_history"]) == len(sb["s_step_history"])
    for kept_a, kept_b in zip(sa["s_step_history"], sb["s_step_history"], strict=True):
        for xa, xb in zip(kept_a, kept_b, strict=True):
            np.testing.assert_array_equal(xa, xb)


def test_learn_after_load_equals_uninterrupted_run(tmp_path: Path, fast_kwargs: dict) -> None:
    # Four iterations cover the on-policy switch (iteration 1) and the second segment's start.
    fast_kwargs.update(n_iterations=4, segment_delay=2)
    whole = MDGPS("PointMass-v0", **fast_kwargs).learn()

    fast_kwargs.update(n_iterations=2)
    first = MDGPS("PointMass-v0", **fast_kwargs).learn()
    first.save(tmp_path / "half")
    resumed = MDGPS.load(tmp_path / "half", env=gym.make("PointMass-v0"))
    _assert_same_training_state(first, resumed)  # load restored, _setup_model kept it
    assert resumed.n_iterations == 2 and resumed.segment_delay == 2
    resumed.learn()
    _assert_same_training_state(whole, resumed)


def test_adam_state_is_saved(tmp_path: Path, fast_kwargs: dict) -> None:
    model = MDGPS("PointMass-v0", **fast_kwargs).learn()
    model.save(tmp_path / "m.zip")
    loaded = MDGPS.load(tmp_path / "m.zip")
    sa, sb = model.policy.optimizer.state_dict(), loaded.policy.optimizer.state_dict()
    assert sa["state"].keys() == sb["state"].keys() and len(sa["state"]) > 0
    for key in sa["state"]:
        th.testing.assert_close(sa["state"][key]["exp_avg"], sb["state"][key]["exp_avg"])


def test_loaded_model_predicts_without_env(tmp_path: Path, fast_kwargs: dict) -> None:
    model = MDGPS("PointMass-v0", **fast_kwargs).learn()
    model.save(tmp_path / "m.zip")
    loaded = MDGPS.load(tmp_path / "m.zip")
    obs = np.array([[0.3, -0.2, 0.1, 0.0], [1.0, 1.0, 0.0, 0.0]], dtype=np.float32)
    np.testing.assert_array_equal(
        model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0]
    )
    assert bool(loaded.policy.obs_norm_fitted)


def test_policy_alone_saves_and_loads(tmp_path: Path, fast_kwargs: dict) -> None:
    from sb3_mdgps.mdgps import MDGPSPolicy

    model = MDGPS("PointMass-v0", **fast_kwargs).learn()
    model.policy.save(tmp_path / "policy.pt")
    policy = MDGPSPolicy.load(tmp_path / "policy.pt")
    obs = np.array([0.3, -0.2, 0.1, 0.0], dtype=np.float32)
    np.testing.assert_array_equal(
        policy.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
    )
    th.testing.assert_close(policy.action_var, model.policy.action_var)

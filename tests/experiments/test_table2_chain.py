"""Sequential chaining of the Table II ablation: segment 2 starts from segment 1's end states
bit for bit, and a chained run is the uninterrupted run of the same actions."""

from __future__ import annotations

import csv

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers SuperBall-v0)
from sb3_mdgps.experiments.chain import sample_chain
from sb3_mdgps.experiments.report import merge_runs, read_csv, write_outputs
from sb3_mdgps.experiments.table2 import Table2Config, run_arm
from sb3_mdgps.local import LinearGaussianPolicy


@pytest.fixture(scope="module")
def env():
    e = gym.make("SuperBall-v0", observation_mode="state")
    yield e
    e.close()


def _random_controller(rng: np.random.Generator, T: int, dX: int, dU: int, var: float):
    """A state-feedback controller, so actions depend on the exact state reached."""
    K = 0.01 * rng.standard_normal((T, dU, dX))
    k = 0.3 * rng.standard_normal((T, dU))
    return LinearGaussianPolicy(K, k, np.broadcast_to(var * np.eye(dU), (T, dU, dU)))


def _start(env, face: int = 0):
    _, info = env.reset(seed=0, options={"face": face})
    return env.unwrapped.snapshot(), info


def test_segment2_starts_from_segment1_end_states_bit_for_bit(env):
    start, info = _start(env, face=2)
    rng = np.random.default_rng(1)
    dX = info["state"].size
    ctrls = [_random_controller(rng, T, dX, 12, 0.1) for T in (4, 3)]
    seg1, seg2 = sample_chain(env, start, ctrls, n_samples=3, rng=rng)
    assert seg1.X.shape == (3, 5, dX) and seg2.X.shape == (3, 4, dX)
    np.testing.assert_array_equal(seg2.X[:, 0], seg1.X[:, -1])
    np.testing.assert_array_equal(seg2.start_distance, seg1.end_distance)
    # The samples differ from one another (noise), so each sample's own end state is used.
    assert np.ptp(seg1.X[:, -1], axis=0).max() > 0
    # Every chain starts at the face's resting state.
    np.testing.assert_array_equal(seg1.X[:, 0], np.broadcast_to(info["state"], (3, dX)))


def test_chained_run_equals_uninterrupted_run(env):
    start, info = _start(env)
    rng = np.random.default_rng(2)
    dX = info["state"].size
    ctrls = [_random_controller(rng, T, dX, 12, 0.2) for T in (3, 3)]
    seg1, seg2 = sample_chain(env, start, ctrls, n_samples=2, rng=rng)
    for i in range(2):
        # Replay the same actions in one episode, never restoring.  The snapshot at the
        # boundary is still taken: saving continues from the restored state (the contacts'
        # friction anchors, which PyBullet does not save, start afresh), so that every
        # continuation of a snapshot is the same; without it the run differs by ~3e-4 m.
        _, info = env.reset(options={"snapshot": start})
        states = [info["state"]]
        for t, u in enumerate(np.concatenate([seg1.U[i], seg2.U[i]])):
            if t == len(seg1.U[i]):
                env.unwrapped.discard_snapshot(env.unwrapped.snapshot())
            _, _, _, _, info = env.step(u.astype(np.float32))
            states.append(info["state"])
        chained = np.concatenate([seg1.X[i], seg2.X[i, 1:]])
        np.testing.assert_array_equal(np.array(states), chained)
        assert info["distance"] == seg2.end_distance[i]


def test_mean_controllers_are_deterministic(env):
    start, info = _start(env)
    rng = np.random.default_rng(3)
    ctrls = [_random_controller(rng, 3, info["state"].size, 12, 0.5)]
    a = sample_chain(env, start, ctrls, 1, np.random.default_rng(0), mean_only=True)
    b = sample_chain(env, start, ctrls, 1, np.random.default_rng(99), mean_only=True)
    np.testing.assert_array_equal(a[0].X, b[0].X)
    np.testing.assert_array_equal(a[0].U[0, 0], np.clip(ctrls[0].mean(0, info["state"]), -1, 1))


def test_sample_chain_rejects_bad_input(env):
    start, _ = _start(env)
    with pytest.raises(ValueError, match="n_samples"):
        sample_chain(env, start, [LinearGaussianPolicy.constant(2, 96, 12)], 0, None)
    with pytest.raises(ValueError, match="controller"):
        sample_chain(env, start, [], 1, np.random.default_rng(0))


@pytest.fixture(scope="module")
def small_run(env):
    config = Table2Config(segment_steps=3, n_iterations=3, n_samples=2, settle_tail=3)
    return config, [run_arm("sequential", 0, config, env), run_arm("single", 0, config, env)]


def test_small_run_of_both_arms_has_equal_step_budget(small_run):
    config, (seq, single) = small_run
    for it, (a, b) in enumerate(zip(seq.records, single.records, strict=True)):
        assert a.control_steps == b.control_steps == 2 * 6 * (it + 1)
        assert a.episodes == 2 * b.episodes == 2 * 2 * (it + 1)
    # Segment 2 is sampled but not trained before segment 1 has a window of updates.
    assert [r.segments_trained for r in seq.records[: config.stabilisation.window]] == [1] * 3
    assert all(np.isnan(r.kl[1]) for r in seq.records[:3])
    assert all(r.kl[0] > 0 for r in seq.records)
    assert len(seq.records[0].segment_distances) == 2
    # The 10 s distance of a chain is the sum of its segments' distances.
    for r in seq.records:
        assert r.distance_10s == pytest.approx(sum(r.segment_distances), abs=1e-12)


def test_unknown_arm_is_named(env):
    with pytest.raises(ValueError, match="'triple'"):
        run_arm("triple", 0, Table2Config(n_iterations=5), env)


def test_outputs_hold_every_iteration(small_run, tmp_path):
    config, results = small_run
    paths = write_outputs(results, tmp_path / "t2", {"command": "python -m x"})
    assert sorted(p.name for p in paths) == ["curve.png", "summary.json", "table.csv", "table.md"]
    with open(tmp_path / "t2" / "table.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(r["arm"], int(r["iteration"])) for r in rows] == [
        (arm, it) for arm in ("sequential", "single") for it in range(3)
    ]
    got = [float(r["distance_10s"]) for r in rows]
    want = [rec.distance_10s for res in results for rec in res.records]
    np.testing.assert_allclose(got, want, rtol=1e-5)
    md = (tmp_path / "t2" / "table.md").read_text()
    assert "`python -m x`" in md and "3.156" in md and "1.228" in md
    assert (tmp_path / "t2" / "curve.png").read_bytes()[:4] == b"\x89PNG"
    # The CSV holds the curves: reading it back gives the same summaries.
    back = read_csv(tmp_path / "t2" / "table.csv", config)
    assert [(r.arm, r.seed, r.settled_iteration) for r in back] == [
        (r.arm, r.seed, r.settled_iteration) for r in results
    ]
    assert [r.records[-1].segments_trained for r in back] == [
        r.records[-1].segments_trained for r in results
    ]


def test_runs_made_apart_merge_into_one_table(small_run, tmp_path):
    """One process per arm (the 2-core recipe), then one Table II from both folders."""
    config, (seq, single) = small_run
    write_outputs([single], tmp_path / "b", {"command": "python -m x --arms single"})
    write_outputs([seq], tmp_path / "a", {"command": "python -m x --arms sequential"})
    merged = merge_runs([tmp_path / "b", tmp_path / "a"], tmp_path / "t2", config)
    assert [(r.arm, r.seed) for r in merged] == [("sequential", 0), ("single", 0)]
    with open(tmp_path / "t2" / "table.csv") as f:
        rows = list(csv.DictReader(f))
    got = [float(r["distance_10s"]) for r in rows]
    want = [rec.distance_10s for res in (seq, single) for rec in res.records]
    np.testing.assert_allclose(got, want, rtol=1e-5)
    md = (tmp_path / "t2" / "table.md").read_text()
    assert "`python -m x --arms single` and `python -m x --arms sequential`" in md
    # the same arm and seed twice is an error naming both folders
    with pytest.raises(ValueError, match=r"'sequential', seed 0 .* both"):
        merge_runs([tmp_path / "a", tmp_path / "t2"], tmp_path / "t3", config)
    assert not (tmp_path / "t3").exists()
    with pytest.raises(FileNotFoundError, match="no table.csv"):
        merge_runs([tmp_path / "missing"], tmp_path / "t4", config)


def test_saved_chain_warm_starts_an_mdgps_run(env, tmp_path):
    """A chain trained alone, saved, is what an MDGPS run on that face starts from."""
    from sb3_mdgps import MDGPS

    config = Table2Config(segment_steps=3, n_iterations=2, n_samples=2, settle_tail=2)
    run_arm("sequential", 0, config, env, save_to=tmp_path)
    path = tmp_path / "sequential_seed_0.zip"
    assert path.exists()
    saved = MDGPS.load(path, device="cpu").controllers
    run_env = gym.make("SuperBall-v0", observation_mode="limited", initial_faces=[0])
    try:
        model = MDGPS("MlpPolicy", run_env, n_segments=2, segment_steps=3, n_samples=2,
                      init_controllers=str(path))
        got = model.controllers
    finally:
        run_env.close()
    assert len(got) == 1 and len(got[0]) == 2
    for a, b in zip(got[0], saved[0], strict=True):
        np.testing.assert_array_equal(a.K, b.K)
        np.testing.assert_array_equal(a.k, b.k)
    # trained: segment 1's controller is no longer the zero-mean initial one
    assert np.abs(saved[0][0].k).max() > 0

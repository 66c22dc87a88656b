"""Kinematic safety constraint: tension model, safe-action set, projector (paper, Sec. IV.A)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from envs.safety import (
    SafeActionProjector,
    SafeSetError,
    TensionCheck,
    TensionModel,
    build_safe_set,
    load_default_projector,
    load_safe_set,
    save_safe_set,
)
from envs.safety.builder import partial_path
from envs.safety.defaults import CACHE_ENV_VAR, default_cache_dir, default_set_path
from envs.safety.safe_set import SafeSet
from envs.superball.actions import action_to_motor_angles, action_to_rest_lengths
from envs.superball.geometry import CABLES, N_ACTUATED, RODS, nominal_nodes
from envs.superball.params import HEAVY, NORMAL

#: With the current parameters almost no setting stays below 250 N (see the builder's error),
#: so the set-level tests use a limit that keeps about a quarter of the action space.
LIMIT = 400.0


@pytest.fixture(scope="module")
def model() -> TensionModel:
    return TensionModel(NORMAL)


@pytest.fixture(scope="module")
def random_actions() -> np.ndarray:
    return np.random.default_rng(7).uniform(-1.0, 1.0, size=(64, N_ACTUATED))


@pytest.fixture(scope="module")
def small_set() -> SafeSet:
    return build_safe_set(NORMAL, 40, tension_limit=LIMIT, seed=3, batch_size=128)


def _cable_forces(nodes: np.ndarray, tensions: np.ndarray) -> np.ndarray:
    """Net cable force (12, 3) on each node, from positions and tensions alone."""
    v = nodes[CABLES[:, 1]] - nodes[CABLES[:, 0]]
    f = tensions[:, None] * v / np.linalg.norm(v, axis=1, keepdims=True)
    out = np.zeros_like(nodes)
    np.add.at(out, CABLES[:, 0], f)
    np.add.at(out, CABLES[:, 1], -f)
    return out


# --- tension model -----------------------------------------------------------------------
def test_equilibrium_balances_every_rod(model, random_actions):
    """Static equilibrium of rigid rods: on each rod the two end forces are equal, opposite
    and along the rod (zero net force, zero net torque), rods keep their length, and the
    tensions are Hooke's law of the returned shape."""
    eq = model.equilibrium(action_to_rest_lengths(random_actions, NORMAL))
    assert eq.converged.all()
    rest = model.rest_lengths(action_to_rest_lengths(random_actions, NORMAL))
    stiff = np.r_[np.full(12, NORMAL.actuated_stiffness), np.full(12, NORMAL.passive_stiffness)]
    for nodes, tens, r0 in zip(eq.nodes, eq.tensions, rest, strict=True):
        a, b = nodes[RODS[:, 0]], nodes[RODS[:, 1]]
        np.testing.assert_allclose(np.linalg.norm(a - b, axis=1), NORMAL.rod_length, rtol=1e-12)
        f = _cable_forces(nodes, tens)
        fa, fb = f[RODS[:, 0]], f[RODS[:, 1]]
        np.testing.assert_allclose(fa + fb, 0.0, atol=1e-5)
        axis = (a - b) / np.linalg.norm(a - b, axis=1, keepdims=True)
        np.testing.assert_allclose(np.cross(fa, axis), 0.0, atol=1e-5)
        # Rods are compressed: cables pull each end towards the other one.
        assert np.all(np.einsum("rx,rx->r", fa, axis) < 0)
        length = np.linalg.norm(nodes[CABLES[:, 1]] - nodes[CABLES[:, 0]], axis=1)
        np.testing.assert_allclose(tens, stiff * np.maximum(length - r0, 0), atol=1e-9)


def test_equilibrium_is_an_energy_minimum(model):
    """Small rigid motions of single rods only raise the elastic energy (a stable shape)."""
    rest = model.rest_lengths(action_to_rest_lengths(np.full((1, 12), 0.3), NORMAL))[0]
    eq = model.equilibrium(rest[:N_ACTUATED])
    stiff = np.r_[np.full(12, NORMAL.actuated_stiffness), np.full(12, NORMAL.passive_stiffness)]

    def energy(nodes):
        length = np.linalg.norm(nodes[CABLES[:, 1]] - nodes[CABLES[:, 0]], axis=1)
        return 0.5 * np.sum(stiff * np.maximum(length - rest, 0) ** 2)

    e0 = energy(eq.nodes)
    rng = np.random.default_rng(0)
    for _ in range(50):
        nodes = eq.nodes.copy()
        r = rng.integers(6)
        a, b = RODS[r]
        c, half = 0.5 * (nodes[a] + nodes[b]), 0.5 * (nodes[a] - nodes[b])
        w = rng.normal(size=3) * 1e-3
        angle = np.linalg.norm(w)
        k = w / angle
        rot = (half * np.cos(angle) + np.cross(k, half) * np.sin(angle)
               + k * (k @ half) * (1 - np.cos(angle)))
        shift = rng.normal(size=3) * 1e-3
        nodes[a], nodes[b] = c + shift + rot, c + shift - rot
        assert energy(nodes) > e0


def test_symmetric_setting_has_symmetric_tensions(model):
    """Equal actuated rest lengths: by the icosahedral symmetry actuated tensions take two
    values and passive ones alternate; the fully relaxed setting is the least loaded."""
    relaxed = model.action_tensions(-np.ones((1, 12)))[0]
    assert np.unique(relaxed[:12].round(6)).size == 2
    np.testing.assert_allclose(relaxed[12::2], relaxed[12], rtol=1e-9)
    np.testing.assert_allclose(relaxed[13::2], relaxed[13], rtol=1e-9)
    contracted = model.action_tensions(np.ones((1, 12)))[0]
    assert contracted.max() > relaxed.max()


def test_contracting_a_cable_raises_its_tension(model):
    base = np.zeros((13, 12))
    base[1:] += 0.2 * np.eye(12)  # contract motor i a little
    t = model.action_tensions(base)
    assert np.all(t[1:, :12][np.eye(12, dtype=bool)] > t[0, :12])


def test_batch_matches_single_and_chunks(model, random_actions):
    rest = action_to_rest_lengths(random_actions[:5], NORMAL)
    batch = model.equilibrium(rest).tensions
    single = np.array([model.equilibrium(r).tensions for r in rest])
    chunked = TensionModel(NORMAL, chunk_size=2).equilibrium(rest).tensions
    np.testing.assert_allclose(single, batch, atol=1e-6)
    np.testing.assert_allclose(chunked, batch, atol=1e-6)


def test_model_rejects_bad_input(model):
    with pytest.raises(ValueError, match=r"shape \(B, 12\)"):
        model.equilibrium(np.ones((3, 11)))
    with pytest.raises(ValueError, match="non-finite"):
        model.equilibrium(np.full(12, np.nan))
    with pytest.raises(ValueError, match="> 0 m"):
        model.equilibrium(np.full(12, -0.1))
    with pytest.raises(ValueError, match="tol"):
        TensionModel(NORMAL, tol=0.0)


def test_model_matches_pybullet_simulator(model):
    """Settle random settings in the PyBullet robot with gravity off, starting from the
    nominal icosahedron; its time-averaged tensions match the model's within 5 %."""
    from envs.superball.robot import SuperBallRobot
    from envs.superball.world import World

    actions = np.concatenate(
        [-np.ones((1, 12)), np.random.default_rng(11).uniform(-1, 1, size=(3, 12))])
    expected = model.action_tensions(actions)
    for a, want in zip(actions, expected, strict=True):
        world = World(gravity_scale=0.0)
        try:
            robot = SuperBallRobot(world)
            world.add_robot(robot)
            robot.set_node_configuration(nominal_nodes(NORMAL.rod_length) + [0.0, 0.0, 20.0])
            robot.reset_motors(action_to_motor_angles(a, NORMAL))
            world.step_for(4.0)
            steps = int(round(1.0 / world.physics_dt))
            got = np.zeros(24)
            for _ in range(steps):
                world.step()
                got += robot.cable_tensions() / steps
        finally:
            world.close()
        np.testing.assert_allclose(got, want, rtol=0.05)


# --- safe set ------------------------------------------------------------------------------
def test_every_member_is_below_the_limit(small_set, model):
    assert len(small_set) == 40
    assert small_set.actions.dtype == np.float32
    assert np.all(np.abs(small_set.actions) <= 1.0)
    # Recompute the members' tensions independently of the stored figures.
    t = model.action_tensions(small_set.actions.astype(np.float64))
    assert np.all(t.max(axis=1) < LIMIT)
    np.testing.assert_allclose(small_set.max_tensions, t.max(axis=1), rtol=1e-5)


def test_build_keeps_exactly_the_safe_candidates(model):
    """The kept actions are exactly the candidates below the limit, in sampling order."""
    from envs.safety.builder import sample_batch

    s = build_safe_set(NORMAL, 10, tension_limit=LIMIT, seed=5, batch_size=128)
    cand = sample_batch(5, 0, 128)
    safe = model.action_tensions(cand.astype(np.float64)).max(axis=1) < LIMIT
    assert safe.sum() >= 10  # about a quarter of 128
    np.testing.assert_array_equal(s.actions, cand[safe][:10])


def test_resumed_build_equals_uninterrupted(tmp_path):
    out = tmp_path / "set.npz"
    kw = dict(tension_limit=LIMIT, seed=1, batch_size=32)
    part = build_safe_set(NORMAL, 20, out=out, stop_after_batches=1, **kw)
    assert 0 < len(part) < 20 and partial_path(out).is_file() and not out.exists()
    with pytest.raises(SafeSetError, match="interrupted"):
        load_safe_set(partial_path(out))
    with pytest.raises(SafeSetError, match="seed"):
        build_safe_set(NORMAL, 20, out=out, tension_limit=LIMIT, seed=2, batch_size=32)
    resumed = build_safe_set(NORMAL, 20, out=out, **kw)
    whole = build_safe_set(NORMAL, 20, **kw)
    np.testing.assert_array_equal(resumed.actions, whole.actions)
    assert resumed.meta["candidates"] == whole.meta["candidates"]
    assert not partial_path(out).exists()
    np.testing.assert_array_equal(load_safe_set(out, NORMAL, LIMIT).actions, whole.actions)


def test_parallel_build_gives_the_same_set():
    kw = dict(tension_limit=LIMIT, seed=4, batch_size=32)
    np.testing.assert_array_equal(build_safe_set(NORMAL, 12, workers=2, **kw).actions,
                                  build_safe_set(NORMAL, 12, **kw).actions)


def test_impossible_limit_fails_fast_with_figures():
    with pytest.raises(SafeSetError, match=r"0 safe settings among .* below 100 N"):
        build_safe_set(NORMAL, 5, tension_limit=100.0, batch_size=8192)


def test_corrupt_files_are_refused(tmp_path, small_set):
    good = save_safe_set(tmp_path / "good.npz", small_set)
    assert len(load_safe_set(good, NORMAL, LIMIT)) == 40
    raw = good.read_bytes()

    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(SafeSetError, match="corrupt"):
        load_safe_set(truncated)

    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file at all")
    with pytest.raises(SafeSetError, match="corrupt"):
        load_safe_set(garbage)

    # A member edited inside an otherwise valid archive: the checksum catches it.
    edited = tmp_path / "edited.npz"
    acts = small_set.actions.copy()
    acts[0, 0] = 0.999
    with np.load(good) as data:
        meta = json.loads(str(data["meta"]))
    np.savez(edited, actions=acts, max_tensions=small_set.max_tensions,
             meta=np.array(json.dumps(meta)))
    with pytest.raises(SafeSetError, match="checksum"):
        load_safe_set(edited)

    with pytest.raises(FileNotFoundError):
        load_safe_set(tmp_path / "missing.npz")


def test_mismatched_parameters_are_refused(tmp_path, small_set):
    path = save_safe_set(tmp_path / "s.npz", small_set)
    with pytest.raises(SafeSetError, match="passive_rest_length"):
        load_safe_set(path, NORMAL.replace(passive_rest_length=1.0), LIMIT)
    with pytest.raises(SafeSetError, match="tension_limit"):
        load_safe_set(path, NORMAL, 300.0)
    with pytest.raises(SafeSetError, match="tension_limit"):
        # Without an explicit limit, the params' own safe_tension_limit must match.
        load_safe_set(path, NORMAL.replace(safe_tension_limit=LIMIT + 1.0))
    assert len(load_safe_set(path, NORMAL.replace(safe_tension_limit=LIMIT))) == 40
    # Mass and motor speed do not enter the static tensions: the heavy robot shares the set.
    assert len(load_safe_set(path, HEAVY, LIMIT)) == 40


# --- projector -----------------------------------------------------------------------------
@pytest.fixture(scope="module", params=["ivf", "exact"])
def projector(request, small_set) -> SafeActionProjector:
    return SafeActionProjector(small_set.actions, method=request.param, n_cells=6)


def _is_member(a: np.ndarray, members: np.ndarray) -> bool:
    return bool(np.any(np.all(members == a.astype(np.float32), axis=1)))


def test_projection_is_a_member_and_idempotent(projector, small_set):
    rng = np.random.default_rng(2)
    for q in rng.uniform(-1, 1, size=(30, 12)):
        p, moved = projector.project(q)
        assert _is_member(p, small_set.actions)
        assert moved == pytest.approx(np.abs(p - q).sum(), rel=1e-5)
        again, moved_again = projector.project(p)
        np.testing.assert_array_equal(again, p)
        assert moved_again == 0.0


def test_members_project_onto_themselves(projector, small_set):
    for a in small_set.actions[:10].astype(np.float64):
        p, moved = projector.project(a)
        np.testing.assert_array_equal(p, a)
        assert moved == 0.0


def test_exact_projection_is_the_nearest_member(small_set):
    proj = SafeActionProjector(small_set.actions, method="exact")
    q = np.random.default_rng(4).uniform(-1, 1, size=(20, 12))
    brute = np.abs(small_set.actions[None].astype(np.float64) - q[:, None]).sum(axis=2).min(1)
    _, moved = proj.project_batch(q)
    np.testing.assert_allclose(moved, brute, rtol=1e-5)
    # Scanning every cell, the inverted file is exact too.
    full = SafeActionProjector(small_set.actions, n_cells=6, n_probe=6)
    np.testing.assert_allclose(full.project_batch(q)[1], brute, rtol=1e-5)


def test_batch_matches_single_queries(projector):
    q = np.random.default_rng(5).uniform(-1, 1, size=(8, 12))
    pb, mb = projector.project_batch(q)
    for k in range(8):
        p, m = projector.project(q[k])
        np.testing.assert_array_equal(p, pb[k])
        assert m == pytest.approx(mb[k])


# --- tension check: safe commands pass, unsafe ones go to the set -------------------------
@pytest.fixture(scope="module")
def check() -> TensionCheck:
    return TensionCheck(NORMAL, tension_limit=LIMIT)


@pytest.fixture(scope="module", params=["ivf", "exact"])
def checked(request, small_set, check) -> SafeActionProjector:
    return SafeActionProjector(small_set.actions, check=check, method=request.param, n_cells=6)


def test_check_decides_as_the_builder(check, small_set, model):
    """Every member is safe, and on fresh candidates the check keeps exactly what the
    builder's screening keeps."""
    from envs.safety.builder import SCREEN_TOL, sample_batch, screen

    assert check.is_safe(small_set.actions).all()
    cand = sample_batch(9, 0, 256)
    _, kept, _ = screen(TensionModel(NORMAL, tol=SCREEN_TOL), cand, LIMIT)
    np.testing.assert_array_equal(check.is_safe(cand), kept)
    assert 0 < kept.sum() < kept.size
    # The relaxed corner carries about 233 N, the contracted one more than the limit.
    t = check.max_tensions(np.array([-np.ones(12), np.ones(12)]))
    assert t[0] == pytest.approx(233.5, abs=0.5) and t[1] > LIMIT
    np.testing.assert_allclose(t, model.action_tensions(np.array([-np.ones(12), np.ones(12)]))
                               .max(axis=1), atol=1e-3)


def test_safe_action_off_the_set_passes_untouched(checked, check, small_set):
    relaxed = -np.ones(12)
    assert not _is_member(relaxed, small_set.actions)
    p, moved = checked.project(relaxed)
    np.testing.assert_array_equal(p, relaxed)
    assert moved == 0.0
    q = np.random.default_rng(12).uniform(-1, 1, size=(64, 12))
    safe = q[check.is_safe(q)]
    assert len(safe) >= 5
    for a in safe:
        p, moved = checked.project(a)
        np.testing.assert_array_equal(p, a)
        assert moved == 0.0
    # Without the check the same action is replaced by a member.
    p, moved = SafeActionProjector(small_set.actions, method="exact").project(relaxed)
    assert _is_member(p, small_set.actions) and moved > 0.0


def test_unsafe_action_moves_to_the_nearest_member(checked, check, small_set, model):
    contracted = np.ones(12)
    p, moved = checked.project(contracted)
    assert _is_member(p, small_set.actions)
    assert moved == pytest.approx(np.abs(p - contracted).sum(), rel=1e-6) and moved > 0
    assert model.action_tensions(p[None]).max() < LIMIT
    q = np.random.default_rng(13).uniform(-1, 1, size=(40, 12))
    unsafe = q[~check.is_safe(q)]
    assert len(unsafe) >= 10
    brute = np.abs(small_set.actions[None].astype(np.float64) - unsafe[:, None]).sum(2).min(1)
    for a, best in zip(unsafe, brute, strict=True):
        p, moved = checked.project(a)
        assert _is_member(p, small_set.actions)
        if checked.method == "exact":
            assert moved == pytest.approx(best, rel=1e-5)


def test_checked_projection_is_idempotent(checked):
    for a in np.random.default_rng(14).uniform(-1, 1, size=(30, 12)):
        p, _ = checked.project(a)
        again, moved = checked.project(p)
        np.testing.assert_array_equal(again, p)
        assert moved == 0.0


def test_checked_batch_matches_single(checked, check):
    q = np.random.default_rng(15).uniform(-1, 1, size=(24, 12))
    q[0] = -1.0
    q[1] = 1.0
    safe = check.is_safe(q)
    assert safe.any() and not safe.all()
    pb, mb = checked.project_batch(q)
    np.testing.assert_array_equal(mb == 0.0, safe)
    for k in range(len(q)):
        p, m = checked.project(q[k])
        np.testing.assert_array_equal(p, pb[k])
        assert m == pytest.approx(mb[k])
    empty, d = checked.project_batch(np.zeros((0, 12)))
    assert empty.shape == (0, 12) and d.shape == (0,)


def test_check_rejects_bad_input(check):
    with pytest.raises(ValueError, match="tension_limit"):
        TensionCheck(NORMAL, tension_limit=0.0)
    with pytest.raises(ValueError, match=r"\[-1, 1\].*1.5"):
        check.max_tensions(np.full((1, 12), 1.5))
    with pytest.raises(ValueError, match=r"\(B, 12\)"):
        check.is_safe(np.zeros(12))
    with pytest.raises(TypeError, match="TensionCheck"):
        SafeActionProjector(np.zeros((3, 12)), check=LIMIT)


def test_projector_rejects_bad_input(projector):
    with pytest.raises(ValueError, match=r"\(12,\)"):
        projector.project(np.zeros(11))
    with pytest.raises(ValueError, match="non-finite"):
        projector.project(np.full(12, np.inf))
    with pytest.raises(ValueError, match=r"\(B, 12\)"):
        projector.project_batch(np.zeros(12))
    with pytest.raises(ValueError, match=r"\[-1, 1\].*-2"):
        projector.project(np.r_[-2.0, np.zeros(11)])
    with pytest.raises(ValueError, match="method"):
        SafeActionProjector(np.zeros((3, 12)), method="flann")


def test_projector_is_read_only(projector):
    with pytest.raises(ValueError, match="read-only"):
        projector.points[0, 0] = 0.5


# --- default set ---------------------------------------------------------------------------
def test_default_projector_builds_once_and_caches(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV_VAR, str(tmp_path))
    assert default_cache_dir() == tmp_path
    path = default_set_path(NORMAL, 30, 0, LIMIT)
    assert path.parent == tmp_path and not path.exists()
    proj = load_default_projector(NORMAL, size=30, tension_limit=LIMIT, progress=False)
    assert path.is_file() and proj.size == 30
    stamp = path.stat().st_mtime_ns
    again = load_default_projector(NORMAL, size=30, tension_limit=LIMIT, progress=False)
    assert path.stat().st_mtime_ns == stamp  # loaded, not rebuilt
    assert again is proj  # one shared projector per set file and settings
    assert proj.check is not None and proj.check.tension_limit == LIMIT
    # The heavy robot's tensions are the normal one's: same set, same projector.
    assert load_default_projector(HEAVY, size=30, tension_limit=LIMIT, progress=False) is proj
    other = load_default_projector(NORMAL, size=30, tension_limit=LIMIT, progress=False,
                                   method="exact")
    assert other is not proj
    np.testing.assert_array_equal(other.points, proj.points)
    unchecked = load_default_projector(NORMAL, size=30, tension_limit=LIMIT, progress=False,
                                       check_tensions=False)
    assert unchecked.check is None
    # A different limit is a different set, never the cached one.
    assert default_set_path(NORMAL, 30, 0, 350.0) != path
    path.write_bytes(b"corrupted")
    with pytest.raises(SafeSetError, match="corrupt"):
        load_default_projector(NORMAL, size=30, tension_limit=LIMIT, progress=False)


def test_command_line_builds_resumes_and_refuses(tmp_path, capsys):
    from envs.safety.build import main

    out = tmp_path / "cli.npz"
    args = ["--size", "8", "--limit", str(LIMIT), "--out", str(out), "--batch-size", "32",
            "--no-progress"]
    assert main(args) == 0
    assert len(load_safe_set(out, NORMAL, LIMIT)) == 8
    assert main(args) == 0
    assert "already complete" in capsys.readouterr().out
    # Same file, other limit: refused with the mismatching field named.
    assert main([*args[:2], "--limit", "350", *args[4:]]) == 2
    assert "tension_limit" in capsys.readouterr().err

"""Kinematic safety constraint: tension model, safe-action set, projector (paper, Sec. IV.A)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from envs.superball.actions import action_to_motor_angles, action_to_rest_lengths
from envs.superball.cables import POS, QUAT, CableNetwork
from envs.superball.geometry import N_ACTUATED, RODS, nominal_nodes
from envs.superball.params import HEAVY, NORMAL
from envs.superball.safety import (
    SafeActionProjector,
    SafeSetError,
    TensionCheck,
    TensionModel,
    build_safe_set,
    load_default_projector,
    load_safe_set,
    save_safe_set,
)
from envs.superball.safety.builder import partial_path
from envs.superball.safety.defaults import CACHE_ENV_VAR, default_cache_dir, default_set_path
from envs.superball.safety.safe_set import SafeSet

#: The set-level tests use a limit that keeps about half of the action space (250 N, the
#: robot's own limit, keeps about 3 %; see test_default_limit_keeps_a_few_percent).
LIMIT = 300.0


@pytest.fixture(scope="module")
def model() -> TensionModel:
    return TensionModel(NORMAL)


@pytest.fixture(scope="module")
def random_actions() -> np.ndarray:
    return np.random.default_rng(7).uniform(-1.0, 1.0, size=(64, N_ACTUATED))


@pytest.fixture(scope="module")
def small_set() -> SafeSet:
    return build_safe_set(NORMAL, 40, tension_limit=LIMIT, seed=3, batch_size=128)


def _rod_rows(centres: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """CableNetwork's rod rows (6, 13) of rods at rest at the given poses."""
    rows = np.zeros((6, 13))
    rows[:, POS] = centres
    rows[:, QUAT] = Rotation.from_matrix(rotations).as_quat()  # (x, y, z, w)
    return rows


# --- tension model -----------------------------------------------------------------------
def test_equilibrium_balances_every_rod(model, random_actions):
    """Static equilibrium of rigid rods with the cables between their surface anchors, as the
    dynamics (CableNetwork) measures them: zero net force and torque on every rod, the
    network's tensions equal to the model's, rods rigid and of their length."""
    rest = model.rest_lengths(action_to_rest_lengths(random_actions, NORMAL))
    eq = model.equilibrium(rest[:, :N_ACTUATED])
    assert eq.converged.all() and (eq.residual <= model.tol).all()
    net = CableNetwork(NORMAL)
    for k in range(len(rest)):
        rot = eq.rotations[k]
        np.testing.assert_allclose(rot @ rot.transpose(0, 2, 1), np.broadcast_to(np.eye(3),
                                   (6, 3, 3)), atol=1e-12)
        rows = _rod_rows(eq.centres[k], rot)
        nodes = net.nodes(rows)[:, :3]
        np.testing.assert_allclose(nodes, eq.nodes[k], atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(nodes[RODS[:, 0]] - nodes[RODS[:, 1]], axis=1),
                                   NORMAL.rod_length, rtol=1e-12)
        tension, wrench = net.wrenches(rows, rest[k], dt=1e-3)
        np.testing.assert_allclose(tension, eq.tensions[k], atol=1e-9)
        np.testing.assert_allclose(wrench[:12], 0.0, atol=1e-5)  # forces (N), torques (N m)
        # The anchors are on the surface: a rod's cables also twist it about its own axis,
        # and those torques balance too.
        axes = rot[:, :, 2]
        _, pos, _ = net.anchors(rows)
        off_axis = pos - eq.centres[k][net.end_rod]
        radial = off_axis - np.einsum("ckx,ckx->ck", off_axis, axes[net.end_rod])[..., None] \
            * axes[net.end_rod]
        np.testing.assert_allclose(np.linalg.norm(radial, axis=2), NORMAL.rod_radius,
                                   rtol=1e-9)


def test_equilibrium_is_an_energy_minimum(model):
    """Small rigid motions of single rods, spins about their own axes included, only raise the
    elastic energy measured by CableNetwork (a stable shape)."""
    rest = model.rest_lengths(action_to_rest_lengths(np.full((1, 12), 0.3), NORMAL))[0]
    eq = model.equilibrium(rest[:N_ACTUATED])
    net = CableNetwork(NORMAL)

    def energy(centres, rotations):
        _, length, _ = net.cables(_rod_rows(centres, rotations))
        return 0.5 * np.sum(net.stiffness * np.maximum(length - rest, 0) ** 2)

    e0 = energy(eq.centres, eq.rotations)
    assert e0 == pytest.approx(model.energy(eq.centres[None], eq.rotations[None],
                                            rest[None])[0], rel=1e-12)
    rng = np.random.default_rng(0)
    for trial in range(60):
        c, rot = eq.centres.copy(), eq.rotations.copy()
        r = rng.integers(6)
        if trial % 3 == 0:  # pure spin about the rod's own axis
            w = rot[r, :, 2] * rng.choice([-1.0, 1.0]) * 1e-3
        else:
            w = rng.normal(size=3) * 1e-3
            c[r] += rng.normal(size=3) * 1e-3
        rot[r] = Rotation.from_rotvec(w).as_matrix() @ rot[r]
        assert energy(c, rot) > e0


def test_gradient_and_hessian_match_finite_differences(model, random_actions):
    """Away from equilibrium: the gradient is the energy's derivative along retracted steps,
    the Hessian the gradient's (symmetrised), and the compiled cables, gradient and Hessian
    the numpy formulas'."""
    rest = model.rest_lengths(action_to_rest_lengths(random_actions[:3], NORMAL))
    c, rot = model._initial_guess(rest)
    c = c + np.random.default_rng(1).normal(size=c.shape) * 1e-2
    grad, hess = model.gradient(c, rot, rest), model.hessian(c, rot, rest)
    np.testing.assert_allclose(hess, model.hessian_reference(c, rot, rest), atol=1e-8)
    compiled, reference = model._cables(c, rot, rest), model._cables_reference(c, rot, rest)
    for x, y in zip(compiled, reference, strict=True):
        np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(grad, model._gradient_reference(*reference[:2], reference[3])[0],
                               atol=1e-10)
    np.testing.assert_allclose(hess, hess.transpose(0, 2, 1), atol=1e-8)
    eps = 1e-6
    g_fd, h_fd = np.empty_like(grad), np.empty_like(hess)
    for i in range(36):
        step = np.zeros((3, 36))
        step[:, i] = eps
        plus, minus = model.retract(c, rot, step), model.retract(c, rot, -step)
        g_fd[:, i] = (model.energy(*plus, rest) - model.energy(*minus, rest)) / (2 * eps)
        h_fd[:, :, i] = (model.gradient(*plus, rest) - model.gradient(*minus, rest)) / (2 * eps)
    np.testing.assert_allclose(grad, g_fd, atol=1e-5 * np.abs(grad).max())
    h_fd = 0.5 * (h_fd + h_fd.transpose(0, 2, 1))
    np.testing.assert_allclose(hess, h_fd, atol=1e-7 * np.abs(hess).max())
    # Along a random direction the energy's second difference is the Hessian's quadratic form
    # (the geometric-stiffness term included: the retraction is the exponential map).
    d = np.random.default_rng(2).normal(size=(3, 36))
    e = 1e-4
    second = (model.energy(*model.retract(c, rot, e * d), rest) - 2 * model.energy(c, rot, rest)
              + model.energy(*model.retract(c, rot, -e * d), rest)) / e**2
    np.testing.assert_allclose(second, np.einsum("bi,bij,bj->b", d, hess, d), rtol=1e-5)


def test_warm_start_needs_about_two_newton_steps():
    m = TensionModel(NORMAL, tol=1e-4)  # the builder's screening tolerance
    acts = np.random.default_rng(8).uniform(-1, 1, size=(512, 12))
    eq = m.equilibrium(action_to_rest_lengths(acts, NORMAL))
    assert eq.converged.all()
    assert eq.iterations.mean() < 2.6 and eq.iterations.max() <= 6


def test_symmetric_setting_has_symmetric_tensions(model):
    """Equal actuated rest lengths: by the icosahedral symmetry actuated tensions take two
    values and passive ones alternate; the fully relaxed setting is the least loaded, with a
    mean near NTRT's rest tension (about 105 N)."""
    relaxed = model.action_tensions(-np.ones((1, 12)))[0]
    assert np.unique(relaxed[:12].round(6)).size == 2
    np.testing.assert_allclose(relaxed[12::2], relaxed[12], rtol=1e-9)
    np.testing.assert_allclose(relaxed[13::2], relaxed[13], rtol=1e-9)
    assert 95.0 < relaxed.mean() < 120.0
    contracted = model.action_tensions(np.ones((1, 12)))[0]
    assert contracted.max() > relaxed.max()


def test_contracting_a_cable_raises_its_tension(model):
    base = np.zeros((13, 12))
    base[1:] += 0.2 * np.eye(12)  # contract motor i a little
    t = model.action_tensions(base)
    assert np.all(t[1:, :12][np.eye(12, dtype=bool)] > t[0, :12])


def test_batch_matches_single_and_chunks(model, random_actions):
    rest = action_to_rest_lengths(random_actions[:5], NORMAL)
    batch = model.equilibrium(rest)
    single = np.array([model.equilibrium(r).tensions for r in rest])
    chunked = TensionModel(NORMAL, chunk_size=2).equilibrium(rest).tensions
    np.testing.assert_allclose(single, batch.tensions, atol=1e-6)
    np.testing.assert_allclose(chunked, batch.tensions, atol=1e-6)
    # The compiled single-setting path takes the same steps to the same tensions.
    for r, t, its in zip(rest, batch.tensions, batch.iterations, strict=True):
        t_one, res, its_one, ok = model.equilibrium_one(r)
        assert ok and res <= model.tol and its_one == its
        np.testing.assert_allclose(t_one, t, atol=1e-8)


def test_model_rejects_bad_input(model):
    with pytest.raises(ValueError, match=r"shape \(B, 12\)"):
        model.equilibrium(np.ones((3, 11)))
    with pytest.raises(ValueError, match="non-finite"):
        model.equilibrium(np.full(12, np.nan))
    with pytest.raises(ValueError, match="> 0 m"):
        model.equilibrium(np.full(12, -0.1))
    with pytest.raises(ValueError, match="non-finite"):
        model.equilibrium_one(np.full(12, np.nan))
    with pytest.raises(ValueError, match="shape"):
        model.equilibrium_one(np.ones(11))
    with pytest.raises(ValueError, match="tol"):
        TensionModel(NORMAL, tol=0.0)


def _settle_without_gravity(params, start, motor_angles, settle_s, average_s=1.0):
    """The PyBullet robot placed by ``start(robot)``, motors at ``motor_angles``, settled for
    ``settle_s`` without gravity: its tensions averaged over ``average_s``, its rest lengths."""
    from envs.superball.robot import SuperBallRobot
    from envs.superball.world import World

    world = World(gravity_scale=0.0)
    try:
        robot = SuperBallRobot(world, params)
        world.add_robot(robot)
        start(robot)
        robot.reset_motors(motor_angles)
        if settle_s:
            world.step_for(settle_s)
        steps = int(round(average_s / world.physics_dt))
        got = np.zeros(24)
        for _ in range(steps):
            world.step()
            got += robot.cable_tensions() / steps
        return got, robot.rest_lengths.copy(), robot.kinetic_energy()
    finally:
        world.close()


def test_model_matches_pybullet_simulator(model):
    """Settle random settings in the PyBullet robot (surface anchors) with gravity off,
    starting from the nominal icosahedron; its time-averaged tensions match the model's to
    within 1 N (0.3 % measured).  The motors' 400 N tension cap is lifted: the violent start
    from the unstressed shape would otherwise pay cable out (it lengthened one by 0.28 m),
    and the cap does not enter a static setting below it."""
    actions = np.concatenate(
        [-np.ones((1, 12)), np.random.default_rng(11).uniform(-1, 1, size=(3, 12))])
    expected = model.action_tensions(actions)
    params = NORMAL.replace(tension_cap=1e6)
    nodes = nominal_nodes(NORMAL.rod_length) + [0.0, 0.0, 20.0]
    for a, want in zip(actions, expected, strict=True):
        got, rest, _ = _settle_without_gravity(
            params, lambda robot: robot.set_node_configuration(nodes),
            action_to_motor_angles(a, NORMAL), settle_s=5.0)
        np.testing.assert_allclose(rest[:12], action_to_rest_lengths(a, NORMAL), atol=1e-12)
        np.testing.assert_allclose(got, want, atol=1.0)


def test_model_equilibrium_is_at_rest_in_pybullet(model):
    """Placed at the model's equilibrium (rod poses, spins included), the PyBullet robot
    without gravity stays there: its tensions keep the model's to within 1e-6 N."""
    actions = np.concatenate(
        [-np.ones((1, 12)), np.random.default_rng(12).uniform(-1, 1, size=(2, 12))])
    eq = model.equilibrium(action_to_rest_lengths(actions, NORMAL))
    zero = np.zeros((6, 3))
    for k, a in enumerate(actions):
        def place(robot, k=k):
            robot.set_rod_poses(eq.centres[k] + [0.0, 0.0, 20.0],
                                Rotation.from_matrix(eq.rotations[k]).as_quat(), zero, zero)

        got, _, kinetic = _settle_without_gravity(NORMAL, place,
                                                  action_to_motor_angles(a, NORMAL), settle_s=0.0)
        np.testing.assert_allclose(got, eq.tensions[k], atol=1e-6)
        assert kinetic < 1e-9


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
    from envs.superball.safety.builder import sample_batch

    s = build_safe_set(NORMAL, 10, tension_limit=LIMIT, seed=5, batch_size=128)
    cand = sample_batch(5, 0, 128)
    safe = model.action_tensions(cand.astype(np.float64)).max(axis=1) < LIMIT
    assert safe.sum() >= 10  # about half of 128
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
    # The passive rest length follows from the pretension, the anchors from the rod radius.
    with pytest.raises(SafeSetError, match="passive_pretension"):
        load_safe_set(path, NORMAL.replace(passive_pretension=20.0), LIMIT)
    with pytest.raises(SafeSetError, match="rod_radius"):
        load_safe_set(path, NORMAL.replace(rod_radius=0.04), LIMIT)
    with pytest.raises(SafeSetError, match="tension_limit"):
        load_safe_set(path, NORMAL, 350.0)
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
    from envs.superball.safety.builder import SCREEN_TOL, sample_batch, screen

    assert check.is_safe(small_set.actions).all()
    cand = sample_batch(9, 0, 256)
    _, kept, _ = screen(TensionModel(NORMAL, tol=SCREEN_TOL), cand, LIMIT)
    np.testing.assert_array_equal(check.is_safe(cand), kept)
    assert 0 < kept.sum() < kept.size
    # One setting at a time (the compiled path) decides exactly as the batch.
    np.testing.assert_array_equal([check.is_safe(c[None])[0] for c in cand], kept)
    # The relaxed corner's largest tension is about 125 N, the contracted one's above the limit.
    t = check.max_tensions(np.array([-np.ones(12), np.ones(12)]))
    assert t[0] == pytest.approx(124.6, abs=0.5) and t[1] > LIMIT
    np.testing.assert_allclose(t, model.action_tensions(np.array([-np.ones(12), np.ones(12)]))
                               .max(axis=1), atol=1e-3)


def test_default_limit_keeps_a_few_percent():
    """At the robot's own 250 N limit (the hardware's) the set is not empty: about 3 % of
    uniform settings pass, the relaxed corner among them, as NTRT's ~105 N rest tension and
    ~190-235 N flop peaks suggest."""
    assert NORMAL.safe_tension_limit == 250.0
    s = build_safe_set(NORMAL, 10, seed=6, batch_size=1024)
    assert len(s) == 10 and s.max_tensions.max() < 250.0
    cand = TensionCheck(NORMAL)
    frac = cand.is_safe(np.random.default_rng(0).uniform(-1, 1, size=(2048, 12))).mean()
    assert 0.01 < frac < 0.06
    assert cand.is_safe(-np.ones((1, 12)))[0] and not cand.is_safe(np.ones((1, 12)))[0]


def test_verdict_near_the_limit_comes_from_the_batch(monkeypatch):
    """A single-setting verdict within DECISIVE_MARGIN of the limit is confirmed by the
    builder's batched solve; repeated commands are answered from the cache."""
    from envs.superball.safety import check as check_mod

    a = np.random.default_rng(16).uniform(-1, 1, size=(1, 12))
    t = TensionCheck(NORMAL).max_tensions(a)[0]
    for limit, safe in ((t + 0.5 * check_mod.DECISIVE_MARGIN, True),
                        (t - 0.5 * check_mod.DECISIVE_MARGIN, False),
                        (t + 10.0, True), (t - 10.0, False)):
        chk = TensionCheck(NORMAL, tension_limit=limit)
        assert chk.is_safe(a)[0] == safe
        assert chk.confirmations == (1 if abs(limit - t) < 1.0 else 0)
    chk = TensionCheck(NORMAL, tension_limit=t + 10.0)
    calls = []
    solve = chk.model.equilibrium_one
    monkeypatch.setattr(chk.model, "equilibrium_one", lambda x: calls.append(1) or solve(x))
    for _ in range(3):
        assert chk.is_safe(a)[0]
    assert chk.max_tension_one(a[0]) == pytest.approx(t, abs=1e-8)
    assert len(calls) == 1
    for b in np.random.default_rng(17).uniform(-1, 1, size=(check_mod.CACHE_SIZE + 5, 12)):
        chk.is_safe(b[None])
    assert len(chk._cache) == check_mod.CACHE_SIZE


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
    with pytest.raises(ValueError, match=r"\(12,\)"):
        check.is_safe_one(np.zeros((2, 12)))
    with pytest.raises(ValueError, match="non-finite"):
        check.is_safe_one(np.full(12, np.nan))
    with pytest.raises(ValueError, match=r"\[-1, 1\]"):
        check.max_tension_one(np.full(12, -1.5))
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
    from envs.superball.safety.build import main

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

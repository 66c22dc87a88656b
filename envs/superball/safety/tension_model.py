"""Static cable tensions of SUPERball for given actuated rest lengths (paper, Section IV.A).

The paper screens motor settings with "a simple forward kinematics model": the robot's static
equilibrium shape without gravity, and the cable tensions in that shape.  Here that
equilibrium is the minimum of the cables' elastic energy

    E = sum_c 1/2 k_c max(l_c - L0_c, 0)^2,

cables being tension-only linear springs, over all poses of six *exactly rigid* rods.  The
cables end where the dynamics (:class:`~envs.superball.cables.CableNetwork`) attaches them:
on the rod surface, at anchors ``o = R_r b`` fixed in each rod's body frame
(:func:`~envs.superball.geometry.anchor_offsets`, as NTRT places them), and ``l_c`` is the
anchor-to-anchor length.  An anchor sits one rod radius off the axis, so a rod's spin about its
own axis matters, and rod ``r`` is parametrised by its centre ``c_r`` and full rotation
``R_r``.

The minimiser is a batched Riemannian Newton method on (R^3 x SO(3))^6.  A step is
``(dc_r, w_r)`` per rod, retracted by ``c_r <- c_r + dc_r`` and ``R_r <- exp([w_r]) R_r`` (a
rotation vector in the world frame), so an anchor moves to ``exp([w]) o = o + w x o +
1/2 w x (w x o) + ...``.  The Hessian of the energy in these coordinates is the cables'
stiffness carried through the rigid-body Jacobian (an anchor's displacement is
``dc - [o]x w``) plus, from the second-order term, the geometric stiffness of each anchor's
energy gradient ``g``: ``1/2 (g o^T + o g^T) - (g . o) I`` on its rod's rotation block.
Levenberg damping handles the six rigid-body null modes and non-convex regions; an Armijo
backtracking line search guarantees descent.

Every setting starts from a second-order Taylor expansion of the equilibrium about the middle
of the actuated range, so about two Newton steps reach the tolerance.  The iteration is
vectorised over settings (active sets, batched LAPACK solves, the line search); the per-setting
kinematics, gradient and Hessian, some hundred tiny operations each, are compiled loops over
the batch (numba, as the simulator's kernel), held by the tests to the numpy formulas kept
beside them (``_cables_reference``, ``_gradient_reference``, ``_hessian_reference``).
:meth:`TensionModel.equilibrium_one` runs the same iteration for one setting as one compiled
call, for the per-control-step safety check.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numba import njit
from threadpoolctl import ThreadpoolController

from envs.superball.actions import action_to_rest_lengths
from envs.superball.geometry import (
    CABLES,
    N_ACTUATED,
    N_CABLES,
    N_NODES,
    N_RODS,
    RODS,
    anchor_offsets,
    node_to_rod,
    nominal_nodes,
    quaternion_matrices,
    rod_poses_from_nodes,
)
from envs.superball.params import NORMAL, SuperBallParams

#: Tangent coordinates: per rod a centre step (3) then a rotation vector (3); 36 numbers.
_N_Q = 6 * N_RODS

#: Relative Levenberg damping (fraction of the largest cable stiffness, N/m); it only has to
#: lift the rigid-body null modes, whose gradient is zero by symmetry.
_DAMPING_REL = 1e-6
#: Damping factor up when a Newton direction is not a descent direction, down after a step.
_DAMPING_GROWTH = 10.0
_MAX_DAMPING_RAISES = 20
_ARMIJO = 1e-4
#: Residual (N) of the mid-range equilibrium the warm start expands about.
_PREDICTOR_TOL = 1e-9
#: Rest-length step (m) of the finite differences for the predictor's second derivatives.
_FD_STEP = 1e-3
_MAX_BACKTRACKS = 30


@functools.cache
def _blas_controller() -> ThreadpoolController:
    # Scanning the loaded libraries costs about 10 ms, which would dominate a single-setting
    # solve; limiting through a kept controller costs microseconds.
    return ThreadpoolController()


@dataclass(frozen=True)
class Equilibrium:
    """Result of :meth:`TensionModel.equilibrium` for a batch of ``B`` settings."""

    nodes: np.ndarray  #: (B, 12, 3) m, rod ends on the axis (centred arbitrarily, no gravity)
    tensions: np.ndarray  #: (B, 24) N, cable tensions, actuated first
    residual: np.ndarray  #: (B,) largest generalised force left (N, N*m)
    iterations: np.ndarray  #: (B,) Newton iterations used
    converged: np.ndarray  #: (B,) bool, residual below the tolerance
    centres: np.ndarray  #: (B, 6, 3) m, rod centres
    rotations: np.ndarray  #: (B, 6, 3, 3) rod rotations (body frame of ``anchor_offsets``)


def _skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices (..., 3, 3) of vectors (..., 3): ``_skew(a) @ b == a x b``."""
    out = np.zeros((*v.shape, 3))
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    out[..., 0, 1], out[..., 0, 2] = -z, y
    out[..., 1, 0], out[..., 1, 2] = z, -x
    out[..., 2, 0], out[..., 2, 1] = -y, x
    return out


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (np.cross, without its generality's overhead)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def rotation_exp(w: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of rotation vectors (..., 3) (Rodrigues' formula)."""
    theta2 = np.einsum("...x,...x->...", w, w)
    theta = np.sqrt(theta2)
    small = theta2 < 1e-12
    safe = np.where(small, 1.0, theta)
    # sin(t)/t and (1 - cos(t))/t^2, by their series where t is tiny
    a = np.where(small, 1.0 - theta2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta2 / 24.0, (1.0 - np.cos(safe)) / (safe * safe))
    k = _skew(w)
    out = a[..., None, None] * k + b[..., None, None] * (k @ k)
    out[..., 0, 0] += 1.0
    out[..., 1, 1] += 1.0
    out[..., 2, 2] += 1.0
    return out


@njit(cache=True)
def _assemble_hessian(o, n, length, tension, stiffness, end_rod, out):  # pragma: no cover
    """Compiled :meth:`TensionModel._hessian_reference`, cable by cable into ``out``
    (B, 36, 36): per cable the blocks ``a j_e j_e'^T + b s_e s_e' G(e, e')`` of its two ends
    ``e, e'`` (``j_e = s_e [n; o_e x n]``, ``G = A_e^T A_e'`` for ``A_e = [I, -[o_e]x]``) and
    each end's geometric stiffness.  Slack cables contribute nothing."""
    nb, nc = tension.shape
    jj = np.empty((2, 6))
    sg = (-1.0, 1.0)
    for b in range(nb):
        h = out[b]
        h[:, :] = 0.0
        for c in range(nc):
            t = tension[b, c]
            if t <= 0.0:
                continue
            beta = t / length[b, c]
            alpha = stiffness[c] - beta
            nx, ny, nz = n[b, c, 0], n[b, c, 1], n[b, c, 2]
            for e in range(2):
                ox, oy, oz = o[b, 2 * c + e, 0], o[b, 2 * c + e, 1], o[b, 2 * c + e, 2]
                s = sg[e]
                jj[e, 0], jj[e, 1], jj[e, 2] = s * nx, s * ny, s * nz
                jj[e, 3] = s * (oy * nz - oz * ny)
                jj[e, 4] = s * (oz * nx - ox * nz)
                jj[e, 5] = s * (ox * ny - oy * nx)
            for e in range(2):
                re = 6 * end_rod[c, e]
                ax, ay, az = o[b, 2 * c + e, 0], o[b, 2 * c + e, 1], o[b, 2 * c + e, 2]
                for f in range(2):
                    rf = 6 * end_rod[c, f]
                    bx, by, bz = o[b, 2 * c + f, 0], o[b, 2 * c + f, 1], o[b, 2 * c + f, 2]
                    bs = beta * sg[e] * sg[f]
                    for i in range(6):
                        for k in range(6):
                            h[re + i, rf + k] += alpha * jj[e, i] * jj[f, k]
                    # beta G(e, f): [[I, -[o_f]x], [[o_e]x, (o_e . o_f) I - o_f o_e^T]]
                    for i in range(3):
                        h[re + i, rf + i] += bs
                    h[re + 0, rf + 4] += bs * bz
                    h[re + 0, rf + 5] -= bs * by
                    h[re + 1, rf + 3] -= bs * bz
                    h[re + 1, rf + 5] += bs * bx
                    h[re + 2, rf + 3] += bs * by
                    h[re + 2, rf + 4] -= bs * bx
                    h[re + 3, rf + 1] -= bs * az
                    h[re + 3, rf + 2] += bs * ay
                    h[re + 4, rf + 0] += bs * az
                    h[re + 4, rf + 2] -= bs * ax
                    h[re + 5, rf + 0] -= bs * ay
                    h[re + 5, rf + 1] += bs * ax
                    dot = ax * bx + ay * by + az * bz
                    oa = (ax, ay, az)
                    ob = (bx, by, bz)
                    for i in range(3):
                        for k in range(3):
                            v = -ob[i] * oa[k]
                            if i == k:
                                v += dot
                            h[re + 3 + i, rf + 3 + k] += bs * v
                # geometric stiffness of this end: g = s T n at o
                s = sg[e] * t
                gv = (s * nx, s * ny, s * nz)
                oa = (ax, ay, az)
                go = gv[0] * ax + gv[1] * ay + gv[2] * az
                for i in range(3):
                    for k in range(3):
                        v = 0.5 * (gv[i] * oa[k] + oa[i] * gv[k])
                        if i == k:
                            v -= go
                        h[re + 3 + i, re + 3 + k] += v


@njit(cache=True)
def _pose_cables(c, rot, rest, offsets, anchor_rod, stiffness, o, n, length, tension):
    """One setting's anchors o (48, 3), directions n, lengths, tensions (24,) of rods at
    ``c`` (6, 3), ``rot`` (6, 3, 3); returns the energy (compiled :meth:`_cables`)."""
    for a in range(offsets.shape[0]):
        r = anchor_rod[a]
        for i in range(3):
            o[a, i] = rot[r, i, 0] * offsets[a, 0] + rot[r, i, 1] * offsets[a, 1] \
                + rot[r, i, 2] * offsets[a, 2]
    energy = 0.0
    for k in range(tension.shape[0]):
        r0, r1 = anchor_rod[2 * k], anchor_rod[2 * k + 1]
        sq = 0.0
        for i in range(3):
            d = c[r1, i] + o[2 * k + 1, i] - c[r0, i] - o[2 * k, i]
            n[k, i] = d
            sq += d * d
        ln = np.sqrt(sq)
        length[k] = ln
        for i in range(3):
            n[k, i] /= ln
        t = stiffness[k] * max(ln - rest[k], 0.0)
        tension[k] = t
        energy += 0.5 * t * t / stiffness[k]
    return energy


@njit(cache=True)
def _pose_energy(c, rot, rest, offsets, anchor_rod, stiffness):
    na, nc = offsets.shape[0], rest.shape[0]
    return _pose_cables(c, rot, rest, offsets, anchor_rod, stiffness, np.empty((na, 3)),
                        np.empty((nc, 3)), np.empty(nc), np.empty(nc))


@njit(cache=True)
def _retract_one(c, rot, step, t, c_out, rot_out):
    """``c + t dc`` and ``exp([t w]) R`` per rod (compiled :meth:`TensionModel.retract`)."""
    e = np.empty((3, 3))
    for r in range(c.shape[0]):
        wx, wy, wz = t * step[6 * r + 3], t * step[6 * r + 4], t * step[6 * r + 5]
        th2 = wx * wx + wy * wy + wz * wz
        if th2 < 1e-12:
            a, b = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
        else:
            th = np.sqrt(th2)
            a, b = np.sin(th) / th, (1.0 - np.cos(th)) / th2
        # exp([w]) = I + a [w]x + b [w]x^2, [w]x^2 = w w^T - |w|^2 I
        e[0, 0] = 1.0 + b * (wx * wx - th2)
        e[1, 1] = 1.0 + b * (wy * wy - th2)
        e[2, 2] = 1.0 + b * (wz * wz - th2)
        e[0, 1], e[1, 0] = b * wx * wy - a * wz, b * wx * wy + a * wz
        e[0, 2], e[2, 0] = b * wx * wz + a * wy, b * wx * wz - a * wy
        e[1, 2], e[2, 1] = b * wy * wz - a * wx, b * wy * wz + a * wx
        for i in range(3):
            c_out[r, i] = c[r, i] + t * step[6 * r + i]
            for j in range(3):
                rot_out[r, i, j] = e[i, 0] * rot[r, 0, j] + e[i, 1] * rot[r, 1, j] \
                    + e[i, 2] * rot[r, 2, j]


@njit(cache=True)
def _pose_gradient(o, n, tension, anchor_rod, grad):
    """One setting's energy gradient (36,) into ``grad`` (compiled :meth:`_gradient_reference`):
    per rod the sum of its anchors' ``g = s T n`` and of their moments ``o x g``."""
    grad[:] = 0.0
    for a in range(o.shape[0]):
        k, r = a // 2, anchor_rod[a]
        s = tension[k] * (1.0 if a % 2 else -1.0)
        gx, gy, gz = s * n[k, 0], s * n[k, 1], s * n[k, 2]
        ox, oy, oz = o[a, 0], o[a, 1], o[a, 2]
        grad[6 * r] += gx
        grad[6 * r + 1] += gy
        grad[6 * r + 2] += gz
        grad[6 * r + 3] += oy * gz - oz * gy
        grad[6 * r + 4] += oz * gx - ox * gz
        grad[6 * r + 5] += ox * gy - oy * gx


@njit(cache=True)
def _batch_cables(c, rot, rest, offsets, anchor_rod, stiffness, o, n, length, tension,
                  energy):  # pragma: no cover
    """:func:`_pose_cables` for every setting of a batch."""
    for b in range(c.shape[0]):
        energy[b] = _pose_cables(c[b], rot[b], rest[b], offsets, anchor_rod, stiffness, o[b],
                                 n[b], length[b], tension[b])


@njit(cache=True)
def _batch_gradient(o, n, tension, anchor_rod, grad):  # pragma: no cover
    """:func:`_pose_gradient` for every setting of a batch."""
    for b in range(o.shape[0]):
        _pose_gradient(o[b], n[b], tension[b], anchor_rod, grad[b])


@njit(cache=True)
def _newton_one(c, rot, rest, offsets, anchor_rod, end_rod, stiffness, base_damping, tol,
                max_iter, tension):  # pragma: no cover
    """:meth:`TensionModel._newton` for one setting, compiled: the same damped Newton steps
    and Armijo line search.  Moves ``c``, ``rot`` in place, fills ``tension`` (24,) and
    returns the residual and the iterations."""
    na, nc = offsets.shape[0], rest.shape[0]
    nq = 6 * c.shape[0]
    o, n, length = np.empty((1, na, 3)), np.empty((1, nc, 3)), np.empty((1, nc))
    t1 = np.empty((1, nc))
    hess = np.empty((1, nq, nq))
    grad = np.empty(nq)
    c_try, r_try = np.empty_like(c), np.empty_like(rot)
    damping = base_damping
    res = np.inf
    for it in range(max_iter + 1):
        e0 = _pose_cables(c, rot, rest, offsets, anchor_rod, stiffness, o[0], n[0], length[0],
                          t1[0])
        _pose_gradient(o[0], n[0], t1[0], anchor_rod, grad)
        res = np.max(np.abs(grad))
        if res <= tol or it == max_iter:
            tension[:] = t1[0]
            return res, it
        _assemble_hessian(o, n, length, t1, stiffness, end_rod, hess)
        step = np.zeros(nq)
        h = hess[0]
        for i in range(nq):
            h[i, i] += damping
        for _ in range(_MAX_DAMPING_RAISES):
            s_try = -np.linalg.solve(h, grad)
            if np.dot(grad, s_try) < 0:
                step = s_try
                break
            raise_by = damping * (_DAMPING_GROWTH - 1.0)
            damping += raise_by
            for i in range(nq):
                h[i, i] += raise_by
        slope = np.dot(grad, step)
        t = 1.0
        slack = 1e-13 * (1.0 + abs(e0))
        for _ in range(_MAX_BACKTRACKS):
            _retract_one(c, rot, step, t, c_try, r_try)
            e_try = _pose_energy(c_try, r_try, rest, offsets, anchor_rod, stiffness)
            if e_try <= e0 + _ARMIJO * t * slope + slack:
                c[:, :] = c_try
                rot[:, :, :] = r_try
                break
            t *= 0.5
        damping = max(damping / _DAMPING_GROWTH, base_damping)
    return res, max_iter


@njit(cache=True)
def _solve_one(actuated, passive_rest, l_mid, sens, curv, c_mid, r_mid, offsets, anchor_rod,
               end_rod, stiffness, base_damping, tol, max_iter, tension):  # pragma: no cover
    """One setting from its 12 actuated rest lengths: the Taylor start of
    :meth:`TensionModel._initial_guess`, then :func:`_newton_one`.  Returns the residual and
    the iterations; fills ``tension`` (24,)."""
    na = actuated.shape[0]
    rest = np.empty(stiffness.shape[0])
    rest[:na] = actuated
    rest[na:] = passive_rest
    dl = actuated - l_mid
    nq = sens.shape[0]
    step = np.empty(nq)
    for q in range(nq):
        acc = 0.0
        for i in range(na):
            acc += sens[q, i] * dl[i]
            quad = 0.0
            for j in range(na):
                quad += curv[q, i * na + j] * dl[j]
            acc += 0.5 * quad * dl[i]
        step[q] = acc
    c, rot = np.empty_like(c_mid), np.empty_like(r_mid)
    _retract_one(c_mid, r_mid, step, 1.0, c, rot)
    return _newton_one(c, rot, rest, offsets, anchor_rod, end_rod, stiffness, base_damping,
                       tol, max_iter, tension)


class _Layout:
    """The fixed bookkeeping of rods, anchors and cables that the vectorised math indexes."""

    def __init__(self) -> None:
        node_rod, _ = node_to_rod()
        #: rod of each cable end (24, 2); each cable joins two different rods
        self.end_rod = node_rod[CABLES]
        if np.any(self.end_rod[:, 0] == self.end_rod[:, 1]):
            raise ValueError("a cable joins the two ends of one rod")
        # Anchors a = 2 c + k (cable c, end k).  Grouped by rod: every rod carries 8 of them.
        flat = self.end_rod.ravel()
        counts = np.bincount(flat, minlength=N_RODS)
        if not np.all(counts == counts[0]):
            raise ValueError(f"rods carry unequal numbers of anchors: {counts.tolist()}")
        self.per_rod = int(counts[0])
        self.by_rod = np.argsort(flat, kind="stable")  # (48,), rod r's anchors in a block
        # Pairs of rods joined by cables, and per pair its cables' anchors on either rod.
        pairs: dict[tuple[int, int], list[tuple[int, int]]] = {}
        for c, (r0, r1) in enumerate(self.end_rod):
            lo, hi = (0, 1) if r0 < r1 else (1, 0)
            key = (int(self.end_rod[c, lo]), int(self.end_rod[c, hi]))
            pairs.setdefault(key, []).append((2 * c + lo, 2 * c + hi))
        sizes = {len(v) for v in pairs.values()}
        if len(sizes) != 1:
            raise ValueError(f"rod pairs share unequal numbers of cables: {sorted(sizes)}")
        keys = sorted(pairs)
        self.pair_rods = np.array(keys, dtype=np.int64)  # (P, 2), lower rod first
        self.pair_lo = np.array([[a for a, _ in pairs[k]] for k in keys])  # (P, m) anchors
        self.pair_hi = np.array([[b for _, b in pairs[k]] for k in keys])
        #: +1 on a cable's second end, -1 on its first: dl = n . (dp_1 - dp_0)
        self.sign = np.tile([-1.0, 1.0], N_CABLES)


_LAYOUT = _Layout()


class TensionModel:
    """Gravity-free static equilibrium and cable tensions of one SUPERball parameter set.

    :param params: the robot; uses rod length and radius (the anchors), cable stiffnesses
        and the passive rest length (``params.passive_rest_length``, from the pretension).
    :param tol: convergence tolerance on the largest generalised force (N on rod centres,
        N*m on rod rotations); tensions are then accurate to far better than ``tol`` newtons.
    :param max_iter: Newton iterations per setting before giving up (``converged`` False).
    :param chunk_size: settings solved together; sized so the working set stays in cache.
    """

    def __init__(
        self,
        params: SuperBallParams = NORMAL,
        *,
        tol: float = 1e-6,
        max_iter: int = 60,
        chunk_size: int = 512,
    ) -> None:
        if not tol > 0:
            raise ValueError(f"tol must be > 0, got {tol}")
        if max_iter < 1:
            raise ValueError(f"max_iter must be >= 1, got {max_iter}")
        if chunk_size < 1:
            raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
        self.params = params
        self.tol = float(tol)
        self.max_iter = int(max_iter)
        self.chunk_size = int(chunk_size)
        self._h = 0.5 * params.rod_length
        self._passive_rest = float(params.passive_rest_length)
        self._stiffness = np.concatenate(
            [np.full(N_ACTUATED, params.actuated_stiffness),
             np.full(N_CABLES - N_ACTUATED, params.passive_stiffness)]
        )
        #: body-frame anchors (48, 3), anchor a = 2 c + k, and their rods (48,)
        self._offsets = anchor_offsets(params.rod_length, params.rod_radius).reshape(-1, 3)
        self._anchor_rod = _LAYOUT.end_rod.ravel()
        k_max = float(self._stiffness.max())
        self._damping = _DAMPING_REL * k_max
        self._diag_idx = np.arange(_N_Q) * (_N_Q + 1)
        self._predictor = self._build_predictor()

    # --- public API ---------------------------------------------------------------------
    def rest_lengths(self, actuated: np.ndarray) -> np.ndarray:
        """All 24 rest lengths (B, 24) from the 12 actuated ones (B, 12), passive fixed."""
        actuated = self._check_actuated(actuated)
        passive = np.full((actuated.shape[0], N_CABLES - N_ACTUATED), self._passive_rest)
        return np.concatenate([actuated, passive], axis=1)

    def equilibrium(self, actuated_rest_lengths: np.ndarray) -> Equilibrium:
        """Equilibrium shapes and tensions for actuated rest lengths (B, 12) or (12,), in m."""
        single = np.ndim(actuated_rest_lengths) == 1
        rest = self.rest_lengths(np.atleast_2d(actuated_rest_lengths))
        n = rest.shape[0]
        centres = np.empty((n, N_RODS, 3))
        rotations = np.empty((n, N_RODS, 3, 3))
        tensions = np.empty((n, N_CABLES))
        residual = np.empty(n)
        iterations = np.empty(n, dtype=np.int64)
        # Many tiny matrix products: BLAS threads only add contention here.
        with _blas_controller().limit(limits=1, user_api="blas"):
            for start in range(0, n, self.chunk_size):
                sl = slice(start, min(start + self.chunk_size, n))
                c, rot = self._initial_guess(rest[sl])
                (centres[sl], rotations[sl], residual[sl], iterations[sl],
                 tensions[sl]) = self._newton(c, rot, rest[sl], self.max_iter, self.tol)
        fields = (self.nodes(centres, rotations), tensions, residual, iterations,
                  residual <= self.tol, centres, rotations)
        if single:
            fields = tuple(f[0] for f in fields)
        return Equilibrium(*fields)

    def equilibrium_one(self, actuated_rest_lengths: np.ndarray
                        ) -> tuple[np.ndarray, float, int, bool]:
        """One setting's equilibrium by the compiled single-setting path: tensions (24,) N,
        residual, iterations, converged.  The same start, Newton steps and line search as
        :meth:`equilibrium`, without the batch's per-call overhead (for run-time checks)."""
        a = np.asarray(actuated_rest_lengths, dtype=np.float64)
        if a.shape != (N_ACTUATED,) or not np.all(np.isfinite(a)) or not np.all(a > 0):
            self._check_actuated(np.reshape(a, (1, -1)))  # raises, naming the fault
            raise ValueError(f"one setting's rest lengths must have shape (12,), got {a.shape}")
        c_mid, r_mid, l_mid, sens, curv = self._predictor
        tension = np.empty(N_CABLES)
        res, its = _solve_one(a, self._passive_rest, l_mid, sens, curv, c_mid, r_mid,
                              self._offsets, self._anchor_rod, _LAYOUT.end_rod,
                              self._stiffness, self._damping, self.tol, self.max_iter, tension)
        return tension, float(res), int(its), bool(res <= self.tol)

    def tensions(self, actuated_rest_lengths: np.ndarray) -> np.ndarray:
        """Cable tensions (B, 24) in N at equilibrium; raises if a setting did not converge."""
        eq = self.equilibrium(actuated_rest_lengths)
        converged = np.atleast_1d(eq.converged)
        if not np.all(converged):
            bad = np.flatnonzero(~converged)
            raise RuntimeError(
                f"equilibrium did not converge for {bad.size} setting(s), first index {bad[0]} "
                f"(residual {np.atleast_1d(eq.residual)[bad[0]]:.3g} > tol {self.tol:g})"
            )
        return eq.tensions

    def action_tensions(self, actions: np.ndarray) -> np.ndarray:
        """Cable tensions (B, 24) for normalised actions (B, 12) in [-1, 1]."""
        return self.tensions(action_to_rest_lengths(actions, self.params))

    def nodes(self, centres: np.ndarray, rotations: np.ndarray) -> np.ndarray:
        """Rod ends (B, 12, 3) on the axes of rods at ``centres`` (B, 6, 3) with ``rotations``
        (B, 6, 3, 3): each rod's local z runs from its first node to its second."""
        ha = self._h * rotations[..., :, 2]
        out = np.empty((centres.shape[0], N_NODES, 3))
        out[:, RODS[:, 0]] = centres - ha
        out[:, RODS[:, 1]] = centres + ha
        return out

    def energy(self, centres: np.ndarray, rotations: np.ndarray,
               rest: np.ndarray) -> np.ndarray:
        """Elastic energy (B,) J of rods at ``centres``, ``rotations`` with all 24 rest
        lengths ``rest`` (B, 24)."""
        return self._cables(centres, rotations, rest)[4]

    def gradient(self, centres: np.ndarray, rotations: np.ndarray,
                 rest: np.ndarray) -> np.ndarray:
        """Energy gradient (B, 36): per rod, the force (N) on its centre and torque (N*m)
        about it, both as derivatives of the energy (minus the cables' wrench)."""
        o, n, _, tension, _ = self._cables(centres, rotations, rest)
        return self._gradient_of(o, n, tension)

    def hessian(self, centres: np.ndarray, rotations: np.ndarray,
                rest: np.ndarray) -> np.ndarray:
        """Hessian (B, 36, 36) of the energy in the step coordinates ``(dc_r, w_r)``."""
        o, n, length, tension, _ = self._cables(centres, rotations, rest)
        return self._hessian(o, n, length, tension)

    def hessian_reference(self, centres: np.ndarray, rotations: np.ndarray,
                          rest: np.ndarray) -> np.ndarray:
        """:meth:`hessian` by the vectorised numpy formula (the compiled one's reference)."""
        o, n, length, tension, _ = self._cables_reference(centres, rotations, rest)
        _, g = self._gradient_reference(o, n, tension)
        return self._hessian_reference(o, n, length, tension, g)

    @staticmethod
    def retract(centres: np.ndarray, rotations: np.ndarray,
                step: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rods moved by ``step`` (B, 36): ``c + dc`` and ``exp([w]) R``."""
        s = step.reshape(-1, N_RODS, 6)
        return centres + s[..., :3], rotation_exp(s[..., 3:]) @ rotations

    # --- internals ----------------------------------------------------------------------
    def _check_actuated(self, actuated: np.ndarray) -> np.ndarray:
        a = np.asarray(actuated, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != N_ACTUATED:
            raise ValueError(f"actuated rest lengths must have shape (B, 12), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("actuated rest lengths contain non-finite values")
        if np.any(a <= 0):
            raise ValueError(f"actuated rest lengths must be > 0 m, smallest is {a.min():g}")
        return a

    def _cables(self, centres: np.ndarray, rotations: np.ndarray, rest: np.ndarray):
        """World anchor offsets o (B, 48, 3), unit cable directions n (B, 24, 3) from the first
        anchor to the second, lengths (B, 24), tensions (B, 24) and energies (B,) (compiled;
        :meth:`_cables_reference` is the same in numpy)."""
        b = centres.shape[0]
        o, n = np.empty((b, 2 * N_CABLES, 3)), np.empty((b, N_CABLES, 3))
        length, tension, energy = np.empty((b, N_CABLES)), np.empty((b, N_CABLES)), np.empty(b)
        _batch_cables(np.ascontiguousarray(centres), np.ascontiguousarray(rotations),
                      np.ascontiguousarray(rest), self._offsets, self._anchor_rod,
                      self._stiffness, o, n, length, tension, energy)
        return o, n, length, tension, energy

    def _cables_reference(self, centres: np.ndarray, rotations: np.ndarray, rest: np.ndarray):
        """:meth:`_cables` in numpy: anchors ``o = R b``, cables from anchor to anchor."""
        rot = rotations[:, self._anchor_rod]  # (B, 48, 3, 3)
        o = np.einsum("baij,aj->bai", rot, self._offsets)
        p = centres[:, self._anchor_rod] + o
        d = p[:, 1::2] - p[:, 0::2]
        length = np.sqrt(np.einsum("bcx,bcx->bc", d, d))
        tension = self._stiffness * np.maximum(length - rest, 0.0)
        return o, d / length[..., None], length, tension, self._energy_of(tension)

    def _energy_of(self, tension: np.ndarray) -> np.ndarray:
        return 0.5 * np.einsum("bc,bc->b", tension, tension / self._stiffness)

    def _gradient_of(self, o: np.ndarray, n: np.ndarray, tension: np.ndarray) -> np.ndarray:
        """Gradient (B, 36) (compiled; :meth:`_gradient_reference` is the same in numpy)."""
        grad = np.empty((o.shape[0], _N_Q))
        _batch_gradient(o, n, tension, self._anchor_rod, grad)
        return grad

    def _gradient_reference(self, o: np.ndarray, n: np.ndarray, tension: np.ndarray):
        """Gradient (B, 36) and each anchor's energy gradient g = dE/dp (B, 48, 3), in numpy."""
        b = o.shape[0]
        g = (tension[..., None] * n)[:, :, None, :] * _LAYOUT.sign.reshape(N_CABLES, 2, 1)
        g = g.reshape(b, 2 * N_CABLES, 3)
        gs, os_ = g[:, _LAYOUT.by_rod], o[:, _LAYOUT.by_rod]  # grouped by rod
        per = (b, N_RODS, _LAYOUT.per_rod, 3)
        grad = np.empty((b, N_RODS, 6))
        grad[..., :3] = gs.reshape(per).sum(axis=2)
        grad[..., 3:] = _cross(os_, gs).reshape(per).sum(axis=2)
        return grad.reshape(b, _N_Q), g

    def _hessian(self, o, n, length, tension) -> np.ndarray:
        """Hessian (B, 36, 36) in the step coordinates (compiled; see
        :meth:`_hessian_reference` for the math)."""
        out = np.empty((o.shape[0], _N_Q, _N_Q))
        _assemble_hessian(o, n, length, tension, self._stiffness, _LAYOUT.end_rod, out)
        return out

    def _hessian_reference(self, o, n, length, tension, g) -> np.ndarray:
        """Hessian (B, 36, 36) in the step coordinates, rod-major (6 r + [c, w]), in numpy.

        Cable c's Hessian with respect to its vector is ``K = a n n^T + b I`` with
        ``a = k - T/l = k L0/l`` and ``b = T/l`` (both >= 0; 0 when slack), so ``K = M M^T``
        with ``M = [sqrt(a) n, sqrt(b) I]`` (3 x 4).  An anchor's displacement is
        ``s (dc - [o]x w)`` along the cable (``s = -1`` on its first end), so anchor ``a``
        contributes the factor ``W_a = s [M; o x M]`` (6 x 4) and the rod-pair blocks are
        sums of ``W_a W_a'^T`` over the anchor pairs of each cable; the rotation blocks add
        each anchor's geometric stiffness ``1/2 (g o^T + o g^T) - (g . o) I``.
        """
        b = o.shape[0]
        beta = tension / length
        alpha = np.where(tension > 0, self._stiffness - beta, 0.0)
        m = np.empty((b, N_CABLES, 3, 4))
        m[..., 0] = np.sqrt(alpha)[..., None] * n
        m[..., 1:] = np.sqrt(beta)[..., None, None] * np.eye(3)
        m = np.repeat(m, 2, axis=1) * _LAYOUT.sign[:, None, None]  # (B, 48, 3, 4), signed
        w = np.empty((b, 2 * N_CABLES, 6, 4))
        w[:, :, :3] = m
        w[:, :, 3:] = np.cross(o[..., None, :], m.transpose(0, 1, 3, 2)).transpose(0, 1, 3, 2)
        # Diagonal blocks: every anchor on the rod with itself.
        wr = w[:, _LAYOUT.by_rod].reshape(b, N_RODS, _LAYOUT.per_rod, 6, 4)
        wr = wr.transpose(0, 1, 3, 2, 4).reshape(b, N_RODS, 6, 4 * _LAYOUT.per_rod)
        diag = wr @ wr.transpose(0, 1, 3, 2)  # (B, 6, 6, 6)
        gs, os_ = g[:, _LAYOUT.by_rod], o[:, _LAYOUT.by_rod]
        s = np.einsum("brkx,brky->brxy", gs.reshape(b, N_RODS, -1, 3),
                      os_.reshape(b, N_RODS, -1, 3))
        geo = 0.5 * (s + s.transpose(0, 1, 3, 2))
        tr = np.trace(s, axis1=2, axis2=3)
        for x in range(3):
            geo[:, :, x, x] -= tr
        diag[:, :, 3:, 3:] += geo
        # Off-diagonal blocks: the two ends of each cable, summed over the cables of a pair.
        npairs = _LAYOUT.pair_rods.shape[0]
        lo = w[:, _LAYOUT.pair_lo].transpose(0, 1, 3, 2, 4).reshape(b, npairs, 6, -1)
        hi = w[:, _LAYOUT.pair_hi].transpose(0, 1, 3, 2, 4).reshape(b, npairs, 6, -1)
        off = lo @ hi.transpose(0, 1, 3, 2)  # (B, P, 6, 6), block (lower rod, higher rod)
        hess = np.zeros((b, N_RODS, N_RODS, 6, 6))
        r = np.arange(N_RODS)
        hess[:, r, r] = diag
        pr0, pr1 = _LAYOUT.pair_rods[:, 0], _LAYOUT.pair_rods[:, 1]
        hess[:, pr0, pr1] = off
        hess[:, pr1, pr0] = off.transpose(0, 1, 3, 2)
        return hess.transpose(0, 1, 3, 2, 4).reshape(b, _N_Q, _N_Q)

    def _sensitivity(self, centres, rotations, rest) -> np.ndarray:
        """d(step)/dL0 (B, 36, 12) of equilibria (implicit function theorem)."""
        b = centres.shape[0]
        o, n, length, tension, _ = self._cables(centres, rotations, rest)
        hess = self._hessian(o, n, length, tension)
        hess.reshape(b, -1)[:, self._diag_idx] += self._damping
        # d(grad)/d(L0_c) = -k_c [n; o x n] on each end's rod (signed) for a taut cable c.
        taut = (tension[:, :N_ACTUATED] > 0) * self._stiffness[:N_ACTUATED]
        dg = np.zeros((b, N_ACTUATED, N_RODS, 6))
        cab = np.arange(N_ACTUATED)
        for k, sign in ((0, -1.0), (1, 1.0)):
            ok = o[:, 2 * cab + k]
            nk = n[:, :N_ACTUATED]
            j = np.concatenate([nk, np.cross(ok, nk)], axis=-1) * (-sign * taut)[..., None]
            dg[:, cab, _LAYOUT.end_rod[:N_ACTUATED, k]] = j
        return -np.linalg.solve(hess, dg.reshape(b, N_ACTUATED, _N_Q).transpose(0, 2, 1))

    def _build_predictor(self) -> tuple[np.ndarray, ...]:
        """Equilibrium at the middle of the actuated range with its first and second
        derivatives with respect to the actuated rest lengths: a second-order Taylor warm start
        that leaves about two Newton steps for any setting."""
        mid = np.full(N_ACTUATED, 0.5 * (self.params.min_rest_length
                                         + self.params.max_rest_length))
        rest = self.rest_lengths(mid[None])
        centres, quats = rod_poses_from_nodes(nominal_nodes(self.params.rod_length))
        c0, r0 = centres[None], quaternion_matrices(quats)[None]
        c, rot, res, _, _ = self._newton(c0, r0, rest, max_iter=200, tol=_PREDICTOR_TOL)
        if not res[0] <= _PREDICTOR_TOL:
            raise RuntimeError(f"no equilibrium at the mid-range setting (residual {res[0]:.3g})")
        sens = self._sensitivity(c, rot, rest)[0]  # (36, 12)
        # Second derivatives by central differences of the sensitivity (24 nearby equilibria).
        # In the chart R = exp([w]) R_mid the sensitivities at nearby points, world angular
        # rates, differ from dw/dL0 by 1/2 w x (dw/dL0) (the left Jacobian of SO(3)): a term
        # antisymmetric in the two rest lengths, which the symmetrisation removes.
        steps = np.concatenate([np.eye(N_ACTUATED), -np.eye(N_ACTUATED)]) * _FD_STEP
        rest_fd = self.rest_lengths(mid + steps)
        c_fd, r_fd = self.retract(np.repeat(c, 2 * N_ACTUATED, 0),
                                  np.repeat(rot, 2 * N_ACTUATED, 0), steps @ sens.T)
        c_fd, r_fd, res, _, _ = self._newton(c_fd, r_fd, rest_fd, max_iter=50,
                                             tol=_PREDICTOR_TOL)
        if not np.all(res <= _PREDICTOR_TOL):
            raise RuntimeError("no equilibrium next to the mid-range setting")
        s_fd = self._sensitivity(c_fd, r_fd, rest_fd)
        curv = (s_fd[:N_ACTUATED] - s_fd[N_ACTUATED:]).transpose(1, 0, 2) / (2 * _FD_STEP)
        curv = 0.5 * (curv + curv.transpose(0, 2, 1))  # (36, 12, 12), symmetric in (i, j)
        return c[0], rot[0], mid, sens, curv.reshape(_N_Q, -1)

    def _predict_steps(self, actuated: np.ndarray) -> np.ndarray:
        """Taylor predictor's step (B, 36) from the mid-range equilibrium."""
        _, _, l_mid, sens, curv = self._predictor
        dl = actuated - l_mid
        quad = (dl[:, :, None] * dl[:, None, :]).reshape(dl.shape[0], -1)
        return dl @ sens.T + 0.5 * (quad @ curv.T)

    def _initial_guess(self, rest: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c_mid, r_mid = self._predictor[:2]
        dq = self._predict_steps(rest[:, :N_ACTUATED])
        b = rest.shape[0]
        return self.retract(np.broadcast_to(c_mid, (b, N_RODS, 3)),
                            np.broadcast_to(r_mid, (b, N_RODS, 3, 3)), dq)

    def _newton(self, centres, rotations, rest, max_iter: int, tol: float):
        """Minimise from the given poses; returns the poses, residuals, iterations and the
        tensions at the returned poses."""
        b = centres.shape[0]
        c, rot = centres.copy(), rotations.copy()
        out_res = np.full(b, np.inf)
        out_it = np.full(b, max_iter, dtype=np.int64)
        out_t = np.empty((b, N_CABLES))
        damping = np.full(b, self._damping)
        active = np.arange(b)
        for it in range(max_iter + 1):
            ca, ra, la = c[active], rot[active], rest[active]
            o, n, length, tension, energy = self._cables(ca, ra, la)
            grad = self._gradient_of(o, n, tension)
            res = np.abs(grad).max(axis=1)
            done = res <= tol
            if it == max_iter:
                done[:] = True
            if np.any(done):
                out_res[active[done]] = res[done]
                out_it[active[done]] = it
                out_t[active[done]] = tension[done]
                keep = ~done
                active = active[keep]
                if active.size == 0:
                    break
                ca, ra, la, grad = ca[keep], ra[keep], la[keep], grad[keep]
                o, n, length, tension, energy = (o[keep], n[keep], length[keep], tension[keep],
                                                 energy[keep])
            hess = self._hessian(o, n, length, tension)
            step, damping[active] = self._damped_solve(hess, grad, damping[active])
            slope = np.einsum("bq,bq->b", grad, step)
            # The energy at the current point is already at hand.
            c[active], rot[active] = self._line_search(ca, ra, la, step, slope, energy)
            # Relax the damping again once a step went downhill (Levenberg-Marquardt).
            damping[active] = np.maximum(damping[active] / _DAMPING_GROWTH, self._damping)
        return c, rot, out_res, out_it, out_t

    def _damped_solve(self, hess: np.ndarray, g: np.ndarray, damping: np.ndarray):
        """Solve (hess + damping I) step = -g, raising the damping of each system until its
        step is downhill (g . step < 0).  Adds the damping to ``hess`` in place."""
        step = np.zeros_like(g)
        damping = damping.copy()
        hess.reshape(g.shape[0], -1)[:, self._diag_idx] += damping[:, None]
        todo, sys = np.arange(g.shape[0]), hess
        for _ in range(_MAX_DAMPING_RAISES):
            s = -np.linalg.solve(sys, g[todo, :, None])[..., 0]
            downhill = np.einsum("bq,bq->b", g[todo], s) < 0
            step[todo[downhill]] = s[downhill]
            todo = todo[~downhill]
            if todo.size == 0:
                break
            raise_by = damping[todo] * (_DAMPING_GROWTH - 1.0)
            damping[todo] += raise_by
            hess.reshape(g.shape[0], -1)[todo[:, None], self._diag_idx] += raise_by[:, None]
            sys = hess[todo]
        return step, damping

    def _line_search(self, c, rot, rest, step, slope, e0):
        """Armijo backtracking along ``step`` from energy ``e0``, retracting rotations by the
        exponential map."""
        t = np.ones(c.shape[0])
        c_out, r_out = c.copy(), rot.copy()
        pending = np.arange(c.shape[0])
        for _ in range(_MAX_BACKTRACKS):
            c_try, r_try = self.retract(c[pending], rot[pending],
                                        t[pending, None] * step[pending])
            e_try = self.energy(c_try, r_try, rest[pending])
            # Round-off slack so steps at convergence are not rejected for 1e-16 noise.
            slack = 1e-13 * (1.0 + np.abs(e0[pending]))
            ok = e_try <= e0[pending] + _ARMIJO * t[pending] * slope[pending] + slack
            c_out[pending[ok]], r_out[pending[ok]] = c_try[ok], r_try[ok]
            pending = pending[~ok]
            if pending.size == 0:
                break
            t[pending] *= 0.5
        return c_out, r_out

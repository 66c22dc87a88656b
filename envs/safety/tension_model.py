"""Static cable tensions of SUPERball for given actuated rest lengths (paper, Section IV.A).

The paper screens motor settings with "a simple forward kinematics model": the robot's static
equilibrium shape without gravity, and the cable tensions in that shape.  Here that
equilibrium is the minimum of the cables' elastic energy

    E = sum_c 1/2 k_c max(l_c - L0_c, 0)^2,

cables being tension-only linear springs, over all shapes of six *exactly rigid* rods.  Rod
``r`` is parametrised by its centre ``c_r`` and unit axis ``u_r``; its ends are
``c_r +- h u_r`` with ``h`` half the rod length.  The minimiser is a batched Riemannian Newton
method on (R^3 x S^2)^6: each step minimises the quadratic model (Lagrangian Hessian, with the
sphere's curvature term) with a stiff penalty holding the step tangent (``u_r . du_r = 0``),
then retracts by renormalising ``u_r``.  Levenberg damping handles the six rigid-body null
modes and non-convex regions; an Armijo backtracking line search guarantees descent.

Every setting starts from a second-order Taylor expansion of the equilibrium about the middle
of the actuated range, so about two Newton steps reach a 1e-6 N residual.  Everything is
vectorised over settings, and the Hessian is one matrix product of the cables' stiffness
blocks with a fixed incidence tensor.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from threadpoolctl import ThreadpoolController

from envs.superball.actions import action_to_rest_lengths
from envs.superball.geometry import (
    CABLES,
    N_ACTUATED,
    N_CABLES,
    N_NODES,
    N_RODS,
    RODS,
    nominal_nodes,
)
from envs.superball.params import NORMAL, SuperBallParams

# Coordinates: per rod a "centre" group (3) then an "axis" group (3); 12 groups, 36 numbers.
_N_GROUPS = 2 * N_RODS
_N_Q = 3 * _N_GROUPS

#: Relative Levenberg damping (fraction of the largest cable stiffness, N/m); it only has to
#: lift the rigid-body null modes, whose gradient is zero by symmetry.
_DAMPING_REL = 1e-6
#: Penalty on an axis's radial direction (fraction of the largest cable stiffness): it stands
#: in for the constraint row, leaving a step error of about 1 / _PENALTY_REL per iteration.
_PENALTY_REL = 1e4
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

    nodes: np.ndarray  #: (B, 12, 3) m, node positions (centred arbitrarily, no gravity)
    tensions: np.ndarray  #: (B, 24) N, cable tensions, actuated first
    residual: np.ndarray  #: (B,) largest generalised force left (N, N*m)
    iterations: np.ndarray  #: (B,) Newton iterations used
    converged: np.ndarray  #: (B,) bool, residual below the tolerance


def _incidence() -> np.ndarray:
    """Coefficients m (24, 12 groups): cable c's vector x_j - x_i = sum_p m[c, p] q_p, where
    group 2r is rod r's centre c_r and group 2r + 1 is h u_r.

    Node ``i`` is end ``s`` of rod ``r`` (``s = +1`` for the rod's first node, ``-1`` for the
    second), so ``x_i = c_r + s h u_r``.
    """
    sign = np.empty(N_NODES)
    rod = np.empty(N_NODES, dtype=np.int64)
    for r, (a, b) in enumerate(RODS):
        rod[a], sign[a] = r, 1.0
        rod[b], sign[b] = r, -1.0
    m = np.zeros((N_CABLES, _N_GROUPS))
    for c, (i, j) in enumerate(CABLES):
        m[c, 2 * rod[j]] += 1.0
        m[c, 2 * rod[j] + 1] += sign[j]
        m[c, 2 * rod[i]] -= 1.0
        m[c, 2 * rod[i] + 1] -= sign[i]
    return m


def _check_rods_are_consecutive() -> None:
    # The node layout (x_i from rod i // 2) relies on rods pairing nodes (0,1), (2,3), ...
    expected = np.arange(N_NODES).reshape(N_RODS, 2)
    if not np.array_equal(RODS, expected):
        raise ValueError(f"rods must pair consecutive nodes, got {RODS.tolist()}")


class TensionModel:
    """Gravity-free static equilibrium and cable tensions of one SUPERball parameter set.

    :param params: the robot; uses rod length, cable stiffnesses, passive rest length.
    :param tol: convergence tolerance on the largest generalised force (N on rod centres,
        N*m on rod axes); tensions are then accurate to far better than ``tol`` newtons.
    :param max_iter: Newton iterations per setting before giving up (``converged`` False).
    :param chunk_size: settings solved together; sized so the working set stays in cache.
    """

    def __init__(
        self,
        params: SuperBallParams = NORMAL,
        *,
        tol: float = 1e-6,
        max_iter: int = 60,
        chunk_size: int = 1024,
    ) -> None:
        if not tol > 0:
            raise ValueError(f"tol must be > 0, got {tol}")
        if max_iter < 1:
            raise ValueError(f"max_iter must be >= 1, got {max_iter}")
        if chunk_size < 1:
            raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
        _check_rods_are_consecutive()
        self.params = params
        self.tol = float(tol)
        self.max_iter = int(max_iter)
        self.chunk_size = int(chunk_size)
        self._h = 0.5 * params.rod_length
        self._stiffness = np.concatenate(
            [np.full(N_ACTUATED, params.actuated_stiffness),
             np.full(N_CABLES - N_ACTUATED, params.passive_stiffness)]
        )
        # Scale the axis coefficient by h so coordinates are (c_r [m], u_r [1]).
        m = _incidence()
        m[:, 1::2] *= self._h
        self._m = m  # (24, 12)
        self._mm = np.einsum("cp,cq->cpq", m, m).reshape(N_CABLES, _N_GROUPS**2)
        k_max = float(self._stiffness.max())
        self._damping = _DAMPING_REL * k_max
        self._penalty = _PENALTY_REL * k_max
        # Index of component x of axis group r in the component-major (x, group) layout.
        axis_idx = np.arange(3)[None, :] * _N_GROUPS + 2 * np.arange(N_RODS)[:, None] + 1
        self._pen_idx = (axis_idx[:, :, None] * _N_Q + axis_idx[:, None, :]).ravel()
        self._rad_idx = (axis_idx * (_N_Q + 1)).ravel()
        self._diag = np.arange(_N_Q)
        self._diag_idx = self._diag * (_N_Q + 1)
        self._predictor = self._build_predictor()

    # --- public API ---------------------------------------------------------------------
    def rest_lengths(self, actuated: np.ndarray) -> np.ndarray:
        """All 24 rest lengths (B, 24) from the 12 actuated ones (B, 12), passive fixed."""
        actuated = self._check_actuated(actuated)
        passive = np.full((actuated.shape[0], N_CABLES - N_ACTUATED),
                          self.params.passive_rest_length)
        return np.concatenate([actuated, passive], axis=1)

    def equilibrium(self, actuated_rest_lengths: np.ndarray) -> Equilibrium:
        """Equilibrium shapes and tensions for actuated rest lengths (B, 12) or (12,), in m."""
        single = np.ndim(actuated_rest_lengths) == 1
        rest = self.rest_lengths(np.atleast_2d(actuated_rest_lengths))
        n = rest.shape[0]
        nodes = np.empty((n, N_NODES, 3))
        tensions = np.empty((n, N_CABLES))
        residual = np.empty(n)
        iterations = np.empty(n, dtype=np.int64)
        # Many tiny matrix products: BLAS threads only add contention here.
        with _blas_controller().limit(limits=1, user_api="blas"):
            for start in range(0, n, self.chunk_size):
                sl = slice(start, min(start + self.chunk_size, n))
                q = self._initial_guess(rest[sl])
                nodes[sl], tensions[sl], residual[sl], iterations[sl] = self._solve(q, rest[sl])
        fields = (nodes, tensions, residual, iterations, residual <= self.tol)
        if single:
            fields = tuple(f[0] for f in fields)
        return Equilibrium(*fields)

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

    def _nodes(self, q: np.ndarray) -> np.ndarray:
        """(B, 12, 3) node positions from coordinates q (B, 12 groups, 3)."""
        c, hu = q[:, 0::2], self._h * q[:, 1::2]
        return np.stack([c + hu, c - hu], axis=2).reshape(q.shape[0], N_NODES, 3)

    def _cables(self, q: np.ndarray, rest: np.ndarray):
        nodes = self._nodes(q)
        v = nodes[:, CABLES[:, 1]] - nodes[:, CABLES[:, 0]]  # (B, 24, 3), i -> j
        length = np.sqrt(np.einsum("bcx,bcx->bc", v, v))
        tension = self._stiffness * np.maximum(length - rest, 0.0)
        return v, length, tension

    def _energy(self, q: np.ndarray, rest: np.ndarray) -> np.ndarray:
        _, _, tension = self._cables(q, rest)
        return self._energy_of(tension)

    def _energy_of(self, tension: np.ndarray) -> np.ndarray:
        return 0.5 * np.einsum("bc,bc->b", tension, tension / self._stiffness)

    def _gradient(self, q: np.ndarray, rest: np.ndarray):
        """Energy gradient in (B, 12 groups, 3) with the axes' radial parts split off."""
        v, length, tension = self._cables(q, rest)
        n = v / length[..., None]
        grad = np.einsum("bcx,cp->bpx", tension[..., None] * n, self._m)
        # radial = g_u . u is minus the multiplier of the constraint |u| = 1.
        radial = np.einsum("brx,brx->br", grad[:, 1::2], q[:, 1::2])
        grad[:, 1::2] -= radial[..., None] * q[:, 1::2]
        return grad, radial, length, tension, n

    def _hessian(self, q, length, tension, n, radial) -> np.ndarray:
        """Penalised Riemannian Hessian (B, 36, 36) in the component-major layout.

        Cable c's Hessian wrt its vector is (k - T/l) n n^T + (T/l) I; summed through the
        incidence m it gives the Euclidean Hessian.  The unit-axis constraint adds the
        multiplier term -(g_u . u) I on axis blocks (negative for a compressed rod), and a
        stiff penalty on the radial direction u u^T replaces the constraint row.
        """
        b = q.shape[0]
        beta = tension / length
        alpha = np.where(tension > 0, self._stiffness - beta, 0.0)
        k = np.einsum("bc,bcx,bcy->bxyc", alpha, n, n)  # (B, 3, 3, 24)
        for x in range(3):
            k[:, x, x] += beta
        # One matrix product with the fixed incidence gives H[x, y, p, q]; reorder to (x p, y q).
        hess = (k.reshape(b * 9, N_CABLES) @ self._mm).reshape(b, 3, 3, _N_GROUPS, _N_GROUPS)
        hess = hess.transpose(0, 1, 3, 2, 4).reshape(b, _N_Q, _N_Q)
        u = q[:, 1::2]
        flat = hess.reshape(b, _N_Q * _N_Q)  # a view: flat indices are cheap to scatter to
        flat[:, self._pen_idx] += self._penalty * np.einsum("brx,bry->brxy", u, u).reshape(b, -1)
        flat[:, self._rad_idx] -= np.repeat(radial, 3, axis=1)
        return hess

    def _sensitivity(self, q: np.ndarray, rest: np.ndarray) -> np.ndarray:
        """dq/dL0 (B, 36, 12) of equilibria q (implicit function theorem), component-major."""
        grad, radial, length, tension, n = self._gradient(q, rest)
        hess = self._hessian(q, length, tension, n, radial)
        hess.reshape(q.shape[0], -1)[:, self._diag_idx] += self._damping
        # d(grad)/d(L0_c) = -k_c n_c (x) m_c for a taut actuated cable c.
        taut = (tension[:, :N_ACTUATED] > 0) * self._stiffness[:N_ACTUATED]
        dg = -(n[:, :N_ACTUATED, :, None] * self._m[None, :N_ACTUATED, None, :]).reshape(
            q.shape[0], N_ACTUATED, _N_Q) * taut[..., None]
        return -np.linalg.solve(hess, dg.transpose(0, 2, 1))

    def _build_predictor(self) -> tuple[np.ndarray, ...]:
        """Equilibrium at the middle of the actuated range with its first and second
        derivatives with respect to the actuated rest lengths: a second-order Taylor warm start
        that leaves about two Newton steps for any setting."""
        mid = np.full(N_ACTUATED, 0.5 * (self.params.min_rest_length
                                         + self.params.max_rest_length))
        rest = self.rest_lengths(mid[None])
        nominal = nominal_nodes(self.params.rod_length)
        axis = nominal[0::2] - nominal[1::2]
        q0 = np.empty((1, _N_GROUPS, 3))
        q0[0, 0::2] = 0.5 * (nominal[0::2] + nominal[1::2])
        q0[0, 1::2] = axis / np.linalg.norm(axis, axis=1, keepdims=True)
        q, res = self._newton(q0, rest, max_iter=200, tol=_PREDICTOR_TOL)
        if not res[0] <= _PREDICTOR_TOL:
            raise RuntimeError(f"no equilibrium at the mid-range setting (residual {res[0]:.3g})")
        sens = self._sensitivity(q, rest)[0]  # (36, 12)
        # Second derivatives by central differences of the sensitivity (24 nearby equilibria).
        steps = np.concatenate([np.eye(N_ACTUATED), -np.eye(N_ACTUATED)]) * _FD_STEP
        rest_fd = self.rest_lengths(mid + steps)
        q_fd = q + (steps @ sens.T).reshape(-1, 3, _N_GROUPS).transpose(0, 2, 1)
        q_fd[:, 1::2] /= np.linalg.norm(q_fd[:, 1::2], axis=2, keepdims=True)
        q_fd, res = self._newton(q_fd, rest_fd, max_iter=50, tol=_PREDICTOR_TOL)
        if not np.all(res <= _PREDICTOR_TOL):
            raise RuntimeError("no equilibrium next to the mid-range setting")
        s_fd = self._sensitivity(q_fd, rest_fd)
        curv = (s_fd[:N_ACTUATED] - s_fd[N_ACTUATED:]).transpose(1, 0, 2) / (2 * _FD_STEP)
        curv = 0.5 * (curv + curv.transpose(0, 2, 1))  # (36, 12, 12), symmetric in (i, j)
        return q[0], mid, sens, curv.reshape(_N_Q, -1)

    def _initial_guess(self, rest: np.ndarray) -> np.ndarray:
        q_mid, l_mid, sens, curv = self._predictor
        dl = rest[:, :N_ACTUATED] - l_mid
        quad = (dl[:, :, None] * dl[:, None, :]).reshape(dl.shape[0], -1)
        dq = dl @ sens.T + 0.5 * (quad @ curv.T)  # (B, 36) component-major
        q = q_mid + dq.reshape(-1, 3, _N_GROUPS).transpose(0, 2, 1)
        q[:, 1::2] /= np.linalg.norm(q[:, 1::2], axis=2, keepdims=True)
        return q

    def _solve(self, q: np.ndarray, rest: np.ndarray):
        q, res, its, tension = self._newton(q, rest, self.max_iter, self.tol, full_output=True)
        return self._nodes(q), tension, res, its

    def _newton(self, q, rest, max_iter: int, tol: float, full_output: bool = False):
        """Minimise from ``q``; returns ``q`` and the residuals, with ``full_output`` also the
        iterations and the tensions at the returned ``q``."""
        b = q.shape[0]
        q = q.copy()
        out_res = np.full(b, np.inf)
        out_it = np.full(b, max_iter, dtype=np.int64)
        out_t = np.empty((b, N_CABLES))
        damping = np.full(b, self._damping)
        active = np.arange(b)
        for it in range(max_iter + 1):
            qa, ra = q[active], rest[active]
            grad, radial, length, tension, n = self._gradient(qa, ra)
            res = np.abs(grad).max(axis=(1, 2))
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
                qa, ra, grad, radial = qa[keep], ra[keep], grad[keep], radial[keep]
                length, tension, n = length[keep], tension[keep], n[keep]
            hess = self._hessian(qa, length, tension, n, radial)
            g = grad.transpose(0, 2, 1).reshape(-1, _N_Q)
            step, damping[active] = self._damped_solve(hess, g, damping[active])
            slope = np.einsum("bq,bq->b", g, step)
            step = step.reshape(-1, 3, _N_GROUPS).transpose(0, 2, 1)
            # The energy at the current point comes from the tensions already at hand.
            q[active] = self._line_search(qa, ra, step, slope, self._energy_of(tension))
            # Relax the damping again once a step went downhill (Levenberg-Marquardt).
            damping[active] = np.maximum(damping[active] / _DAMPING_GROWTH, self._damping)
        if full_output:
            return q, out_res, out_it, out_t
        return q, out_res

    def _damped_solve(self, hess: np.ndarray, g: np.ndarray, damping: np.ndarray):
        """Solve (hess + damping I) step = -g, raising the damping of each system until its
        step is downhill (g . step < 0)."""
        step = np.zeros_like(g)
        damping = damping.copy()
        todo = np.arange(g.shape[0])
        for _ in range(_MAX_DAMPING_RAISES):
            sys = hess[todo]
            sys.reshape(todo.size, -1)[:, self._diag_idx] += damping[todo, None]
            s = -np.linalg.solve(sys, g[todo, :, None])[..., 0]
            downhill = np.einsum("bq,bq->b", g[todo], s) < 0
            step[todo[downhill]] = s[downhill]
            todo = todo[~downhill]
            if todo.size == 0:
                break
            damping[todo] *= _DAMPING_GROWTH
        return step, damping

    def _line_search(self, q, rest, step, slope, e0):
        """Armijo backtracking along ``step`` from energy ``e0``, retracting axes onto the unit
        sphere."""
        t = np.ones(q.shape[0])
        q_out = q.copy()
        pending = np.arange(q.shape[0])
        for _ in range(_MAX_BACKTRACKS):
            q_try = q[pending] + t[pending, None, None] * step[pending]
            q_try[:, 1::2] /= np.linalg.norm(q_try[:, 1::2], axis=2, keepdims=True)
            e_try = self._energy(q_try, rest[pending])
            # Round-off slack so steps at convergence are not rejected for 1e-16 noise.
            slack = 1e-13 * (1.0 + np.abs(e0[pending]))
            ok = e_try <= e0[pending] + _ARMIJO * t[pending] * slope[pending] + slack
            q_out[pending[ok]] = q_try[ok]
            pending = pending[~ok]
            if pending.size == 0:
                break
            t[pending] *= 0.5
        return q_out

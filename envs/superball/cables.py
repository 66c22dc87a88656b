"""SUPERball's 24 cables as one vectorised network: rod kinematics, the cable law, wrenches.

Pure numpy, no PyBullet: :class:`~envs.superball.robot.SuperBallRobot` reads the rod states,
this module turns them into one force and one torque per rod.

Kinematics (rod ``r`` with centre ``p_r``, unit axis ``a_r`` from its end 0 to its end 1, half
length ``h``): node = ``p_r + s h a_r`` with ``s = -1`` (end 0) or ``+1`` (end 1), node
velocity = ``v_r + s h (w_r x a_r)``.  Both are linear in the stacked rows ``[p_r; h a_r]``
and ``[v_r; h w_r x a_r]``, so one matrix product gives every cable vector and its rate.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dposv as _dposv

from envs.superball import geometry as g
from envs.superball.params import SuperBallParams

# Levi-Civita tensor flattened so that cross(u, v) = (u[:, :, None] * v[:, None, :]) @ _EPS.
_EPS = np.zeros((9, 3))
for _i, _j, _k, _s in [(0, 1, 2, 1), (1, 2, 0, 1), (2, 0, 1, 1), (1, 0, 2, -1), (2, 1, 0, -1),
                       (0, 2, 1, -1)]:
    _EPS[3 * _i + _j, _k] = _s
# z axis of a unit quaternion (x, y, z, w) as the quadratic form q q^T @ _QZ:
# (2(xz + wy), 2(yz - wx), 1 - 2(x^2 + y^2)), where 1 = x^2 + y^2 + z^2 + w^2.
_QZ = np.zeros((16, 3))
for (_a, _b), _col, _s in [((0, 2), 0, 2), ((3, 1), 0, 2), ((1, 2), 1, 2), ((3, 0), 1, -2),
                           ((0, 0), 2, -1), ((1, 1), 2, -1), ((2, 2), 2, 1), ((3, 3), 2, 1)]:
    _QZ[4 * _a + _b, _col] += _s

#: Columns of a rod-state row (see :meth:`CableNetwork.stacked`): position, linear velocity,
#: quaternion (x, y, z, w), angular velocity.
POS, LIN, QUAT, ANG = slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13)


def cable_tension(
    length: np.ndarray,
    length_rate: np.ndarray,
    rest_length: np.ndarray,
    stiffness: np.ndarray,
    damping: np.ndarray,
) -> np.ndarray:
    """Tension-only spring-damper (reference: NTRT's cable model), vectorised over cables.

    ``T = k (L - L0) + c dL/dt`` while ``L > L0`` and 0 when slack; the damping term is
    clipped to the spring term, ``|c dL/dt| <= k (L - L0)``, so ``0 <= T <= 2 k (L - L0)``.
    """
    spring = stiffness * (length - rest_length)
    damp = np.minimum(np.maximum(damping * length_rate, -spring), spring)
    # When slack, spring < 0 and the clip returns spring, so the sum is negative -> 0.
    return np.maximum(spring + damp, 0.0)


def motor_step(
    rest: np.ndarray,
    target: np.ndarray,
    tension: np.ndarray,
    cable_speed: float,
    tension_cap: float,
    spool_length_per_rad: float,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The motor law for one physics step (reference: NTRT's motor model), vectorised over
    the 12 motors: new actuated rest lengths (m) and motor velocities (rad/s).

    Each rest length moves towards its target at ``cable_speed``; a motor does not reel in
    (shorten its cable) while that cable's tension exceeds ``tension_cap``.  The spool model
    ``L0 = L0(0) - spool theta`` turns the rest-length change into a motor velocity.
    """
    step = cable_speed * dt
    delta = np.minimum(np.maximum(target - rest, -step), step)
    delta[(delta < 0.0) & (tension > tension_cap)] = 0.0
    return rest + delta, delta * (-1.0 / (spool_length_per_rad * dt))


def rod_inertia(params: SuperBallParams) -> tuple[float, float]:
    """Transverse and axial moments of inertia (kg m^2) of NTRT's solid-cylinder rod."""
    m, r, length = params.rod_mass, params.rod_radius, params.rod_length
    return m * (3 * r**2 + length**2) / 12, 0.5 * m * r**2


class CableNetwork:
    """The constant matrices of the cable network of one robot, and the math of one step."""

    def __init__(self, params: SuperBallParams) -> None:
        self.half_length = h = 0.5 * params.rod_length
        self.mass = params.rod_mass
        self.inertia_t, self.inertia_a = rod_inertia(params)
        node_rod, node_end = g.node_to_rod()
        node_sign = 2.0 * node_end - 1.0  # end 0 -> -1, end 1 -> +1

        # node = N @ [p; h a]   (12 x 12);  cable vector = G @ [p; h a]   (24 x 12)
        self.N = np.zeros((g.N_NODES, 2 * g.N_RODS))
        self.N[np.arange(g.N_NODES), node_rod] = 1.0
        self.N[np.arange(g.N_NODES), g.N_RODS + node_rod] = node_sign
        incidence = np.zeros((g.N_CABLES, g.N_NODES))
        incidence[np.arange(g.N_CABLES), g.CABLES[:, 1]] = 1.0
        incidence[np.arange(g.N_CABLES), g.CABLES[:, 0]] = -1.0
        self.G = incidence @ self.N
        # Cable c pulls its first node towards its second with T n and the second back with
        # -T n, so the generalised force on the rows [p; h a] is -G^T (T n).
        self._neg_GT = -self.G.T.copy()
        self.stiffness = np.repeat([params.actuated_stiffness, params.passive_stiffness],
                                   [g.N_ACTUATED, g.N_PASSIVE])
        self.damping = np.full(g.N_CABLES, params.cable_damping)
        self.spin_damping = params.rod_spin_damping
        self._qz_h = _QZ * h

        # Implicit damping (see step_tensions): cable-rod incidences with sign sigma = -1 at a
        # cable's first end and +1 at its second, and sigma * s (s = the end's side of the rod).
        b_sig = np.zeros((g.N_CABLES, g.N_RODS))
        b_sig_s = np.zeros((g.N_CABLES, g.N_RODS))
        for c, (first, second) in enumerate(g.CABLES):
            for node, sigma in ((first, -1.0), (second, 1.0)):
                b_sig[c, node_rod[node]] = sigma
                b_sig_s[c, node_rod[node]] = sigma * node_sign[node]
        self._w1 = (b_sig @ b_sig.T) / self.mass + (h**2 / self.inertia_t) * (b_sig_s @ b_sig_s.T)
        self._b_sig_s = b_sig_s / np.sqrt(self.inertia_t)
        self._undamped = params.cable_damping == 0.0
        self._inv_damping = np.diag(1.0 / np.maximum(self.damping, 1e-300))

    # ------------------------------------------------------------------ kinematics
    def stacked(self, rods: np.ndarray) -> np.ndarray:
        """From rod rows (6, 13) (columns POS, LIN, QUAT, ANG): the rows [p_r, v_r] (6) over
        the rows [h a_r, h w_r x a_r] (6), a (12, 6) array."""
        q = rods[:, QUAT]
        ha = (q[:, :, None] * q[:, None, :]).reshape(g.N_RODS, 16) @ self._qz_h
        hwa = (rods[:, ANG, None] * ha[:, None, :]).reshape(g.N_RODS, 9) @ _EPS
        return np.concatenate((rods[:, :6], np.concatenate((ha, hwa), axis=1)))

    def nodes(self, stacked: np.ndarray) -> np.ndarray:
        """Node positions and velocities (12, 6) from :meth:`stacked`."""
        return self.N @ stacked

    def cables(self, stacked: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cable vectors d (24, 3) (first node to second), lengths L (24,), rates dL/dt (24,)."""
        dd = self.G @ stacked
        d = dd[:, :3]
        dots = (dd.reshape(g.N_CABLES, 2, 3) * d[:, None, :]).sum(axis=2)  # d.d, d.d'
        length = np.sqrt(dots[:, 0])
        return d, length, dots[:, 1] / length

    # ------------------------------------------------------------------ one physics step
    def step_tensions(
        self,
        ha: np.ndarray,
        n: np.ndarray,
        length: np.ndarray,
        rate: np.ndarray,
        rest: np.ndarray,
        dt: float,
    ) -> np.ndarray:
        """Tensions (24,) for one physics step: the cable law of :func:`cable_tension` with the
        damping term taken at the end of the step (linearly implicit Euler).

        ``ha`` (6, 3) holds h a_r, ``n`` (24, 3) the cables' unit vectors.  Explicit damping
        needs ``dt * eig(c J M^-1 J^T) < 2``: under 1.5 ms at NTRT's c = 200 N s/m.  Taking
        ``T_d = c dL/dt`` at the velocity the damping itself leaves at the step's end,
        ``dL/dt - dt A T_d`` with ``A = J M^-1 J^T`` (cable-space inverse mass), gives
        ``(1/c + dt A) T_d = dL/dt`` over the taut cables: stable at any step, and exactly 0
        at rest, so equilibria do not depend on the step.  The springs stay explicit
        (symplectic Euler, stable for omega_max dt < 2).  ``T_d`` is then clipped to the
        spring term as in the law.

        ``A`` needs no Jacobian: cable ends on one rod have levers ``s h a`` along its axis,
        so ``(s h a x n) . (s' h a x n') = s s' h^2 (n . n' - (a . n)(a . n'))`` and
        ``A = W1 o (N N^T) - Q Q^T`` with the constant incidence weights ``W1`` and
        ``Q[c, r] = sigma s (h a_r . n_c) / sqrt(I)`` on the cable's two rods.
        """
        stretch = length - rest
        taut = stretch > 0.0
        spring = self.stiffness * (stretch * taut)
        if self._undamped:
            return spring
        n_taut = n * taut[:, None]  # slack cables: zero rows, so they take no part
        q = self._b_sig_s * (n_taut @ ha.T)
        system = self._w1 * (n_taut @ n_taut.T)
        system -= q @ q.T
        system *= dt
        system += self._inv_damping
        _, damp, info = _dposv(system, rate * taut, lower=1, overwrite_a=1, overwrite_b=1)
        if info != 0:
            raise FloatingPointError(f"implicit cable damping: dposv failed (info={info})")
        return spring + np.minimum(np.maximum(damp, -spring), spring)

    def wrenches(
        self, rods: np.ndarray, rest: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Tensions (24,) of one physics step and, per rod, the net force (rows 0-5), torque
        about the centre (rows 6-11) and the centre (rows 12-17): (18, 3).

        One force at the centre plus the torque ``h a x sum_ends s F`` is exactly the 48 end
        forces' action on the rigid rods; the torque also carries the spin damping
        ``-c (w . a) a`` (``params.rod_spin_damping``).
        """
        stacked = self.stacked(rods)
        ha = stacked[g.N_RODS :, :3]
        d, length, rate = self.cables(stacked)
        n = d / length[:, None]
        tension = self.step_tensions(ha, n, length, rate, rest, dt)
        gen = self._neg_GT @ (tension[:, None] * n)  # (12, 3): [F_r; sum_ends s F]
        torque = (ha[:, :, None] * gen[g.N_RODS :, None, :]).reshape(g.N_RODS, 9) @ _EPS
        spin_h2 = (rods[:, ANG] * ha).sum(axis=1)  # (w . a) h^2
        torque -= (self.spin_damping / self.half_length**2) * spin_h2[:, None] * ha
        return tension, np.concatenate((gen[: g.N_RODS], torque, rods[:, POS]))

    def kinetic_energy(self, rods: np.ndarray) -> float:
        """Kinetic energy (J) of the rods: translation plus rotation with the transverse and
        axial inertia."""
        q = rods[:, QUAT]
        axis = (q[:, :, None] * q[:, None, :]).reshape(g.N_RODS, 16) @ _QZ
        w = rods[:, ANG]
        spin = (w * axis).sum(axis=1)
        transverse = (w * w).sum(axis=1) - spin * spin
        return 0.5 * float(self.mass * (rods[:, LIN] ** 2).sum() + self.inertia_t * transverse.sum()
                           + self.inertia_a * (spin * spin).sum())

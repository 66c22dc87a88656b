"""SUPERball's 24 cables as one vectorised network: anchor kinematics, the cable law, wrenches.

Pure numpy, no PyBullet: :class:`~envs.superball.robot.SuperBallRobot` reads the rod states,
this module turns them into one force and one torque per rod.  It is the readable reference
that the compiled kernel (:mod:`envs.superball.kernel`) is held to.

Kinematics (rod ``r`` with centre ``p_r``, rotation ``R_r``, velocity ``v_r``, angular velocity
``w_r``): a cable end anchored at ``b`` in its rod's body frame sits at ``p_r + o`` with
``o = R_r b`` and moves at ``v_r + w_r x o``.  The anchors lie on the rod's surface, as NTRT
places them (:func:`envs.superball.geometry.anchor_offsets`), so a taut cable also twists its
rods about their own axes, and that torque holds each rod's spin.  The nodes (rod ends on the
axis, ``p_r +- h a_r``) are what the state and the sensors read.
"""

from __future__ import annotations

import numpy as np

from envs.superball import geometry as g
from envs.superball.params import SuperBallParams

#: Columns of a rod-state row: position, linear velocity, quaternion (x, y, z, w), angular
#: velocity.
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
    length: np.ndarray,
    stiffness: float,
    cable_speed: float,
    tension_cap: float,
    spool_length_per_rad: float,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The motor law for one physics step (NTRT's ``tgBasicActuator::moveMotors``), vectorised
    over the 12 motors: new actuated rest lengths (m) and motor velocities (rad/s).

    First the tension cap: where the commanded target would carry more than ``tension_cap``
    at the cable's present length, ``k (L - target) > cap``, this step's target is
    ``L - cap / k`` instead, so an over-tensioned cable pays out.  (NTRT's controllers hand
    the command in again every step, so the lowered target lasts one step.)  Then each rest
    length moves towards its target at ``cable_speed``; the spool model
    ``L0 = L0(0) - spool theta`` turns the change into a motor velocity.
    """
    target = np.maximum(target, length - tension_cap / stiffness)
    step = cable_speed * dt
    delta = np.minimum(np.maximum(target - rest, -step), step)
    return rest + delta, delta * (-1.0 / (spool_length_per_rad * dt))


def rod_inertia(params: SuperBallParams) -> tuple[float, float]:
    """Transverse and axial moments of inertia (kg m^2) of a rod: NTRT's solid cylinder
    holding ``1 - end_cap_mass_fraction`` of its mass, and two point masses at its ends the
    rest (about its centre, transverse only; the axial moment stays the cylinder's, so a
    rod's spin keeps NTRT's response)."""
    m, r, length = params.rod_mass, params.rod_radius, params.rod_length
    caps = params.end_cap_mass_fraction
    cylinder_t = m * (3 * r**2 + length**2) / 12
    return (1 - caps) * cylinder_t + caps * m * (length / 2) ** 2, 0.5 * m * r**2


class CableNetwork:
    """The constant geometry of one robot's cable network, and the math of one step."""

    def __init__(self, params: SuperBallParams) -> None:
        self.half_length = 0.5 * params.rod_length
        self.mass = params.rod_mass
        self.inertia_t, self.inertia_a = rod_inertia(params)
        node_rod, node_end = g.node_to_rod()
        self._node_rod = node_rod
        self._node_sign = 2.0 * node_end - 1.0  # end 0 -> -1, end 1 -> +1
        #: rod of each cable end (24, 2) and the ends' anchors in the rod frames (24, 2, 3)
        self.end_rod = node_rod[g.CABLES]
        self.offsets = g.anchor_offsets(params.rod_length, params.rod_radius)
        self.stiffness = np.repeat([params.actuated_stiffness, params.passive_stiffness],
                                   [g.N_ACTUATED, g.N_PASSIVE])
        self.damping = np.full(g.N_CABLES, params.cable_damping)
        self.spin_damping = params.rod_spin_damping

    # ------------------------------------------------------------------ kinematics
    @staticmethod
    def rotations(rods: np.ndarray) -> np.ndarray:
        """Rotation matrices (6, 3, 3) of the rod rows (6, 13)."""
        return g.quaternion_matrices(rods[:, QUAT])

    def nodes(self, rods: np.ndarray) -> np.ndarray:
        """Node (rod end, on the axis) positions and velocities (12, 6)."""
        ha = self.half_length * self.rotations(rods)[:, :, 2]
        s = self._node_sign[:, None]
        r = self._node_rod
        pos = rods[r, POS] + s * ha[r]
        vel = rods[r, LIN] + s * np.cross(rods[r, ANG], ha[r])
        return np.concatenate([pos, vel], axis=1)

    def anchors(self, rods: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World offsets ``o = R b`` of the anchors from their rod centres (24, 2, 3), and the
        anchors' positions and velocities (24, 2, 3)."""
        rot = self.rotations(rods)[self.end_rod]  # (24, 2, 3, 3)
        o = np.einsum("ckij,ckj->cki", rot, self.offsets)
        rows = rods[self.end_rod]  # (24, 2, 13)
        return o, rows[..., POS] + o, rows[..., LIN] + np.cross(rows[..., ANG], o)

    def cables(self, rods: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cable vectors d (24, 3) (first anchor to second), lengths L (24,), rates dL/dt."""
        _, pos, vel = self.anchors(rods)
        d = pos[:, 1] - pos[:, 0]
        length = np.linalg.norm(d, axis=1)
        rate = (d * (vel[:, 1] - vel[:, 0])).sum(axis=1) / length
        return d, length, rate

    def jacobian(self, rods: np.ndarray) -> np.ndarray:
        """dL/dt as a linear map of the rods' velocities: J (24, 36), columns per rod
        ``[v_r (3), w_r (3)]``; ``dL/dt = n . (v_1 - v_0)`` at the anchors, and an anchor at
        ``o`` moves at ``v + w x o``, so rod ``r`` gets ``+-[n, o x n]``."""
        o, pos, _ = self.anchors(rods)
        d = pos[:, 1] - pos[:, 0]
        n = d / np.linalg.norm(d, axis=1, keepdims=True)
        jac = np.zeros((g.N_CABLES, 6 * g.N_RODS))
        for c in range(g.N_CABLES):
            for k, sign in ((0, -1.0), (1, 1.0)):
                r = self.end_rod[c, k]
                jac[c, 6 * r : 6 * r + 3] += sign * n[c]
                jac[c, 6 * r + 3 : 6 * r + 6] += sign * np.cross(o[c, k], n[c])
        return jac

    def inverse_mass(self, rods: np.ndarray) -> np.ndarray:
        """The rods' inverse mass matrix (36, 36): 1/m and the world-frame inverse inertia
        ``R diag(1/I_t, 1/I_t, 1/I_a) R^T`` per rod."""
        rot = self.rotations(rods)
        minv = np.zeros((6 * g.N_RODS, 6 * g.N_RODS))
        body = np.diag([1 / self.inertia_t, 1 / self.inertia_t, 1 / self.inertia_a])
        for r in range(g.N_RODS):
            minv[6 * r : 6 * r + 3, 6 * r : 6 * r + 3] = np.eye(3) / self.mass
            minv[6 * r + 3 : 6 * r + 6, 6 * r + 3 : 6 * r + 6] = rot[r] @ body @ rot[r].T
        return minv

    # ------------------------------------------------------------------ one physics step
    def step_tensions(self, rods: np.ndarray, rest: np.ndarray, dt: float) -> np.ndarray:
        """Tensions (24,) for one physics step: the cable law of :func:`cable_tension` with the
        damping term taken at the end of the step (linearly implicit Euler).

        Explicit damping needs ``dt * eig(c J M^-1 J^T) < 2``, which the stiff spin of a rod
        about its own axis (axial inertia 1.6e-3 kg m^2 against levers of one rod radius) and
        NTRT's c = 200 N s/m break at any practical step.  Taking ``T_d = c dL/dt`` at the
        velocity the damping itself leaves at the step's end, ``dL/dt - dt A T_d`` with the
        cable-space inverse mass ``A = J M^-1 J^T``, gives ``(1/c + dt A) T_d = dL/dt`` over
        the taut cables: stable at any step, and exactly 0 at rest, so equilibria do not
        depend on the step.  The springs stay explicit (symplectic Euler).  ``T_d`` is then
        clipped to the spring term as in the law.
        """
        _, length, rate = self.cables(rods)
        stretch = length - rest
        taut = stretch > 0.0
        spring = self.stiffness * (stretch * taut)
        if not (self.damping > 0).all():
            return spring
        jac = self.jacobian(rods)[taut]
        system = np.diag(1.0 / self.damping[taut]) + dt * (jac @ self.inverse_mass(rods) @ jac.T)
        damp = np.zeros(g.N_CABLES)
        damp[taut] = np.linalg.solve(system, rate[taut])
        return spring + np.minimum(np.maximum(damp, -spring), spring)

    def wrenches(
        self, rods: np.ndarray, rest: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Tensions (24,) of one physics step and, per rod, the net force (rows 0-5), torque
        about the centre (rows 6-11) and the centre (rows 12-17): (18, 3).

        Cable ``c`` pulls its first anchor towards its second with ``T n`` and the second back
        with ``-T n``; each force at an anchor ``o`` from its rod's centre adds the torque
        ``o x F``.  The torque also carries the spin damping ``-c_s (w . a) a``
        (``params.rod_spin_damping``).
        """
        tension = self.step_tensions(rods, rest, dt)
        o, pos, _ = self.anchors(rods)
        d = pos[:, 1] - pos[:, 0]
        f = (tension / np.linalg.norm(d, axis=1))[:, None] * d  # on each first end
        force, torque = np.zeros((g.N_RODS, 3)), np.zeros((g.N_RODS, 3))
        for k, sign in ((0, 1.0), (1, -1.0)):
            np.add.at(force, self.end_rod[:, k], sign * f)
            np.add.at(torque, self.end_rod[:, k], np.cross(o[:, k], sign * f))
        axes = self.rotations(rods)[:, :, 2]
        spin = (rods[:, ANG] * axes).sum(axis=1)
        torque -= self.spin_damping * spin[:, None] * axes
        return tension, np.concatenate((force, torque, rods[:, POS]))

    def kinetic_energy(self, rods: np.ndarray) -> float:
        """Kinetic energy (J) of the rods: translation plus rotation with the transverse and
        axial inertia."""
        axis = self.rotations(rods)[:, :, 2]
        w = rods[:, ANG]
        spin = (w * axis).sum(axis=1)
        transverse = (w * w).sum(axis=1) - spin * spin
        return 0.5 * float(self.mass * (rods[:, LIN] ** 2).sum() + self.inertia_t * transverse.sum()
                           + self.inertia_a * (spin * spin).sum())

"""The simulator's hot path, compiled: motor update, cable tensions, per-rod wrenches.

Paper, Section III.A: SUPERball's 24 tension-only cables and 12 motors.  Every physics
step the robot turns six rod states into six forces and six torques.  In
numpy that is some 50 operations on arrays of 6 to 576 numbers, each paying more call overhead
than arithmetic, so this module runs the same math as one compiled loop nest.  The readable
reference, which the tests hold this kernel to, is :class:`~envs.superball.cables.CableNetwork`
(kinematics, :meth:`~envs.superball.cables.CableNetwork.step_tensions`,
:meth:`~envs.superball.cables.CableNetwork.wrenches`) and :func:`~envs.superball.cables.
motor_step` (the motor law).  No ``fastmath``: IEEE arithmetic in a fixed order, so runs are
deterministic.  ``cache=True`` keeps the compiled code on disk, so only the first import on a
machine pays the compile (about 10 s; later processes load it in well under a second).
The few per-control-step helpers (:func:`set_targets`, :func:`state_vector`,
:func:`centre_of_mass`) live here too, for the same call-overhead reason.

Layouts: every argument is a flat C-contiguous float64 array (numba checks a 1-D argument
about four times faster than a 2-D one, and this is called 100 times a simulated second).

* ``rows`` (78,): the (6, 13) rod rows, per rod centre, linear velocity, quaternion
  (x, y, z, w), angular velocity (:data:`~envs.superball.cables.POS` ...
  :data:`~envs.superball.cables.ANG`).
* ``motors`` (:data:`MOTOR_BUFFER`,): rest lengths (24, m; actuated first), targets (12, m),
  motor velocities (12, rad/s), the last step's tensions (24, N), then the flags
  ``[motors idle (0/1), largest tension since reset (N)]``; see the slices below.
* ``consts`` (:data:`CONST_BUFFER`,): :class:`KernelConstants`.
* ``out`` (54,): the (18, 3) per rod net force (rows 0-5), torque about the centre
  (rows 6-11) and centre (rows 12-17), as :meth:`~envs.superball.cables.CableNetwork.wrenches`
  returns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from envs.superball import geometry as g
from envs.superball.cables import CableNetwork
from envs.superball.params import SuperBallParams
from envs.superball.state import MOTOR_POS, MOTOR_VEL, NODE_POS, NODE_VEL

_NR, _NC, _NA, _NN = g.N_RODS, g.N_CABLES, g.N_ACTUATED, g.N_NODES
_X_POS, _X_VEL, _X_MPOS, _X_MVEL = NODE_POS.start, NODE_VEL.start, MOTOR_POS.start, MOTOR_VEL.start
#: Slices of the ``motors`` buffer.
REST = slice(0, _NC)
TARGET = slice(_NC, _NC + _NA)
MOTOR_VEL = slice(_NC + _NA, _NC + 2 * _NA)
TENSION = slice(_NC + 2 * _NA, 2 * _NC + 2 * _NA)
_T0 = TENSION.start
IDLE = 2 * _NC + 2 * _NA  # 1.0 while every motor sits at its target
MAX_TENSION = IDLE + 1  # N, largest applied tension since the last motor reset
MOTOR_BUFFER = MAX_TENSION + 1


def _coupled_pairs() -> np.ndarray:
    """Cable pairs (i, j), j <= i, whose damping couples (they share a rod: elsewhere
    J M^-1 J^T vanishes), with, for each common rod (one or two), the end of cable i and of
    cable j on it (0/1; -1 for no second rod): (P, 6) rows (i, j, ki1, kj1, ki2, kj2)."""
    node_rod, _ = g.node_to_rod()
    end_rod = node_rod[g.CABLES]  # (24, 2)
    pairs = []
    for i in range(_NC):
        for j in range(i + 1):
            common = [(ki, kj) for ki in range(2) for kj in range(2)
                      if end_rod[i, ki] == end_rod[j, kj]]
            if common:
                (ki1, kj1), (ki2, kj2) = common[0], common[1] if len(common) > 1 else (-1, -1)
                pairs.append([i, j, ki1, kj1, ki2, kj2])
    return np.array(pairs, dtype=np.float64)


_PAIRS = _coupled_pairs()
#: Offsets in the ``consts`` buffer: the scalars, then stiffness (24,), the cables' end rods
#: (24 x 2), the anchors in their rod frames (24 x 2 x 3) and the coupled pairs (P x 6),
#: row-major.
(_H, _INV_C, _DAMPED, _SPEED, _CAP, _SPOOL, _SPOOL_REST, _MIN_ANGLE, _MAX_ANGLE, _SPIN,
 _INV_M, _INV_IT, _BETA) = range(13)
_K0 = 13
_R0 = _K0 + _NC
_O0 = _R0 + 2 * _NC
_P0 = _O0 + 6 * _NC
_PAIR_COLS = 6  # i, j, ki1, kj1, ki2, kj2
CONST_BUFFER = _P0 + _PAIR_COLS * len(_PAIRS)
# node_states relies on geometry's numbering: rod r's ends are nodes 2r and 2r + 1
assert (g.RODS == np.arange(g.N_NODES).reshape(_NR, 2)).all()


@dataclass(frozen=True)
class KernelConstants:
    """The constants of one robot's kernel, from its :class:`CableNetwork`, in one buffer.

    Scalars: half rod length h (m), 1 / damping (m/(N s)), damped (0/1), cable speed (m/s),
    tension cap (N), spool length per rad (m/rad), spool rest length at 0 rad (m), the
    command range's smallest and largest motor angle (rad), the rods' spin damping (N m s),
    1 / rod mass (1/kg), 1 / transverse inertia and 1 / axial - 1 / transverse inertia
    (1/(kg m^2)).  Then the cable stiffnesses (N/m), the rod of each cable end, each end's
    anchor in its rod's frame (m), and the cable pairs that share a rod
    (:func:`_coupled_pairs`).
    """

    buffer: np.ndarray  # (CONST_BUFFER,)

    @classmethod
    def build(cls, net: CableNetwork, params: SuperBallParams) -> KernelConstants:
        damped = params.cable_damping > 0.0
        scalars = [net.half_length, 1.0 / params.cable_damping if damped else 0.0,
                   float(damped), params.cable_speed, params.tension_cap,
                   params.spool_length_per_rad, params.spool_rest_length,
                   params.motor_min_angle, params.motor_max_angle, params.rod_spin_damping,
                   1.0 / net.mass, 1.0 / net.inertia_t, 1.0 / net.inertia_a - 1.0 / net.inertia_t]
        parts = (scalars, net.stiffness, net.end_rod, net.offsets, _PAIRS)
        buffer = np.concatenate([np.ravel(np.asarray(a, dtype=np.float64)) for a in parts])
        assert buffer.shape == (CONST_BUFFER,)
        buffer.setflags(write=False)
        return cls(buffer)


@njit(cache=True)
def set_targets(theta: np.ndarray, motors: np.ndarray, consts: np.ndarray) -> bool:
    """Command motor angles ``theta`` (12,) rad: clipped to the command range, as rest-length
    targets (``params.angle_to_rest_length``); wakes the motors.  Returns False, setting
    nothing, if an angle is not finite."""
    for i in range(_NA):
        if not np.isfinite(theta[i]):
            return False
    for i in range(_NA):
        t = min(max(theta[i], consts[_MIN_ANGLE]), consts[_MAX_ANGLE])
        motors[_NC + i] = consts[_SPOOL_REST] - consts[_SPOOL] * t
    motors[IDLE] = 0.0
    return True


@njit(cache=True)
def motor_update(motors: np.ndarray, length: np.ndarray, consts: np.ndarray, dt: float) -> None:
    """The motor law of :func:`~envs.superball.cables.motor_step`, in place on ``motors``,
    given the cables' present lengths ``length`` (24,): for this step the tension cap lowers
    a target the cable could not reach under ``tension_cap``, then the rest lengths move
    towards their targets at the cable speed.  The commanded targets are kept."""
    step = consts[_SPEED] * dt
    vel_scale = -1.0 / (consts[_SPOOL] * dt)  # dL0 = -spool dtheta
    moved = False
    at_target = True
    for i in range(_NA):
        target = max(motors[_NC + i], length[i] - consts[_CAP] / consts[_K0 + i])
        rest = motors[i]
        delta = min(max(target - rest, -step), step)
        rest += delta
        motors[i] = rest
        motors[_NC + _NA + i] = delta * vel_scale
        moved = moved or delta != 0.0
        at_target = at_target and rest == target
    motors[IDLE] = 1.0 if (not moved and at_target) else 0.0


@njit(cache=True)
def rod_axes(rows: np.ndarray, h: float, ha: np.ndarray, hwa: np.ndarray) -> None:
    """``h a_r`` and ``h (w_r x a_r)`` (6, 3) into ``ha``, ``hwa``: the rod's local z axis
    from its quaternion, ``a = (2(xz + wy), 2(yz - wx), z^2 + w^2 - x^2 - y^2)``."""
    for r in range(_NR):
        o = 13 * r
        x, y, z, w = rows[o + 6], rows[o + 7], rows[o + 8], rows[o + 9]
        a0 = h * (2.0 * (x * z + w * y))
        a1 = h * (2.0 * (y * z - w * x))
        a2 = h * (z * z + w * w - x * x - y * y)
        ha[r, 0], ha[r, 1], ha[r, 2] = a0, a1, a2
        wx, wy, wz = rows[o + 10], rows[o + 11], rows[o + 12]
        hwa[r, 0] = wy * a2 - wz * a1
        hwa[r, 1] = wz * a0 - wx * a2
        hwa[r, 2] = wx * a1 - wy * a0


@njit(cache=True)
def node_states(rows: np.ndarray, consts: np.ndarray, out: np.ndarray) -> None:
    """Node positions and velocities, the (12, 6) ``out``: ``p_r + s h a_r``,
    ``v_r + s h (w_r x a_r)`` (see :meth:`~envs.superball.cables.CableNetwork.nodes`)."""
    ha = np.empty((_NR, 3))
    hwa = np.empty((_NR, 3))
    rod_axes(rows, consts[_H], ha, hwa)
    for r in range(_NR):
        for end in range(2):  # a rod's nodes are 2r (end 0, s = -1) and 2r + 1 (end 1)
            s = 2.0 * end - 1.0
            i = 2 * r + end
            for k in range(3):
                out[i, k] = rows[13 * r + k] + s * ha[r, k]
                out[i, 3 + k] = rows[13 * r + 3 + k] + s * hwa[r, k]


@njit(cache=True)
def state_vector(rows: np.ndarray, motors: np.ndarray, consts: np.ndarray,
                 out: np.ndarray) -> None:
    """The 96-D state into ``out``, as :func:`envs.superball.state.build_state` lays it out:
    node positions centred on their mean, node velocities, motor angles
    (``params.rest_length_to_angle``) and motor velocities."""
    nodes = np.empty((_NN, 6))
    node_states(rows, consts, nodes)
    for k in range(3):
        mean = 0.0
        for i in range(_NN):
            mean += nodes[i, k]
        mean /= _NN
        for i in range(_NN):
            out[_X_POS + 3 * i + k] = nodes[i, k] - mean
            out[_X_VEL + 3 * i + k] = nodes[i, 3 + k]
    for i in range(_NA):
        out[_X_MPOS + i] = (consts[_SPOOL_REST] - motors[i]) / consts[_SPOOL]
        out[_X_MVEL + i] = motors[_NC + _NA + i]


@njit(cache=True)
def centre_of_mass(rows: np.ndarray) -> np.ndarray:
    """Mean of the six rod centres (3,) (equal rods), summed in rod order as numpy's mean."""
    com = np.zeros(3)
    for r in range(_NR):
        for k in range(3):
            com[k] += rows[13 * r + k]
    for k in range(3):
        com[k] /= _NR
    return com


@njit(cache=True)
def cholesky_solve(a: np.ndarray, b: np.ndarray) -> int:
    """Solve ``a x = b`` in place (``b`` becomes x) for symmetric positive definite ``a``
    (only its lower triangle is read; it is overwritten with the Cholesky factor L).
    Returns 0, or LAPACK's ``info``: the 1-based order of the first non-positive pivot.

    Left-looking, as LAPACK's unblocked ``dpotf2``: column j from the finished columns, then
    scaled by the reciprocal of its pivot.  At 24 x 24 this beats right-looking updates.
    Each entry's sum runs in the same order whichever way the rows are grouped.
    """
    n = b.shape[0]
    inv = np.empty(n)
    for j in range(n):
        d = a[j, j]
        for k in range(j):
            d -= a[j, k] * a[j, k]
        if not d > 0.0:
            return j + 1
        d = np.sqrt(d)
        a[j, j] = d
        r = 1.0 / d
        inv[j] = r
        i = j + 1
        while i + 1 < n:  # two rows at once: two independent chains keep the FPU busy
            s0, s1 = a[i, j], a[i + 1, j]
            for k in range(j):
                ajk = a[j, k]
                s0 -= a[i, k] * ajk
                s1 -= a[i + 1, k] * ajk
            a[i, j], a[i + 1, j] = s0 * r, s1 * r
            i += 2
        if i < n:
            s0 = a[i, j]
            for k in range(j):
                s0 -= a[i, k] * a[j, k]
            a[i, j] = s0 * r
    for i in range(n):  # L y = b
        s = b[i]
        for k in range(i):
            s -= a[i, k] * b[k]
        b[i] = s * inv[i]
    for i in range(n - 1, -1, -1):  # L^T x = y
        s = b[i]
        for k in range(i + 1, n):
            s -= a[k, i] * b[k]
        b[i] = s * inv[i]
    return 0


@njit(cache=True)
def rod_frames(rows: np.ndarray, rot: np.ndarray) -> None:
    """Each rod's rotation matrix (6, 3, 3) into ``rot``, from its quaternion (x, y, z, w)
    (:func:`envs.superball.geometry.quaternion_matrices`)."""
    for r in range(_NR):
        o = 13 * r
        x, y, z, w = rows[o + 6], rows[o + 7], rows[o + 8], rows[o + 9]
        rot[r, 0, 0] = 1.0 - 2.0 * (y * y + z * z)
        rot[r, 0, 1] = 2.0 * (x * y - z * w)
        rot[r, 0, 2] = 2.0 * (x * z + y * w)
        rot[r, 1, 0] = 2.0 * (x * y + z * w)
        rot[r, 1, 1] = 1.0 - 2.0 * (x * x + z * z)
        rot[r, 1, 2] = 2.0 * (y * z - x * w)
        rot[r, 2, 0] = 2.0 * (x * z - y * w)
        rot[r, 2, 1] = 2.0 * (y * z + x * w)
        rot[r, 2, 2] = 1.0 - 2.0 * (x * x + y * y)


@njit(cache=True)
def physics_step(rows: np.ndarray, motors: np.ndarray, consts: np.ndarray, dt: float,
                 out: np.ndarray) -> int:
    """One physics step's robot work: anchor kinematics, :func:`motor_update`, then the
    tensions of :meth:`~envs.superball.cables.CableNetwork.step_tensions` (spring explicit,
    damping linearly implicit) and the per-rod wrenches (cables at their anchors, spin
    damping) of :meth:`~envs.superball.cables.CableNetwork.wrenches` into ``out``.  Records
    the tensions and their running maximum in ``motors``.  Returns 0, or the Cholesky
    ``info`` if the damping system is not positive definite."""
    rot = np.empty((_NR, 3, 3))
    rod_frames(rows, rot)
    end_rod = consts[_R0:_O0].reshape(_NC, 2)
    body = consts[_O0:_P0].reshape(_NC, 2, 3)

    # anchors: world offsets o = R b from the rod centres, positions and velocities
    off = np.empty((_NC, 2, 3))
    d = np.empty((_NC, 3))
    dv = np.empty((_NC, 3))
    length = np.empty(_NC)
    for c in range(_NC):
        for k in range(3):
            d[c, k] = 0.0
            dv[c, k] = 0.0
        for e in range(2):
            r = int(end_rod[c, e])
            o = 13 * r
            b0, b1, b2 = body[c, e, 0], body[c, e, 1], body[c, e, 2]
            o0 = rot[r, 0, 0] * b0 + rot[r, 0, 1] * b1 + rot[r, 0, 2] * b2
            o1 = rot[r, 1, 0] * b0 + rot[r, 1, 1] * b1 + rot[r, 1, 2] * b2
            o2 = rot[r, 2, 0] * b0 + rot[r, 2, 1] * b1 + rot[r, 2, 2] * b2
            off[c, e, 0], off[c, e, 1], off[c, e, 2] = o0, o1, o2
            wx, wy, wz = rows[o + 10], rows[o + 11], rows[o + 12]
            s = 2.0 * e - 1.0  # the cable vector runs from end 0 to end 1
            d[c, 0] += s * (rows[o] + o0)
            d[c, 1] += s * (rows[o + 1] + o1)
            d[c, 2] += s * (rows[o + 2] + o2)
            dv[c, 0] += s * (rows[o + 3] + wy * o2 - wz * o1)
            dv[c, 1] += s * (rows[o + 4] + wz * o0 - wx * o2)
            dv[c, 2] += s * (rows[o + 5] + wx * o1 - wy * o0)
        length[c] = np.sqrt(d[c, 0] * d[c, 0] + d[c, 1] * d[c, 1] + d[c, 2] * d[c, 2])

    motor_update(motors, length, consts, dt)

    # unit vectors (zero rows when slack), rates and spring tensions of the taut cables
    n = np.zeros((_NC, 3))
    rate = np.zeros(_NC)
    spring = np.zeros(_NC)
    for c in range(_NC):
        stretch = length[c] - motors[c]
        if stretch > 0.0:  # taut; slack cables take no part
            inv = 1.0 / length[c]
            n[c, 0], n[c, 1], n[c, 2] = d[c, 0] * inv, d[c, 1] * inv, d[c, 2] * inv
            rate[c] = (d[c, 0] * dv[c, 0] + d[c, 1] * dv[c, 1] + d[c, 2] * dv[c, 2]) * inv
            spring[c] = consts[_K0 + c] * stretch

    tension = motors[_T0 : _T0 + _NC]
    if consts[_DAMPED] != 0.0:
        # (1/c + dt A) T_d = dL/dt with A = J M^-1 J^T: per common rod of cables i and j,
        # sigma_i sigma_j (n_i . n_j / m + l_i . l_j / I_t + beta (l_i . a)(l_j . a)),
        # levers l = o x n, beta = 1/I_a - 1/I_t, a the rod's axis
        lever = np.empty((_NC, 2, 3))
        lever_a = np.empty((_NC, 2))
        for c in range(_NC):
            for e in range(2):
                r = int(end_rod[c, e])
                o0, o1, o2 = off[c, e, 0], off[c, e, 1], off[c, e, 2]
                l0 = o1 * n[c, 2] - o2 * n[c, 1]
                l1 = o2 * n[c, 0] - o0 * n[c, 2]
                l2 = o0 * n[c, 1] - o1 * n[c, 0]
                lever[c, e, 0], lever[c, e, 1], lever[c, e, 2] = l0, l1, l2
                lever_a[c, e] = l0 * rot[r, 0, 2] + l1 * rot[r, 1, 2] + l2 * rot[r, 2, 2]
        inv_m, inv_it, beta = consts[_INV_M], consts[_INV_IT], consts[_BETA]
        # the lower triangle (all the solve reads), nonzero only where two cables share a rod
        system = np.zeros((_NC, _NC))
        pairs = consts[_P0:].reshape(-1, _PAIR_COLS)
        for p in range(pairs.shape[0]):
            i, j = int(pairs[p, 0]), int(pairs[p, 1])
            nn = n[i, 0] * n[j, 0] + n[i, 1] * n[j, 1] + n[i, 2] * n[j, 2]
            entry = 0.0
            for q in range(2):
                ki, kj = int(pairs[p, 2 + 2 * q]), int(pairs[p, 3 + 2 * q])
                if ki < 0:
                    break
                ll = (lever[i, ki, 0] * lever[j, kj, 0] + lever[i, ki, 1] * lever[j, kj, 1]
                      + lever[i, ki, 2] * lever[j, kj, 2])
                sign = 1.0 if ki == kj else -1.0  # sigma = -1 at end 0, +1 at end 1
                entry += sign * (nn * inv_m + ll * inv_it + beta * lever_a[i, ki] * lever_a[j, kj])
            system[i, j] = dt * entry
        for i in range(_NC):
            system[i, i] += consts[_INV_C]
        info = cholesky_solve(system, rate)  # rate becomes T_d
        if info != 0:
            return info
        for c in range(_NC):
            tension[c] = spring[c] + min(max(rate[c], -spring[c]), spring[c])
    else:
        tension[:] = spring

    # per rod: the net force and the torque o x F of every anchor force about the centre
    force = np.zeros((_NR, 3))
    torque = np.zeros((_NR, 3))
    t_max = motors[MAX_TENSION]
    for c in range(_NC):
        t = tension[c]
        t_max = max(t_max, t)
        for e in range(2):
            r = int(end_rod[c, e])
            s = t if e == 0 else -t  # pulls end 0 towards end 1, end 1 back
            f0, f1, f2 = s * n[c, 0], s * n[c, 1], s * n[c, 2]
            o0, o1, o2 = off[c, e, 0], off[c, e, 1], off[c, e, 2]
            force[r, 0] += f0
            force[r, 1] += f1
            force[r, 2] += f2
            torque[r, 0] += o1 * f2 - o2 * f1
            torque[r, 1] += o2 * f0 - o0 * f2
            torque[r, 2] += o0 * f1 - o1 * f0
    motors[MAX_TENSION] = t_max
    spin_c = consts[_SPIN]
    for r in range(_NR):
        ft, tq, ct = 3 * r, 3 * (_NR + r), 3 * (2 * _NR + r)
        o = 13 * r + 10  # the spin damping -c (w . a) a
        a0, a1, a2 = rot[r, 0, 2], rot[r, 1, 2], rot[r, 2, 2]
        spin = spin_c * (rows[o] * a0 + rows[o + 1] * a1 + rows[o + 2] * a2)
        for k in range(3):
            out[ft + k] = force[r, k]
            out[ct + k] = rows[13 * r + k]
        out[tq] = torque[r, 0] - spin * a0
        out[tq + 1] = torque[r, 1] - spin * a1
        out[tq + 2] = torque[r, 2] - spin * a2
    return 0

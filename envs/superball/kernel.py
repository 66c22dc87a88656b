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
    """Cable pairs (i, j), j <= i, whose damping couples (they share a rod: elsewhere W1 and
    Q Q^T vanish), with their common rods r1 < r2 (r2 = -1 if just one): (P, 4)."""
    node_rod, _ = g.node_to_rod()
    rods = [sorted({int(node_rod[a]), int(node_rod[b])}) for a, b in g.CABLES]
    pairs = []
    for i in range(_NC):
        for j in range(i + 1):
            common = [r for r in rods[i] if r in rods[j]]
            if common:
                pairs.append([i, j, common[0], common[1] if len(common) > 1 else -1])
    return np.array(pairs, dtype=np.float64)


_PAIRS = _coupled_pairs()
#: Offsets in the ``consts`` buffer: ten scalars, then stiffness (24,), b_sig_s (24 x 6),
#: the cables' end rods and sides (24 x 4) and the coupled pairs with their W1 entry (P x 5),
#: row-major.  (W1 travels with the pairs: the kernel then reads 1.4 kB where the dense 24 x 24
#: matrix was 4.6 kB, which stepSimulation has evicted from the cache by the next step.)
_H, _INV_C, _DAMPED, _SPEED, _CAP, _SPOOL, _SPOOL_REST, _MIN_ANGLE, _MAX_ANGLE, _SPIN = range(10)
_K0 = 10
_B0 = _K0 + _NC
_E0 = _B0 + _NC * _NR
_P0 = _E0 + 4 * _NC
_PAIR_COLS = 5  # i, j, r1, r2, W1[i, j]
CONST_BUFFER = _P0 + _PAIR_COLS * len(_PAIRS)
# node_states relies on geometry's numbering: rod r's ends are nodes 2r and 2r + 1
assert (g.RODS == np.arange(g.N_NODES).reshape(_NR, 2)).all()


@dataclass(frozen=True)
class KernelConstants:
    """The constants of one robot's kernel, from its :class:`CableNetwork`, in one buffer.

    Scalars: half rod length h (m), 1 / damping (m/(N s)), damped (0/1), cable speed (m/s),
    tension cap (N), spool length per rad (m/rad), spool rest length at 0 rad (m), the
    command range's smallest and largest motor angle (rad), the rods' spin damping over h^2
    (N s/m).  Then the
    cable stiffnesses (N/m), the scaled signs b_sig_s of
    :meth:`~envs.superball.cables.CableNetwork.step_tensions`, and per cable the rods of its
    first and second node and those nodes' sides s (-1 end 0, +1 end 1); last the cable
    pairs that share a rod, with the common rods (:func:`_coupled_pairs`) and their entry of
    the constant incidence weights W1.
    """

    buffer: np.ndarray  # (CONST_BUFFER,)

    @classmethod
    def build(cls, net: CableNetwork, params: SuperBallParams) -> KernelConstants:
        node_rod, node_end = g.node_to_rod()
        first, second = g.CABLES[:, 0], g.CABLES[:, 1]
        ends = np.stack([node_rod[first], node_rod[second], 2 * node_end[first] - 1,
                         2 * node_end[second] - 1], axis=1)
        damped = params.cable_damping > 0.0
        scalars = [net.half_length, 1.0 / params.cable_damping if damped else 0.0,
                   float(damped), params.cable_speed, params.tension_cap,
                   params.spool_length_per_rad, params.spool_rest_length,
                   params.motor_min_angle, params.motor_max_angle,
                   params.rod_spin_damping / net.half_length**2]
        i, j = _PAIRS[:, 0].astype(np.int64), _PAIRS[:, 1].astype(np.int64)
        pairs = np.column_stack([_PAIRS, net._w1[i, j]])
        parts = (scalars, net.stiffness, net._b_sig_s, ends, pairs)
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
def motor_update(motors: np.ndarray, cable_speed: float, tension_cap: float, spool: float,
                 dt: float) -> None:
    """The motor law of :func:`~envs.superball.cables.motor_step`, in place on ``motors``."""
    if motors[IDLE] != 0.0:
        return
    step = cable_speed * dt
    vel_scale = -1.0 / (spool * dt)  # dL0 = -spool dtheta
    moved = False
    at_target = True
    for i in range(_NA):
        rest, target = motors[i], motors[_NC + i]
        delta = min(max(target - rest, -step), step)
        if delta < 0.0 and motors[_T0 + i] > tension_cap:
            delta = 0.0  # no reeling in above the cap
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
def physics_step(rows: np.ndarray, motors: np.ndarray, consts: np.ndarray, dt: float,
                 out: np.ndarray) -> int:
    """One physics step's robot work: :func:`motor_update`, then the tensions of
    :meth:`~envs.superball.cables.CableNetwork.step_tensions` (spring explicit, damping
    linearly implicit) and the per-rod wrenches (cables and spin damping) of
    :meth:`~envs.superball.cables.CableNetwork.wrenches` into ``out``.  Records the tensions
    and their running maximum in ``motors``.  Returns 0, or the Cholesky ``info`` if the
    damping system is not positive definite."""
    motor_update(motors, consts[_SPEED], consts[_CAP], consts[_SPOOL], dt)
    ha = np.empty((_NR, 3))
    hwa = np.empty((_NR, 3))
    rod_axes(rows, consts[_H], ha, hwa)
    ends = consts[_E0:_P0].reshape(_NC, 4)
    ra_, rb_ = ends[:, 0].astype(np.int64), ends[:, 1].astype(np.int64)

    # cable unit vectors (zero rows when slack), lengths, rates and spring tensions; n and
    # the q below are kept transposed so the system's rows are built by contiguous loops
    nt = np.zeros((3, _NC))
    rate = np.zeros(_NC)
    spring = np.zeros(_NC)
    for c in range(_NC):
        ra, rb, sa, sb = ra_[c], rb_[c], ends[c, 2], ends[c, 3]
        oa, ob = 13 * ra, 13 * rb
        d0 = (rows[ob] - rows[oa]) + (sb * ha[rb, 0] - sa * ha[ra, 0])
        d1 = (rows[ob + 1] - rows[oa + 1]) + (sb * ha[rb, 1] - sa * ha[ra, 1])
        d2 = (rows[ob + 2] - rows[oa + 2]) + (sb * ha[rb, 2] - sa * ha[ra, 2])
        v0 = (rows[ob + 3] - rows[oa + 3]) + (sb * hwa[rb, 0] - sa * hwa[ra, 0])
        v1 = (rows[ob + 4] - rows[oa + 4]) + (sb * hwa[rb, 1] - sa * hwa[ra, 1])
        v2 = (rows[ob + 5] - rows[oa + 5]) + (sb * hwa[rb, 2] - sa * hwa[ra, 2])
        length = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        stretch = length - motors[c]
        if stretch > 0.0:  # taut; slack cables take no part
            nt[0, c], nt[1, c], nt[2, c] = d0 / length, d1 / length, d2 / length
            rate[c] = (d0 * v0 + d1 * v1 + d2 * v2) / length
            spring[c] = consts[_K0 + c] * stretch

    tension = motors[_T0 : _T0 + _NC]
    if consts[_DAMPED] != 0.0:
        # (1/c + dt A) T_d = dL/dt, A = W1 o (N N^T) - Q Q^T, Q[c, r] = b_sig_s (n_c . h a_r)
        bss = consts[_B0:_E0].reshape(_NC, _NR)
        qt = np.empty((_NR, _NC))
        for r in range(_NR):
            for c in range(_NC):
                qt[r, c] = bss[c, r] * (nt[0, c] * ha[r, 0] + nt[1, c] * ha[r, 1]
                                        + nt[2, c] * ha[r, 2])
        # the lower triangle (all the solve reads), nonzero only where two cables share a rod
        system = np.zeros((_NC, _NC))
        pairs = consts[_P0:].reshape(-1, _PAIR_COLS)
        for p in range(pairs.shape[0]):
            i, j, r1, r2 = int(pairs[p, 0]), int(pairs[p, 1]), int(pairs[p, 2]), int(pairs[p, 3])
            nn = nt[0, i] * nt[0, j] + nt[1, i] * nt[1, j] + nt[2, i] * nt[2, j]
            qq = qt[r1, i] * qt[r1, j]
            if r2 >= 0:
                qq += qt[r2, i] * qt[r2, j]
            system[i, j] = dt * (pairs[p, 4] * nn - qq)
        for i in range(_NC):
            system[i, i] += consts[_INV_C]
        info = cholesky_solve(system, rate)  # rate becomes T_d
        if info != 0:
            return info
        for c in range(_NC):
            tension[c] = spring[c] + min(max(rate[c], -spring[c]), spring[c])
    else:
        tension[:] = spring

    # per rod: force at the centre and sum_ends s F (rows _NR..), then torque = h a x that
    gen = np.zeros((2 * _NR, 3))
    t_max = motors[MAX_TENSION]
    for c in range(_NC):
        t = tension[c]
        t_max = max(t_max, t)
        ra, rb, sa, sb = ra_[c], rb_[c], ends[c, 2], ends[c, 3]
        for k in range(3):
            f = t * nt[k, c]  # pulls the first node towards the second
            gen[ra, k] += f
            gen[rb, k] -= f
            gen[_NR + ra, k] += sa * f
            gen[_NR + rb, k] -= sb * f
    motors[MAX_TENSION] = t_max
    spin_c = consts[_SPIN]
    for r in range(_NR):
        m0, m1, m2 = gen[_NR + r, 0], gen[_NR + r, 1], gen[_NR + r, 2]
        ft, tq, ct = 3 * r, 3 * (_NR + r), 3 * (2 * _NR + r)
        for k in range(3):
            out[ft + k] = gen[r, k]
            out[ct + k] = rows[13 * r + k]
        o = 13 * r + 10  # the spin damping -c (w . a) a, as (c / h^2) (w . h a) h a
        spin = spin_c * (rows[o] * ha[r, 0] + rows[o + 1] * ha[r, 1] + rows[o + 2] * ha[r, 2])
        out[tq] = ha[r, 1] * m2 - ha[r, 2] * m1 - spin * ha[r, 0]
        out[tq + 1] = ha[r, 2] * m0 - ha[r, 0] * m2 - spin * ha[r, 1]
        out[tq + 2] = ha[r, 0] * m1 - ha[r, 1] * m0 - spin * ha[r, 2]
    return 0

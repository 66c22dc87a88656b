"""The env's per-control-step work, compiled: action check, observations, sensor noise.

Paper, Sec. V.A (observations) and appendix A (noise and dropout).  Each function here runs
the math of a readable numpy function once per 0.1 s control step; in numpy each is a dozen
or more operations on arrays of 6 to 96 numbers, so call overhead, not arithmetic, sets
their cost.  The references the tests hold these to (1e-12 on random inputs) are
:func:`envs.superball.actions.action_to_motor_angles`,
:func:`envs.superball.sensors.full_observation`,
:func:`envs.superball.sensors.limited_observation` and
:class:`envs.superball.sensors.SensorNoise`.  No ``fastmath`` (IEEE arithmetic in a fixed
order: runs stay deterministic); ``cache=True`` (compiled once per machine).

All arrays are flat, C-contiguous float64 (masks: bool); inputs in the 96-D layout of
:mod:`envs.superball.state`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from envs.superball import geometry as g
from envs.superball.state import MOTOR_POS, NODE_POS, NODE_VEL

_NR, _NA, _NN = g.N_RODS, g.N_ACTUATED, g.N_NODES
_X_POS, _X_VEL, _X_MPOS = NODE_POS.start, NODE_VEL.start, MOTOR_POS.start
_TINY = 1e-12  # as sensors._TINY: floor of the angle rates' denominators
# rod r's ends are nodes 2r (end 0) and 2r + 1 (end 1), the layout the loops below index
assert (g.RODS == np.arange(_NN).reshape(_NR, 2)).all()


@njit(cache=True)
def map_action(action: np.ndarray, lo: float, hi: float, clipped: np.ndarray,
               theta: np.ndarray) -> int:
    """Clip ``action`` (12,) to [-1, 1] into ``clipped`` and map it to motor angles
    ``lo + (a + 1) / 2 (hi - lo)`` (rad) into ``theta``.  Returns -1, or the index of the
    first non-finite entry (then the outputs are incomplete)."""
    for i in range(action.shape[0]):
        a = action[i]
        if not math.isfinite(a):
            return i
        a = min(max(a, -1.0), 1.0)
        clipped[i] = a
        theta[i] = lo + 0.5 * (a + 1.0) * (hi - lo)
    return -1


@njit(cache=True)
def all_finite(x: np.ndarray) -> bool:
    """Whether every entry of ``x`` is finite."""
    for v in x:
        if not math.isfinite(v):
            return False
    return True


@njit(cache=True)
def full_observation(state: np.ndarray, out: np.ndarray) -> None:
    """The clean 36-D full observation of a state (96,) into ``out``: motor positions, then
    each rod's elevation, rotation and their rates (:func:`envs.superball.sensors.rod_angles`)."""
    for i in range(_NA):
        out[i] = state[_X_MPOS + i]
    for r in range(_NR):
        p0, p1 = _X_POS + 6 * r, _X_POS + 6 * r + 3  # nodes 2r, 2r + 1
        v0, v1 = _X_VEL + 6 * r, _X_VEL + 6 * r + 3
        dx, dy, dz = state[p1] - state[p0], state[p1 + 1] - state[p0 + 1], \
            state[p1 + 2] - state[p0 + 2]
        ex, ey, ez = state[v1] - state[v0], state[v1 + 1] - state[v0 + 1], \
            state[v1 + 2] - state[v0 + 2]
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        ux, uy, uz = dx / length, dy / length, dz / length
        along = ex * ux + ey * uy + ez * uz
        dux, duy, duz = (ex - along * ux) / length, (ey - along * uy) / length, \
            (ez - along * uz) / length
        horizontal_sq = ux * ux + uy * uy
        horizontal = math.sqrt(horizontal_sq)
        out[_NA + r] = math.atan2(uz, horizontal)
        out[_NA + _NR + r] = math.atan2(uy, ux)
        out[_NA + 2 * _NR + r] = duz / max(horizontal, _TINY)
        out[_NA + 3 * _NR + r] = (ux * duy - uy * dux) / max(horizontal_sq, _TINY)


@njit(cache=True)
def limited_observation(state: np.ndarray, previous_node_vel: np.ndarray, period: float,
                        gravity: np.ndarray, out: np.ndarray) -> None:
    """The clean 12-D accelerometer readings into ``out``: ``(a_i - g) . u_i`` with the mean
    node acceleration ``a = (v - previous_node_vel) / period`` over the control period and
    the outward rod axis ``u_i`` (:func:`envs.superball.sensors.accelerometers`)."""
    for r in range(_NR):
        p0, p1 = _X_POS + 6 * r, _X_POS + 6 * r + 3
        dx, dy, dz = state[p1] - state[p0], state[p1 + 1] - state[p0 + 1], \
            state[p1 + 2] - state[p0 + 2]
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        ux, uy, uz = dx / length, dy / length, dz / length
        for end in range(2):
            i = 2 * r + end
            sign = 2.0 * end - 1.0  # outward: end 1 along the axis, end 0 against it
            v = _X_VEL + 3 * i
            fx = (state[v] - previous_node_vel[3 * i]) / period - gravity[0]
            fy = (state[v + 1] - previous_node_vel[3 * i + 1]) / period - gravity[1]
            fz = (state[v + 2] - previous_node_vel[3 * i + 2]) / period - gravity[2]
            out[i] = fx * (ux * sign) + fy * (uy * sign) + fz * (uz * sign)


@njit(cache=True)
def corrupt(clean: np.ndarray, draws: np.ndarray, std: np.ndarray, low: np.ndarray,
            high: np.ndarray, periodic: np.ndarray, frozen: np.ndarray,
            previous: np.ndarray, has_previous: bool, out: np.ndarray) -> None:
    """:class:`envs.superball.sensors.SensorNoise` on one reading, the observation not
    dropped: ``clean + std * draws``, headings (``periodic``) wrapped into their range, the
    rest saturated, and, when ``has_previous``, the ``frozen`` entries taken from
    ``previous``.  ``draws`` are the standard normal draws (ignored where ``std`` is 0)."""
    for i in range(clean.shape[0]):
        x = clean[i]
        if std[i] != 0.0:
            x = x + std[i] * draws[i]
            if periodic[i]:
                span = high[i] - low[i]
                x = low[i] + np.mod(x - low[i], span)
        x = min(max(x, low[i]), high[i])
        if has_previous and frozen[i]:
            x = previous[i]
        out[i] = x

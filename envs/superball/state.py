"""Layout of SUPERball's 96-D state vector (paper, Section V.A).

    x = [node positions (12 x 3, centred on the centre of mass, m),
         node velocities (12 x 3, m/s),
         motor positions (12, rad),
         motor velocities (12, rad/s)]

The velocities are either the simulator's instantaneous ones at the control instant or, as
the paper's code computed them, finite differences over the control period
(:func:`finite_difference_velocities`), the mean velocity over the period: its sum over a
segment is exactly the distance rolled.  The instantaneous ones also carry the cables'
ringing and the contact impacts of the moment; on a rolling gait they differ from the
period's mean by about 30 % rms.

Nodes are the rod ends in the order of :mod:`envs.superball.geometry` (node-major: node i's
x, y, z sit at 3i, 3i+1, 3i+2).  All rods have equal mass and their centres are the midpoints
of their ends, so the centre-of-mass velocity is the mean of the 12 node velocities.
"""

from __future__ import annotations

import numpy as np

from envs.superball.geometry import N_ACTUATED, N_NODES

NODE_POS = slice(0, 3 * N_NODES)
NODE_VEL = slice(3 * N_NODES, 6 * N_NODES)
MOTOR_POS = slice(6 * N_NODES, 6 * N_NODES + N_ACTUATED)
MOTOR_VEL = slice(6 * N_NODES + N_ACTUATED, 6 * N_NODES + 2 * N_ACTUATED)
STATE_DIM = 6 * N_NODES + 2 * N_ACTUATED  # 96


def build_state(
    node_pos: np.ndarray, node_vel: np.ndarray, motor_pos: np.ndarray, motor_vel: np.ndarray
) -> np.ndarray:
    """Assemble the state from world-frame node positions (12, 3), velocities (12, 3) and
    motor positions/velocities (12,); positions are centred on their mean (the COM)."""
    x = np.empty(STATE_DIM)
    x[NODE_POS] = (node_pos - node_pos.mean(axis=0)).ravel()
    x[NODE_VEL] = node_vel.ravel()
    x[MOTOR_POS] = motor_pos
    x[MOTOR_VEL] = motor_vel
    return x


def com_velocity(x: np.ndarray) -> np.ndarray:
    """Centre-of-mass velocity (..., 3) from states (..., 96)."""
    return x[..., NODE_VEL].reshape(*x.shape[:-1], N_NODES, 3).mean(axis=-2)


def finite_difference_velocities(
    x: np.ndarray, com: np.ndarray, x_prev: np.ndarray, com_prev: np.ndarray, dt: float
) -> np.ndarray:
    """``x`` (96,) with its node and motor velocities replaced by their mean over the last
    ``dt`` seconds: (world node positions - those of ``x_prev``) / dt, where a state's world
    positions are its centred ones plus its centre of mass ``com`` (3,), and (motor
    positions - those of ``x_prev``) / dt."""
    out = np.array(x, dtype=np.float64)
    shift = np.tile(np.asarray(com, dtype=np.float64) - np.asarray(com_prev), N_NODES)
    out[NODE_VEL] = (out[NODE_POS] - x_prev[NODE_POS] + shift) / dt
    out[MOTOR_VEL] = (out[MOTOR_POS] - x_prev[MOTOR_POS]) / dt
    return out


def at_rest(x: np.ndarray) -> np.ndarray:
    """``x`` (96,) with every velocity zero (a robot placed at rest)."""
    out = np.array(x, dtype=np.float64)
    out[NODE_VEL] = 0.0
    out[MOTOR_VEL] = 0.0
    return out

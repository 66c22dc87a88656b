"""The normalised action space of SUPERball: 12 motor targets in [-1, 1].

Action -1 is the motor's smallest angle (longest, most relaxed actuated cable) and +1 its
largest angle (shortest, most contracted cable), linear in between, so "pull" is positive.
"""

from __future__ import annotations

import numpy as np

from envs.superball.params import SuperBallParams


def action_to_motor_angles(action: np.ndarray, params: SuperBallParams) -> np.ndarray:
    """Map actions in [-1, 1] (any leading shape, last axis 12) to motor angles in rad."""
    a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    lo, hi = params.motor_min_angle, params.motor_max_angle
    return lo + 0.5 * (a + 1.0) * (hi - lo)


def motor_angles_to_action(theta: np.ndarray, params: SuperBallParams) -> np.ndarray:
    """Inverse of :func:`action_to_motor_angles` (no clipping)."""
    lo, hi = params.motor_min_angle, params.motor_max_angle
    return 2.0 * (np.asarray(theta, dtype=np.float64) - lo) / (hi - lo) - 1.0


def action_to_rest_lengths(action: np.ndarray, params: SuperBallParams) -> np.ndarray:
    """Map actions in [-1, 1] to the 12 actuated rest lengths in m."""
    return params.angle_to_rest_length(action_to_motor_angles(action, params))

"""Friction in the actuated cables' routing, as the hardware has it and NTRT leaves out.

The paper (Sec. V.D) explains why the open-loop replay failed on the real SUPERball: "the
real SUPERball robot has friction in the cable routing system, which introduces noticeable
hysteresis and non-linear behavior into the spring forces", so its motors "cannot reach the
same motor positions over a fixed number of time steps as in simulation".  NTRT's cables, and
this simulator's, are ideal springs whose rest length is the motor's.

Model (phenomenological; ours): a Coulomb friction ``F`` (N) where the cable runs from the
motor's spool through the rod to the outside acts, against the actuated cable's spring of
stiffness ``k``, as a play (backlash) of half-width ``w = F / k`` between the motor and the
cable's rest length, in motor angle ``w / spool_length_per_rad``.  Each physics step the
cable holds its present rest length while the motor is within ``w`` of it and is dragged
along once the motor is farther::

    cable_next = clip(cable, motor - w, motor + w)

so a motor that reverses turns ``2 w`` before the cable follows, and the spring's force
against the motor position traces a loop ``2 k w = 2 F`` high.  The play acts on the motor
*shaft*, which the motor loop (:mod:`envs.superball.motor_lag`) drives towards the command;
the shaft angle is this model's own state (the 96-D state holds the cable's rest lengths),
kept in the env's snapshots.  The tension cap still applies to the cable on top.
"""

from __future__ import annotations

import numpy as np

from envs.superball.checks import check_constants


class RoutingFriction:
    """The play between every motor's shaft and its cable (module doc).

    Args:
        friction: ``F``, the routing's Coulomb friction (N, >= 0; 0: none).
        stiffness: ``k``, the actuated cables' stiffness (N/m, > 0).
        length_per_rad: the spool's rest length per motor radian (m/rad, > 0).
    """

    def __init__(self, friction: float, stiffness: float, length_per_rad: float) -> None:
        check_constants(("routing_friction", friction, False),
                        ("actuated_stiffness", stiffness, True),
                        ("spool_length_per_rad", length_per_rad, True))
        #: half-width of the play in motor angle (rad)
        self.half_width = float(friction) / float(stiffness) / float(length_per_rad)
        self.shaft = np.zeros(0)

    def reset(self, angles: np.ndarray) -> None:
        """Shafts and cables together at ``angles`` (12,) rad: a robot at rest."""
        self.shaft = np.array(angles, dtype=np.float64)

    def cable_target(self, cable: np.ndarray) -> np.ndarray:
        """The rest lengths' angles (rad) the cables, now at ``cable``, take this step with
        the shafts at :attr:`shaft`."""
        w = self.half_width
        return np.minimum(np.maximum(cable, self.shaft - w), self.shaft + w)

    def get_state(self) -> np.ndarray:
        return self.shaft.copy()

    def set_state(self, state: np.ndarray) -> None:
        self.shaft = np.array(state, dtype=np.float64)

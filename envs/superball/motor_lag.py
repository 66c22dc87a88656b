"""Motor position tracking that lags the command, as the hardware's motors do.

NTRT's motors, and this simulator's (:func:`envs.superball.kernel.motor_update`), move each
rest length straight to its target at the full cable speed.  The real SUPERball's do not: the
paper's real-robot figure (Sec. V.D) shows the measured motor positions trailing the
commanded ones "due to motor dynamics and network UDP packet loss", and the paper explains
the open-loop replay's failure on the robot by motors that "cannot reach the same motor
positions over a fixed number of time steps as in simulation".

Model: each motor is a proportional position loop whose speed saturates at the motor speed
``omega`` (rad/s), with time constant ``tau`` = ``params.motor_lag``::

    d theta / dt = clip((theta_cmd - theta) / tau, -omega, omega)

A command step small enough for the linear range (under ``omega * tau``) reaches
``1 - 1/e`` (63.2 %) of the way after ``tau`` and 95 % after ``3 tau``; a larger one moves at
the motor speed until it is within ``omega * tau`` of the command, then closes in
exponentially.  The loop has no state of its own (the motor angles are in the 96-D state), so
the lagged robot stays Markov in that state.  Integrated per physics step of ``dt`` (the
linear part exactly)::

    theta_next = theta + clip((theta_cmd - theta) (1 - exp(-dt / tau)), -omega dt, omega dt)

and handed to the simulator's motor law as that step's target, which then reaches it (the
step is within the law's own speed limit); the tension cap still applies on top.
"""

from __future__ import annotations

import math

import numpy as np

from envs.superball.checks import check_constants


class MotorServo:
    """The saturated proportional position loop of every motor (module doc).

    Args:
        time_constant: ``tau`` (s, >= 0); 0 is NTRT's motor (a target at once, at full speed).
        speed: ``omega``, the motor speed (rad/s, > 0): ``params.motor_speed``.
        dt: the physics step it is integrated at (s, > 0).
    """

    def __init__(self, time_constant: float, speed: float, dt: float) -> None:
        check_constants(("motor_lag", time_constant, False), ("motor speed", speed, True),
                        ("dt", dt, True))
        self.time_constant = float(time_constant)
        self.speed = float(speed)
        self.dt = float(dt)
        #: fraction of the remaining error closed in one step (1: no lag)
        self.gain = 1.0 - math.exp(-dt / time_constant) if time_constant > 0 else 1.0
        #: largest angle change in one step (rad)
        self.max_step = speed * dt

    def next_target(self, command: np.ndarray, position: np.ndarray) -> np.ndarray:
        """The angles (rad) the motors at ``position`` reach one physics step towards
        ``command`` (both (12,) float64 arrays, rad)."""
        step = (command - position) * self.gain
        # min/max: np.clip's result at half its call overhead (this runs every physics step)
        return position + np.minimum(np.maximum(step, -self.max_step), self.max_step)

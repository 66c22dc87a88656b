"""Physical parameters of SUPERball, in SI units, with the source of every value.

This is the one place where the robot's physics constants live.  Sources:

* NTRT: the NASA Tensegrity Robotics Toolkit model the paper trained in
  (branch ``gps_superball``, ``T6Model``).
* HW: the SUPERball hardware (kinematics code, J. Bruce's dissertation).

Where the sources disagree we follow NTRT, because the paper's simulated results
(Table I) were obtained with it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass


@dataclass(frozen=True)
class SuperBallParams:
    """Parameters of one SUPERball robot. Frozen: build variants with :meth:`replace`."""

    # --- rods -------------------------------------------------------------------
    rod_length: float = 1.74  # m, NTRT (HW: 1.67-1.7 m)
    rod_radius: float = 0.035  # m, NTRT
    rod_density: float = 386.0  # kg/m^3, NTRT: solid cylinder of rod_length x rod_radius
    rod_friction: float = 0.99  # NTRT
    ground_friction: float = 0.5  # NTRT, "effectively 0.5"
    rolling_friction: float = 0.0  # NTRT, approximately zero
    restitution: float = 0.0  # NTRT
    #: N*m*s, damping of each rod's spin about its own axis (ours; neither source has one).
    #: The cables pull on the axis, so nothing else resists that spin, and with it free
    #: PyBullet pumps energy into it: rods rolling on their end caps spun up to 110 rad/s,
    #: end caps sank into the ground (up to 51 cm) and the robot was thrown off at 5.7-17 m/s
    #: (a learned policy tumbling down the uphill slope: 7 of 20 trials; none of the same 20
    #: with this damping).  A spin decay time inertia / damping of about 1 s (0.05-5 s all
    #: did) stops it; NTRT's 1 ms step did without.
    rod_spin_damping: float = 1.6e-3

    # --- cables -----------------------------------------------------------------
    passive_stiffness: float = 998.25  # N/m, NTRT (HW 998)
    actuated_stiffness: float = 3152.36  # N/m, NTRT (HW 2850-3150)
    cable_damping: float = 200.0  # N*s/m, NTRT; damping force clipped to the spring force
    passive_rest_length: float = 0.99  # m, HW kinematics code

    # --- motors (spool model: rest = spool_rest_length - spool_radius_per_rad * theta) ---
    spool_rest_length: float = 0.95  # m at theta = 0, NTRT
    spool_length_per_rad: float = 0.009  # m/rad, NTRT (9 mm spool)
    motor_min_angle: float = 7.5  # rad, the paper's agent clamp (NTRT allowed 0)
    motor_max_angle: float = 40.0  # rad, the paper's agent clamp (NTRT allowed 45)
    cable_speed: float = 0.2  # m/s of rest-length change, NTRT (HW ~0.26)
    tension_cap: float = 400.0  # N, NTRT: a motor stops reeling in above this tension
    spool_min_angle: float = 0.0  # rad, NTRT's motor range (0.95 m rest length)
    spool_max_angle: float = 45.0  # rad, NTRT's motor range (0.545 m rest length)
    #: rad; every motor's angle at reset: the most relaxed setting the agent can command,
    #: so that a reset robot holding action -1 is at rest.  (From NTRT's 0 rad start, 0.95 m,
    #: one ring-face cable pulled to 40 rad flops the robot; from 7.5 rad it takes 45 rad.)
    initial_motor_angle: float = 7.5

    # --- safety (Section IV.A) ----------------------------------------------------
    #: N, limit for the safe-action set.  The hardware's limit is 250 N, but in this model the
    #: most relaxed setting (every action -1) already carries 233 N and no uniformly sampled
    #: setting of 40,000 stays under 250 N (smallest largest-tension 291 N), so the default is
    #: NTRT's 400 N motor tension cap (about 25 % of settings pass); 250 N is a replace() away.
    safe_tension_limit: float = 400.0

    @property
    def rod_mass(self) -> float:
        """kg; NTRT's solid cylinder, about 2.59 kg."""
        return self.rod_density * math.pi * self.rod_radius**2 * self.rod_length

    @property
    def motor_speed(self) -> float:
        """rad/s of spool rotation that gives :attr:`cable_speed`."""
        return self.cable_speed / self.spool_length_per_rad

    @property
    def min_rest_length(self) -> float:
        """Shortest actuated rest length the agent may command (m)."""
        return self.angle_to_rest_length(self.motor_max_angle)

    @property
    def max_rest_length(self) -> float:
        """Longest actuated rest length the agent may command (m)."""
        return self.angle_to_rest_length(self.motor_min_angle)

    def angle_to_rest_length(self, theta):  # float or ndarray, rad -> m
        return self.spool_rest_length - self.spool_length_per_rad * theta

    def rest_length_to_angle(self, rest_length):  # float or ndarray, m -> rad
        return (self.spool_rest_length - rest_length) / self.spool_length_per_rad

    def replace(self, **changes) -> SuperBallParams:
        return dataclasses.replace(self, **changes)


#: The training robot.
NORMAL = SuperBallParams()

#: Table I "heavy robot": heavier rods and slower motors.  The paper gives no figures;
#: we double the rod mass and halve the cable speed (both parameters).
HEAVY = NORMAL.replace(rod_density=2.0 * NORMAL.rod_density, cable_speed=0.5 * NORMAL.cable_speed)

ROBOTS: dict[str, SuperBallParams] = {"normal": NORMAL, "heavy": HEAVY}

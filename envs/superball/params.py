"""Physical parameters of SUPERball, in SI units, with the source of every value.

This is the one place where the robot's physics constants live.  Sources:

* NTRT: the NASA Tensegrity Robotics Toolkit model the paper trained in
  (branch ``gps_superball``, ``T6Model``).
* HW: the SUPERball hardware (kinematics code, J. Bruce's dissertation).

Where the sources disagree we follow NTRT, because the paper's simulated results
(Table I) were obtained with it; :data:`HARDWARE` is the robot built from the hardware's
own figures instead, the stand-in for the paper's real-robot trial (Sec. V.D).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from envs.superball import geometry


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
    #: Off by default: with the cables on the rod surface (NTRT) their torque holds the
    #: spin.  (With the cables on the axis nothing did, PyBullet pumped energy into the spin
    #: and 1.6e-3 was needed to keep the robot whole.)
    rod_spin_damping: float = 0.0
    #: Fraction of each rod's mass carried by its two end caps, modelled as point masses at
    #: the rod's ends (they raise its transverse inertia, not its mass or axial inertia).
    #: 0: NTRT's solid cylinder.
    end_cap_mass_fraction: float = 0.0

    # --- cables -----------------------------------------------------------------
    passive_stiffness: float = 998.25  # N/m, NTRT (HW 998)
    actuated_stiffness: float = 3152.36  # N/m, NTRT (HW 2850-3150)
    cable_damping: float = 200.0  # N*s/m, NTRT; damping force clipped to the spring force
    #: N, NTRT: each passive cable is built with this tension in the nominal shape, so its
    #: rest length is the nominal anchor-to-anchor length less pretension / stiffness
    #: (1.0036 m; :attr:`passive_rest_length`).  (HW kinematics code: 0.99 m.)
    passive_pretension: float = 10.0

    # --- motors (spool model: rest = spool_rest_length - spool_radius_per_rad * theta) ---
    spool_rest_length: float = 0.95  # m at theta = 0, NTRT, anchor to anchor
    spool_length_per_rad: float = 0.009  # m/rad, NTRT (9 mm spool)
    motor_min_angle: float = 7.5  # rad, the paper's agent clamp (NTRT allowed 0)
    motor_max_angle: float = 40.0  # rad, the paper's agent clamp (NTRT allowed 45)
    cable_speed: float = 0.2  # m/s of rest-length change, NTRT (HW ~0.26)
    #: N, NTRT (``tgBasicActuator``): a target that would carry more than this at the cable's
    #: present length is lowered to it, so an over-tensioned cable pays out.
    tension_cap: float = 400.0
    spool_min_angle: float = 0.0  # rad, NTRT's motor range (0.95 m rest length)
    spool_max_angle: float = 45.0  # rad, NTRT's motor range (0.545 m rest length)
    #: rad; every motor's angle at reset: the most relaxed setting the agent can command,
    #: so that a reset robot holding action -1 is at rest.  (From NTRT's 0 rad start, 0.95 m,
    #: one ring-face cable pulled to 40 rad flops the robot; from 7.5 rad it takes 45 rad.)
    initial_motor_angle: float = 7.5

    # --- safety (Section IV.A) ----------------------------------------------------
    #: N, the hardware's safety limit, used for the safe-action set.
    safe_tension_limit: float = 250.0

    # --- what hardware has and a simulator leaves out (all off in NTRT) -------------
    #: s, time constant of the motors' position tracking (:mod:`envs.superball.motor_lag`):
    #: each motor is a proportional position loop whose speed saturates at
    #: :attr:`motor_speed`, so a small command step reaches 63 % after ``motor_lag``.
    #: 0: NTRT's motor, straight to its target at full speed.
    motor_lag: float = 0.0
    #: Control steps between a command leaving the controller and reaching the motors
    #: (:mod:`envs.superball.command_link`).  0: NTRT, commands act at once.
    command_latency: int = 0
    #: Probability that a command packet is lost on its way to the motors, which then keep
    #: the last command that arrived (:mod:`envs.superball.command_link`).  0: NTRT.
    command_loss: float = 0.0
    #: s, time constant of the IMU's first-order low-pass on the accelerometer readings
    #: (:mod:`envs.superball.imu_filter`).  0: none, the paper's code's 0.1 s mean only.
    accel_filter: float = 0.0
    #: N, Coulomb friction where each actuated cable runs through its rod: a play of
    #: ``routing_friction / actuated_stiffness`` between motor and cable rest length
    #: (:mod:`envs.superball.cable_routing`).  0: NTRT's ideal cable.
    routing_friction: float = 0.0

    @property
    def rod_mass(self) -> float:
        """kg; NTRT's solid cylinder, about 2.59 kg."""
        return self.rod_density * math.pi * self.rod_radius**2 * self.rod_length

    @property
    def passive_rest_length(self) -> float:
        """m, anchor to anchor: NTRT's build rule, nominal length less pretension / stiffness."""
        nominal = geometry.nominal_anchor_lengths(self.rod_length, self.rod_radius)
        return float(nominal.mean()) - self.passive_pretension / self.passive_stiffness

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


#: The fields of what hardware has and a simulator leaves out (all off on NTRT's robots).
HARDWARE_EFFECTS = ("motor_lag", "command_latency", "command_loss", "accel_filter",
                    "routing_friction")

#: The training robot.
NORMAL = SuperBallParams()

#: Table I "heavy robot": heavier rods and slower motors.  The paper gives no figures;
#: we double the rod mass and halve the cable speed (both parameters).
HEAVY = NORMAL.replace(rod_density=2.0 * NORMAL.rod_density, cable_speed=0.5 * NORMAL.cable_speed)

#: The hardware stand-in for the paper's real-robot trial (Sec. V.D): the hardware's own
#: figures where they differ from NTRT's, and what a simulator leaves out.  Each value:
HARDWARE = NORMAL.replace(
    # HW kinematics code (the dissertation says 1.7 m)
    rod_length=1.67,
    # HW: the robot weighs ~21 kg, 3.5 kg a rod (NTRT's six solid cylinders: 15.5 kg); as a
    # solid cylinder of 1.67 m x 0.035 m that is 544.6 kg/m^3.
    rod_density=21.0 / 6.0 / (math.pi * 0.035**2 * 1.67),
    # No published figure.  Each rod is two end-cap modules (motor with encoder, IMU, control
    # board; the paper, Sec. III) joined by a tube: an aluminium tube 1.67 m long weighs
    # 0.7 kg (35 mm across, 1.5 mm wall) to 1.9 kg (70 mm, 2 mm), leaving the end caps 80 %
    # to 45 % of the 3.5 kg.  Ours: 0.6, between them (transverse inertia 2.2x the solid
    # cylinder's; across 0.45-0.8 the stand-in's distances move by under 10 %, docs).
    end_cap_mass_fraction=0.6,
    passive_stiffness=998.0,  # N/m, HW
    actuated_stiffness=2850.0,  # N/m, HW (the low end of its 2,850-3,150)
    cable_damping=70.0,  # N*s/m, HW kinematics code
    cable_speed=0.26,  # m/s, HW (26,500 rpm motor, 109:1 gearbox, 9 mm spool)
    # NTRT's 0.95 m spool zero is for 1.74 m rods; scaled with the rod length (0.912 m) the
    # stand-in rests at the hardware's nominal 100 N pretension (mean rest tension 100 N on
    # the actuated cables, 103 N on the passive ones, every motor at 7.5 rad; unscaled it
    # would rest at 73 N, a looser robot than either).
    spool_rest_length=0.95 * 1.67 / 1.74,
    safe_tension_limit=250.0,  # N, HW (as the training robot)
    # No published figure (the paper's real-robot figure shows the motor positions trailing
    # their commands "due to motor dynamics and network UDP packet loss"): ours, two control
    # steps, so a command change settles over several steps (63 % in 0.2 s, 95 % in 0.6 s).
    motor_lag=0.2,
    # The policy runs off the robot: readings travel to it and commands back over UDP at
    # 10 Hz, so a command answers readings up to a control period old; we take the worst
    # case, one whole step.
    command_latency=1,
    # The same UDP link loses commands as it loses readings; the paper models that loss as
    # dropping 10 % of the observations (appendix A), so 10 % of the commands are lost too.
    command_loss=0.1,
    # No published figure: ours, one control period (0.1 s), which halves what the 10 Hz
    # stream cannot carry (gain 0.46 at its 5 Hz Nyquist frequency) and keeps the gait's band
    # (gain 0.96 and 10 deg of lag at 0.5 Hz, a flop every 2 s).
    accel_filter=0.1,
    # The paper names friction in the cable routing as what defeated the open-loop replay on
    # the hardware (Sec. V.D) and gives no figure.  Ours: a cable wrapped about 90 degrees
    # over a guide with a friction coefficient of 0.1-0.2 loses 17-37 % of its tension to it
    # (capstan law, e^(mu beta) - 1); 20 % of the 100 N nominal pretension is 20 N, a play of
    # 7.0 mm of rest length (0.78 rad of motor, 2.4 % of the command's stroke) each way.
    routing_friction=20.0,
)

#: The training robot driven the way the hardware is driven: NTRT's robot with only the
#: stand-in's effects that a simulator leaves out (its motor lag, command latency, lost
#: commands and accelerometer filter), none of the hardware's own figures.  It separates
#: the two halves of the stand-in: the hardware's heavier rods, lower damping and faster
#: motors make rolling easier for the learned gaits (benchmarks/transfer_ablation.py), so
#: on the full stand-in they hide what the effects cost.
LAGGED = NORMAL.replace(**{name: getattr(HARDWARE, name) for name in HARDWARE_EFFECTS})

ROBOTS: dict[str, SuperBallParams] = {"normal": NORMAL, "heavy": HEAVY, "hardware": HARDWARE,
                                      "lagged": LAGGED}

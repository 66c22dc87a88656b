"""The SUPERball robot in PyBullet: six capsule rods, 24 cables, 12 motors.

Paper, Section III.A: six rods held together by 24 elastic cables, 12 of them actuated by one
motor per end cap.  The cables are not PyBullet objects: every physics step the robot reads the
six rod states and the compiled kernel of :mod:`envs.superball.kernel` (the math of
:class:`~envs.superball.cables.CableNetwork`) computes all 24 tension-only spring-damper forces;
the robot applies, per rod, one net force at the centre of mass and one torque (12 PyBullet
calls instead of 48).  The cables end on the rods' surfaces, as NTRT attaches them, so their
torques also hold each rod's spin about its own axis.

:func:`settled_configuration` finds the robot's rest on each ring face by simulation, which
:meth:`SuperBallRobot.place_on_face` puts down on the world's terrain.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import pybullet as pb

from envs.superball import geometry as g
from envs.superball import kernel as kn
from envs.superball.cables import ANG, LIN, POS, QUAT, CableNetwork, cable_tension, rod_inertia
from envs.superball.equilibrium import (
    Equilibrium,
    move_poses,
    place_configuration,
    rolling_direction,
    rotation_between,
    yaw_rotation,
)
from envs.superball.params import NORMAL, SuperBallParams
from envs.superball.state import STATE_DIM
from envs.superball.world import STANDARD_GRAVITY, World

__all__ = ["SuperBallRobot", "cable_tension", "settled_configuration"]

_physics_step = kn.physics_step  # module-level name: one lookup less in the hot path
_TORQUE, _CENTRE = g.N_RODS, 2 * g.N_RODS  # first torque and centre rows of the wrenches
_CLEAR_HEIGHT = 100.0  # m: lift that takes every rod clear of the terrain and of other robots
_ROD_SPACING = 5.0  # m, extra lift per rod: clear of each other too (> a rod's length)


def _check_params(p: SuperBallParams) -> None:
    """Reject physically meaningless parameters, naming the field and its value."""
    positive = ("rod_length", "rod_radius", "rod_density", "passive_stiffness",
                "actuated_stiffness", "spool_rest_length", "spool_length_per_rad",
                "cable_speed", "tension_cap", "passive_rest_length")
    non_negative = ("rod_friction", "ground_friction", "rolling_friction", "restitution",
                    "cable_damping", "rod_spin_damping")
    if not np.isfinite(p.passive_pretension):
        raise ValueError(f"params.passive_pretension must be finite, got {p.passive_pretension!r}")
    for name in positive + non_negative:
        value = getattr(p, name)
        if not np.isfinite(value) or value < 0 or (name in positive and value == 0):
            kind = "> 0" if name in positive else ">= 0"
            raise ValueError(f"params.{name} must be finite and {kind}, got {value!r}")
    if not (p.spool_min_angle <= p.motor_min_angle < p.motor_max_angle <= p.spool_max_angle):
        raise ValueError(
            "params need spool_min_angle <= motor_min_angle < motor_max_angle <= "
            f"spool_max_angle, got {p.spool_min_angle}, {p.motor_min_angle}, "
            f"{p.motor_max_angle}, {p.spool_max_angle}"
        )
    if not p.spool_min_angle <= p.initial_motor_angle <= p.spool_max_angle:
        raise ValueError(f"params.initial_motor_angle {p.initial_motor_angle} is outside the "
                         f"spool range [{p.spool_min_angle}, {p.spool_max_angle}]")
    if not 0 <= p.end_cap_mass_fraction <= 1:
        raise ValueError("params.end_cap_mass_fraction must be in [0, 1], got "
                         f"{p.end_cap_mass_fraction!r}")
    if not 0 < p.rod_radius < 0.25 * p.rod_length:
        raise ValueError(f"params.rod_radius {p.rod_radius} must be below a quarter of "
                         f"rod_length {p.rod_length} (the anchors sit on the rod surface)")
    if p.angle_to_rest_length(p.spool_max_angle) <= 0:
        raise ValueError("params give a non-positive rest length at spool_max_angle")


class SuperBallRobot:
    """One SUPERball in a :class:`~envs.superball.world.World`.

    The robot registers itself with ``world`` (``world.add_robot`` is idempotent).  Motor
    angles are in rad; the actuated rest length of motor ``i`` is
    ``params.angle_to_rest_length(theta_i)`` (spool model, :mod:`envs.superball.params`).
    """

    def __init__(self, world: World, params: SuperBallParams = NORMAL) -> None:
        if not isinstance(params, SuperBallParams):
            raise TypeError(f"params must be a SuperBallParams, got {type(params).__name__}")
        _check_params(params)
        self.world = world
        self.params = params
        self._client = world.client
        self._net = CableNetwork(params)
        self._h = self._net.half_length
        self._consts = kn.KernelConstants.build(self._net, params).buffer
        self._body_ids = self._create_bodies()
        # Motor state in one buffer the kernel updates in place; named views into it.
        self._motors = np.zeros(kn.MOTOR_BUFFER)
        self._rest = self._motors[kn.REST]
        self._target = self._motors[kn.TARGET]
        self._motor_vel = self._motors[kn.MOTOR_VEL]
        self._last_tension = self._motors[kn.TENSION]
        self._out = np.empty(9 * g.N_RODS)  # the kernel's wrenches, (18, 3) flat
        self._out_rows = self._out.reshape(3 * g.N_RODS, 3)
        # The last rod read (flat) and the world's state_version it was taken at: PyBullet's
        # state changes only through World.step/restore_state and this robot's teleports, so
        # a read stays valid until one of them (saves the reads after a control step).
        self._flat_rows = np.empty(13 * g.N_RODS)
        self._rows_version = -1
        self.reset_motors(np.full(g.N_ACTUATED, params.initial_motor_angle))
        world.add_robot(self)

    # ------------------------------------------------------------------ construction
    def _create_bodies(self) -> list[int]:
        """Six rods (:func:`rod_collision_shape`) with NTRT's friction, restitution and
        solid-cylinder inertia, parked above the origin until placed."""
        p, c = self.params, self._client
        shape = rod_collision_shape(p, c)
        # a visual shape for the GUI and for offscreen (TinyRenderer) images alike
        visual = pb.createVisualShape(
            pb.GEOM_CAPSULE, radius=p.rod_radius, length=p.rod_length,
            rgbaColor=[0.8, 0.5, 0.2, 1.0], physicsClientId=c,
        )
        inertia_t, inertia_a = rod_inertia(p)
        nodes = g.nominal_nodes(p.rod_length)
        nodes[:, 2] += p.rod_length * (1 + 2 * len(self.world.robots))  # clear of others
        ids = []
        for pos, quat in zip(*self._poses_from_nodes(nodes), strict=True):
            body = pb.createMultiBody(
                baseMass=p.rod_mass, baseCollisionShapeIndex=shape,
                baseVisualShapeIndex=visual, basePosition=pos.tolist(),
                baseOrientation=quat.tolist(), physicsClientId=c,
            )
            pb.changeDynamics(
                body, -1, lateralFriction=p.rod_friction, rollingFriction=p.rolling_friction,
                spinningFriction=0.0, restitution=p.restitution, linearDamping=0.0,
                angularDamping=0.0,
                # Bullet's friction is a velocity constraint: under a steady sideways load a
                # resting end cap creeps (a robot at rest slid 2.7 mm in 30 s, ~0.1 mm/s);
                # the friction anchor holds a sticking contact in place (10 um in 30 s).
                frictionAnchor=1,
                localInertiaDiagonal=[inertia_t, inertia_t, inertia_a],
                physicsClientId=c,
            )
            ids.append(body)
        return ids

    def set_params(self, params: SuperBallParams) -> None:
        """Give this robot other physical parameters in place (domain randomisation): rod
        mass and inertia, friction and restitution, cables and motors.  The rods' shape
        (length, radius) must stay, for the collision shapes and the cable anchors are built
        from it.  Pose, velocities and motor state are kept (a reset places the robot
        afresh); the passive rest lengths follow the new stiffness only at
        :meth:`reset_motors`."""
        if not isinstance(params, SuperBallParams):
            raise TypeError(f"params must be a SuperBallParams, got {type(params).__name__}")
        if (params.rod_length, params.rod_radius) != (self.params.rod_length,
                                                       self.params.rod_radius):
            raise ValueError(
                "set_params keeps the rods' shape: rod_length and rod_radius must stay "
                f"{self.params.rod_length} and {self.params.rod_radius}, got "
                f"{params.rod_length} and {params.rod_radius}"
            )
        _check_params(params)
        if params == self.params:
            return
        net = CableNetwork(params)
        inertia_t, inertia_a = rod_inertia(params)
        for body in self._body_ids:
            pb.changeDynamics(
                body, -1, mass=params.rod_mass, lateralFriction=params.rod_friction,
                rollingFriction=params.rolling_friction, restitution=params.restitution,
                localInertiaDiagonal=[inertia_t, inertia_t, inertia_a],
                physicsClientId=self._client,
            )
        self.params, self._net = params, net
        self._consts = kn.KernelConstants.build(net, params).buffer

    _poses_from_nodes = staticmethod(g.rod_poses_from_nodes)

    @property
    def body_ids(self) -> tuple[int, ...]:
        """PyBullet body ids of the six rods (rod r = geometry.RODS[r])."""
        return tuple(self._body_ids)

    # ------------------------------------------------------------------ motors
    def reset_motors(self, theta: np.ndarray) -> None:
        """Set motor angles (and targets) to ``theta`` (12,) rad at once, anywhere in the
        spool's range [spool_min_angle, spool_max_angle]; passive rest lengths to their
        constant; clears the motor velocities and the running maximum tension."""
        theta = self._check_angles(theta, clip=False)
        self._rest[: g.N_ACTUATED] = self.params.angle_to_rest_length(theta)
        self._rest[g.N_ACTUATED :] = self.params.passive_rest_length
        self._target[:] = self._rest[: g.N_ACTUATED]
        self._motor_vel[:] = 0.0
        self._motors[kn.IDLE] = 1.0
        self._last_tension[:] = 0.0
        self._motors[kn.MAX_TENSION] = 0.0

    def set_motor_targets(self, theta: np.ndarray) -> None:
        """Command motor angles (12,) rad, clipped to [motor_min_angle, motor_max_angle]."""
        arr = np.ascontiguousarray(theta, dtype=np.float64)
        if arr.shape != (g.N_ACTUATED,):
            raise ValueError(f"motor angles must have shape (12,), got {arr.shape}")
        if not kn.set_targets(arr, self._motors, self._consts):
            raise ValueError(f"motor angles must be finite, got {arr}")

    def _check_angles(self, theta: np.ndarray, clip: bool = True) -> np.ndarray:
        """Validate (12,) angles; clip to the command range, or require the spool range."""
        arr = np.asarray(theta, dtype=np.float64)
        if arr.shape != (g.N_ACTUATED,):
            raise ValueError(f"motor angles must have shape (12,), got {arr.shape}")
        if not np.isfinite(arr).all():
            raise ValueError(f"motor angles must be finite, got {arr}")
        p = self.params
        if clip:
            # min/max: np.clip's result for finite input at half its call overhead
            return np.minimum(np.maximum(arr, p.motor_min_angle), p.motor_max_angle)
        bad = (arr < p.spool_min_angle) | (arr > p.spool_max_angle)
        if bad.any():
            raise ValueError(
                f"motor angles {arr[bad]} outside the spool range "
                f"[{p.spool_min_angle}, {p.spool_max_angle}] rad"
            )
        return arr

    @property
    def motor_targets(self) -> np.ndarray:
        """Commanded motor angles (12,) rad."""
        return self.params.rest_length_to_angle(self._target)

    @property
    def motor_angles(self) -> np.ndarray:
        """Motor (spool) angles (12,) rad."""
        return self.params.rest_length_to_angle(self._rest[: g.N_ACTUATED])

    @property
    def motor_velocities(self) -> np.ndarray:
        """Motor angular velocities (12,) rad/s over the last physics step."""
        return self._motor_vel.copy()

    @property
    def rest_lengths(self) -> np.ndarray:
        """Rest lengths (24,) m, actuated (motor order) first."""
        return self._rest.copy()

    @property
    def applied_tensions(self) -> np.ndarray:
        """Tensions (24,) N the last physics step applied (damping at the step's end, see
        :meth:`CableNetwork.step_tensions`); zeros before the first step after a reset."""
        return self._last_tension.copy()

    @property
    def max_tension_since_reset(self) -> float:
        """Largest applied cable tension (N) over the physics steps since the last reset."""
        return float(self._motors[kn.MAX_TENSION])

    # ------------------------------------------------------------------ state reads
    def _read_flat(self) -> np.ndarray:
        """Rod rows (6, 13) flattened (78,); read from PyBullet only if the world changed
        since the last read (treat as read-only)."""
        version = self.world.state_version
        if version == self._rows_version:
            return self._flat_rows
        c, pose, vel = self._client, pb.getBasePositionAndOrientation, pb.getBaseVelocity
        flat: list[float] = []
        for body in self._body_ids:
            pos, orn = pose(body, physicsClientId=c)
            lin, ang = vel(body, physicsClientId=c)
            flat += pos  # four in-place extends: cheaper than concatenating the tuples
            flat += lin
            flat += orn
            flat += ang
        self._flat_rows = np.fromiter(flat, np.float64, 13 * g.N_RODS)
        self._rows_version = version
        return self._flat_rows

    def _read(self) -> np.ndarray:
        """Rod rows (6, 13): columns POS, LIN, QUAT (xyzw), ANG of :mod:`~envs.superball.cables`
        (read-only)."""
        return self._read_flat().reshape(g.N_RODS, 13)

    def _nodes(self) -> np.ndarray:
        """Node positions and velocities (12, 6), world frame."""
        out = np.empty((g.N_NODES, 6))
        kn.node_states(self._read_flat(), self._consts, out)
        return out

    def node_positions(self) -> np.ndarray:
        """Rod-end positions (12, 3), world frame, m."""
        return self._nodes()[:, :3]

    def node_velocities(self) -> np.ndarray:
        """Rod-end velocities (12, 3), world frame, m/s."""
        return self._nodes()[:, 3:]

    def rod_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Rod centres (6, 3) m and orientations (6, 4) as quaternions xyzw."""
        rods = self._read()
        return rods[:, POS].copy(), rods[:, QUAT].copy()

    def rod_velocities(self) -> tuple[np.ndarray, np.ndarray]:
        """Rod linear (6, 3) m/s and angular (6, 3) rad/s velocities, world frame."""
        rods = self._read()
        return rods[:, LIN].copy(), rods[:, ANG].copy()

    def cable_lengths(self) -> np.ndarray:
        """Current cable lengths (24,) m, actuated first."""
        return self._net.cables(self._read())[1]

    def cable_tensions(self) -> np.ndarray:
        """Cable tensions (24,) N at the current state by the cable law (:func:`cable_tension`,
        damping at the current rates), actuated first; >= 0, 0 when slack."""
        _, length, rate = self._net.cables(self._read())
        return cable_tension(length, rate, self._rest, self._net.stiffness, self._net.damping)

    def state(self) -> np.ndarray:
        """The 96-D state of :mod:`envs.superball.state`."""
        x = np.empty(STATE_DIM)
        kn.state_vector(self._read_flat(), self._motors, self._consts, x)
        return x

    def kinetic_energy(self) -> float:
        """Kinetic energy (J) of the six rods (solid cylinders)."""
        return self._net.kinetic_energy(self._read())

    def com(self) -> np.ndarray:
        """Centre of mass (3,) m: the mean of the rod centres (all rods weigh the same)."""
        return kn.centre_of_mass(self._read_flat())

    # ------------------------------------------------------------------ physics step
    def pre_step(self, dt: float) -> None:
        """Motor update and cable forces for one physics step of ``dt`` seconds.

        Called by :meth:`World.step` before ``stepSimulation``; PyBullet clears external
        forces after every step.  (:meth:`_apply` inlined: this runs 100 times a simulated
        second.)
        """
        wrenches = self._wrenches(dt)
        c, world_frame = self._client, pb.WORLD_FRAME
        force, moment = pb.applyExternalForce, pb.applyExternalTorque
        for i, body in enumerate(self._body_ids):
            force(body, -1, wrenches[i], wrenches[_CENTRE + i], world_frame, physicsClientId=c)
            moment(body, -1, wrenches[_TORQUE + i], world_frame, physicsClientId=c)

    def _wrenches(self, dt: float) -> list[list[float]]:
        """Update the motors and return :meth:`CableNetwork.wrenches`' rows (18, 3) as lists
        (one compiled call, :func:`envs.superball.kernel.physics_step`)."""
        info = _physics_step(self._read_flat(), self._motors, self._consts, dt, self._out)
        if info != 0:
            raise FloatingPointError(f"implicit cable damping: Cholesky failed (info={info})")
        return self._out_rows.tolist()

    def _apply(self, wrenches: list[list[float]]) -> None:
        """Apply :meth:`_wrenches`' output: 12 PyBullet calls."""
        c, world_frame, n_rods = self._client, pb.WORLD_FRAME, g.N_RODS
        force, moment = pb.applyExternalForce, pb.applyExternalTorque
        for i, body in enumerate(self._body_ids):
            force(body, -1, wrenches[i], wrenches[2 * n_rods + i], world_frame, physicsClientId=c)
            moment(body, -1, wrenches[n_rods + i], world_frame, physicsClientId=c)

    # ------------------------------------------------------------------ placement
    def set_node_configuration(
        self, nodes: np.ndarray, node_velocities: np.ndarray | None = None
    ) -> None:
        """Put the rods at the poses given by their end positions (12, 3) (rod lengths are
        taken from the rods, not from ``nodes``) with optional node velocities (12, 3).

        Nodes do not fix a rod's spin about its own axis, and the cable anchors sit on the
        rod surface: each rod takes the spin of its built frame
        (:func:`~envs.superball.geometry.rod_poses_from_nodes`) and no spin rate.  To move a
        robot without losing its spins use :meth:`set_rod_poses`.
        """
        nodes = np.asarray(nodes, dtype=np.float64)
        if nodes.shape != (g.N_NODES, 3) or not np.isfinite(nodes).all():
            raise ValueError(f"nodes must be a finite (12, 3) array, got shape {nodes.shape}")
        centres, quats = self._poses_from_nodes(nodes)
        if node_velocities is None:
            lin = np.zeros((g.N_RODS, 3))
            ang = np.zeros((g.N_RODS, 3))
        else:
            nv = np.asarray(node_velocities, dtype=np.float64)
            e0, e1 = nv[g.RODS[:, 0]], nv[g.RODS[:, 1]]
            lin = 0.5 * (e0 + e1)
            axes = nodes[g.RODS[:, 1]] - nodes[g.RODS[:, 0]]
            axes /= np.linalg.norm(axes, axis=1, keepdims=True)
            # w = a x (v1 - v0) / (2h): the spin about the axis is not observable from nodes
            ang = np.cross(axes, e1 - e0) / (2.0 * self._h)
        self.set_rod_poses(centres, quats, lin, ang)

    def set_rod_poses(
        self,
        centres: np.ndarray,
        quats: np.ndarray,
        lin: np.ndarray | None = None,
        ang: np.ndarray | None = None,
    ) -> None:
        """Put the rods at centres (6, 3) m and orientations (6, 4) (quaternions xyzw), with
        optional linear (6, 3) m/s and angular (6, 3) rad/s velocities (default at rest)."""
        centres = np.asarray(centres, dtype=np.float64)
        quats = np.asarray(quats, dtype=np.float64)
        if centres.shape != (g.N_RODS, 3) or quats.shape != (g.N_RODS, 4):
            raise ValueError(f"rod poses must be (6, 3) centres and (6, 4) quaternions, got "
                             f"{centres.shape} and {quats.shape}")
        if not (np.isfinite(centres).all() and np.isfinite(quats).all()):
            raise ValueError("rod poses must be finite")
        quats = quats / np.linalg.norm(quats, axis=1, keepdims=True)
        lin = np.zeros((g.N_RODS, 3)) if lin is None else np.asarray(lin, dtype=np.float64)
        ang = np.zeros((g.N_RODS, 3)) if ang is None else np.asarray(ang, dtype=np.float64)
        c = self._client
        self._rows_version = -1  # teleported: the cached read is stale
        for i, body in enumerate(self._body_ids):
            pb.resetBasePositionAndOrientation(
                body, centres[i].tolist(), quats[i].tolist(), physicsClientId=c
            )
            pb.resetBaseVelocity(body, lin[i].tolist(), ang[i].tolist(), physicsClientId=c)

    def place_on_face(
        self,
        face: int,
        xy: tuple[float, float] = (0.0, 0.0),
        motor_angles: np.ndarray | None = None,
    ) -> None:
        """Put the robot at rest on ring face ``face`` (0..5, index into
        ``geometry.RING_FACES``) at ground position ``xy``, heading +x, on the world's terrain.

        The settled equilibrium for (params, physics step, gravity, motor angles) is computed
        once per process and cached (:func:`settled_configuration`).  ``motor_angles``
        defaults to ``params.initial_motor_angle`` for every motor.
        """
        if isinstance(face, bool) or not isinstance(face, (int, np.integer)) or not (
            0 <= int(face) < len(g.RING_FACES)
        ):
            raise ValueError(f"face must be an int in 0..5, got {face!r}")
        if motor_angles is None:
            theta = np.full(g.N_ACTUATED, self.params.initial_motor_angle)
        else:
            theta = self._check_angles(motor_angles, clip=False)
        eq = settled_configuration(
            self.params, self.world.physics_dt, float(np.linalg.norm(self.world.gravity)),
            int(face), tuple(theta.tolist()),
        )
        centres, quats = place_configuration(eq, self.world, xy)
        self.drop_contacts()
        self.set_rod_poses(centres, quats)
        self.reset_motors(theta)

    def drop_contacts(self) -> None:
        """Forget this robot's contacts: PyBullet keeps contact manifolds, with their
        warm-start impulses, across teleports, so without this a placement would depend on
        what the robot touched before.  Lifting the rods clear and running collision
        detection drops them (the rods are left lifted).  The rods are lifted apart as well:
        the rod-rod pairs of compound shapes keep state that saveState does not hold."""
        c = self._client
        self._rows_version = -1  # teleported: the cached read is stale
        for k, body in enumerate(self._body_ids):
            pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=c)
            lift = _CLEAR_HEIGHT + k * _ROD_SPACING
            pb.resetBasePositionAndOrientation(
                body, [pos[0], pos[1], pos[2] + lift], orn, physicsClientId=c
            )
        pb.performCollisionDetection(physicsClientId=c)

    # ------------------------------------------------------------------ snapshots
    def get_internal_state(self) -> dict[str, Any]:
        """The robot's own (non-PyBullet) state: motors and tension records."""
        return {
            "rest": self._rest.copy(), "target": self._target.copy(),
            "motor_vel": self._motor_vel.copy(), "last_tension": self._last_tension.copy(),
            "max_tension": float(self._motors[kn.MAX_TENSION]),
            "motors_idle": bool(self._motors[kn.IDLE]),
        }

    def set_internal_state(self, s: dict[str, Any]) -> None:
        """Inverse of :meth:`get_internal_state`."""
        self._rest[:] = s["rest"]
        self._target[:] = s["target"]
        self._motor_vel[:] = s["motor_vel"]
        self._last_tension[:] = s["last_tension"]
        self._motors[kn.MAX_TENSION] = s["max_tension"]
        self._motors[kn.IDLE] = float(s["motors_idle"])


def rod_collision_shape(params: SuperBallParams, client: int) -> int:
    """A rod's collision shape: a capsule (axis = local z, end-cap centres at +-length/2)
    plus its own two end-cap spheres.

    The spheres add no surface (a capsule is a cylinder and those two spheres), only
    contacts: Bullet's capsule-vs-ground manifold pumps energy into a rod rolling on its side
    (a lone rod on the plane went 0.035 -> 0.69 m/s in 20 s, sunk 9 mm), while a sphere's
    contact is one exact point, and the end caps are what touches the ground.
    """
    half = 0.5 * params.rod_length
    return pb.createCollisionShapeArray(
        [pb.GEOM_CAPSULE, pb.GEOM_SPHERE, pb.GEOM_SPHERE],
        radii=[params.rod_radius] * 3, lengths=[params.rod_length, 0.0, 0.0],
        collisionFramePositions=[[0.0, 0.0, 0.0], [0.0, 0.0, -half], [0.0, 0.0, half]],
        physicsClientId=client,
    )


SHAPE_S = 3.0  # s of damped settling in the air without gravity (the prestressed shape)
SETTLE_DAMPED_S = 4.0  # s of settling with Bullet damping
SETTLE_UNDAMPED_S = 2.0  # s under the real dynamics afterwards
SETTLE_DAMPING = 0.9  # Bullet's linear/angular damping during the damped phase (1/s-like)


@functools.lru_cache(maxsize=256)
def settled_configuration(
    params: SuperBallParams,
    physics_dt: float,
    gravity: float,
    face: int,
    motor_angles: tuple[float, ...],
) -> Equilibrium:
    """The robot at rest on ring face ``face`` on flat ground (cached per argument set), in
    the canonical frame of :class:`~envs.superball.equilibrium.Equilibrium`.

    ``gravity`` is the magnitude in m/s^2, ``motor_angles`` the 12 fixed motor angles (rad).
    Found by simulation: the nominal shape contracts to its prestressed shape in the air
    without gravity, that face is set down on flat ground, gravity comes on and the robot
    settles with extra (Bullet) velocity damping, then runs on without that damping until it
    is at rest under the real dynamics.
    """
    if not 0 <= face < len(g.RING_FACES):
        raise ValueError(f"face must be in 0..5, got {face!r}")
    with World("flat", gravity_scale=gravity / STANDARD_GRAVITY, physics_dt=physics_dt) as world:
        robot = SuperBallRobot(world, params)
        theta = np.asarray(motor_angles, dtype=np.float64)
        robot.reset_motors(theta)
        for body in robot.body_ids:
            pb.changeDynamics(body, -1, linearDamping=SETTLE_DAMPING,
                              angularDamping=SETTLE_DAMPING, physicsClientId=world.client)
        # 1. the prestressed shape, floating (far above the ground, no gravity)
        pb.setGravity(0.0, 0.0, 0.0, physicsClientId=world.client)
        robot.set_node_configuration(g.nominal_nodes(params.rod_length) + [0.0, 0.0, 10.0])
        world.step_for(SHAPE_S)
        # 2. face down on the ground, gravity on
        nodes = robot.node_positions()
        face_nodes = list(g.RING_FACES[face][0])
        down = nodes[face_nodes].mean(axis=0) - nodes.mean(axis=0)
        tilt = rotation_between(down / np.linalg.norm(down), np.array([0, 0, -1.0]))
        lift = params.rod_radius - (nodes @ tilt.T)[:, 2].min()
        robot.set_rod_poses(*move_poses(*robot.rod_poses(), tilt, [0.0, 0.0, lift]))
        pb.setGravity(*world.gravity.tolist(), physicsClientId=world.client)
        world.step_for(SETTLE_DAMPED_S)
        for body in robot.body_ids:
            pb.changeDynamics(body, -1, linearDamping=0.0, angularDamping=0.0,
                              physicsClientId=world.client)
        world.step_for(SETTLE_UNDAMPED_S)
        nodes = robot.node_positions()
        centres, quats = robot.rod_poses()
        tensions = robot.cable_tensions()
        energy = robot.kinetic_energy()

    lowest = set(np.argsort(nodes[:, 2])[:3].tolist())
    if lowest != set(face_nodes):
        raise RuntimeError(
            f"face {face} {tuple(face_nodes)} is not a stable rest for these parameters, "
            f"gravity {gravity} m/s^2 and motor angles {motor_angles}: the robot tipped onto "
            f"nodes {sorted(lowest)}"
        )
    heading = rolling_direction(nodes, face)
    com = nodes.mean(axis=0)
    yaw = yaw_rotation(-np.arctan2(heading[1], heading[0]))
    shift = -np.array([com[0], com[1], 0.0]) @ yaw.T
    nodes = nodes @ yaw.T + shift
    centres, quats = move_poses(centres, quats, yaw, shift)
    for a in (nodes, centres, quats, tensions):
        a.setflags(write=False)
    return Equilibrium(face, tuple(motor_angles), nodes, centres, quats, tensions, energy)

"""``SuperBall-v0``: the SUPERball tensegrity robot rolling along +x (paper, Secs. III.A, V).

One control step is 0.1 s (10 Hz) of simulated time; the registered episode is 600 steps
(60 s, Table I).  The action is 12 motor targets in [-1, 1] (:mod:`envs.superball.actions`,
+1 = most contracted cable); the reward is the centre of mass's displacement along the
heading +x during the step, so the return is the distance rolled in metres.

The env also implements the MDGPS environment protocol (``n_conditions``, ``snapshot``,
``reset(options={"condition": i} | {"snapshot": s})``, ``info["state"]``, ``cost``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from envs.superball import render as rendering
from envs.superball import sensor_kernel as sk
from envs.superball.actions import action_to_motor_angles
from envs.superball.cable_routing import RoutingFriction
from envs.superball.command_link import CommandLink
from envs.superball.cost import DEFAULT_ACTION_WEIGHT, DEFAULT_VELOCITY_WEIGHT, VelocityCost
from envs.superball.geometry import N_ACTUATED, N_NODES, RING_FACES
from envs.superball.imu_filter import AccelerometerFilter
from envs.superball.motor_lag import MotorServo
from envs.superball.params import ROBOTS, SuperBallParams
from envs.superball.randomisation import DomainRandomisation, RobotDraw
from envs.superball.robot import SuperBallRobot
from envs.superball.scenarios import Scenario, make_scenario
from envs.superball.sensors import (
    FULL_DIM,
    LIMITED_DIM,
    SensorNoise,
    check_observation_mode,
    end_cap_sensor_mask,
    noise_spans,
    observation_bounds,
    periodic_sensor_mask,
)
from envs.superball.state import (
    NODE_VEL,
    STATE_DIM,
    at_rest,
    finite_difference_velocities,
)
from envs.superball.world import World

#: s, control period (10 Hz, Sec. V.A).
CONTROL_DT = 0.1
#: Number of initial conditions: the six ring faces (Sec. V).
N_CONDITIONS = len(RING_FACES)
#: m, how far inside a bounded terrain's edge the centre of mass must stay (about the robot's
#: radius, so no rod end hangs over the edge); beyond it the episode is truncated.
OFF_TERRAIN_MARGIN = 1.0
_RESET_OPTIONS = ("face", "condition", "snapshot")
#: What ``info["state"]``'s velocities are (``SuperBallEnv(state_velocities=...)``).
STATE_VELOCITIES = ("finite_difference", "instantaneous")
COMMAND_RANGES = ("agent", "motor")


class ActionProjector(Protocol):
    """What ``safe_actions`` needs: the safe action for a command (12,) in [-1, 1] and the
    L1 distance moved (0 when the command was already safe)."""

    def project(self, action: np.ndarray) -> tuple[np.ndarray, float]: ...


@dataclass(frozen=True)
class _EnvSnapshot:
    """Everything needed to continue an episode bit-for-bit."""

    owner: int  # id() of the env that took it: PyBullet state ids are per client
    world_token: Any
    rng_state: dict[str, Any]
    face: int
    start_com: np.ndarray
    com: np.ndarray
    node_vel: np.ndarray
    state: np.ndarray
    observation: np.ndarray
    held_targets: np.ndarray
    robot: RobotDraw  # the robot's parameters and sensor levels (drawn, with randomisation)
    link_state: dict[str, Any] | None
    filter_state: np.ndarray | None
    routing_state: np.ndarray | None = None


def _check_initial_faces(faces: Sequence[int] | None) -> tuple[int, ...]:
    if faces is None:
        return tuple(range(N_CONDITIONS))
    out = tuple(faces) if isinstance(faces, (list, tuple)) else None
    if (
        not out
        or any(isinstance(f, bool) or not isinstance(f, (int, np.integer)) for f in out)
        or any(not 0 <= f < N_CONDITIONS for f in out)
        or len(set(out)) != len(out)
    ):
        raise ValueError(
            f"initial_faces must be a non-empty list of distinct ring faces in "
            f"0..{N_CONDITIONS - 1}, got {faces!r}"
        )
    return tuple(int(f) for f in out)


class SuperBallEnv(gym.Env[np.ndarray, np.ndarray]):
    """Gymnasium env of SUPERball in PyBullet.

    Args:
        observation_mode: ``"full"`` (36-D), ``"limited"`` (12-D accelerometers) or
            ``"state"`` (96-D); see :mod:`envs.superball.sensors`.
        scenario: a preset of :data:`envs.superball.scenarios.ALL_PRESETS` (Table I's rows
            and the ``hardware`` stand-in).
        terrain, gravity_scale, robot, failed_end_cap, obs_noise, obs_dropout,
            safe_set_robot: override the preset's field (``None`` keeps the preset's
            value).  ``failed_end_cap`` (0..11): that end cap's sensors read as dropped and
            its motor ignores the commands, holding its reset angle (clipped into the command
            range).  ``safe_set_robot``: the robot whose safe set the projection uses.
        initial_faces: the ring faces that are the MDGPS conditions (default all six, the
            paper's six initial states; ``(0,)`` for its one-state policy): condition ``i``
            is face ``initial_faces[i]``, and a plain ``reset()`` draws among them.
        velocity_weight, action_weight: weights of :meth:`cost` (MDGPS's cost).
        state_velocities: the velocities in ``info["state"]``: ``"instantaneous"`` (default:
            the simulator's at the control instant) or ``"finite_difference"`` (the paper's
            code: the mean velocities over the control period); see
            :mod:`envs.superball.state`.  The sensors read the instantaneous ones either way.
        command_range: the motor angles the actions [-1, 1] span: ``"agent"`` (default) the
            paper's agent clamp, ``params.motor_min_angle``..``motor_max_angle``
            (7.5-40 rad); ``"motor"`` NTRT's whole spool range, ``spool_min_angle``..
            ``spool_max_angle`` (0-45 rad), which the hand-engineered gait uses (its other
            cables at 0 rad let one ring-face cable tip SUPERball up the 0.1 rad slope too).
            The reset angles are the same either way.
        noise_reference: what ``obs_noise`` is a fraction of: ``"nominal"`` (default, the
            paper's code: each signal's nominal span, accelerometers 20 m/s^2, motor
            positions their stroke; :func:`envs.superball.sensors.noise_spans`) or
            ``"full_scale"`` (each sensor's measuring range, the earlier model).
        physics_dt: physics step (s); ``None`` takes the world's default.
        safe_actions: keep the cable tensions safe (Sec. IV.A; on by default, as in the
            paper's training and tests): an action whose static tensions exceed
            ``params.safe_tension_limit`` is replaced by its nearest (L1) safe action, a safe
            one passes untouched; ``info["action_projected"]``,
            ``info["action_moved"]`` and ``info["projection_distance"]`` report it.
        action_projector: the projector ``safe_actions`` uses; ``None`` takes
            ``envs.superball.safety.load_default_projector(params)`` for the params of the
            scenario's ``safe_set_robot`` (default its own robot; the ``hardware`` preset's
            is the training robot, ``normal``: the controller knows only the model it was
            designed on), shared by the envs of a process.
        domain_randomisation: ``None``/``False`` (default: off), ``True`` (the ranges of
            :data:`envs.superball.randomisation.DEFAULT_RANGES`) or a mapping of parameter
            names to ``[low, high]``: each reset that starts an episode draws the robot's
            parameters (masses, stiffnesses, damping, motor speed and lag, friction, sensor
            noise) around the scenario's robot from the env's ``np_random``; see
            :mod:`envs.superball.randomisation`.  The safe set stays the scenario's.
        render_mode: ``None``, ``"rgb_array"`` (offscreen, camera following the robot) or
            ``"human"`` (PyBullet GUI).
        render_width, render_height: image size of ``"rgb_array"`` (pixels).

    What hardware has and a simulator leaves out, each on where the robot's params set it
    (the ``hardware`` robot sets all five; NTRT's robots none): motors that lag their
    commands (``params.motor_lag``, :mod:`envs.superball.motor_lag`), commands that arrive
    late or not at all (``params.command_latency``, ``params.command_loss``,
    :mod:`envs.superball.command_link`), accelerometer readings low-pass filtered by the
    IMU (``params.accel_filter``, limited observation only, :mod:`envs.superball.imu_filter`)
    and friction in the cables' routing, a play between motor and cable
    (``params.routing_friction``, :mod:`envs.superball.cable_routing`).

    ``info`` (from ``reset`` and ``step``): ``state`` (96-D, :mod:`envs.superball.state`,
    noise-free), ``distance`` (m along +x since the reset), ``com`` (world frame, m),
    ``max_tension`` (largest cable tension since the reset, N), ``face`` (the reset's ring
    face); from ``step`` also ``action_projected`` (the action after clipping and, with
    ``safe_actions``, projection; a failed end cap's motor still ignores its entry),
    ``action_moved`` (whether the projection changed it), ``projection_distance`` (the
    L1 distance it moved; 0 without projection) and ``motor_command`` (the motor angles,
    rad, the motors were commanded during the step: ``action_projected``'s, unless the
    command link delayed or lost it).  ``env.unwrapped.params`` is the robot of the
    episode (drawn, with randomisation).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": round(1.0 / CONTROL_DT)}

    def __init__(
        self,
        observation_mode: str = "full",
        scenario: str = "normal",
        *,
        terrain: str | None = None,
        gravity_scale: float | None = None,
        robot: str | None = None,
        failed_end_cap: int | None = None,
        obs_noise: float | None = None,
        obs_dropout: float | None = None,
        safe_set_robot: str | None = None,
        initial_faces: Sequence[int] | None = None,
        velocity_weight: float = DEFAULT_VELOCITY_WEIGHT,
        action_weight: float = DEFAULT_ACTION_WEIGHT,
        state_velocities: str = "instantaneous",
        command_range: str = "agent",
        noise_reference: str = "nominal",
        physics_dt: float | None = None,
        safe_actions: bool = True,
        action_projector: ActionProjector | None = None,
        domain_randomisation: bool | Mapping[str, Any] | None = None,
        render_mode: str | None = None,
        render_width: int = rendering.DEFAULT_WIDTH,
        render_height: int = rendering.DEFAULT_HEIGHT,
    ) -> None:
        super().__init__()
        self.observation_mode = check_observation_mode(observation_mode)
        if state_velocities not in STATE_VELOCITIES:
            raise ValueError(
                f"state_velocities must be one of {STATE_VELOCITIES}, got {state_velocities!r}"
            )
        self.state_velocities = state_velocities
        self.scenario: Scenario = make_scenario(
            scenario,
            terrain=terrain,
            gravity_scale=gravity_scale,
            robot=robot,
            failed_end_cap=failed_end_cap,
            obs_noise=obs_noise,
            obs_dropout=obs_dropout,
            safe_set_robot=safe_set_robot,
        )
        self.domain_randomisation = DomainRandomisation.from_option(domain_randomisation)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"unknown render_mode {render_mode!r}; valid modes: None, "
                + ", ".join(self.metadata["render_modes"])
            )
        for name, size in (("render_width", render_width), ("render_height", render_height)):
            if not (isinstance(size, int) and size > 0):
                raise ValueError(f"{name} must be a positive int, got {size!r}")
        self.render_mode = render_mode
        self._render_size = (render_width, render_height)
        if command_range not in COMMAND_RANGES:
            raise ValueError(
                f"command_range must be one of {COMMAND_RANGES}, got {command_range!r}"
            )
        self.command_range = command_range
        #: the scenario's robot; with domain randomisation each episode's is drawn around it
        self.base_params: SuperBallParams = self._robot_params(self.scenario.robot)
        self.params: SuperBallParams = self.base_params
        self.initial_faces = _check_initial_faces(initial_faces)
        self.n_conditions = len(self.initial_faces)
        self._cost = VelocityCost(velocity_weight=velocity_weight, action_weight=action_weight)

        world_kwargs: dict[str, Any] = {
            "terrain": self.scenario.terrain,
            "gravity_scale": self.scenario.gravity_scale,
            "gui": render_mode == "human",
        }
        if physics_dt is not None:
            world_kwargs["physics_dt"] = physics_dt
        self.world = World(**world_kwargs)
        self.robot = SuperBallRobot(self.world, self.params)
        self._physics_steps = int(round(CONTROL_DT / self.world.physics_dt))
        self._gravity = np.asarray(self.world.gravity, dtype=np.float64)

        self.action_space = spaces.Box(-1.0, 1.0, shape=(N_ACTUATED,), dtype=np.float32)
        # The sensors' ranges and noise spans are the scenario robot's, whatever is drawn:
        # the spaces stay the same from episode to episode.
        low, high = observation_bounds(self.observation_mode, self.params)
        self.observation_space = spaces.Box(
            low.astype(np.float32), high.astype(np.float32), dtype=np.float32
        )
        self._sensor_args: dict[str, Any] = {
            "periodic": periodic_sensor_mask(self.observation_mode),
            "span": noise_spans(self.observation_mode, self.params, noise_reference),
        }
        self._sensor_range = (low, high)
        self._draw = RobotDraw(self.params, self.scenario.obs_noise, self.scenario.obs_dropout,
                               self.scenario.failed_end_cap)
        self._sensors = self._make_sensors(self._draw)
        self._servo, self._link, self._accel_filter, self._routing = self._hardware_effects(
            self.params)

        if not isinstance(safe_actions, (bool, np.bool_)):
            raise ValueError(f"safe_actions must be True or False, got {safe_actions!r}")
        self.safe_actions = bool(safe_actions)
        if action_projector is not None and not self.safe_actions:
            raise ValueError("action_projector is given but safe_actions is False")
        self._projector: ActionProjector | None = None
        if self.safe_actions:
            safe_set_robot = self.scenario.safe_set_robot or self.scenario.robot
            self._projector = action_projector or self._load_projector(
                self._robot_params(safe_set_robot))

        # Episode bookkeeping, set by reset().
        self._face = -1
        self._start_com = np.zeros(3)
        self._com = np.zeros(3)
        self._node_vel = np.zeros((N_NODES, 3))
        self._state = np.zeros(STATE_DIM)  # info["state"]
        self._observation: np.ndarray | None = None
        self._held_targets = np.zeros(N_ACTUATED)

    # ------------------------------------------------------------------ gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset onto a ring face, or continue from a snapshot.

        ``options``: ``{"face": i}`` (0..5) puts the robot at rest on ring face i, and
        ``{"condition": i}`` on face ``initial_faces[i]`` (the same by default);
        ``{"snapshot": s}`` restores :meth:`snapshot`'s ``s`` bit-for-bit (its noise
        generator too, unless ``seed`` is given as well).  With neither, the face is drawn
        among ``initial_faces`` from the env's ``np_random``.
        """
        self._check_open("reset")
        if options is not None and not isinstance(options, Mapping):
            raise ValueError(f"reset options must be a dict or None, got {options!r}")
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - set(_RESET_OPTIONS))
        if unknown:
            raise ValueError(
                f"unknown reset options {unknown}; valid options: {', '.join(_RESET_OPTIONS)}"
            )
        if "snapshot" in options:
            if "face" in options or "condition" in options:
                raise ValueError(
                    "reset options 'snapshot' and 'face'/'condition' exclude each other"
                )
            self._restore(options["snapshot"], keep_rng=seed is not None)
            return self._observation_out(), self._info()

        face = self._face_from_options(options)
        if self.domain_randomisation is not None:
            self._set_robot(self.domain_randomisation.draw(
                self.base_params, self.scenario.obs_noise, self.scenario.obs_dropout,
                self.np_random, self.scenario.failed_end_cap))
        self.robot.place_on_face(face)  # drops stale contacts: resets do not see history
        self._face = face
        state = self.robot.state()
        self._com = self.robot.com()
        self._start_com = self._com.copy()
        self._node_vel = state[NODE_VEL].reshape(N_NODES, 3)
        self._state = at_rest(state) if self.state_velocities == "finite_difference" else state
        self._held_targets = np.clip(
            self.robot.motor_targets, self.params.motor_min_angle, self.params.motor_max_angle
        )
        if self._link is not None:
            self._link.reset(self._held_targets)
        if self._routing is not None:
            self._routing.reset(self.robot.motor_angles)
        # A resting robot: zero acceleration (its own velocities as the previous ones).
        clean = self._clean_observation(state, self._node_vel)
        if self._accel_filter is not None:
            clean = self._accel_filter.reset(clean)
        self._observation = self._sensors.fast(clean, None, self.np_random)
        if self.render_mode == "human":
            self.render()
        return self._observation_out(), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Command the motors, simulate 0.1 s, and read the sensors."""
        self._check_open("step")
        if self._observation is None:
            raise RuntimeError("call reset() before step()")
        a, targets = self._check_action(action)
        projection_distance = 0.0
        if self._projector is not None:
            a, projection_distance = self._projector.project(a)
            a = np.asarray(a, dtype=np.float64)
            targets = action_to_motor_angles(a, self.params)
        if self._link is not None:  # the network delivers it late, or loses it
            targets = self._link.send(targets, self.np_random)
        cap = self._draw.failed_end_cap  # the scenario's, or this episode's draw
        if cap is not None:  # the failed end cap's motor ignores its command
            targets[cap] = self._held_targets[cap]
        if self._servo is None:
            self.robot.set_motor_targets(targets)
            self.world.step_for(CONTROL_DT)
        elif self._routing is None:  # the motors' position loops, one physics step at a time
            robot, servo, step = self.robot, self._servo, self.world.step
            for _ in range(self._physics_steps):
                robot.set_motor_targets(servo.next_target(targets, robot.motor_angles))
                step()
        else:  # the loops drive the shafts; each cable follows its shaft through the play
            robot, servo, routing, step = self.robot, self._servo, self._routing, self.world.step
            for _ in range(self._physics_steps):
                routing.shaft = servo.next_target(targets, routing.shaft)
                robot.set_motor_targets(routing.cable_target(robot.motor_angles))
                step()

        state = self.robot.state()
        if not sk.all_finite(state):
            raise RuntimeError(
                "the simulation diverged (non-finite state); physics_dt "
                f"{self.world.physics_dt} s may be too large"
            )
        com = self.robot.com()
        reward = float(com[0] - self._com[0])
        if self.state_velocities == "finite_difference":
            self._state = finite_difference_velocities(
                state, com, self._state, self._com, CONTROL_DT
            )
        else:
            self._state = state
        clean = self._clean_observation(state, self._node_vel)
        if self._accel_filter is not None:
            clean = self._accel_filter(clean)
        self._com, self._node_vel = com, state[NODE_VEL].reshape(N_NODES, 3)
        self._observation = self._sensors.fast(clean, self._observation, self.np_random)
        info = self._info()
        info["action_projected"] = a.astype(np.float32)
        info["motor_command"] = targets
        info["action_moved"] = bool(projection_distance > 0.0)
        info["projection_distance"] = float(projection_distance)
        # A bounded terrain (hills, slopes) has an edge the real world lacks: leaving it is
        # outside the task, so the episode is truncated, not terminated (gymnasium's
        # convention for going out of bounds).
        off_terrain = not self.world.on_terrain(com[0], com[1], margin=OFF_TERRAIN_MARGIN)
        info["off_terrain"] = off_terrain
        if self.render_mode == "human":
            self.render()
        return self._observation_out(), reward, False, off_terrain, info

    def render(self) -> np.ndarray | None:
        """An RGB image (``"rgb_array"``) or a GUI camera update (``"human"``)."""
        if self.render_mode == "rgb_array":
            return rendering.render_rgb(self.world.client, self._com, *self._render_size)
        if self.render_mode == "human":
            rendering.follow_camera(self.world.client, self._com)
        return None

    def close(self) -> None:
        world = getattr(self, "world", None)
        if world is not None:
            world.close()
            self.world = None  # type: ignore[assignment]

    @property
    def failed_end_cap(self) -> int | None:
        """The end cap failed in this episode: the scenario's, or the one domain
        randomisation's ``end_cap_failure`` drew at the last reset (None: all work)."""
        return self._draw.failed_end_cap

    # ------------------------------------------------------------------ MDGPS protocol
    def snapshot(self) -> _EnvSnapshot:
        """The full simulator and episode state; restore with ``reset(options={"snapshot": s})``.

        Valid within this env instance.
        """
        if self._observation is None:
            raise RuntimeError("call reset() before snapshot()")
        return _EnvSnapshot(
            owner=id(self),
            world_token=self.world.save_state(),
            rng_state=self.np_random.bit_generator.state,
            face=self._face,
            start_com=self._start_com.copy(),
            com=self._com.copy(),
            node_vel=self._node_vel.copy(),
            state=self._state.copy(),
            observation=self._observation.copy(),
            held_targets=self._held_targets.copy(),
            robot=self._draw,
            link_state=None if self._link is None else self._link.get_state(),
            filter_state=None if self._accel_filter is None else self._accel_filter.get_state(),
            routing_state=None if self._routing is None else self._routing.get_state(),
        )

    def discard_snapshot(self, snap: _EnvSnapshot) -> None:
        """Free the simulator memory a snapshot holds; it can no longer be restored."""
        self.world.discard_state(snap.world_token)

    def cost(self, X: np.ndarray, U: np.ndarray):
        """MDGPS cost ``(l, lx, lu, lxx, luu, lux)`` of states (T, 96) and actions (T, 12):
        negative heading velocity of the centre of mass (weighted) plus an action penalty;
        see :class:`envs.superball.cost.VelocityCost`."""
        return self._cost(X, U)

    # ------------------------------------------------------------------ helpers
    def _check_open(self, method: str) -> None:
        if self.world is None:
            raise RuntimeError(f"{method}() after close(): make a new env")

    def _restore(self, snap: Any, keep_rng: bool) -> None:
        if not isinstance(snap, _EnvSnapshot):
            raise ValueError(
                "options['snapshot'] must come from this env's snapshot(), got "
                f"{type(snap).__name__}"
            )
        if snap.owner != id(self):
            raise ValueError("options['snapshot'] was taken by another env instance")
        self._set_robot(snap.robot)  # the world's snapshot holds the robot's state, not its params
        self.world.restore_state(snap.world_token)
        if not keep_rng:
            self.np_random.bit_generator.state = snap.rng_state
        self._face = snap.face
        self._start_com = snap.start_com.copy()
        self._com = snap.com.copy()
        self._node_vel = snap.node_vel.copy()
        self._state = snap.state.copy()
        self._observation = snap.observation.copy()
        self._held_targets = snap.held_targets.copy()
        if self._link is not None:
            self._link.set_state(snap.link_state)
        if self._accel_filter is not None:
            self._accel_filter.set_state(snap.filter_state)
        if self._routing is not None:
            self._routing.set_state(snap.routing_state)

    def _robot_params(self, name: str) -> SuperBallParams:
        """The params of robot ``name`` with this env's command range."""
        params = ROBOTS[name]
        if self.command_range == "motor":
            params = params.replace(motor_min_angle=params.spool_min_angle,
                                    motor_max_angle=params.spool_max_angle)
        return params

    def _make_sensors(self, draw: RobotDraw) -> SensorNoise:
        frozen = end_cap_sensor_mask(self.observation_mode, draw.failed_end_cap)
        return SensorNoise(*self._sensor_range, noise=draw.obs_noise, dropout=draw.obs_dropout,
                           frozen=frozen, **self._sensor_args)

    def _hardware_effects(
        self, params: SuperBallParams
    ) -> tuple[MotorServo | None, CommandLink | None, AccelerometerFilter | None,
               RoutingFriction | None]:
        """The motor loops, command link, accelerometer filter and routing friction
        ``params`` ask for (None for each that is off, so NTRT's robot runs exactly as
        before).  Routing friction acts on the motor shafts, so it needs the motor loops
        (without lag: straight to the command at the motor speed, as NTRT's motors)."""
        servo = link = accel = routing = None
        if params.routing_friction != 0.0:
            routing = RoutingFriction(params.routing_friction, params.actuated_stiffness,
                                      params.spool_length_per_rad)
        if params.motor_lag != 0.0 or routing is not None:
            servo = MotorServo(params.motor_lag, params.motor_speed, self.world.physics_dt)
        if params.command_latency != 0 or params.command_loss != 0.0:
            link = CommandLink(params.command_latency, params.command_loss)
        if params.accel_filter != 0.0 and self.observation_mode == "limited":
            accel = AccelerometerFilter(params.accel_filter, CONTROL_DT)
        return servo, link, accel, routing

    def _set_robot(self, draw: RobotDraw) -> None:
        """Make ``draw`` this episode's robot: parameters, hardware effects, sensor levels."""
        if draw.params != self.params:
            self.robot.set_params(draw.params)
            self.params = draw.params
            self._servo, self._link, self._accel_filter, self._routing = (
                self._hardware_effects(draw.params))
        sensing = (draw.obs_noise, draw.obs_dropout, draw.failed_end_cap)
        if sensing != (self._draw.obs_noise, self._draw.obs_dropout, self._draw.failed_end_cap):
            self._sensors = self._make_sensors(draw)
        self._draw = draw

    def _face_from_options(self, options: dict[str, Any]) -> int:
        given = {k: options[k] for k in ("face", "condition") if k in options}
        if not given:
            return self.initial_faces[int(self.np_random.integers(self.n_conditions))]
        values = set()
        for key, value in given.items():
            n = N_CONDITIONS if key == "face" else self.n_conditions
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, np.integer))
                or not (0 <= value < n)
            ):
                raise ValueError(
                    f"reset option {key!r} must be an int in 0..{n - 1}, got {value!r}"
                )
            values.add(int(value) if key == "face" else self.initial_faces[int(value)])
        if len(values) > 1:
            raise ValueError(f"reset options 'face' and 'condition' disagree: {given}")
        return values.pop()

    def _check_action(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The action clipped to [-1, 1] (12,) float64 and its motor targets (rad), as
        :func:`~envs.superball.actions.action_to_motor_angles` maps them (one compiled call)."""
        a = np.ascontiguousarray(action, dtype=np.float64)
        if a.shape != (N_ACTUATED,):
            raise ValueError(f"action must have shape ({N_ACTUATED},), got {a.shape}")
        clipped, targets = np.empty(N_ACTUATED), np.empty(N_ACTUATED)
        p = self.params
        if sk.map_action(a, p.motor_min_angle, p.motor_max_angle, clipped, targets) >= 0:
            bad = np.flatnonzero(~np.isfinite(a))
            raise ValueError(
                f"action has non-finite entries at indices {bad.tolist()}: {a[bad].tolist()}"
            )
        return clipped, targets

    def _clean_observation(self, state: np.ndarray, previous_node_vel: np.ndarray) -> np.ndarray:
        """The noise-free observation of ``state``; ``previous_node_vel`` (12, 3) are the node
        velocities one control period earlier (the accelerometers' mean acceleration)."""
        if self.observation_mode == "state":
            return self._state
        if self.observation_mode == "full":
            out = np.empty(FULL_DIM)
            sk.full_observation(state, out)
            return out
        out = np.empty(LIMITED_DIM)
        # the accelerometers' box filter: the mean acceleration over the control period
        sk.limited_observation(state, previous_node_vel.reshape(-1), CONTROL_DT, self._gravity,
                               out)
        return out

    def _observation_out(self) -> np.ndarray:
        assert self._observation is not None
        return self._observation.astype(np.float32)

    def _info(self) -> dict[str, Any]:
        return {
            "state": self._state.copy(),
            "distance": float(self._com[0] - self._start_com[0]),
            "com": self._com.copy(),
            "max_tension": float(self.robot.max_tension_since_reset),
            "face": self._face,
        }

    @staticmethod
    def _load_projector(params: SuperBallParams):
        try:
            from envs.superball.safety import load_default_projector
        except ImportError as exc:
            raise ImportError(
                "safe_actions=True needs envs.superball.safety.load_default_projector, which is "
                f"not available ({exc})"
            ) from exc
        return load_default_projector(params)

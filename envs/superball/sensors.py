"""SUPERball's onboard sensors as pure functions of the rod-end kinematics (paper, Sec. V.A).

Each end cap carries a motor and an IMU.  Two observations are built from them:

* ``"full"`` (36-D): the 12 motor positions, then for each rod its elevation and rotation
  angles and their rates (what the end caps' accelerometers and magnetometers give).
* ``"limited"`` (12-D): each end cap's accelerometer reading along its rod's axis.

A third, privileged observation ``"state"`` is the 96-D simulator state of
:mod:`envs.superball.state`.

Conventions
-----------
* A rod's axis points from its end 0 to its end 1 (:data:`geometry.RODS`).  Its *elevation*
  is the axis's angle above the horizontal plane, in [-pi/2, pi/2]; its *rotation* is the
  axis's azimuth about the world's vertical, measured from +x (the heading) towards +y, in
  [-pi, pi] (what a magnetometer gives, up to a fixed offset).
* Accelerometers measure specific force, ``f = a - g`` (``g`` the gravity vector, pointing
  down), along the end cap's *outward* rod axis (from the rod's centre towards the cap; the
  two caps of a rod are mirror images, so their axes are opposite).  A rod at rest standing
  vertically therefore reads ``+|g|`` at its upper cap and ``-|g|`` at its lower cap.  The
  acceleration ``a`` the env passes in is the mean over the last control period (a box
  filter matched to the 10 Hz sampling), so contact impulses do not alias into the reading.
* Every sensor has a measuring range (:func:`observation_bounds`); readings saturate there.
  The noise scales with a different, nominal span per signal (:func:`noise_spans`): the
  paper's code took 10 % of ``+-1 g`` for its accelerometers, not of their full scale.
"""

from __future__ import annotations

import math

import numpy as np

from envs.superball import sensor_kernel
from envs.superball.geometry import N_ACTUATED, N_NODES, N_RODS, RODS, node_to_rod
from envs.superball.params import SuperBallParams
from envs.superball.state import MOTOR_POS, MOTOR_VEL, NODE_POS, NODE_VEL, STATE_DIM

# --- sensor ranges (one place, with units) -------------------------------------------------
#: m/s^2, standard gravity; accelerometer readings are in m/s^2.
STANDARD_GRAVITY = 9.80665
#: m/s^2, accelerometer full scale (+-4 g, an MPU-class IMU setting that leaves headroom for
#: the 200 % gravity scenario).
ACCEL_RANGE = 4.0 * STANDARD_GRAVITY
#: rad/s, full scale of the rod-angle rates (+-250 deg/s, the smallest MPU gyro range).
ANGLE_RATE_RANGE = math.radians(250.0)
#: m, range of a node's position relative to the centre of mass in the 96-D state
#: (as a multiple of the rod length; the nominal shape reaches 0.56 L).
STATE_POSITION_RANGE_PER_ROD_LENGTH = 1.0
#: m/s, range of a node's velocity in the 96-D state.
STATE_VELOCITY_RANGE = 5.0
#: Margin on the motor speed for the motor-velocity range of the 96-D state.
MOTOR_SPEED_MARGIN = 1.05

# --- nominal spans the noise scales with (one place, with units) ---------------------------
# The paper's text: Gaussian noise of "variance 10 % of the range of the observation".  Its
# code (gps_superball_public, the accelerometer run's hyperparams.py and agent_superball.py):
# a standard deviation of 0.1 x a nominal range per signal type, accelerations 20 m/s^2 and
# motor positions their stroke.  We follow the code.  Where it gives no figure the span is
# what a rolling gait covers (benchmarks/sensor_spans.py: the hand-engineered gait, 60 s from
# every ring face, the 1st-99th percentile span pooled over the channels, rounded).
#: m/s^2, accelerometers: +-1 g, the paper's code (the gait covers 17.7).
ACCEL_NOISE_SPAN = 20.0
#: rad, rod elevation (the gait covers 1.64).
ELEVATION_NOISE_SPAN = 1.6
#: rad, rod heading (the gait covers 5.56 of the 2 pi circle).
ROTATION_NOISE_SPAN = 5.6
#: rad/s, rod elevation and heading rates (the gait covers 1.94 and 1.89).
ANGLE_RATE_NOISE_SPAN = 2.0
#: m and m/s, node positions and velocities of the 96-D state (the gait covers 1.98, 1.88).
STATE_POSITION_NOISE_SPAN = 2.0
STATE_VELOCITY_NOISE_SPAN = 2.0
#: How a noise level is read: ``"nominal"`` (the default, the paper's code: a fraction of
#: :func:`noise_spans`) or ``"full_scale"`` (a fraction of each sensor's measuring range,
#: this package's model before; 3.9x more noise on the accelerometers).
NOISE_REFERENCES = ("nominal", "full_scale")

OBSERVATION_MODES = ("full", "limited", "state")

# --- layout of the full observation ---------------------------------------------------------
FULL_MOTOR_POS = slice(0, N_ACTUATED)
FULL_ELEVATION = slice(N_ACTUATED, N_ACTUATED + N_RODS)
FULL_ROTATION = slice(N_ACTUATED + N_RODS, N_ACTUATED + 2 * N_RODS)
FULL_ELEVATION_RATE = slice(N_ACTUATED + 2 * N_RODS, N_ACTUATED + 3 * N_RODS)
FULL_ROTATION_RATE = slice(N_ACTUATED + 3 * N_RODS, N_ACTUATED + 4 * N_RODS)
FULL_DIM = N_ACTUATED + 4 * N_RODS  # 36
LIMITED_DIM = N_NODES  # 12

OBSERVATION_DIMS = {"full": FULL_DIM, "limited": LIMITED_DIM, "state": STATE_DIM}

_NODE_ROD, _NODE_END = node_to_rod()
#: +1 where the node is its rod's end 1, -1 where it is end 0: the outward axis sign.
_OUTWARD_SIGN = np.where(_NODE_END == 1, 1.0, -1.0)
_TINY = 1e-12


def check_observation_mode(mode: str) -> str:
    """Return ``mode`` if it names an observation mode, else raise a ValueError."""
    if mode not in OBSERVATION_MODES:
        raise ValueError(
            f"unknown observation_mode {mode!r}; valid modes: {', '.join(OBSERVATION_MODES)}"
        )
    return mode


def rod_axes(node_pos: np.ndarray) -> np.ndarray:
    """Unit axes (..., 6, 3) of the rods, from end 0 to end 1, for node positions (..., 12, 3)."""
    d = node_pos[..., RODS[:, 1], :] - node_pos[..., RODS[:, 0], :]
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def end_cap_axes(node_pos: np.ndarray) -> np.ndarray:
    """Outward unit axes (..., 12, 3): for each end cap, from its rod's centre towards it."""
    return rod_axes(node_pos)[..., _NODE_ROD, :] * _OUTWARD_SIGN[:, None]


def accelerometers(node_pos: np.ndarray, node_acc: np.ndarray, gravity: np.ndarray) -> np.ndarray:
    """End-cap accelerometer readings (..., 12) in m/s^2 along each cap's outward rod axis.

    Specific-force model: ``(a_i - g) . u_i`` for node accelerations ``a`` (..., 12, 3), the
    world's gravity vector ``g`` (3,) and the outward axes ``u`` of :func:`end_cap_axes`.
    """
    f = np.asarray(node_acc, dtype=np.float64) - np.asarray(gravity, dtype=np.float64)
    return np.einsum("...ij,...ij->...i", f, end_cap_axes(node_pos))


def rod_angles(
    node_pos: np.ndarray, node_vel: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Elevation, rotation (azimuth) and their rates (each (..., 6), rad and rad/s).

    Inputs are node positions and velocities (..., 12, 3).  The axis rate is
    ``du/dt = (dv - (dv . u) u) / |d|`` with ``d`` the end-0-to-end-1 vector and ``dv`` its
    rate; the angle rates follow from differentiating ``asin(u_z)`` and ``atan2(u_y, u_x)``.
    At a vertical rod the azimuth rate is singular (a real magnetometer heading is too); it
    is floored and saturates at the sensor range.
    """
    d = node_pos[..., RODS[:, 1], :] - node_pos[..., RODS[:, 0], :]
    dv = node_vel[..., RODS[:, 1], :] - node_vel[..., RODS[:, 0], :]
    length = np.linalg.norm(d, axis=-1, keepdims=True)
    u = d / length
    du = (dv - np.einsum("...ij,...ij->...i", dv, u)[..., None] * u) / length
    ux, uy, uz = u[..., 0], u[..., 1], u[..., 2]
    horizontal_sq = ux**2 + uy**2
    horizontal = np.sqrt(horizontal_sq)
    elevation = np.arctan2(uz, horizontal)
    rotation = np.arctan2(uy, ux)
    # d/dt asin(u_z) = du_z / cos(elevation), and cos(elevation) = |u_xy|.
    elevation_rate = du[..., 2] / np.maximum(horizontal, _TINY)
    rotation_rate = (ux * du[..., 1] - uy * du[..., 0]) / np.maximum(horizontal_sq, _TINY)
    return elevation, rotation, elevation_rate, rotation_rate


def full_observation(
    motor_pos: np.ndarray, node_pos: np.ndarray, node_vel: np.ndarray
) -> np.ndarray:
    """The clean full observation (..., 36) (layout: the ``FULL_*`` slices of this module)
    from motor positions (..., 12) and node positions and velocities (..., 12, 3)."""
    motor_pos = np.asarray(motor_pos, dtype=np.float64)
    return np.concatenate([motor_pos, *rod_angles(node_pos, node_vel)], axis=-1)


def limited_observation(
    node_pos: np.ndarray, node_acc: np.ndarray, gravity: np.ndarray
) -> np.ndarray:
    """The clean limited observation (..., 12): the readings of :func:`accelerometers`."""
    return accelerometers(node_pos, node_acc, gravity)


def motor_position_range(params: SuperBallParams) -> tuple[float, float]:
    """Measuring range (rad) of a motor's position: the spool's whole range.

    Wider than the agent's command range, so that every angle the spool can reach (e.g. a
    reset angle outside the command range) reads true instead of saturating.
    """
    return params.spool_min_angle, params.spool_max_angle


def observation_bounds(mode: str, params: SuperBallParams) -> tuple[np.ndarray, np.ndarray]:
    """Per-dimension sensor ranges ``(low, high)`` (float64) of an observation mode."""
    check_observation_mode(mode)
    m_lo, m_hi = motor_position_range(params)
    if mode == "full":
        low, high = np.empty(FULL_DIM), np.empty(FULL_DIM)
        low[FULL_MOTOR_POS], high[FULL_MOTOR_POS] = m_lo, m_hi
        low[FULL_ELEVATION], high[FULL_ELEVATION] = -math.pi / 2, math.pi / 2
        low[FULL_ROTATION], high[FULL_ROTATION] = -math.pi, math.pi
        for rates in (FULL_ELEVATION_RATE, FULL_ROTATION_RATE):
            low[rates], high[rates] = -ANGLE_RATE_RANGE, ANGLE_RATE_RANGE
        return low, high
    if mode == "limited":
        return np.full(LIMITED_DIM, -ACCEL_RANGE), np.full(LIMITED_DIM, ACCEL_RANGE)
    low, high = np.empty(STATE_DIM), np.empty(STATE_DIM)
    pos_range = STATE_POSITION_RANGE_PER_ROD_LENGTH * params.rod_length
    low[NODE_POS], high[NODE_POS] = -pos_range, pos_range
    low[NODE_VEL], high[NODE_VEL] = -STATE_VELOCITY_RANGE, STATE_VELOCITY_RANGE
    low[MOTOR_POS], high[MOTOR_POS] = m_lo, m_hi
    vel_range = MOTOR_SPEED_MARGIN * params.motor_speed
    low[MOTOR_VEL], high[MOTOR_VEL] = -vel_range, vel_range
    return low, high


def noise_spans(mode: str, params: SuperBallParams, reference: str = "nominal") -> np.ndarray:
    """Per-dimension span (float64) the noise standard deviation is a fraction of.

    ``"nominal"``: the module's ``*_NOISE_SPAN`` constants; motor positions their stroke,
    the agent's command range (``motor_max_angle - motor_min_angle``, the paper's code's
    cable-length stroke); motor velocities twice the motor speed.  ``"full_scale"``: the
    measuring range of :func:`observation_bounds`.
    """
    if reference not in NOISE_REFERENCES:
        raise ValueError(f"noise_reference must be one of {NOISE_REFERENCES}, got {reference!r}")
    if reference == "full_scale":
        low, high = observation_bounds(mode, params)
        return high - low
    check_observation_mode(mode)
    stroke = params.motor_max_angle - params.motor_min_angle
    if mode == "limited":
        return np.full(LIMITED_DIM, ACCEL_NOISE_SPAN)
    if mode == "full":
        span = np.empty(FULL_DIM)
        span[FULL_MOTOR_POS] = stroke
        span[FULL_ELEVATION] = ELEVATION_NOISE_SPAN
        span[FULL_ROTATION] = ROTATION_NOISE_SPAN
        span[FULL_ELEVATION_RATE] = span[FULL_ROTATION_RATE] = ANGLE_RATE_NOISE_SPAN
        return span
    span = np.empty(STATE_DIM)
    span[NODE_POS] = STATE_POSITION_NOISE_SPAN
    span[NODE_VEL] = STATE_VELOCITY_NOISE_SPAN
    span[MOTOR_POS] = stroke
    span[MOTOR_VEL] = 2.0 * params.motor_speed
    return span


def periodic_sensor_mask(mode: str) -> np.ndarray:
    """Boolean mask of the observation dimensions that are headings (they wrap, not saturate)."""
    mask = np.zeros(OBSERVATION_DIMS[check_observation_mode(mode)], dtype=bool)
    if mode == "full":
        mask[FULL_ROTATION] = True
    return mask


def end_cap_sensor_mask(mode: str, end_cap: int | None) -> np.ndarray:
    """Boolean mask of the observation dimensions that end cap ``end_cap`` (0..11) measures.

    * ``"full"``: its motor's position.  The rod's angles stay available: both end caps of
      a rod carry an IMU, and the healthy one still measures them.
    * ``"limited"``: its accelerometer.
    * ``"state"``: its motor's position and velocity (rod-end positions and velocities come
      from an external state estimator, not the end cap).
    """
    check_observation_mode(mode)
    mask = np.zeros(OBSERVATION_DIMS[mode], dtype=bool)
    if end_cap is None:
        return mask
    if not (isinstance(end_cap, (int, np.integer)) and 0 <= end_cap < N_NODES):
        raise ValueError(f"end cap must be an integer in 0..{N_NODES - 1}, got {end_cap!r}")
    if mode == "full":
        mask[FULL_MOTOR_POS.start + end_cap] = True
    elif mode == "limited":
        mask[end_cap] = True
    else:
        mask[MOTOR_POS.start + end_cap] = True
        mask[MOTOR_VEL.start + end_cap] = True
    return mask


class SensorNoise:
    """Noise, dropout and failed-sensor model of the observation (paper, appendix A).

    Each reading gets zero-mean Gaussian noise with standard deviation ``noise`` times its
    signal's ``span`` (default the sensor's range ``high - low``; the env passes the nominal
    spans of :func:`noise_spans`), then saturates at the range, except for the angles in
    ``periodic`` (a heading), which wrap around it instead.  With probability
    ``dropout`` the whole observation is dropped and the previous one repeated; the
    dimensions in ``frozen`` (a failed end cap's sensors) always read as dropped, so they
    keep the value of the first observation after a reset.  The first observation after a
    reset is never dropped (there is nothing to repeat).

    The paper gives the noise's *variance* as 10 % of the range; a variance (units squared)
    cannot be a fraction of a range (units), so we read it as the standard deviation.

    All randomness comes from the ``rng`` passed to :meth:`__call__` (the env's
    ``np_random``), so a seeded env is reproducible.
    """

    def __init__(
        self,
        low: np.ndarray,
        high: np.ndarray,
        noise: float = 0.0,
        dropout: float = 0.0,
        frozen: np.ndarray | None = None,
        periodic: np.ndarray | None = None,
        span: np.ndarray | None = None,
    ) -> None:
        if not (math.isfinite(noise) and noise >= 0.0):
            raise ValueError(f"obs_noise must be a finite fraction >= 0, got {noise!r}")
        if not (0.0 <= dropout < 1.0):
            raise ValueError(f"obs_dropout must be a probability in [0, 1), got {dropout!r}")
        self.low = np.asarray(low, dtype=np.float64)
        self.high = np.asarray(high, dtype=np.float64)
        if self.low.shape != self.high.shape or np.any(self.low >= self.high):
            raise ValueError("sensor ranges need low < high elementwise and equal shapes")
        self.noise = float(noise)
        self.dropout = float(dropout)
        self.frozen = self._mask("frozen", frozen)
        self.periodic = self._mask("periodic", periodic)
        span = self.high - self.low if span is None else np.asarray(span, dtype=np.float64)
        if span.shape != self.low.shape or not (np.isfinite(span).all() and (span > 0).all()):
            raise ValueError(f"noise span must be finite and > 0 with shape {self.low.shape}")
        self.span = span
        self._std = self.noise * span
        self._no_draws = np.zeros(self.low.shape)

    def _mask(self, name: str, mask: np.ndarray | None) -> np.ndarray:
        out = np.zeros(self.low.shape, dtype=bool) if mask is None else np.asarray(mask, bool)
        if out.shape != self.low.shape:
            raise ValueError(f"{name} mask has shape {out.shape}, expected {self.low.shape}")
        return out

    def __call__(
        self, clean: np.ndarray, previous: np.ndarray | None, rng: np.random.Generator
    ) -> np.ndarray:
        """Corrupt a clean reading; ``previous`` is the last returned observation or None."""
        obs = np.asarray(clean, dtype=np.float64)
        if self.noise > 0.0:
            obs = obs + self._std * rng.standard_normal(obs.shape)
            if self.periodic.any():
                lo, span = self.low[self.periodic], (self.high - self.low)[self.periodic]
                obs[self.periodic] = lo + np.mod(obs[self.periodic] - lo, span)
        obs = np.clip(obs, self.low, self.high)
        if previous is None:
            return obs
        if self.dropout > 0.0 and rng.random() < self.dropout:
            return np.array(previous, dtype=np.float64)
        obs[self.frozen] = previous[self.frozen]
        return obs

    def fast(
        self, clean: np.ndarray, previous: np.ndarray | None, rng: np.random.Generator
    ) -> np.ndarray:
        """:meth:`__call__` for a flat float64 ``clean`` reading, compiled
        (:func:`envs.superball.sensor_kernel.corrupt`): the same result to round-off from the
        same draws of ``rng``, taken in the same order."""
        draws = rng.standard_normal(clean.shape) if self.noise > 0.0 else self._no_draws
        if previous is not None and self.dropout > 0.0 and rng.random() < self.dropout:
            return np.array(previous, dtype=np.float64)
        out = np.empty(clean.shape)
        has_previous = previous is not None
        sensor_kernel.corrupt(clean, draws, self._std, self.low, self.high, self.periodic,
                              self.frozen, previous if has_previous else clean, has_previous,
                              out)
        return out

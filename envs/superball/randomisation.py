"""Domain randomisation: every reset draws the robot's parameters from ranges (ours; the
paper trained on one robot).

A policy trained on one simulated robot meets a different one on the hardware (Sec. V.D: its
cables, motors and their dynamics differ from NTRT's).  With
``SuperBallEnv(domain_randomisation=...)`` each reset that starts an episode (not one that
restores a snapshot) draws, uniformly and independently, each randomised parameter from its
range, using the env's ``np_random`` after the ring face; a seeded reset therefore draws the
same robot again.  :data:`DEFAULT_RANGES` are ranges around the training robot
(:data:`~envs.superball.params.NORMAL`) wide enough to hold the hardware's figures
(:data:`~envs.superball.params.HARDWARE`); each has its reason beside it.  Ranges are
absolute values: a randomised parameter replaces the scenario robot's, the others keep it.

What is drawn and what is not:

* The rods' length and radius stay the scenario robot's: they are measured, and the
  sensor ranges and the safe-action set depend on them.
* The safe-action projection keeps the scenario's safe set (the training robot's, under
  training conditions: the controller only knows the model it was designed on), so a draw
  never builds a new set.
* ``command_latency`` and ``command_loss`` may be given ranges but are not randomised by
  default: MDGPS's local controllers and dynamics fits act on the 96-D state, which does not
  carry the commands still in flight, so latency and lost commands break the Markov state
  they assume.  ``accel_filter`` acts on the observation alone (the global policy's input)
  and is randomised.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from envs.superball import geometry
from envs.superball.params import HARDWARE, NORMAL, SuperBallParams


@dataclass(frozen=True)
class _Domain:
    """What values a parameter may take: ``low`` (inclusive unless ``low_open``) up to
    ``high`` (exclusive when ``high_open``), integers only if ``integer``."""

    unit: str
    low: float
    low_open: bool = False
    high: float = math.inf
    high_open: bool = True
    integer: bool = False

    def describe(self) -> str:
        lo = f"> {self.low}" if self.low_open else f">= {self.low}"
        hi = "" if math.isinf(self.high) else (f" and < {self.high}" if self.high_open
                                                else f" and <= {self.high}")
        kind = "an integer" if self.integer else "a finite number"
        return f"{kind} {lo}{hi}" + (f" ({self.unit})" if self.unit else "")

    def holds(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        if self.integer and value != int(value):
            return False
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and below


#: The parameters that can be randomised and the values each may take.  Robot parameters are
#: fields of :class:`~envs.superball.params.SuperBallParams` (``rod_mass`` in kg per rod sets
#: ``rod_density``); ``obs_noise`` and ``obs_dropout`` are the scenario's sensor model.
DOMAINS: dict[str, _Domain] = {
    "rod_mass": _Domain("kg", 0.0, low_open=True),
    "passive_stiffness": _Domain("N/m", 0.0, low_open=True),
    "actuated_stiffness": _Domain("N/m", 0.0, low_open=True),
    "cable_damping": _Domain("N*s/m", 0.0),
    "cable_speed": _Domain("m/s", 0.0, low_open=True),
    "motor_lag": _Domain("s", 0.0),
    "rod_friction": _Domain("", 0.0),
    "end_cap_mass_fraction": _Domain("fraction of the rod's mass", 0.0, high=1.0,
                                     high_open=False),
    "accel_filter": _Domain("s", 0.0),
    "routing_friction": _Domain("N", 0.0),
    "command_latency": _Domain("control steps", 0.0, integer=True),
    "command_loss": _Domain("probability", 0.0, high=1.0),
    "obs_noise": _Domain("fraction of the nominal span", 0.0),
    "obs_dropout": _Domain("probability", 0.0, high=1.0),
    "end_cap_failure": _Domain("probability", 0.0, high=1.0, high_open=False),
}
SENSOR_PARAMETERS = ("obs_noise", "obs_dropout")
#: Not a parameter of the robot but of the episode: with the drawn probability one end cap,
#: drawn uniformly, fails for the episode (its sensors frozen, its motor holding its reset
#: angle, as the ``end_cap_failure`` scenario fails end cap 0).  Off in
#: :data:`DEFAULT_RANGES`; ``{"end_cap_failure": [0.5, 0.5]}`` trains with a failed end cap
#: in about half the episodes.  Ours: the paper trained without failures, and its limited
#: policy still rolled 89 % of its distance with one; ours stops (README, "End-cap failure").
FAILURE_PARAMETER = "end_cap_failure"

#: The default ranges (low, high), each around the training robot and holding the hardware's
#: value (NORMAL -> HARDWARE in brackets).
DEFAULT_RANGES: dict[str, tuple[float, float]] = {
    # 0.8-1.5 x the training rod (2.58 -> 3.5 kg: the hardware weighs 21 kg)
    "rod_mass": (0.8 * NORMAL.rod_mass, 1.5 * NORMAL.rod_mass),
    # +-10 % (998.25 -> 998 N/m): cables of one batch differ, and the hardware's cable routing
    # adds friction and hysteresis to their springs (Sec. V.D)
    "passive_stiffness": (0.9 * NORMAL.passive_stiffness, 1.1 * NORMAL.passive_stiffness),
    # the hardware's 2,850-3,150 N/m with 5 % to spare each side (3,152 -> 2,850 N/m)
    "actuated_stiffness": (0.95 * HARDWARE.actuated_stiffness, 1.05 * 3150.0),
    # from below the hardware's to above NTRT's (200 -> 70 N*s/m)
    "cable_damping": (50.0, 220.0),
    # 0.75-1.5 x the training motors (0.2 -> 0.26 m/s)
    "cable_speed": (0.75 * NORMAL.cable_speed, 1.5 * NORMAL.cable_speed),
    # from none to 1.5 x the stand-in's (0 -> 0.2 s)
    "motor_lag": (0.0, 1.5 * HARDWARE.motor_lag),
    # effective rod-ground friction 0.35-0.65 about NTRT's 0.5 (Bullet multiplies the rod's
    # coefficient, 0.99, by the ground's, 0.505); the hardware's on its test floor is not known
    "rod_friction": (0.7, 1.3),
    # from none to 1.5 x the stand-in's (0 -> 0.1 s)
    "accel_filter": (0.0, 1.5 * HARDWARE.accel_filter),
    # the paper's training level of 10 % (Table I tests 0 and 20 %; 0.1 -> 0.1)
    "obs_noise": (0.05, 0.2),
    "obs_dropout": (0.05, 0.2),
}


def _check_range(name: str, value: Any) -> tuple[float, float]:
    """``value`` as a valid (low, high) range of parameter ``name``, or a ValueError that
    names both."""
    if name not in DOMAINS:
        raise ValueError(f"unknown domain_randomisation parameter {name!r}; valid: "
                         f"{', '.join(DOMAINS)}")
    where = f"domain_randomisation[{name!r}] = {value!r}"
    if (isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2
            or not all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in value)):
        raise ValueError(f"{where}: a range must be two numbers [low, high]")
    low, high = float(value[0]), float(value[1])
    domain = DOMAINS[name]
    for label, v in (("low", low), ("high", high)):
        if not domain.holds(v):
            raise ValueError(f"{where}: {label} {v!r} is invalid; {name} must be "
                             f"{domain.describe()}")
    if low > high:
        raise ValueError(f"{where}: low {low!r} is above high {high!r}")
    return low, high


@dataclass(frozen=True)
class RobotDraw:
    """One reset's robot: its parameters and the sensor model's noise and dropout."""

    params: SuperBallParams
    obs_noise: float
    obs_dropout: float
    failed_end_cap: int | None = None


@dataclass(frozen=True)
class DomainRandomisation:
    """The validated ranges (``(name, low, high)`` in :data:`DOMAINS` order) a reset draws
    from; build with :meth:`from_option`."""

    ranges: tuple[tuple[str, float, float], ...]

    @classmethod
    def from_option(
        cls, option: bool | Mapping[str, Any] | None
    ) -> DomainRandomisation | None:
        """The env option: ``None``/``False`` (off), ``True`` (:data:`DEFAULT_RANGES`) or a
        mapping of parameter names to ``[low, high]`` (exactly those are randomised; a range
        with ``low == high`` fixes the parameter at that value)."""
        if option is None or option is False:
            return None
        if option is True:
            option = DEFAULT_RANGES
        if not isinstance(option, Mapping):
            raise ValueError("domain_randomisation must be True, False, None or a mapping of "
                             f"parameter names to [low, high], got {option!r}")
        if not option:
            raise ValueError("domain_randomisation is an empty mapping: give at least one "
                             "range, or False to turn it off")
        checked = {str(name): _check_range(str(name), value) for name, value in option.items()}
        return cls(tuple((n, *checked[n]) for n in DOMAINS if n in checked))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n for n, _, _ in self.ranges)

    def draw(self, base: SuperBallParams, obs_noise: float, obs_dropout: float,
             rng: np.random.Generator, failed_end_cap: int | None = None) -> RobotDraw:
        """One robot: each randomised parameter drawn uniformly from its range (integers
        uniformly among the integers in it), in :data:`DOMAINS` order, the rest as ``base``
        and the given sensor levels and failed end cap have them.  With
        :data:`FAILURE_PARAMETER` randomised, a failed end cap (or none) is drawn after the
        parameters and replaces ``failed_end_cap``."""
        values: dict[str, float] = {}
        for name, low, high in self.ranges:
            if DOMAINS[name].integer:
                values[name] = int(rng.integers(int(low), int(high) + 1))
            else:
                values[name] = float(rng.uniform(low, high))
        if FAILURE_PARAMETER in values:
            fails = rng.uniform() < values.pop(FAILURE_PARAMETER)
            cap = int(rng.integers(geometry.N_NODES))
            failed_end_cap = cap if fails else None
        sensors = {k: values.pop(k) for k in SENSOR_PARAMETERS if k in values}
        if "rod_mass" in values:
            volume = math.pi * base.rod_radius**2 * base.rod_length
            values["rod_density"] = values.pop("rod_mass") / volume
        return RobotDraw(base.replace(**values), sensors.get("obs_noise", obs_noise),
                         sensors.get("obs_dropout", obs_dropout), failed_end_cap)

    def to_dict(self) -> dict[str, list[float]]:
        """The ranges as a plain mapping (what :meth:`from_option` takes)."""
        return {n: [lo, hi] for n, lo, hi in self.ranges}

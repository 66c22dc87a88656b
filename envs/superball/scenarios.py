"""Test conditions of SUPERball: the rows of the paper's Table I as named presets.

A :class:`Scenario` bundles terrain, gravity, robot variant, a failed end cap and the
sensor-noise level.  ``normal`` is the training condition (flat ground, 1 g, 10 % Gaussian
noise and 10 % dropout, Sec. V.B and appendix A); every other preset changes one thing.

The paper's "added noise" of 0 % / 20 % covers both parts of its noise model (Gaussian
noise and dropped readings), so ``noise_0`` and ``noise_20`` set both.  The paper does not
say which end cap failed; ``end_cap_failure`` fails end cap 0 (NTRT node 1), whose motor
drives cable 1-11 of a fully actuated face, so no ring face loses its rolling cable.

``hardware`` is not a row of Table I but the stand-in for the paper's real-robot trial
(Sec. V.D): the :data:`~envs.superball.params.HARDWARE` robot (the hardware's own figures,
lagging motors, late and lost commands, filtered accelerometers) under the paper's sensor
model, whose 10 % dropout is its model of lost packets.  Its safe-action set is the training
robot's (``safe_set_robot="normal"``): the controller deployed on the hardware knows only
the model it was designed on, so the stand-in does not build a set of its own (a cold build
takes minutes), and the projection it applies is the one the training robot gets.
``lagged`` is the training robot with only the stand-in's effects that a simulator leaves out
(:data:`~envs.superball.params.LAGGED`), on the same safe set.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass

from envs.superball.geometry import N_NODES
from envs.superball.params import ROBOTS

TERRAINS = ("flat", "hilly", "uphill", "downhill")

#: Training condition's noise: Gaussian std as a fraction of each sensor's range.
TRAINING_NOISE = 0.1
#: Training condition's probability that an observation is dropped.
TRAINING_DROPOUT = 0.1
#: End cap failed in the ``end_cap_failure`` preset (see the module docstring).
DEFAULT_FAILED_END_CAP = 0


@dataclass(frozen=True)
class Scenario:
    """One test condition; validated on construction."""

    terrain: str = "flat"
    gravity_scale: float = 1.0
    robot: str = "normal"
    failed_end_cap: int | None = None
    obs_noise: float = TRAINING_NOISE
    obs_dropout: float = TRAINING_DROPOUT
    #: the robot whose safe-action set the projection uses (None: ``robot`` itself)
    safe_set_robot: str | None = None

    def __post_init__(self) -> None:
        if self.terrain not in TERRAINS:
            raise ValueError(
                f"unknown terrain {self.terrain!r}; valid terrains: {', '.join(TERRAINS)}"
            )
        if not (
            isinstance(self.gravity_scale, numbers.Real)
            and not isinstance(self.gravity_scale, bool)
            and math.isfinite(self.gravity_scale)
            and self.gravity_scale > 0.0
        ):
            raise ValueError(
                f"gravity_scale must be a finite number > 0, got {self.gravity_scale!r}"
            )
        if self.robot not in ROBOTS:
            raise ValueError(f"unknown robot {self.robot!r}; valid robots: {', '.join(ROBOTS)}")
        if self.safe_set_robot is not None and self.safe_set_robot not in ROBOTS:
            raise ValueError(f"unknown safe_set_robot {self.safe_set_robot!r}; valid robots: "
                             f"{', '.join(ROBOTS)}")
        cap = self.failed_end_cap
        if cap is not None and not (
            isinstance(cap, numbers.Integral) and not isinstance(cap, bool) and 0 <= cap < N_NODES
        ):
            raise ValueError(
                f"failed_end_cap must be None or an integer in 0..{N_NODES - 1}, got {cap!r}"
            )
        if not (
            isinstance(self.obs_noise, numbers.Real)
            and not isinstance(self.obs_noise, bool)
            and math.isfinite(self.obs_noise)
            and self.obs_noise >= 0.0
        ):
            raise ValueError(f"obs_noise must be a finite fraction >= 0, got {self.obs_noise!r}")
        if not (
            isinstance(self.obs_dropout, numbers.Real)
            and not isinstance(self.obs_dropout, bool)
            and 0.0 <= self.obs_dropout < 1.0
        ):
            raise ValueError(
                f"obs_dropout must be a probability in [0, 1), got {self.obs_dropout!r}"
            )


_NORMAL = Scenario()

#: The rows of Table I.
PRESETS: dict[str, Scenario] = {
    "normal": _NORMAL,
    "hilly": dataclasses.replace(_NORMAL, terrain="hilly"),
    "uphill": dataclasses.replace(_NORMAL, terrain="uphill"),
    "downhill": dataclasses.replace(_NORMAL, terrain="downhill"),
    "gravity_10": dataclasses.replace(_NORMAL, gravity_scale=0.1),
    "gravity_50": dataclasses.replace(_NORMAL, gravity_scale=0.5),
    "gravity_200": dataclasses.replace(_NORMAL, gravity_scale=2.0),
    "heavy": dataclasses.replace(_NORMAL, robot="heavy"),
    "end_cap_failure": dataclasses.replace(_NORMAL, failed_end_cap=DEFAULT_FAILED_END_CAP),
    "noise_0": dataclasses.replace(_NORMAL, obs_noise=0.0, obs_dropout=0.0),
    "noise_20": dataclasses.replace(_NORMAL, obs_noise=0.2, obs_dropout=0.2),
}

#: Test conditions beyond Table I: the hardware stand-in, and the training robot with only
#: the stand-in's lag, latency, lost commands and filter (module doc).
EXTRA_PRESETS: dict[str, Scenario] = {
    "hardware": dataclasses.replace(_NORMAL, robot="hardware", safe_set_robot="normal"),
    "lagged": dataclasses.replace(_NORMAL, robot="lagged", safe_set_robot="normal"),
}
#: Every preset ``make_scenario`` knows: Table I's rows, then the extra ones.
ALL_PRESETS: dict[str, Scenario] = {**PRESETS, **EXTRA_PRESETS}

_FIELDS = tuple(f.name for f in dataclasses.fields(Scenario))


def make_scenario(name: str = "normal", **overrides: object) -> Scenario:
    """The preset ``name`` with the given fields replaced (``None`` values are ignored)."""
    if name not in ALL_PRESETS:
        raise ValueError(f"unknown scenario {name!r}; valid scenarios: {', '.join(ALL_PRESETS)}")
    unknown = sorted(set(overrides) - set(_FIELDS))
    if unknown:
        raise ValueError(f"unknown scenario fields {unknown}; valid fields: {', '.join(_FIELDS)}")
    changes = {k: v for k, v in overrides.items() if v is not None}
    return dataclasses.replace(ALL_PRESETS[name], **changes)

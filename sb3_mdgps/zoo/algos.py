"""The algorithms the runner knows, and what each supports.

To add one, add an :class:`AlgoInfo` to :func:`algorithms` (any SB3 ``BaseAlgorithm``
subclass works: the runner only calls its constructor, ``learn``, ``save`` and ``load``).
"""

from __future__ import annotations

import inspect
import math
import numbers
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv

#: Constructor arguments the runner sets itself; a config must not set them.
RUNNER_ARGS = frozenset(
    {"policy", "env", "n_envs", "tensorboard_log", "verbose", "seed", "device",
     "_init_setup_model"}
)


#: A value check: None if the value is fine, else what it must be ("a number in (0, 1]").
Check = Callable[[Any], str | None]


def real(low: float = -math.inf, high: float = math.inf, *, low_open: bool = False,
         high_open: bool = False, none: bool = False) -> Check:
    """A finite real number in the interval (``none``: or None)."""
    if math.isinf(high):
        what = f"a finite number {'>' if low_open else '>='} {low:g}"
    else:
        left, right = "(" if low_open else "[", ")" if high_open else "]"
        what = f"a finite number in {left}{low:g}, {high:g}{right}"
    what += " or None" if none else ""

    def check(value: Any) -> str | None:
        if value is None and none:
            return None
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            return what
        v = float(value)
        inside = (v > low if low_open else v >= low) and (v < high if high_open else v <= high)
        return None if math.isfinite(v) and inside else what

    return check


def integer(low: int, *, none: bool = False) -> Check:
    """An integer >= ``low`` (YAML's whole floats such as ``1e6`` count)."""
    what = f"an integer >= {low}" + (" or None" if none else "")

    def check(value: Any) -> str | None:
        if value is None and none:
            return None
        if isinstance(value, float) and math.isfinite(value) and value.is_integer():
            value = int(value)
        ok = not isinstance(value, bool) and isinstance(value, numbers.Integral) and value >= low
        return None if ok else what

    return check


def flag(value: Any) -> str | None:
    """True or False."""
    return None if isinstance(value, bool) else "True or False"


def _sac_ent_coef(value: Any) -> str | None:
    if isinstance(value, str):
        if value == "auto":
            return None
        if value.startswith("auto_"):
            return real(0.0, low_open=True)(_float_or_none(value[5:]))
        return "'auto', 'auto_<initial value>' or a finite number >= 0"
    return real(0.0)(value)


def _float_or_none(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


_UNIT = real(0.0, 1.0, low_open=True)
#: What the runner checks of PPO's and SAC's values because SB3 does not (a negative buffer,
#: a discount outside (0, 1], NaN or infinite rates and schedules).  Schedule keys
#: (``"lin_<x>"``) are checked on their start value x.
PPO_CHECKS: dict[str, Check] = {
    "learning_rate": real(0.0, low_open=True), "n_steps": integer(1),
    "batch_size": integer(1), "n_epochs": integer(1), "gamma": _UNIT,
    "gae_lambda": real(0.0, 1.0), "clip_range": real(0.0, low_open=True),
    "clip_range_vf": real(0.0, low_open=True, none=True), "normalize_advantage": flag,
    "ent_coef": real(0.0), "vf_coef": real(0.0), "max_grad_norm": real(0.0, low_open=True),
    "use_sde": flag, "sde_sample_freq": integer(-1),
    "target_kl": real(0.0, low_open=True, none=True), "stats_window_size": integer(1),
}
SAC_CHECKS: dict[str, Check] = {
    "learning_rate": real(0.0, low_open=True), "buffer_size": integer(1),
    "learning_starts": integer(0), "batch_size": integer(1), "tau": _UNIT, "gamma": _UNIT,
    "gradient_steps": integer(-1), "ent_coef": _sac_ent_coef,
    "target_update_interval": integer(1), "use_sde": flag, "sde_sample_freq": integer(-1),
    "use_sde_at_warmup": flag, "optimize_memory_usage": flag, "stats_window_size": integer(1),
}


@dataclass(frozen=True)
class AlgoInfo:
    """An algorithm class with the runner-relevant facts about it.

    :param cls: the ``BaseAlgorithm`` subclass.
    :param multi_env: whether it trains on several envs at once (``n_envs > 1``).
    :param normalize: whether ``VecNormalize`` may wrap its env (MDGPS samples through the
        gymnasium env itself and reads the full state from ``info``, so it may not).
    :param replay_buffer: whether checkpoints include the replay buffer (off-policy).
    :param worker_vec_env: the VecEnv of ``n_envs > 1`` (and of ``--vec-env subproc``) when
        the algorithm needs its own (MDGPS: :class:`~sb3_mdgps.mdgps.workers.MDGPSVecEnv`,
        whose workers also run its samples, fits and C-steps); None: ``--vec-env`` decides.
    :param checks: the runner's checks of hyperparameters the algorithm does not check
        itself (MDGPS checks all of its own).
    """

    cls: type[BaseAlgorithm]
    multi_env: bool = True
    normalize: bool = True
    replay_buffer: bool = False
    worker_vec_env: type[VecEnv] | None = None
    checks: Mapping[str, Check] = field(default_factory=dict)

    @property
    def hyperparameters(self) -> frozenset[str]:
        """Constructor arguments a config may set."""
        params = inspect.signature(self.cls.__init__).parameters
        return frozenset(params) - RUNNER_ARGS - {"self"}

    def first_update(self, algo_kwargs: Mapping[str, Any], n_envs: int = 1) -> int:
        """Env steps collected before the first gradient step: an off-policy algorithm's
        ``learning_starts``, an on-policy one's first rollout (``n_steps * n_envs``), 0 for
        any other (MDGPS updates at the end of each iteration it evaluates after)."""
        params = inspect.signature(self.cls.__init__).parameters
        for key, scale in (("learning_starts", 1), ("n_steps", n_envs)):
            if key in params:
                value = algo_kwargs.get(key, params[key].default)
                return int(value) * scale if isinstance(value, numbers.Real) else 0
        return 0


@lru_cache(maxsize=1)
def algorithms() -> dict[str, AlgoInfo]:
    """Algorithms by their command-line name."""
    from stable_baselines3 import PPO, SAC

    from sb3_mdgps.mdgps import MDGPS
    from sb3_mdgps.mdgps.workers import MDGPSVecEnv

    return {
        "mdgps": AlgoInfo(MDGPS, normalize=False, worker_vec_env=MDGPSVecEnv),
        "ppo": AlgoInfo(PPO, checks=PPO_CHECKS),
        "sac": AlgoInfo(SAC, replay_buffer=True, checks=SAC_CHECKS),
    }


def get_algo(name: str) -> AlgoInfo:
    """The :class:`AlgoInfo` of ``name``, with a clear error for an unknown one."""
    algos = algorithms()
    if name not in algos:
        raise ValueError(f"unknown algo {name!r}; valid algos: {', '.join(sorted(algos))}")
    return algos[name]

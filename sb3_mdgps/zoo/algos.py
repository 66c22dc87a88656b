"""The algorithms the runner knows, and what each supports.

To add one, add an :class:`AlgoInfo` to :func:`algorithms` (any SB3 ``BaseAlgorithm``
subclass works: the runner only calls its constructor, ``learn``, ``save`` and ``load``).
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from functools import lru_cache

from stable_baselines3.common.base_class import BaseAlgorithm

#: Constructor arguments the runner sets itself; a config must not set them.
RUNNER_ARGS = frozenset(
    {"policy", "env", "tensorboard_log", "verbose", "seed", "device", "_init_setup_model"}
)


@dataclass(frozen=True)
class AlgoInfo:
    """An algorithm class with the runner-relevant facts about it.

    :param cls: the ``BaseAlgorithm`` subclass.
    :param multi_env: whether it trains on several envs at once (``n_envs > 1``).
    :param normalize: whether ``VecNormalize`` may wrap its env (MDGPS samples through the
        gymnasium env itself and reads the full state from ``info``, so it may not).
    :param replay_buffer: whether checkpoints include the replay buffer (off-policy).
    """

    cls: type[BaseAlgorithm]
    multi_env: bool = True
    normalize: bool = True
    replay_buffer: bool = False

    @property
    def hyperparameters(self) -> frozenset[str]:
        """Constructor arguments a config may set."""
        params = inspect.signature(self.cls.__init__).parameters
        return frozenset(params) - RUNNER_ARGS - {"self"}


@lru_cache(maxsize=1)
def algorithms() -> dict[str, AlgoInfo]:
    """Algorithms by their command-line name."""
    from stable_baselines3 import PPO, SAC

    from sb3_mdgps.mdgps import MDGPS

    return {
        "mdgps": AlgoInfo(MDGPS, multi_env=False, normalize=False),
        "ppo": AlgoInfo(PPO),
        "sac": AlgoInfo(SAC, replay_buffer=True),
    }


def get_algo(name: str) -> AlgoInfo:
    """The :class:`AlgoInfo` of ``name``, with a clear error for an unknown one."""
    algos = algorithms()
    if name not in algos:
        raise ValueError(f"unknown algo {name!r}; valid algos: {', '.join(sorted(algos))}")
    return algos[name]

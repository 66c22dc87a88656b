"""rl-baselines3-zoo's own ``train``, with MDGPS in its algorithm table.

rl-baselines3-zoo has no plugin entry point for algorithms: this launcher adds ``mdgps`` to
``rl_zoo3.utils.ALGOS`` and runs ``rl_zoo3.train`` with every one of its options::

    python -m sb3_mdgps.zoo.rl_zoo3_train --algo mdgps --env SuperBall-v0 \\
        --conf-file zoo_configs/mdgps.yml -f logs

PPO and SAC need no launcher (``python -m rl_zoo3.train --algo ppo --env SuperBall-v0
--gym-packages sb3_mdgps --conf-file zoo_configs/ppo.yml``).  Importing sb3_mdgps registers
SuperBall-v0 and the toy envs in this process; with ``--vec-env subproc`` pass
``--gym-packages sb3_mdgps`` too, so that the worker processes register them.  rl_zoo3's
evaluations measure the episode return, not the harness's distance, and its ``-optimize`` has
no MDGPS sampler: tune MDGPS with ``python -m sb3_mdgps.zoo train --algo mdgps -optimize``.
"""

from __future__ import annotations

import sys


def register_mdgps() -> None:
    """Add MDGPS to rl_zoo3's algorithm table (as ``mdgps``)."""
    from rl_zoo3.utils import ALGOS

    from sb3_mdgps.mdgps import MDGPS

    ALGOS.setdefault("mdgps", MDGPS)


def main(argv: list[str] | None = None) -> int:
    try:
        import rl_zoo3  # noqa: F401
    except ImportError:
        print("error: this launcher runs rl-baselines3-zoo: pip install rl_zoo3",
              file=sys.stderr)
        return 2
    register_mdgps()
    from rl_zoo3.train import train

    if argv is not None:
        sys.argv = [sys.argv[0], *argv]
    train()
    return 0


if __name__ == "__main__":
    sys.exit(main())

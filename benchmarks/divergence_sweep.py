"""Does any trial blow up?  The hand-engineered gait and random actions on every Table I
scenario, 20 trials of 60 s each (the harness's trials: faces in turn, seeded).

A trial diverges when its centre of mass moves faster than the harness's bound between two
control steps (``sb3_mdgps.evaluation.harness.MAX_COM_SPEED``).  Random actions are uniform in
[-1, 1], a fresh draw every control step, through the env as registered (safe actions on).

Run: ``python benchmarks/divergence_sweep.py [--trials 20] [--seconds 60] [--workers 2]``.
Writes ``benchmarks/results/divergence_sweep.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
import json
import time
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import numpy as np

import envs  # noqa: F401  (registers SuperBall-v0)
from envs.superball.env import CONTROL_DT
from envs.superball.scenarios import PRESETS
from sb3_mdgps.agents import PunctuatedRollingAgent
from sb3_mdgps.evaluation.harness import run_trial

RESULTS = Path(__file__).parent / "results"


class RandomAgent:
    """Uniform random actions in [-1, 1], a new draw every step, from its own seed."""

    def __init__(self, seed: int) -> None:
        self.env_kwargs: dict[str, Any] = {}
        self._rng = np.random.default_rng(seed)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        n = 1 if np.ndim(observation) == 1 else len(observation)
        actions = self._rng.uniform(-1.0, 1.0, (n, 12)).astype(np.float32)
        return (actions[0] if np.ndim(observation) == 1 else actions), state


def _trial(job: tuple[str, str, int, float]) -> dict:
    name, scenario, trial, seconds = job
    agent = PunctuatedRollingAgent() if name == "hand_engineered" else RandomAgent(trial)
    res = run_trial(agent, scenario, trial, seconds, seed=0, agent_name=name)
    speeds = np.linalg.norm(np.diff(res.com_path, axis=0), axis=1) / CONTROL_DT
    return {"agent": name, "scenario": scenario, "trial": trial, "face": res.face,
            "distance": res.distance, "max_tension": res.max_tension,
            "max_com_speed": float(speeds.max()), "diverged": res.diverged}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=20)
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args()
    t0 = time.perf_counter()
    jobs = [(a, s, i, args.seconds) for a in ("hand_engineered", "random") for s in PRESETS
            for i in range(args.trials)]
    with Pool(args.workers) as pool:
        rows = pool.map(_trial, jobs, chunksize=1)
    lines = ["# Divergence sweep (benchmarks/divergence_sweep.py)", "",
             f"{args.trials} trials of {args.seconds:.0f} s per cell.", "",
             "| agent | scenario | diverged | mean distance m | max tension N | "
             "max COM speed m/s |", "|---|---|---:|---:|---:|---:|"]
    for a in ("hand_engineered", "random"):
        for s in PRESETS:
            cell = [r for r in rows if r["agent"] == a and r["scenario"] == s]
            lines.append(f"| {a} | {s} | {sum(r['diverged'] for r in cell)} | "
                         f"{np.mean([r['distance'] for r in cell]):.2f} | "
                         f"{max(r['max_tension'] for r in cell):.0f} | "
                         f"{max(r['max_com_speed'] for r in cell):.2f} |")
    wall = time.perf_counter() - t0
    lines += ["", f"Wall time {wall:.0f} s with {args.workers} workers."]
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "divergence_sweep.json").write_text(json.dumps(
        {"trials": args.trials, "seconds": args.seconds, "rows": rows, "wall_s": wall},
        indent=2) + "\n")
    (RESULTS / "divergence_sweep.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()

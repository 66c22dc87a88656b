"""Env steps per second of ``zoo train`` at 1 and 2 torch/BLAS threads (the ``--threads``
default of ``train`` and ``evaluate`` is the faster one).

SAC and PPO with SuperBall-v0's ``quick`` entries, through the runner itself
(:func:`sb3_mdgps.zoo.train.train` with ``threads``), each run stopped after ``--seconds`` of
training or its step budget; SAC learns from step 200 so that most of a run is gradient
steps.  The runs alternate between thread counts and repeat ``--repeats`` times; the
figures are medians of env steps per wall-clock second and per CPU second of this process
(all its threads).  Writes benchmarks/results/threads.json.

    python benchmarks/bench_threads.py [--repeats 2] [--seconds 40]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback

from sb3_mdgps.zoo.train import TrainOptions, train

OUT = Path(__file__).resolve().parent / "results" / "threads.json"
RUNS = {
    "sac": {"n_timesteps": 3000, "hyperparams": {"learning_starts": 200}},
    "ppo": {"n_timesteps": 4000, "hyperparams": {}},
}


class StopAfter(BaseCallback):
    """Ends training after ``seconds`` of it and records the steps and times."""

    def __init__(self, seconds: float) -> None:
        super().__init__()
        self.seconds = seconds

    def _on_training_start(self) -> None:
        self.wall0, self.cpu0 = time.perf_counter(), time.process_time()

    def _on_step(self) -> bool:
        self.steps = self.num_timesteps
        self.wall = time.perf_counter() - self.wall0
        self.cpu = time.process_time() - self.cpu0
        return self.wall < self.seconds


def measure(algo: str, threads: int, seconds: float, folder: str) -> dict[str, float]:
    run = RUNS[algo]
    stop = StopAfter(seconds)
    train(TrainOptions(algo=algo, env="SuperBall-v0", variant="quick",
                       n_timesteps=run["n_timesteps"], hyperparams=dict(run["hyperparams"]),
                       log_folder=folder, save_freq=0, verbose=0, threads=threads),
          extra_callbacks=[stop])
    return {"steps": stop.steps, "wall_s": stop.wall, "cpu_s": stop.cpu,
            "steps_per_s": stop.steps / stop.wall, "steps_per_cpu_s": stop.steps / stop.cpu}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--seconds", type=float, default=40.0)
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    args = p.parse_args()
    runs: dict[str, dict[int, list[dict[str, float]]]] = {
        algo: {t: [] for t in args.threads} for algo in RUNS
    }
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(args.repeats):
            for algo in RUNS:
                for threads in args.threads:
                    r = measure(algo, threads, args.seconds, folder)
                    runs[algo][threads].append(r)
                    print(f"{algo} threads={threads}: {r['steps']} steps in {r['wall_s']:.1f} s "
                          f"({r['steps_per_s']:.1f}/s, {r['steps_per_cpu_s']:.1f}/CPU-s)",
                          flush=True)
    summary = {
        algo: {
            str(t): {
                "steps_per_s": statistics.median(r["steps_per_s"] for r in rs),
                "steps_per_cpu_s": statistics.median(r["steps_per_cpu_s"] for r in rs),
            }
            for t, rs in per.items()
        }
        for algo, per in runs.items()
    }
    fastest = {algo: max(per, key=lambda t: per[t]["steps_per_s"]) for algo, per in summary.items()}
    record = {
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs (shared with other work)",
        "command": "python benchmarks/bench_threads.py "
        f"--repeats {args.repeats} --seconds {args.seconds:g}",
        "summary": summary,
        "fastest_threads": fastest,
        "runs": {algo: {str(t): rs for t, rs in per.items()} for algo, per in runs.items()},
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(record, indent=2) + "\n")
    for algo, per in summary.items():
        print(algo, {t: round(v["steps_per_s"], 1) for t, v in per.items()}, "steps/s; fastest:",
              fastest[algo], "thread(s)")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()

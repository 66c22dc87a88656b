"""Would an averaged global policy swing less, and roll as far? (#25, SuperBall)

MDGPS's S-step retrains the network on each iteration's samples, and a 60-s SUPERball trial
is chaotic, so the training evaluations of the zoo entry move 0.6-1.5 m between consecutive
iterations (results/training/README.md).  This benchmark asks whether deploying an
exponential moving average of the network's weights over iterations (Polyak averaging, as
SWA does for supervised nets) calms that without giving up distance.  The average does not
feed back into training (sampling, linearisation and S-step use the network as trained), so
it can be measured after the fact on a run's per-iteration checkpoints:

    python -m sb3_mdgps.zoo train --algo mdgps --env SuperBall-v0 -f RUNS --eval-freq 9000 \
        --eval-trials 5 --seed 0 --threads 1 --save-freq 4500
    python benchmarks/mdgps_policy_averaging.py RUNS/mdgps/SuperBall-v0_1 --betas 0 0.5 0.75

For each beta, the weights after iteration k are ``avg_k = beta * avg_{k-1} + (1 - beta) *
theta_k`` (``avg`` starts at the first checkpoint), evaluated on the training evaluations'
trials (5 x 60 s, normal, eval seed 0) at the run's evaluation steps.  beta 0 is the network
as trained and must reproduce the run's own evaluations.npz (checked).  Reported per beta:
best and final mean distance, the median change between consecutive evaluations (whole run
and second half), and the first step at which the hand-engineered gait's 12.86 m is passed.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
import yaml
from eval_floor import median_changes  # (benchmarks/)

from sb3_mdgps.evaluation.harness import HEADING, EvalScenario, evaluate
from sb3_mdgps.run_folder.layout import RunPaths
from sb3_mdgps.zoo.agent import load_run_agent
from sb3_mdgps.zoo.curves import Curve, steps_to_reach

ROOT = Path(__file__).resolve().parents[1]
#: The hand-engineered gait's distance on the benchmark protocol's trials (results/benchmark).
GAIT_M = 12.86
#: Table I's trials (python -m sb3_mdgps.evaluation --paper --seed 100): 5 of 60 s, normal.
TABLE1_TRIALS, TABLE1_SEED = 5, 100
#: MDGPS's training horizon on SuperBall-v0 (2 segments of 5 s) and the env's control step.
HORIZON_S, CONTROL_DT_S = 10.0, 0.1


def checkpoints(run: Path) -> list[int]:
    """Env steps of the run's ``rl_model_<steps>_steps.zip`` checkpoints, ascending."""
    steps = [int(p.stem.split("_")[2]) for p in run.glob("rl_model_*_steps.zip")]
    if not steps:
        raise SystemExit(f"{run} has no checkpoints (train it with --save-freq)")
    return sorted(steps)


def first_seconds_distance(result: Any, seconds: float) -> float:
    """Mean distance along the harness's heading after the first ``seconds`` of each trial."""
    out = []
    for trial in result.trials:
        path = trial.com_path
        k = min(int(round(seconds / CONTROL_DT_S)), len(path) - 1)
        out.append(float((path[k, :2] - path[0, :2]) @ HEADING))
    return float(np.mean(out))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+", help="zoo run folders with checkpoints")
    parser.add_argument("--betas", type=float, nargs="+", default=[0.0, 0.5, 0.75])
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=0, help="the training evaluations' seed")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results"
                        / "mdgps_policy_averaging.json")
    args = parser.parse_args(argv)
    bad = [b for b in args.betas if not 0.0 <= b < 1.0]
    if bad:
        raise SystemExit(f"--betas must lie in [0, 1), got {bad}")
    scenario = EvalScenario("normal", {"scenario": "normal"})
    t0 = time.perf_counter()
    # a rerun keeps the arms already measured (same protocol) and adds what is missing
    results: dict[str, dict] = {}
    if args.out.exists():
        old = json.loads(args.out.read_text())
        if (old["trials"], old["seconds"], old["seed"]) == (args.trials, args.seconds,
                                                            args.seed):
            results = old["runs"]
    for run in args.runs:
        paths = RunPaths(run, "SuperBall-v0")
        name = f"seed_{yaml.safe_load(paths.args.read_text())['seed']}"
        logged = np.load(run / "evaluations.npz")
        eval_steps = [int(s) for s in logged["timesteps"]]
        logged_means = logged["results"].mean(axis=1)
        steps = checkpoints(run)
        thetas = {s: {k: v.detach().clone() for k, v in
                      load_run_agent(paths, s).model.policy.state_dict().items()}
                  for s in steps}
        agent = load_run_agent(paths, steps[-1])
        per_beta: dict[str, dict] = results.setdefault(name, {})
        for beta in args.betas:
            averaged = exponential_averages(thetas, steps, beta)
            row = per_beta.get(f"{beta:g}")
            if row is None or "first_10s_means_m" not in row:
                means, early, at = [], [], []
                for s in eval_steps:
                    if s not in averaged:
                        continue  # the starting policy (step 0) has no checkpoint
                    agent.model.policy.load_state_dict(averaged[s])
                    result = evaluate(agent, scenario, args.trials, args.seconds, args.seed)
                    means.append(result.mean_distance)
                    early.append(first_seconds_distance(result, HORIZON_S))
                    at.append(s)
                means_a = np.asarray(means)
                row = {"steps": at, "means_m": [round(m, 4) for m in means],
                       "first_10s_means_m": [round(m, 4) for m in early],
                       "first_10s_median_change_m": median_changes(early)[
                           "median_change_m"],
                       "best_m": float(means_a.max()), "best_at": at[int(means_a.argmax())],
                       "final_m": float(means_a[-1]),
                       "passes_gait_at": steps_to_reach(
                           Curve(name, np.asarray(at), np.zeros(len(at)), means_a[:, None]),
                           GAIT_M),
                       **median_changes(means_a)}
                if beta == 0.0:
                    ref = np.asarray([m for s, m in zip(eval_steps, logged_means, strict=True)
                                      if s in averaged])
                    row["max_abs_diff_to_logged_m"] = float(np.max(np.abs(ref - means_a)))
            if "table1_normal_best_m" not in row:
                # the best evaluation's weights on Table I's normal trials, as Table I takes
                # a run's best model
                agent.model.policy.load_state_dict(averaged[row["best_at"]])
                row["table1_normal_best_m"] = evaluate(
                    agent, scenario, TABLE1_TRIALS, 60.0, TABLE1_SEED).mean_distance
            per_beta[f"{beta:g}"] = row
            write(args.out, args, results, t0)  # after every arm: nothing lost if stopped
            print(f"{name} beta {beta:g}: best {row['best_m']:.2f} m at {row['best_at']}, "
                  f"final {row['final_m']:.2f}, median change {row['median_change_m']:.2f} "
                  f"(second half {row['median_change_second_half_m']:.2f}), gait passed at "
                  f"{row['passes_gait_at']}, best on Table I's normal trials "
                  f"{row['table1_normal_best_m']:.2f}", flush=True)
    print(f"wrote {args.out}")


def exponential_averages(thetas: dict[int, dict[str, th.Tensor]], steps: list[int],
                         beta: float) -> dict[int, dict[str, th.Tensor]]:
    """avg_k = beta * avg_(k-1) + (1 - beta) * theta_k over the checkpoints in order (from
    the first); integer buffers are taken as they are."""
    avg: dict[str, th.Tensor] | None = None
    out: dict[int, dict[str, th.Tensor]] = {}
    for s in steps:
        theta = thetas[s]
        avg = ({k: v.clone() for k, v in theta.items()} if avg is None else
               {k: (beta * avg[k] + (1 - beta) * v) if v.is_floating_point() else v
                for k, v in theta.items()})
        out[s] = avg
    return out


def write(path: Path, args: argparse.Namespace, results: dict, t0: float) -> None:
    out = {"benchmark": "deployed exponential average of the global policy's weights",
           "trials": args.trials, "seconds": args.seconds, "seed": args.seed,
           "gait_m": GAIT_M, "wall_s": time.perf_counter() - t0, "runs": results}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()

"""How much of the change between consecutive training evaluations is the evaluation itself?

A zoo run evaluates its policy every ``--eval-freq`` steps on the same trials (5 trials of
60 s, seed 0: the same faces and the same sensor-noise draws each time).  The median change
of that mean between consecutive evaluations is #25's volatility measure.  A 60-s SUPERball
trial is chaotic: a policy that changes by almost nothing can still land on another face
at some flop and end metres away.  This benchmark measures that floor on a finished model:

* ``repeat``: the model unchanged, evaluated twice on the training evaluation's trials (the
  harness is deterministic, so the two must agree to the last digit);
* ``perturbed``: each weight multiplied by (1 + eps * N(0, 1)), a fresh draw per evaluation,
  on the same trials as training (for each ``--eps``): the change a policy that did not
  learn anything shows;
* ``reseeded``: the unchanged model on other trials (eval seeds 1, 2, ...), the spread of a
  5-trial mean.

For each arm: the median absolute difference between consecutive evaluations, the same over
all pairs, and the std of the means.  Beside them, the median change of committed training
runs (``--runs``), whole run and second half.

    python benchmarks/eval_floor.py                        # mdgps_full_6 of Table I (NTRT)
    python benchmarks/eval_floor.py --agents mdgps_full_6 mdgps_limited_6 --draws 8
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

import numpy as np
import torch as th

from sb3_mdgps.evaluation.agents import discover_specs
from sb3_mdgps.evaluation.harness import EvalScenario, evaluate

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "results" / "table1_ntrt" / "models"
RUNS = {
    "mdgps_full_6": [f"results/training/ntrt_mdgps_full_6_seed_{s}" for s in range(4)],
    "mdgps_limited_6": [f"results/training/ntrt_mdgps_limited_warm_seed_{s}" for s in range(3)],
}


def change_stats(means: np.ndarray) -> dict[str, float]:
    """Median |difference| of consecutive values and of all pairs, and the std."""
    means = np.asarray(means, dtype=float)
    pairs = [abs(a - b) for a, b in itertools.combinations(means, 2)]
    return {
        "median_consecutive_change_m": float(np.median(np.abs(np.diff(means)))),
        "median_pair_change_m": float(np.median(pairs)),
        "std_m": float(np.std(means, ddof=1)),
    }


def median_changes(means: np.ndarray) -> dict[str, float]:
    """Median |difference| of consecutive evaluations, over the whole run and its second half."""
    means = np.asarray(means, dtype=float)
    half = len(means) // 2
    return {
        "median_change_m": float(np.median(np.abs(np.diff(means)))),
        "median_change_second_half_m": float(np.median(np.abs(np.diff(means[half:])))),
    }


def run_stats(folder: Path) -> dict[str, float]:
    """A committed training run's median change between consecutive evaluations."""
    means = np.load(folder / "evaluations.npz")["results"].mean(axis=1)
    return {"evaluations": int(len(means)), **median_changes(means)}


def perturb(module: th.nn.Module, original: list[th.Tensor], eps: float,
            gen: th.Generator) -> None:
    """Set every parameter to its original value times (1 + eps * N(0, 1))."""
    with th.no_grad():
        for p, p0 in zip(module.parameters(), original, strict=True):
            p.copy_(p0 * (1.0 + eps * th.randn(p0.shape, generator=gen, dtype=p0.dtype)))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", type=Path, default=MODELS)
    parser.add_argument("--agents", nargs="+", default=["mdgps_full_6"])
    parser.add_argument("--draws", type=int, default=8, help="evaluations per arm")
    parser.add_argument("--eps", type=float, nargs="+", default=[1e-6, 1e-3])
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=0, help="the training evaluations' seed")
    parser.add_argument("--out", type=Path,
                        default=ROOT / "benchmarks" / "results" / "eval_floor.json")
    args = parser.parse_args(argv)
    if args.draws < 2:
        raise SystemExit(f"--draws must be >= 2, got {args.draws}")
    specs = {s.name: s for s in discover_specs(args.models)}
    unknown = [a for a in args.agents if a not in specs]
    if unknown:
        raise SystemExit(f"unknown agents {unknown}; known: {sorted(specs)}")
    scenario = EvalScenario("normal", {"scenario": "normal"})

    def mean_distance(agent, seed: int) -> float:
        return evaluate(agent, scenario, args.trials, args.seconds, seed).mean_distance

    t0 = time.perf_counter()
    results: dict[str, dict] = {}
    for name in args.agents:
        agent = specs[name].build()
        module = getattr(agent.model, "policy", agent.model)
        original = [p.detach().clone() for p in module.parameters()]
        base = mean_distance(agent, args.seed)
        again = mean_distance(agent, args.seed)
        print(f"{name}: unchanged {base:.3f} m, again {again:.3f} m", flush=True)
        arms: dict[str, dict] = {"repeat": {"means_m": [base, again]}}
        for eps in args.eps:
            gen = th.Generator().manual_seed(0)
            means = []
            for _ in range(args.draws):
                perturb(module, original, eps, gen)
                means.append(mean_distance(agent, args.seed))
            perturb(module, original, 0.0, gen)
            arms[f"perturbed_{eps:g}"] = {"eps": eps, "means_m": means, **change_stats(means)}
            print(f"{name}: eps {eps:g}: {np.round(means, 2).tolist()}", flush=True)
        means = [base] + [mean_distance(agent, args.seed + k) for k in range(1, args.draws)]
        arms["reseeded"] = {"seeds": list(range(args.seed, args.seed + args.draws)),
                            "means_m": means, **change_stats(means)}
        print(f"{name}: reseeded: {np.round(means, 2).tolist()}", flush=True)
        runs = {Path(r).name: run_stats(ROOT / r) for r in RUNS.get(name, [])
                if (ROOT / r / "evaluations.npz").exists()}
        results[name] = {"arms": arms, "training_runs": runs}
        for arm, r in arms.items():
            if "median_consecutive_change_m" in r:
                print(f"  {arm:18s} median change {r['median_consecutive_change_m']:.2f} m, "
                      f"over pairs {r['median_pair_change_m']:.2f}, std {r['std_m']:.2f}")
        for run, r in runs.items():
            print(f"  {run:40s} median change {r['median_change_m']:.2f} m "
                  f"(second half {r['median_change_second_half_m']:.2f})")
    out = {"benchmark": "the training evaluation's own change (5 x 60 s, normal)",
           "models": str(args.models.relative_to(ROOT)) if args.models.is_relative_to(ROOT)
           else args.models.name,
           "trials": args.trials, "seconds": args.seconds, "seed": args.seed,
           "draws": args.draws, "wall_s": time.perf_counter() - t0, "results": results}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

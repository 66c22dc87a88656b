"""Which end cap fails matters: each learned policy and the hand-engineered gait with each
of the 12 end caps failed in turn (Table I's protocol: 5 trials of 60 s per cap).

The paper says only that "a specific end cap" failed (its sensor readings and motor
commands dropped).  Table I's ``end_cap_failure`` row fails end cap 0 (envs/superball/
scenarios.py).  This sweep measures how much that choice decides the row: per cap, per
agent, the mean distance, and over the 12 caps their mean and minimum.

    python benchmarks/end_cap_sweep.py          # results/table1_ntrt/models, seed 100
    python benchmarks/end_cap_sweep.py --agents mdgps_limited_6 --caps 0 3
    python benchmarks/end_cap_sweep.py --split --caps 0 3 10   # sensors and motor apart

``--split`` separates the two halves of a failure: the failed end cap's sensors frozen at
their first reading with its motor working, and its motor holding its reset angle with its
sensors working (the env's ``failed_end_cap`` does both; the split clears one half on the
env's sensor model).  Written to ``end_cap_split.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from envs.superball.geometry import N_NODES
from envs.superball.sensors import end_cap_sensor_mask
from sb3_mdgps.evaluation.agents import specs_by_name
from sb3_mdgps.evaluation.harness import (
    EvalScenario,
    evaluate,
    make_eval_env,
    rollout,
    trial_seed,
)

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "results" / "table1_ntrt" / "models"


def split_trial(agent, cap: int, part: str, trial: int, seconds: float, seed: int) -> float:
    """Distance of Table I trial ``trial`` with only the sensors ("sensors") or only the motor
    ("motor") of end cap ``cap`` failed."""
    scenario = (EvalScenario("sensors", {"scenario": "normal"}) if part == "sensors" else
                EvalScenario("motor", {"scenario": "end_cap_failure", "failed_end_cap": cap}))
    env, n_steps = make_eval_env(scenario, agent, seconds)
    try:
        base = env.unwrapped
        sensors = base._sensors  # the failure's other half, set or cleared on the sensor model
        sensors.frozen = (end_cap_sensor_mask(base.observation_mode, cap) if part == "sensors"
                          else np.zeros_like(sensors.frozen))
        out = rollout(agent, env, n_steps, trial_seed(seed, trial),
                      condition=trial % base.n_conditions)
    finally:
        env.close()
    return float(out.com_path[-1, 0] - out.com_path[0, 0])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", type=Path, default=MODELS)
    parser.add_argument("--agents", nargs="+",
                        default=["mdgps_full_6", "mdgps_limited_6", "hand_engineered"])
    parser.add_argument("--caps", nargs="+", type=int, default=list(range(N_NODES)))
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=100)
    parser.add_argument("--split", action="store_true",
                        help="fail the sensors and the motor of each cap apart")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    try:
        specs = specs_by_name(args.agents, args.models)
    except ValueError as exc:
        raise SystemExit(str(exc)) from None
    results_dir = ROOT / "benchmarks" / "results"
    if args.split:
        split: dict[str, dict[str, dict[str, float]]] = {}
        t0 = time.perf_counter()
        for name in args.agents:
            agent = specs[name].build()
            split[name] = {}
            for cap in args.caps:
                for part in ("sensors", "motor"):
                    d = [split_trial(agent, cap, part, i, args.seconds, args.seed)
                         for i in range(args.trials)]
                    split[name][f"{cap}_{part}"] = float(np.mean(d))
                    print(f"{name:18s} cap {cap:2d} {part:7s} failed: {np.mean(d):6.2f} m",
                          flush=True)
        out_path = args.out or results_dir / "end_cap_split.json"
        out_path.write_text(json.dumps({
            "benchmark": "end-cap failure, sensors and motor apart (mean distance, m)",
            "trials": args.trials, "seconds": args.seconds, "seed": args.seed,
            "wall_s": time.perf_counter() - t0, "results": split}, indent=2) + "\n")
        return
    results: dict[str, dict[str, float]] = {}
    t0 = time.perf_counter()
    for name in args.agents:
        agent = specs[name].build()
        per_cap = {}
        for cap in [None, *args.caps]:
            kwargs = {"scenario": "normal"} if cap is None else {
                "scenario": "end_cap_failure", "failed_end_cap": cap}
            label = "none" if cap is None else str(cap)
            res = evaluate(agent, EvalScenario(f"end_cap_{label}", kwargs), args.trials,
                           args.seconds, args.seed, agent_name=name)
            per_cap[label] = res.mean_distance
            print(f"{name:18s} cap {label:>4s}: {res.mean_distance:6.2f} m", flush=True)
        caps = np.array([per_cap[str(c)] for c in args.caps])
        results[name] = {"per_cap_m": per_cap, "mean_over_caps_m": float(caps.mean()),
                         "min_over_caps_m": float(caps.min()),
                         "n_caps_at_least_half_of_normal": int(
                             np.sum(caps >= 0.5 * per_cap["none"]))}
    out = {"benchmark": "end-cap failure, each cap in turn (Table I protocol)",
           "models": str(args.models.relative_to(ROOT)) if args.models.is_relative_to(ROOT)
           else args.models.name,
           "trials": args.trials, "seconds": args.seconds, "seed": args.seed,
           "wall_s": time.perf_counter() - t0, "results": results}
    out_path = args.out or results_dir / "end_cap_sweep.json"
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(out, indent=2) + "\n")
    for name, r in results.items():
        print(f"{name}: normal {r['per_cap_m']['none']:.2f} m, over caps mean "
              f"{r['mean_over_caps_m']:.2f}, min {r['min_over_caps_m']:.2f}, "
              f"{r['n_caps_at_least_half_of_normal']} of {len(args.caps)} caps >= half")


if __name__ == "__main__":
    main()

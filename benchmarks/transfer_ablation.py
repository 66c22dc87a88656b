"""Which of the stand-in's differences moves a policy's distance: the real-robot trial
(three 100 s trials, ``python -m sb3_mdgps.evaluation.transfer``) on the hardware stand-in
with one difference taken back at a time, and on the training robot with only the effects
a simulator leaves out (lag, latency, lost commands, the accelerometer filter, routing
friction) added.

Each variant is the ``hardware`` or ``normal`` scenario with parameters fixed through
``domain_randomisation={name: [v, v]}`` (a range of one value), so nothing else changes.

Run: ``python benchmarks/transfer_ablation.py [--agent mdgps_limited_6] [--models DIR]
[--variants NAME ...] [--out FILE]``.  Writes ``benchmarks/results/transfer_ablation.json``
(or ``--out``) and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

import numpy as np

import envs  # noqa: F401  (registers SuperBall-v0)
from envs.superball.params import HARDWARE_EFFECTS, LAGGED, NORMAL
from sb3_mdgps.evaluation.agents import specs_by_name
from sb3_mdgps.evaluation.harness import EvalScenario, evaluate

RESULTS = Path(__file__).parent / "results"
MODELS = Path(__file__).parents[1] / "results" / "table1_ntrt" / "models"

# the stand-in's effects, as the ``lagged`` robot (envs/superball/params.py) carries them
_EFFECTS = {name: [getattr(LAGGED, name)] * 2 for name in HARDWARE_EFFECTS}
#: name -> (scenario, fixed parameters)
VARIANTS: dict[str, tuple[str, dict[str, list[float]]]] = {
    "stand-in": ("hardware", {}),
    "stand-in, training robot's cable speed (0.2 m/s)": (
        "hardware", {"cable_speed": [NORMAL.cable_speed] * 2}),
    "stand-in, no motor lag": ("hardware", {"motor_lag": [0.0, 0.0]}),
    "stand-in, no latency or lost commands": (
        "hardware", {"command_latency": [0, 0], "command_loss": [0.0, 0.0]}),
    "stand-in, no accelerometer filter": ("hardware", {"accel_filter": [0.0, 0.0]}),
    "stand-in, no routing friction": ("hardware", {"routing_friction": [0.0, 0.0]}),
    "stand-in, training robot's damping (200 N*s/m)": (
        "hardware", {"cable_damping": [NORMAL.cable_damping] * 2}),
    "stand-in, training robot's rod mass (2.58 kg)": (
        "hardware", {"rod_mass": [NORMAL.rod_mass] * 2}),
    "stand-in, solid-cylinder rods (no end-cap mass)": (
        "hardware", {"end_cap_mass_fraction": [0.0, 0.0]}),
    "training robot": ("normal", {}),
    "training robot + lag, latency, lost commands, filter, friction": ("normal", _EFFECTS),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--agent", default="mdgps_limited_6", help="a saved agent of --models")
    parser.add_argument("--models", type=Path, default=MODELS)
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=100.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS),
                        metavar="NAME", help="run only these variants (default: all)")
    parser.add_argument("--out", type=Path, default=RESULTS / "transfer_ablation.json")
    args = parser.parse_args()
    try:
        agent = specs_by_name([args.agent], args.models)[args.agent].build()
    except ValueError as exc:
        parser.error(str(exc))
    rows = []
    t0 = time.perf_counter()
    for name in args.variants:
        scenario, fixed = VARIANTS[name]
        kwargs = {"scenario": scenario, **({"domain_randomisation": fixed} if fixed else {})}
        result = evaluate(agent, EvalScenario(name, kwargs), args.trials, args.seconds,
                          args.seed, agent_name=args.agent)
        rows.append({"variant": name, "scenario": scenario, "fixed": fixed,
                     "straight_distances": result.straight_distances.tolist(),
                     "distances": result.distances.tolist(),
                     "max_tension": result.max_tension})
        print(f"{name}: {np.round(result.straight_distances, 2).tolist()}", flush=True)
    doc = {"agent": args.agent, "trials": args.trials, "seconds": args.seconds,
           "seed": args.seed, "wall_s": round(time.perf_counter() - t0, 1),
           "command": "python benchmarks/transfer_ablation.py " + shlex.join(sys.argv[1:]),
           "rows": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=2) + "\n")
    print(f"\n{args.agent}, straight-line distance (m) in {args.seconds:g} s\n")
    print("| variant | trials | mean |\n|---|---|---:|")
    for r in rows:
        d = r["straight_distances"]
        print(f"| {r['variant']} | {' / '.join(f'{x:.1f}' for x in d)} | {np.mean(d):.1f} |")


if __name__ == "__main__":
    main()

"""Summary of the MDGPS training runs on the NTRT robot (results/training/ntrt_*_seed_*).

Each run folder holds the zoo run's ``evaluations.npz`` (training evaluations: 5 trials of
60 s, trial seeds from 0), its ``config.yml``/``args.yml``, and ``table1_<scenario>.json``:
its best model on Table I's trials (``python -m sb3_mdgps.zoo evaluate --algo mdgps
--load-best --scenario <scenario> --seed 100 --out ...``).  Per agent (the folder name less
its ``_seed_N``) this prints and writes, over its seeds: the best training evaluation and
where it came, the median change between consecutive training evaluations, and each Table I
scenario's mean distance (per seed, and mean +- std over seeds).

The PPO and SAC full-observation runs here (``ntrt_ppo_full_seed_N``,
``ntrt_sac_full_tuned_seed_N``) are also the equal-budget benchmark's (results/benchmark
gathers them with ``benchmark --add-runs``; PPO's read up to its budget).

    python benchmarks/ntrt_training_summary.py  # writes results/training/ntrt_summary.{md,json}
"""

from __future__ import annotations

import json
import re
from collections import defaultdict
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parents[1] / "results"
ROOT = RESULTS / "training"
SCENARIOS = ("normal", "noise_0", "noise_20", "heavy", "end_cap_failure", "uphill")


def run_summary(folder: Path) -> dict:
    ev = np.load(folder / "evaluations.npz")
    means = ev["results"].mean(axis=1)
    best = int(np.argmax(means))
    table = {}
    for sc in SCENARIOS:
        f = folder / f"table1_{sc}.json"
        if f.exists():
            table[sc] = json.loads(f.read_text())["mean_distance"]
    return {
        "run": folder.name,
        "best_training_eval_m": float(means[best]),
        "best_at_steps": int(ev["timesteps"][best]),
        "final_training_eval_m": float(means[-1]),
        "median_change_between_evaluations_m": float(np.median(np.abs(np.diff(means)))),
        "table1": table,
    }


def main() -> None:
    agents: dict[str, list[dict]] = defaultdict(list)
    for folder in sorted(ROOT.glob("ntrt_*_seed_*")):
        agent = re.sub(r"_seed_\d+$", "", folder.name)
        agents[agent].append(run_summary(folder))
    lines = ["| agent | seeds | best training eval (m, per seed) | median change between "
             "evaluations (m) | " + " | ".join(SCENARIOS) + " |",
             "|---|---|---|---|" + "---:|" * len(SCENARIOS)]
    out = {}
    for agent, runs in agents.items():
        cells = []
        for sc in SCENARIOS:
            vals = [r["table1"][sc] for r in runs if sc in r["table1"]]
            if not vals:
                cells.append("")
                continue
            per_seed = " / ".join(f"{v:.2f}" for v in vals)
            cells.append(f"{np.mean(vals):.2f} ± {np.std(vals):.2f} ({per_seed})"
                         if len(vals) > 1 else f"{vals[0]:.2f}")
        best = " / ".join(f"{r['best_training_eval_m']:.2f}" for r in runs)
        med = " / ".join(f"{r['median_change_between_evaluations_m']:.2f}" for r in runs)
        lines.append(f"| {agent} | {len(runs)} | {best} | {med} | " + " | ".join(cells) + " |")
        out[agent] = runs
    text = "\n".join(lines)
    print(text)
    (ROOT / "ntrt_summary.md").write_text(
        "Best models on Table I's trials (m in 60 s; mean ± std over seeds, per seed in "
        "brackets); `python benchmarks/ntrt_training_summary.py`.\n\n" + text + "\n")
    (ROOT / "ntrt_summary.json").write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()

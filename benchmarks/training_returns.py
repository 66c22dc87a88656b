"""What the training episodes themselves rolled: the return of every training episode of a
run (stable-baselines3's ``*.monitor.csv`` files in its folder; on SuperBall-v0 the return
is the distance rolled along the heading in the episode's 60 s), in blocks of episodes.

The harness's evaluations run the deterministic policy; these are the stochastic policy's
own episodes, so they show whether an algorithm's exploration ever produces the behaviour
it should learn.  Used to ask why PPO does not roll (results/training/README.md, "PPO
learns to stop rolling backwards, not to roll").

Run: ``python benchmarks/training_returns.py NAME:RUN_FOLDER ... [--blocks 10]``.  Writes
``benchmarks/results/training_returns.json`` (or ``--out``) and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import csv
import json
import shlex
import sys
from pathlib import Path

import numpy as np

from sb3_mdgps.zoo.runs import monotone_times

RESULTS = Path(__file__).parent / "results"


def episode_returns(folder: Path) -> np.ndarray:
    """Every episode's return in the run folder's monitor files, in the order they ended
    (the files of several envs interleaved by their end times)."""
    rows: list[tuple[float, float]] = []
    files = sorted(folder.rglob("*.monitor.csv"))
    if not files:
        raise SystemExit(f"no *.monitor.csv under {folder}")
    for path in files:
        with path.open() as fh:
            fh.readline()  # the monitor's JSON header line
            records = list(csv.DictReader(fh))
        # a resumed run's file may restart t; its rows are in the order they ended
        times = monotone_times([float(r["t"]) for r in records])
        rows += [(t, float(r["r"])) for t, r in zip(times, records, strict=True)]
    rows.sort()
    return np.array([r for _, r in rows])


def blocks(returns: np.ndarray, n_blocks: int) -> list[float]:
    """Mean return of each of ``n_blocks`` consecutive, equal runs of episodes."""
    return [float(b.mean()) for b in np.array_split(returns, n_blocks)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("runs", nargs="+", metavar="NAME:RUN_FOLDER")
    parser.add_argument("--blocks", type=int, default=10)
    parser.add_argument("--out", type=Path, default=RESULTS / "training_returns.json")
    args = parser.parse_args()
    if args.blocks < 1:
        parser.error(f"--blocks must be at least 1, got {args.blocks}")
    runs = {}
    for item in args.runs:
        name, sep, folder = item.partition(":")
        if not sep or not name or not folder:
            parser.error(f"expected NAME:RUN_FOLDER, got {item!r}")
        returns = episode_returns(Path(folder))
        runs[name] = {"folder": folder, "episodes": len(returns),
                      "blocks": blocks(returns, args.blocks),
                      "first_episode": float(returns[0]), "best_episode": float(returns.max())}
    doc = {"benchmark": "training episodes' returns (m rolled in 60 s), in blocks",
           "command": "python benchmarks/training_returns.py " + shlex.join(sys.argv[1:]),
           "n_blocks": args.blocks, "runs": runs}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=2) + "\n")
    print(f"| run | episodes | mean return of each {1 / args.blocks:.0%} of the episodes (m) "
          "| best episode (m) |\n|---|---:|---|---:|")
    for name, r in runs.items():
        print(f"| {name} | {r['episodes']} | {' / '.join(f'{b:.2f}' for b in r['blocks'])} "
              f"| {r['best_episode']:.2f} |")


if __name__ == "__main__":
    main()

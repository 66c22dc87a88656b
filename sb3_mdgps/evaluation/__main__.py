"""Regenerate Table I from saved models: ``python -m sb3_mdgps.evaluation --help``.

Agents: the built-in baselines (hand-engineered, do-nothing) plus every model described by a
``*.json`` in ``--models`` (see :mod:`sb3_mdgps.evaluation.agents`). With ``--open-loop-from
NAME`` the open-loop mean actions of saved agent NAME are recorded first (training
conditions) and saved as ``open_loop_mean`` in the models directory.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from envs.superball.scenarios import ALL_PRESETS, PRESETS
from sb3_mdgps.evaluation.agents import builtin_specs, discover_specs
from sb3_mdgps.evaluation.table import Table, run_table


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sb3_mdgps.evaluation", description=__doc__)
    p.add_argument("--models", type=Path, default=None,
                   help="saved agents directory (default: ./models if it exists; one given "
                   "must exist)")
    p.add_argument("--out", type=Path, default=Path("results/table1_ntrt"), help="output directory")
    p.add_argument("--trials", type=int, default=5, help="trials per cell (paper: 5)")
    p.add_argument("--seconds", type=float, default=60.0, help="seconds per trial (paper: 60)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=2, help="worker processes")
    p.add_argument("--scenarios", nargs="+", default=list(PRESETS),
                   choices=list(ALL_PRESETS))
    p.add_argument("--agents", nargs="+", default=None, help="only these agent names")
    p.add_argument("--paper", action="store_true", help="put the paper's figures beside ours")
    p.add_argument("--open-loop-from", default=None, metavar="NAME")
    p.add_argument(
        "--merge", action="store_true", help="add these cells to the table already in --out"
    )
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    return p


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.models is not None and not args.models.is_dir():
        parser.error(f"--models {args.models} is not a directory")
    args.models = args.models or Path("models")
    specs = builtin_specs()
    if args.models.is_dir():
        if args.open_loop_from is not None:
            _record_open_loop(args.models, args.open_loop_from, args.seconds, args.seed)
        specs += discover_specs(args.models)
    elif args.open_loop_from is not None:
        raise SystemExit(f"--open-loop-from needs the models directory {args.models}")
    if args.agents is not None:
        unknown = sorted(set(args.agents) - {s.name for s in specs})
        if unknown:
            raise SystemExit(f"unknown agents {unknown}; available: {[s.name for s in specs]}")
        specs = [s for s in specs if s.name in args.agents]
    table = run_table(
        specs, args.scenarios, args.trials, args.seconds, args.seed, args.workers,
        progress=not args.no_progress,
    )
    table.config["commands"] = [
        "python -m sb3_mdgps.evaluation " + shlex.join(sys.argv[1:] if argv is None else argv)
    ]
    if args.merge:
        table = Table.load(args.out).merged(table)
    for path in table.save(args.out, paper=args.paper):
        print(f"wrote {path}")
    if not args.no_plots:
        from sb3_mdgps.evaluation.plots import plot_com_paths, plot_table_bars

        print(f"wrote {plot_table_bars(table, args.out / 'table1_bars.png')}")
        if "normal" in table.scenarios:
            print(f"wrote {plot_com_paths(table, args.out / 'com_paths_normal.png')}")
    print(table.to_markdown(paper=args.paper))
    return 0


def _record_open_loop(models: Path, name: str, seconds: float, seed: int) -> None:
    from sb3_mdgps.evaluation.harness import record_mean_actions

    spec = next((s for s in discover_specs(models) if s.name == name), None)
    if spec is None:
        raise SystemExit(f"no saved agent {name!r} in {models}")
    agent = record_mean_actions(spec.build(), "normal", seconds=seconds, seed=seed)
    for path in agent.save(models / "open_loop_mean", recorded_from=name):
        print(f"wrote {path}")


if __name__ == "__main__":
    raise SystemExit(main())

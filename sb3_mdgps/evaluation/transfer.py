"""The paper's real-robot trial on the hardware stand-in:
``python -m sb3_mdgps.evaluation.transfer --help``.

Sec. V.D: the limited-observation policy trained in simulation ran on the real SUPERball
with no tuning; in three trials of 100 s it rolled about 12, 9 and 8 m, "measured as the
linear distance from the robot's start to final position".  There is no hardware here, so
the trial runs on the ``hardware`` scenario (:data:`envs.superball.params.HARDWARE`: the
hardware's own figures, lagging motors, late and lost commands, filtered accelerometers, the
training robot's safe set), and the same trials on the training robot with only those
effects (``lagged``) and on the training robot itself (``normal``) show what the transfer
costs, and which half of the stand-in costs it.  Each agent gets :data:`TRIALS` trials of
:data:`SECONDS` per robot, trial ``i`` from ring face ``i`` (face 0 for a one-face policy)
with the seed ``trial_seed(seed, i)`` of :mod:`sb3_mdgps.evaluation.harness`.

Writes into ``--out``: ``transfer.md``/``.csv``/``.json`` (mean per agent and robot; the JSON
holds every trial and the command), ``transfer_paths.npz`` (the centre-of-mass paths),
``trials.md`` (each trial's distance beside the paper's) and ``com_paths.png`` (a top view of
the paths, as the paper shows its trial).
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

import numpy as np

from envs.superball.scenarios import ALL_PRESETS
from sb3_mdgps.evaluation.agents import AgentSpec, builtin_specs, discover_specs
from sb3_mdgps.evaluation.paper import PAPER_ROWS
from sb3_mdgps.evaluation.table import Table, run_table

#: m, the real SUPERball's three 100 s trials with the limited-observation policy (Sec. V.D),
#: straight-line distances from start to end.
PAPER_REAL_ROBOT = (12.0, 9.0, 8.0)
#: The paper's protocol: three trials of 100 s.
TRIALS = 3
SECONDS = 100.0
#: The stand-in, the training robot with the stand-in's lag, latency, lost commands and
#: filter alone, and the training robot for comparison.
DEFAULT_SCENARIOS = ("hardware", "lagged", "normal")
#: The agent the paper's figures belong to (its limited-observation policy, six faces).
PAPER_AGENT = "mdgps_limited_6"
STEM = "transfer"


#: How the robots are named in the tables and plots.
ROBOT_LABELS = {"hardware": "hardware stand-in", "lagged": "training robot, lagged",
                "normal": "training robot"}


def _label(scenario: str) -> str:
    return ROBOT_LABELS.get(scenario, PAPER_ROWS.get(scenario, scenario))


def trials_markdown(table: Table) -> str:
    """One row per agent and robot: each trial's straight-line distance (the paper's measure)
    and distance along the heading, their means and the largest cable tension; the paper's
    real-robot trials first."""
    n = int(table.config.get("n_trials", TRIALS))
    seconds = table.config.get("seconds", SECONDS)
    head = (["agent", "robot"] + [f"trial {i + 1} (m)" for i in range(n)]
            + ["mean (m)", "along heading, mean (m)", "max tension (N)"])
    lines = ["| " + " | ".join(head) + " |", "|---|---|" + "---:|" * (len(head) - 2)]
    paper = [f"{d:.0f}" for d in PAPER_REAL_ROBOT] + [""] * max(0, n - len(PAPER_REAL_ROBOT))
    lines.append("| paper: limited policy | real SUPERball | " + " | ".join(paper[:n])
                 + f" | {np.mean(PAPER_REAL_ROBOT):.1f} | | |")
    for agent in table.agents:
        for scenario in table.scenarios:
            cell = table.cells.get((agent, scenario))
            if cell is None:
                continue
            trials = [f"{t.straight_distance:.2f}" + (" (diverged)" if t.diverged else "")
                      for t in cell.trials]
            lines.append(
                f"| {agent} | {_label(scenario)} | " + " | ".join(trials)
                + f" | {cell.straight_distances.mean():.2f} | {cell.mean_distance:.2f} "
                + f"| {cell.max_tension:.0f} |"
            )
    intro = (f"Straight-line distance from start to end (m) in each trial of {seconds:g} s, "
             "the paper's measure of its real-robot trial; the distance along the heading "
             "(+x, Table I's measure) beside the means.\n\n")
    return intro + "\n".join(lines) + "\n"


def run_transfer(
    specs: list[AgentSpec],
    scenarios: tuple[str, ...] = DEFAULT_SCENARIOS,
    n_trials: int = TRIALS,
    seconds: float = SECONDS,
    seed: int = 0,
    workers: int = 1,
    progress: bool = True,
) -> Table:
    """The trial of every agent on every robot (a :class:`~sb3_mdgps.evaluation.table.Table`
    with robots as scenarios)."""
    return run_table(specs, list(scenarios), n_trials, seconds, seed, workers, progress)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sb3_mdgps.evaluation.transfer",
                                description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--models", type=Path, nargs="+", default=[],
                   help="saved agents directories (as python -m sb3_mdgps.evaluation takes "
                   "one)")
    p.add_argument("--agents", nargs="+", default=None,
                   help="agent names: saved ones in --models and the built-in "
                   "hand_engineered, do_nothing (default: every saved agent and "
                   "hand_engineered)")
    p.add_argument("--out", type=Path, default=Path("results/transfer"))
    p.add_argument("--scenarios", nargs="+", default=list(DEFAULT_SCENARIOS),
                   choices=list(ALL_PRESETS), help="robots to run on (default: the stand-in, "
                   "then the training robot)")
    p.add_argument("--trials", type=int, default=TRIALS, help="trials per robot (paper: 3)")
    p.add_argument("--seconds", type=float, default=SECONDS, help="seconds a trial (paper: 100)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=1, help="worker processes")
    p.add_argument("--no-progress", action="store_true")
    return p


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    specs = builtin_specs()
    for models in args.models:
        if not models.is_dir():
            parser.error(f"--models {models} is not a directory")
        specs += discover_specs(models)
    names = [s.name for s in specs]
    duplicated = sorted({n for n in names if names.count(n) > 1})
    if duplicated:
        parser.error(f"agents {duplicated} are in more than one --models directory")
    if args.agents is None:
        specs = [s for s in specs if s.kind != "do_nothing"]
    else:
        by_name = {s.name: s for s in specs}
        unknown = [a for a in args.agents if a not in by_name]
        if unknown:
            parser.error(f"unknown agents {unknown}; available: {sorted(by_name)}")
        specs = [by_name[a] for a in args.agents]
    table = run_transfer(specs, tuple(args.scenarios), args.trials, args.seconds, args.seed,
                         args.workers, progress=not args.no_progress)
    table.config["commands"] = [
        "python -m sb3_mdgps.evaluation.transfer "
        + shlex.join(sys.argv[1:] if argv is None else argv)
    ]
    table.config["paper_real_robot"] = {"agent": PAPER_AGENT, "seconds": 100.0,
                                        "straight_distances": list(PAPER_REAL_ROBOT)}
    for path in table.save(args.out, stem=STEM):
        print(f"wrote {path}")
    trials = args.out / "trials.md"
    trials.write_text(trials_markdown(table))
    print(f"wrote {trials}")
    from sb3_mdgps.evaluation.plots import plot_trial_paths

    title = (f"Centre-of-mass paths, {args.seconds:g} s trials (paper, real robot: "
             + ", ".join(f"{d:g}" for d in PAPER_REAL_ROBOT) + " m)")
    png = plot_trial_paths(table, args.out / "com_paths.png", title, ROBOT_LABELS)
    print(f"wrote {png}")
    print(trials_markdown(table))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Tables and figure of the Table II ablation: a per-iteration CSV, a Markdown summary with the
paper's figures beside ours, and learning curves of the 10 s distance."""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from envs.superball.env import CONTROL_DT  # noqa: E402
from sb3_mdgps.experiments.records import (  # noqa: E402
    ARMS,
    PAPER_TABLE2,
    ArmResult,
    IterationRecord,
    Table2Config,
    summarise_arm,
)

ARM_LABELS = {"sequential": "two sequential 5 s controllers", "single": "one 10 s controller"}
CSV_FIELDS = (
    "arm", "seed", "iteration", "episodes", "control_steps", "distance_10s",
    "distance_10s_std", "distance_10s_mean_controller", "segment_distances", "end_spread",
    "segments_trained", "step_mult", "kl", "wall_s",
)  # fmt: skip


def _arms(results: Sequence[ArmResult]) -> list[str]:
    return [a for a in ARMS if any(r.arm == a for r in results)]


def _fmt(values: Sequence[float], digits: int = 2) -> str:
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return "n/a"
    return f"{v.mean():.{digits}f} ± {v.std():.{digits}f}"


def summarise(results: Sequence[ArmResult]) -> dict[str, dict[str, Any]]:
    """Per arm: episodes until convergence (seeds that settled), how many settled, and the
    final sampled and mean-controller 10 s distances, over seeds."""
    out: dict[str, dict[str, Any]] = {}
    for arm in _arms(results):
        rs = [r for r in results if r.arm == arm]
        settled = [r.episodes_to_convergence for r in rs if r.episodes_to_convergence is not None]
        out[arm] = {
            "seeds": [r.seed for r in rs],
            "episodes_to_convergence": settled,
            "n_settled": len(settled),
            "episodes_total": rs[0].records[-1].episodes,
            "final_distance": [r.final_distance for r in rs],
            "final_distance_mean_controller": [r.final_distance_mean_controller for r in rs],
            "seg2_start_iteration": [
                next((rec.iteration for rec in r.records if rec.segments_trained > 1), None)
                for r in rs
            ],
        }
    return out


def summary_lines(results: Sequence[ArmResult]) -> list[str]:
    """Human-readable summary: episodes to convergence and final 10 s distance per arm."""
    lines = []
    for arm, s in summarise(results).items():
        conv = _fmt(s["episodes_to_convergence"], 0)
        lines.append(
            f"{ARM_LABELS[arm]}: episodes to convergence {conv} "
            f"({s['n_settled']}/{len(s['seeds'])} seeds settled within {s['episodes_total']}); "
            f"final 10 s distance {_fmt(s['final_distance'])} m (samples), "
            f"{_fmt(s['final_distance_mean_controller'])} m (mean controller)"
        )
    return lines


def write_csv(results: Sequence[ArmResult], path: Path) -> Path:
    """One row per arm, seed and iteration; tuples as ';'-joined values."""
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_FIELDS)
        w.writeheader()
        for r in results:
            for rec in r.records:
                row = {k: getattr(rec, k) for k in CSV_FIELDS}
                for k, v in row.items():
                    if isinstance(v, tuple):
                        row[k] = ";".join(f"{x:.6g}" for x in v)
                    elif isinstance(v, float):
                        row[k] = f"{v:.6g}"
                w.writerow(row)
    return path


def read_csv(path: Path, config: Table2Config | None = None) -> list[ArmResult]:
    """Learning curves back from :func:`write_csv`'s file, summarised under ``config``'s
    convergence criterion (default settings when None): re-renders tables without rerunning."""
    config = Table2Config() if config is None else config
    curves: dict[tuple[str, int], list[IterationRecord]] = {}
    tuples = {"segment_distances", "end_spread", "step_mult", "kl"}
    ints = {"seed", "iteration", "episodes", "control_steps", "segments_trained"}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            fields: dict[str, Any] = {}
            for k, v in row.items():
                if k == "arm":
                    fields[k] = v
                elif k in tuples:
                    fields[k] = tuple(float(x) for x in v.split(";"))
                elif k in ints:
                    fields[k] = int(v)
                else:
                    fields[k] = float(v)
            rec = IterationRecord(**fields)
            curves.setdefault((rec.arm, rec.seed), []).append(rec)
    return [summarise_arm(recs, config) for recs in curves.values()]


def write_markdown(results: Sequence[ArmResult], path: Path, meta: dict[str, Any]) -> Path:
    """Table II beside the paper's, then the mean learning curve over seeds."""
    summary = summarise(results)
    arms = list(summary)
    lines = [
        "# Table II: sequential local controllers against one long controller",
        "",
        ("Commands (merged): " if "merged" in meta else "Command: ")
        + f"`{meta.get('command', '?')}`"
        + (f"; tables re-rendered with `{meta['rerendered']}`" if "rerendered" in meta else ""),
        "",
        "| | " + " | ".join(ARM_LABELS[a] for a in arms) + " |",
        "|---|" + "---:|" * len(arms),
        "| episodes until convergence (ours, settled seeds) | "
        + " | ".join(
            f"{_fmt(summary[a]['episodes_to_convergence'], 0)} "
            f"({summary[a]['n_settled']}/{len(summary[a]['seeds'])} settled)"
            for a in arms
        )
        + " |",
        "| 10 s distance, final iteration's samples (m) | "
        + " | ".join(_fmt(summary[a]["final_distance"]) for a in arms)
        + " |",
        "| 10 s distance, final mean controller (m) | "
        + " | ".join(_fmt(summary[a]["final_distance_mean_controller"]) for a in arms)
        + " |",
        "| episodes used in the run | "
        + " | ".join(str(summary[a]["episodes_total"]) for a in arms)
        + " |",
        "| paper (NTRT): episodes until convergence | "
        + " | ".join(f"< {PAPER_TABLE2[a][0]}" for a in arms)
        + " |",
        "| paper (NTRT): 10 s distance (m) | "
        + " | ".join(f"{PAPER_TABLE2[a][1]:.3f}" for a in arms)
        + " |",
        "",
        "Mean ± std over seeds " + ", ".join(map(str, summary[arms[0]]["seeds"])) + ". "
        "An episode is one segment rollout (5 s in the sequential arm, 10 s in the single "
        "arm); both arms sample the same 10 s of control per chain and iteration. "
        f"Convergence: the settling iteration of the sampled 10 s distance curve (from it on, "
        f"within max({meta.get('settle_rel_tol', 0.15):.0%}, "
        f"{meta.get('settle_abs_tol', 0.15)} m) of the mean of the last "
        f"{meta.get('settle_tail', '?')} iterations, for at least that many iterations); "
        "seeds that do not settle within the run are not counted.",
    ]
    if "sequential" in summary:
        starts = summary["sequential"]["seg2_start_iteration"]
        lines += [
            "",
            f"Segment 2 started training at iteration(s) {starts} (per seed): once segment 1 "
            "had stabilised (plateau of its 5 s distance and end-state spread below the "
            "bound) or, failing that, after its 10th update.",
        ]
    lines += [
        "",
        "## Learning curve (mean over seeds)",
        "",
        "| iteration | "
        + " | ".join(f"{a}: episodes | {a}: 10 s distance (m)" for a in arms)
        + " |",
        "|---:|" + "---:|---:|" * len(arms),
    ]
    n_it = min(len(r.records) for r in results)
    for it in range(n_it):
        cells = []
        for a in arms:
            recs = [r.records[it] for r in results if r.arm == a]
            cells.append(f"{recs[0].episodes} | {_fmt([x.distance_10s for x in recs])}")
        lines.append(f"| {it} | " + " | ".join(cells) + " |")
    lines.append("")
    path.write_text("\n".join(lines))
    return path


def plot_curves(results: Sequence[ArmResult], path: Path) -> Path:
    """10 s distance against episodes and against simulated time, mean ± std over seeds,
    with the paper's final distances as dashed lines."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for color, arm in zip(("tab:blue", "tab:orange"), _arms(results), strict=False):
        rs = [r for r in results if r.arm == arm]
        n_it = min(len(r.records) for r in rs)
        d = np.array([[rec.distance_10s for rec in r.records[:n_it]] for r in rs])
        ep = np.array([rec.episodes for rec in rs[0].records[:n_it]])
        minutes = np.array([rec.control_steps for rec in rs[0].records[:n_it]]) * CONTROL_DT / 60
        for ax, x in zip(axes, (ep, minutes), strict=True):
            m, s = d.mean(axis=0), d.std(axis=0)
            ax.plot(x, m, color=color, label=f"{ARM_LABELS[arm]} (ours)")
            ax.fill_between(x, m - s, m + s, color=color, alpha=0.2)
            ax.axhline(
                PAPER_TABLE2[arm][1], color=color, linestyle="--", linewidth=1,
                label=f"{ARM_LABELS[arm]} (paper, NTRT)",
            )  # fmt: skip
        # Where the sequential arm's segment 2 began training (first seed that did).
        start = next(
            (i for i, rec in enumerate(rs[0].records[:n_it]) if rec.segments_trained > 1), None
        )
        if start is not None:
            for ax, x in zip(axes, (ep, minutes), strict=True):
                ax.axvline(
                    x[start], color=color, linestyle=":", linewidth=1,
                    label="segment 2 starts training" if ax is axes[1] else None,
                )  # fmt: skip
    axes[0].set_xlabel("episodes (segment rollouts)")
    axes[1].set_xlabel("simulated control time sampled (min)")
    axes[0].set_ylabel("distance rolled in 10 s (m)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[1].legend(fontsize="small")
    fig.suptitle("Table II ablation: sampled 10 s distance per iteration (mean ± std over seeds)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_outputs(results: Sequence[ArmResult], out: Path, meta: dict[str, Any]) -> list[Path]:
    """table.csv, table.md, curve.png and summary.json under ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary_path = out / "summary.json"
    summary_path.write_text(
        json.dumps({"meta": meta, "summary": summarise(results)}, indent=2, default=str)
    )
    return [
        write_csv(results, out / "table.csv"),
        write_markdown(results, out / "table.md", meta),
        plot_curves(results, out / "curve.png"),
        summary_path,
    ]


def read_meta(folder: Path) -> dict[str, Any]:
    """The ``meta`` a run recorded in its ``summary.json`` (empty when it has none)."""
    path = Path(folder) / "summary.json"
    return json.loads(path.read_text()).get("meta", {}) if path.exists() else {}


def merge_runs(
    folders: Sequence[Path], out: Path, config: Table2Config | None = None
) -> list[ArmResult]:
    """One Table II from runs made apart (say one process per arm on a 2-core machine): the
    learning curves of every ``table.csv`` under ``folders``, written with their commands to
    ``out``.  An (arm, seed) found in two folders is an error naming both."""
    config = Table2Config() if config is None else config
    results: list[ArmResult] = []
    seen: dict[tuple[str, int], Path] = {}
    commands: list[str] = []
    wall: list[float] = []
    for folder in map(Path, folders):
        if not (folder / "table.csv").exists():
            raise FileNotFoundError(f"{folder} holds no table.csv")
        for r in read_csv(folder / "table.csv", config):
            if (r.arm, r.seed) in seen:
                raise ValueError(f"arm {r.arm!r}, seed {r.seed} is in both "
                                 f"{seen[(r.arm, r.seed)]} and {folder}")
            seen[(r.arm, r.seed)] = folder
            results.append(r)
        if (folder / "summary.json").exists():
            recorded = read_meta(folder)
            commands.append(recorded.get("command", "?"))
            wall.append(float(recorded.get("wall_s", float("nan"))))
    # arms in the usual order, seeds ascending, whatever order the folders came in
    results.sort(key=lambda r: (ARMS.index(r.arm) if r.arm in ARMS else len(ARMS), r.seed))
    meta = {"command": "` and `".join(commands), "wall_s": wall,
            "merged": [str(f) for f in folders], **settle_meta(config),
            "rerendered": f"python -m sb3_mdgps.experiments.report {out} --merge "
                          + " ".join(str(f) for f in folders)}
    write_outputs(results, out, meta)
    return results


def main(argv: Sequence[str] | None = None) -> None:
    """Re-render table.md, curve.png and summary.json of a run from its table.csv, with the
    current convergence criterion: ``python -m sb3_mdgps.experiments.report results/table2``;
    with ``--merge A B``, first merge the runs in folders A and B into it."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m sb3_mdgps.experiments.report")
    p.add_argument("out", type=Path, help="folder holding table.csv (and summary.json)")
    p.add_argument("--merge", type=Path, nargs="+", default=None, metavar="FOLDER",
                   help="runs made apart (each a folder with table.csv) to merge into out")
    args = p.parse_args(argv)
    config = Table2Config()
    if args.merge:
        results = merge_runs(args.merge, args.out, config)
    else:
        results = read_csv(args.out / "table.csv", config)
        meta = read_meta(args.out)
        meta.update(settle_meta(config))
        meta["rerendered"] = f"python -m sb3_mdgps.experiments.report {args.out}"
        write_outputs(results, args.out, meta)
    for line in summary_lines(results):
        print(line)


def settle_meta(config: Table2Config) -> dict[str, Any]:
    """The convergence criterion's settings, as recorded with the outputs."""
    return {
        "settle_tail": config.settle_tail,
        "settle_rel_tol": config.settle_rel_tol,
        "settle_abs_tol": config.settle_abs_tol,
    }


if __name__ == "__main__":
    main()

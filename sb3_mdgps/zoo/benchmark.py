"""MDGPS against PPO and SAC at equal env-step budgets (``python -m sb3_mdgps.zoo benchmark``).

Every (algorithm, seed) is an ordinary training run of the runner (so its folder is a normal
run folder) with the same budget and the same harness evaluation every ``eval_freq`` steps.
The hand-engineered punctuated rolling gait is evaluated on the same trials as the reference
distance.  Outputs in ``out``: ``benchmark.json`` (the manifest: settings, runs, reference),
``summary.json`` and ``summary.md`` (tables) and ``learning_curves.png``.

The paper's claim to test (Sec. V): MDGPS needs a few hundred episodes where model-free
methods need far more.
"""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sb3_mdgps.evaluation import evaluate
from sb3_mdgps.zoo.config import ConfigError, build_config, check_integer
from sb3_mdgps.zoo.curves import (
    AlgoSummary,
    Curve,
    curve_up_to,
    markdown_curve_table,
    markdown_table,
)
from sb3_mdgps.zoo.plots import plot_learning_curves
from sb3_mdgps.zoo.runs import write_text
from sb3_mdgps.zoo.train import SUPERBALL_IDS, TrainOptions, eval_scenario, limit_threads, train

MANIFEST = "benchmark.json"
#: s, SuperBall-v0's control step.
CONTROL_DT = 0.1
#: Env steps of the paper's SUPERball MDGPS schedule (35 iterations, see zoo_configs/mdgps.yml).
PAPER_MDGPS_STEPS = 292_500
#: Spec fields every part of a merged benchmark shares (algos, seeds, variants may differ).
SHARED_FIELDS = ("env", "budget", "eval_freq", "eval_trials", "eval_seconds", "eval_seed",
                 "scenario", "env_kwargs", "conf_dir", "threads")
#: A run folder's ``args.yml`` key and the spec field it must equal to join a benchmark.
RUN_PROTOCOL = {"env": "env", "eval_freq": "eval_freq", "eval_trials": "eval_trials",
                "eval_seconds": "eval_seconds", "eval_seed": "eval_seed",
                "eval_scenario": "scenario", "env_kwargs": "env_kwargs"}


@dataclass
class BenchmarkSpec:
    """Settings shared by every run of a benchmark (all in env steps / seconds / trials)."""

    env: str = "SuperBall-v0"
    algos: tuple[str, ...] = ("mdgps", "ppo", "sac")
    budget: int = 100_000
    seeds: tuple[int, ...] = (0, 1, 2)
    eval_freq: int = 10_000
    eval_trials: int = 3
    eval_seconds: float = 60.0
    eval_seed: int = 0
    scenario: str | None = None
    variants: dict[str, str] = field(default_factory=dict)
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    conf_dir: str | None = None
    threads: int = 1

    def check(self) -> None:
        if not self.algos or not self.seeds:
            raise ValueError(f"need at least one algo and one seed, got {self.algos}, {self.seeds}")
        unknown = sorted(set(self.variants) - set(self.algos))
        if unknown:
            raise ValueError(f"variants given for algos not benchmarked: {unknown}")
        for name in ("budget", "eval_freq", "eval_trials", "threads"):
            check_integer(name, getattr(self, name), error=ValueError)

    def options(self, algo: str, seed: int, log_folder: str | Path) -> TrainOptions:
        conf = None if self.conf_dir is None else str(Path(self.conf_dir) / f"{algo}.yml")
        return TrainOptions(
            algo=algo, env=self.env, conf=conf, variant=self.variants.get(algo),
            n_timesteps=self.budget, seed=seed, log_folder=str(log_folder),
            env_kwargs=dict(self.env_kwargs), eval_freq=self.eval_freq,
            eval_trials=self.eval_trials, eval_seconds=self.eval_seconds,
            eval_seed=self.eval_seed, eval_scenario=self.scenario, verbose=0,
            threads=self.threads,
        )


def reference_distance(spec: BenchmarkSpec) -> dict[str, Any] | None:
    """The hand-engineered gait on the benchmark's trials (SUPERball only)."""
    if spec.env not in SUPERBALL_IDS:
        return None
    from sb3_mdgps.agents import PunctuatedRollingAgent

    result = evaluate(
        PunctuatedRollingAgent(), eval_scenario(spec.env, spec.scenario),
        n_trials=spec.eval_trials, seconds=spec.eval_seconds, seed=spec.eval_seed,
        agent_name="hand_engineered", env_id=spec.env,
    )
    return {**result.summary(), "distances": result.distances.tolist()}


def run_benchmark(
    spec: BenchmarkSpec, out: str | Path, log_folder: str | Path | None = None,
    command: str = "",
) -> dict[str, Any]:
    """Train every (algo, seed) run, then summarise; returns the summary."""
    spec.check()
    out = Path(out)
    log_folder = Path(log_folder) if log_folder is not None else out / "runs"
    for algo in spec.algos:  # fail on a bad config now, not after hours of training
        opts = spec.options(algo, spec.seeds[0], log_folder)
        opts.check()
        build_config(opts.algo, opts.env, opts.conf, opts.variant, opts.hyperparams,
                     opts.env_kwargs, opts.n_timesteps)
    out.mkdir(parents=True, exist_ok=True)
    manifest: dict[str, Any] = {
        "spec": asdict(spec),
        "command": command,
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, {spec.threads} thread(s) "
        f"per run, runs one after another",
        "runs": {algo: [] for algo in spec.algos},
    }
    started = time.perf_counter()
    with limit_threads(spec.threads):
        manifest["reference"] = reference_distance(spec)
        for seed in spec.seeds:
            for algo in spec.algos:
                paths = train(spec.options(algo, seed, log_folder))
                manifest["runs"][algo].append(str(paths.root))
                manifest["elapsed_s"] = time.perf_counter() - started
                write_text(out / MANIFEST, json.dumps(manifest, indent=2) + "\n")
    return summarize(out)


def run_settings(run_dir: str | Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """A run folder's recorded ``args.yml`` and ``config.yml``: in ``<run>/<env>/`` as the
    runner writes them, or in ``<run>/`` as results/ keeps a run's light files."""
    run_dir = Path(run_dir)
    for folder in [run_dir, *sorted(p for p in run_dir.glob("*") if p.is_dir())]:
        if (folder / "args.yml").is_file() and (folder / "config.yml").is_file():
            return (yaml.safe_load((folder / "args.yml").read_text()),
                    yaml.safe_load((folder / "config.yml").read_text()))
    raise FileNotFoundError(f"{run_dir} holds no args.yml and config.yml (not a run folder?)")


def _same_as_todays_entry(algo: str, args: Mapping[str, Any], config: Mapping[str, Any],
                         spec: Mapping[str, Any]) -> bool:
    """Whether a run's saved config is what the benchmark's config file gives today for its
    budget (so overrides on its command line that the entry now holds change nothing)."""
    conf = None if spec.get("conf_dir") is None else str(Path(spec["conf_dir"]) / f"{algo}.yml")
    try:
        today = build_config(algo, args["env"], conf, args.get("variant"), None,
                             args.get("env_kwargs") or {}, int(config["n_timesteps"]))
    except ConfigError:  # an entry that no longer builds for this run: not the same
        return False
    return yaml.safe_load(yaml.safe_dump(today.raw, sort_keys=True)) == dict(config)


def _check_run_joins(algo: str, run_dir: Path, spec: Mapping[str, Any],
                     up_to: int | None = None) -> tuple[int, int]:
    """The seed and budget of a run made outside the benchmark, after checking that it ran
    the benchmark's protocol (env, budget, evaluations, variant, no overrides but those that
    today's entry holds); with ``up_to``, a budget of at least ``up_to`` joins."""
    args, config = run_settings(run_dir)
    wrong = [f"{key}={args.get(key)!r} (benchmark: {spec[field]!r})"
             for key, field in RUN_PROTOCOL.items() if args.get(key) != spec[field]]
    if args.get("algo") != algo:
        wrong.append(f"algo={args.get('algo')!r} (given as {algo!r})")
    if args.get("variant") != spec["variants"].get(algo):
        wrong.append(f"variant={args.get('variant')!r} "
                     f"(benchmark: {spec['variants'].get(algo)!r})")
    if args.get("hyperparams") and not _same_as_todays_entry(algo, args, config, spec):
        wrong.append(f"hyperparams={args['hyperparams']!r} (benchmark: none, or only what "
                     "today's entry holds)")
    steps = int(config.get("n_timesteps", -1))
    if up_to is None and steps != spec["budget"]:
        wrong.append(f"n_timesteps={config.get('n_timesteps')!r} (benchmark: {spec['budget']})")
    elif up_to is not None and steps < up_to:
        wrong.append(f"n_timesteps={config.get('n_timesteps')!r} (read up to {up_to})")
    if wrong:
        raise ValueError(f"run {run_dir} did not run the benchmark's protocol: "
                         + "; ".join(wrong))
    return int(args["seed"]), steps


def merge_benchmarks(
    parts: Sequence[str | Path], out: str | Path,
    runs: Mapping[str, Sequence[str | Path]] | None = None, command: str = "",
    up_to: int | None = None, protocol: BenchmarkSpec | None = None,
) -> dict[str, Any]:
    """One benchmark from parts run apart (one process per core) and from runs made outside
    it (``runs``: algo -> run folders, e.g. a training run of the same protocol), checked to
    share the protocol; summarised into ``out``.  An (algo, seed) met twice is an error
    naming both places, and nothing is written before every check has passed.

    Without parts, ``protocol`` is the protocol the runs must share (its algos and seeds are
    ignored: they are the runs'), and the hand-engineered reference is evaluated on its
    trials once every run has passed its check.

    ``up_to`` (env steps) lets parts and runs of different budgets join: each is read up to
    ``up_to`` steps, which is the benchmark's budget, and must have trained at least that
    far.  Only honest where the longer runs' first ``up_to`` steps are the shorter run they
    would have been (no schedule over the total budget); the summary names the cut runs."""
    if up_to is not None:
        check_integer("up_to", up_to, unit=" env steps", error=ValueError)
    manifests = []
    for part in map(Path, parts):
        if not (part / MANIFEST).is_file():
            raise FileNotFoundError(f"{part} holds no {MANIFEST}")
        manifests.append((part, json.loads((part / MANIFEST).read_text())))
    if manifests and protocol is not None:
        raise ValueError("give benchmark folders or a protocol for the runs, not both")
    if manifests:
        first_part, first = manifests[0]
        spec = dict(first["spec"])
    elif protocol is not None and runs:
        first, spec = {}, {**asdict(protocol), "algos": [], "seeds": []}
    else:
        raise ValueError("merge needs at least one benchmark folder (its spec and reference), "
                         "or runs and the protocol they share")
    variants: dict[str, str] = {} if manifests else dict(spec["variants"])
    seen: dict[tuple[str, int], str] = {}
    seeded: dict[str, list[tuple[int, str]]] = {}

    def add(algo: str, run: str | Path, seed: int, where: str) -> None:
        if (algo, seed) in seen:
            raise ValueError(f"{algo} seed {seed} is in both {seen[(algo, seed)]} and {where}")
        seen[(algo, seed)] = where
        seeded.setdefault(algo, []).append((seed, str(run)))

    cut: dict[str, int] = {}
    for part, manifest in manifests:
        budget = int(manifest["spec"].get("budget", 0))
        if up_to is not None and budget < up_to:
            raise ValueError(f"{part} has budget={budget}, less than the {up_to} steps it "
                             "is to be read up to")
        for name in SHARED_FIELDS:
            if name == "budget" and up_to is not None:
                continue
            if manifest["spec"].get(name) != spec.get(name):
                raise ValueError(f"{part} has {name}={manifest['spec'].get(name)!r}, "
                                 f"{first_part} {spec.get(name)!r}")
        ref, ref0 = manifest.get("reference"), first.get("reference")
        if (ref is None) != (ref0 is None) or (
                ref is not None and not np.allclose(ref["distances"], ref0["distances"])):
            raise ValueError(f"{part} and {first_part} have different reference trials")
        for algo, variant in manifest["spec"].get("variants", {}).items():
            if variants.setdefault(algo, variant) != variant:
                raise ValueError(f"{algo} ran variant {variant!r} in {part}, "
                                 f"{variants[algo]!r} elsewhere")
        for algo, dirs in manifest["runs"].items():
            for run in dirs:
                add(algo, run, int(run_settings(run)[0]["seed"]), str(part))
                if up_to is not None and budget > up_to:
                    cut[str(run)] = budget
    spec["variants"] = variants
    if up_to is not None:
        spec["budget"] = up_to
    for algo, dirs in (runs or {}).items():
        for run in dirs:
            seed, steps = _check_run_joins(algo, Path(run), spec, up_to)
            add(algo, run, seed, str(run))
            if up_to is not None and steps > up_to:
                cut[str(run)] = steps
    # the first part's algos first, then the others as met; seeds ascending within each algo,
    # whichever part ran them
    spec["algos"] = [a for a in dict.fromkeys([*spec["algos"], *seeded]) if a in seeded]
    spec["seeds"] = sorted({seed for _, seed in seen})
    merged = {algo: [run for _, run in sorted(pairs)] for algo, pairs in seeded.items()}
    reference = first.get("reference") if manifests else reference_distance(protocol)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    manifest = {
        "spec": spec, "command": command, "runs": merged, "reference": reference,
        "parts": [{"folder": str(p), "command": m.get("command", ""),
                   "elapsed_s": m.get("elapsed_s"), "machine": m.get("machine", "")}
                  for p, m in manifests],
        "added_runs": {algo: [str(r) for r in dirs] for algo, dirs in (runs or {}).items()},
    }
    if cut:
        manifest["cut_runs"] = cut
    write_text(out / MANIFEST, json.dumps(manifest, indent=2) + "\n")
    return summarize(out)


def summarize(
    out: str | Path,
    runs: Mapping[str, Sequence[str | Path]] | None = None,
    reference: float | None = None,
    seconds: float | None = None,
    grid_step: int | None = None,
) -> dict[str, Any]:
    """Tables, plot and ``summary.json`` from the manifest in ``out`` (or from ``runs``);
    the learning-curve table has a row every ``grid_step`` env steps (default: the
    benchmark's evaluation frequency, else a tenth of the longest run)."""
    if grid_step is not None:
        check_integer("grid_step", grid_step, unit=" env steps", error=ValueError)
    out = Path(out)
    manifest: dict[str, Any] = {}
    if (out / MANIFEST).is_file():
        manifest = json.loads((out / MANIFEST).read_text())
    runs = runs if runs is not None else manifest.get("runs")
    if not runs:
        raise FileNotFoundError(f"no runs given and no {out / MANIFEST} listing them")
    spec = manifest.get("spec", {})
    seconds = seconds if seconds is not None else float(spec.get("eval_seconds", 60.0))
    if reference is None and manifest.get("reference"):
        reference = float(manifest["reference"]["mean_distance"])
    cut = manifest.get("cut_runs") or {}

    def curve(run: str | Path) -> Curve:
        c = Curve.from_run(run, Path(run).name)
        return curve_up_to(c, int(spec["budget"])) if str(run) in cut else c

    summaries = [
        AlgoSummary(algo, tuple(curve(r) for r in dirs), reference)
        for algo, dirs in runs.items()
        if dirs
    ]
    if not summaries:
        raise ValueError(f"the runs listed for {out} are empty")
    step = int(grid_step or spec.get("eval_freq")
               or max(1, int(max(s.steps.max() for s in summaries)) // 10))
    top = int(max(s.steps.max() for s in summaries))
    grid = np.arange(0, top + 1, step, dtype=np.float64)
    env = spec.get("env", "")
    title = f"{env}: harness distance vs budget" if env else ""
    plot_learning_curves(summaries, out / "learning_curves.png", seconds, title)
    table = markdown_table(summaries, seconds)
    curve_table = markdown_curve_table(summaries, grid)
    header = [f"# Benchmark {env}".rstrip(), ""]
    if manifest.get("parts") or manifest.get("added_runs"):
        if manifest.get("parts"):
            header += ["Run in parts, side by side, then merged:", "", "```bash"]
            header += [p["command"] for p in manifest["parts"]]
        else:
            header += ["Gathered from training runs of one protocol:", "", "```bash"]
        header += [manifest.get("command", ""), "```"]
        header += [""] + [f"- `{p['folder']}`: {p['elapsed_s']:.0f} s ({p['machine']})"
                          for p in manifest.get("parts", []) if p.get("elapsed_s")]
        for algo, dirs in manifest.get("added_runs", {}).items():
            header.append(f"- {algo}: training runs of the same protocol, "
                          + ", ".join(f"`{d}`" for d in dirs))
        if cut:
            header.append(f"- read up to the budget of {spec.get('budget'):,} env steps: "
                          + ", ".join(f"`{run}` ({steps:,} steps)" for run, steps in cut.items()))
        header += ["", "Train times are wall-clock seconds without the evaluations; they follow "
                   "the machine's load, so compare them within one benchmark only.", ""]
    elif manifest.get("command"):
        header += ["Command:", "", "```bash", manifest["command"], "```", ""]
    if spec:
        header += [
            f"Budget {spec.get('budget'):,} env steps per run, seeds {spec.get('seeds')}, "
            f"harness evaluation every {spec.get('eval_freq'):,} steps: "
            f"{spec.get('eval_trials')} trials of {seconds:g} s, seed {spec.get('eval_seed')}, "
            f"scenario {spec.get('scenario') or 'normal'}; variants {spec.get('variants') or {}}.",
            f"Each run's budget is {spec.get('budget', 0) * CONTROL_DT / 60:.1f} simulated minutes "
            f"of experience ({spec.get('budget', 0) / PAPER_MDGPS_STEPS:.1%} of the paper's "
            f"{PAPER_MDGPS_STEPS:,}-step MDGPS schedule, zoo_configs/mdgps.yml).",
            "",
        ]
    if manifest.get("reference"):
        ref = manifest["reference"]
        header += [
            f"Hand-engineered gait on the same trials: {ref['mean_distance']:.2f} ± "
            f"{ref['std_distance']:.2f} m.",
            "",
        ]
    if manifest.get("elapsed_s"):
        header += [f"Whole benchmark: {manifest['elapsed_s']:.0f} s ({manifest.get('machine')}). "
                   "Train times are wall-clock seconds without the evaluations; they follow the "
                   "machine's load, so compare them within one benchmark only.", ""]
    text = "\n".join(header) + "\n## Summary\n\n" + table + "\n## Learning curves (m)\n\n"
    text += curve_table + "\n![learning curves](learning_curves.png)\n"
    (out / "summary.md").write_text(text)
    summary = {
        "spec": spec,
        "reference": manifest.get("reference"),
        "algos": [s.to_dict() for s in summaries],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary

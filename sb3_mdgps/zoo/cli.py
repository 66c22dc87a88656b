"""Command line of the runner: ``python -m sb3_mdgps.zoo {train,evaluate,benchmark,plot}``.

Options follow rl-baselines3-zoo's names (``--algo``, ``--env``, ``-n``, ``-f``,
``--env-kwargs k:v``, ``--eval-freq``, ``--save-freq``).  ``k:v`` values are read as Python
literals (``n_steps:256``, ``net_arch:[64,64]``) by a safe parser, or as plain strings
(``observation_mode:limited``); nothing is ever evaluated.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from sb3_mdgps.zoo.config import EXPRESSION_KEYS, ConfigError
from sb3_mdgps.zoo.literals import LiteralError, parse_key_values

if TYPE_CHECKING:
    from sb3_mdgps.zoo.benchmark import BenchmarkSpec
    from sb3_mdgps.zoo.train import TrainOptions


def _train_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train one run (or --resume one)")
    p.add_argument("--algo", required=True, help="mdgps, ppo or sac")
    p.add_argument("--env", default="SuperBall-v0", help="gymnasium env id")
    p.add_argument("--conf", "-conf", "--conf-file", dest="conf", default=None,
                   help="hyperparameter file (default zoo_configs/<algo>.yml)")
    p.add_argument("--variant", default=None, help="use the entry <env>/<variant> of the file")
    p.add_argument("-n", "--n-timesteps", type=int, default=None, help="env steps to train")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("-f", "--log-folder", default="logs", help="runs go to LOGDIR/<algo>/<env>_<n>")
    p.add_argument("--env-kwargs", nargs="+", default=None, metavar="K:V")
    p.add_argument("-params", "--hyperparams", nargs="+", default=None, metavar="K:V",
                   help="override hyperparameters of the file")
    p.add_argument("--eval-freq", type=int, default=0,
                   help="harness evaluation every N env steps (0: none)")
    p.add_argument("--eval-trials", "--eval-episodes", dest="eval_trials", type=int, default=5)
    p.add_argument("--eval-seconds", type=float, default=60.0)
    p.add_argument("--eval-seed", type=int, default=0)
    p.add_argument("--eval-scenario", default=None, help="Table I preset (default normal)")
    p.add_argument("--save-freq", type=int, default=None,
                   help="checkpoint every N env steps (default: a tenth of the budget, at "
                   "most 25,000; 0: only when interrupted)")
    p.add_argument("--vec-env", default="dummy", choices=["dummy", "subproc"])
    p.add_argument("--device", default="cpu")
    p.add_argument("--verbose", type=int, default=1)
    p.add_argument("--resume", action="store_true",
                   help="continue run --exp-id (default: the latest) from its last checkpoint, "
                   "with the run's saved config.yml and args.yml (only -n may raise the budget)")
    p.add_argument("--exp-id", type=int, default=0, help="run id for --resume (0: latest)")
    _add_threads(p, "the run's own (--resume), else 1")
    _add_optimize(p)


def _add_optimize(p: argparse.ArgumentParser) -> None:
    """rl-baselines3-zoo's hyperparameter search options (see :mod:`.optimize`)."""
    g = p.add_argument_group(
        "hyperparameter search (-optimize)",
        "each trial trains -n env steps with harness evaluations (--eval-trials, "
        "--eval-seconds, ...) reported to the pruner; the study goes to LOGDIR/optimize/STUDY",
    )
    g.add_argument("-optimize", "--optimize-hyperparameters", dest="optimize",
                   action="store_true", help="search hyperparameters with Optuna")
    g.add_argument("--n-trials", type=int, default=500,
                   help="trials of this command, all its --n-jobs workers together")
    g.add_argument("--n-jobs", type=int, default=1, help="worker processes")
    g.add_argument("--sampler", default="tpe", choices=["random", "tpe"])
    g.add_argument("--pruner", default="median", choices=["halving", "median", "none"])
    g.add_argument("--n-startup-trials", type=int, default=10,
                   help="random trials before TPE, and trials before the median pruner prunes")
    g.add_argument("--n-evaluations", type=int, default=None,
                   help="evaluations per trial, every n_timesteps // N env steps (default: one "
                   "per 25,000 steps, at least one)")
    g.add_argument("--storage", default=None,
                   help="Optuna storage URL (sqlite:///f.db, postgresql://...) or journal file "
                   "(PATH.log) shared by processes and machines (default: SQLite in the "
                   "study's folder)")
    g.add_argument("--study-name", default=None, help="default: ALGO_ENV[_VARIANT]")
    g.add_argument("--max-total-trials", type=int, default=None,
                   help="stop once the study has this many trials (complete, pruned or "
                   "running, on every worker and machine)")
    g.add_argument("--search-space", default=None,
                   help="search space (sb3_mdgps/zoo/search_spaces.py; default: the algo's)")
    g.add_argument("--fail-stale-trials", action="store_true",
                   help="first mark failed every trial the storage still lists as running, "
                   "on any machine (only once every worker of the study has stopped: a "
                   "journal file moved to another machine, say)")


def _add_threads(p: argparse.ArgumentParser, default: str) -> None:
    p.add_argument("--threads", type=int, default=None,
                   help=f"torch/BLAS threads (default: {default}, the fastest measured, "
                   "benchmarks/results/threads.json)")


def _add_run_selection(p: argparse.ArgumentParser, verb: str) -> None:
    """The options that pick a run and its model (``evaluate``, ``export``)."""
    p.add_argument("--algo", required=True)
    p.add_argument("--env", default="SuperBall-v0")
    p.add_argument("-f", "--log-folder", default="logs")
    p.add_argument("--exp-id", type=int, default=0, help="run id (0: latest)")
    p.add_argument("--load-checkpoint", type=int, default=None, metavar="STEPS",
                   help=f"{verb} the checkpoint at STEPS instead of the final model")
    p.add_argument("--load-best", action="store_true",
                   help=f"{verb} best_model.zip (the best evaluation during training)")


def _evaluate_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("evaluate", help="evaluate a run's model on the harness")
    _add_run_selection(p, "evaluate")
    p.add_argument("--scenario", default=None, help="Table I preset (default normal)")
    p.add_argument("--n-trials", type=int, default=5)
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=None, help="write the trials to this JSON file")
    _add_threads(p, "1")


def _benchmark_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("benchmark", help="MDGPS vs PPO vs SAC at equal env-step budgets")
    p.add_argument("--env", default="SuperBall-v0")
    p.add_argument("--algos", nargs="+", default=["mdgps", "ppo", "sac"])
    p.add_argument("-n", "--budget", type=int, default=100_000, help="env steps per run")
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--eval-freq", type=int, default=10_000)
    p.add_argument("--eval-trials", type=int, default=3)
    p.add_argument("--eval-seconds", type=float, default=60.0)
    p.add_argument("--eval-seed", type=int, default=0)
    p.add_argument("--scenario", default=None)
    p.add_argument("--variant", nargs="+", default=None, metavar="ALGO:VARIANT",
                   help="config variant per algo, e.g. mdgps:quick")
    p.add_argument("--env-kwargs", nargs="+", default=None, metavar="K:V")
    p.add_argument("--conf-dir", default=None, help="folder of <algo>.yml (default zoo_configs)")
    p.add_argument("--threads", type=int, default=1, help="torch/BLAS threads (equal for all)")
    p.add_argument("-f", "--log-folder", default=None, help="runs folder (default OUT/runs)")
    p.add_argument("--out", type=Path, default=Path("results/benchmark"))
    p.add_argument("--merge", type=Path, nargs="+", default=None, metavar="FOLDER",
                   help="train nothing: merge these benchmark folders (run apart, say one "
                   "process per core) into --out")
    p.add_argument("--add-runs", nargs="+", default=None, metavar="ALGO:RUN_DIR",
                   help="training runs of the same protocol to count as seeds (train "
                   "nothing); without --merge they must share the protocol of -n and the "
                   "--eval-*, --scenario, --variant, --env-kwargs flags")
    p.add_argument("--up-to", type=int, default=None, metavar="STEPS",
                   help="with --merge or --add-runs: read every part and run up to STEPS env "
                   "steps (the budget, in place of -n), so runs trained longer join; without "
                   "it budgets must match")


def _plot_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot", help="learning curves and tables of a benchmark or of runs")
    p.add_argument("--out", type=Path, default=Path("results/benchmark"),
                   help="benchmark folder (its benchmark.json lists the runs) and output folder")
    p.add_argument("--runs", nargs="+", default=None, metavar="ALGO:RUN_DIR",
                   help="plot these run folders instead of the benchmark's; a name given "
                   "more than once pools its runs as seeds (mean +- std)")
    p.add_argument("--reference", type=float, default=None, help="reference distance (m)")
    p.add_argument("--seconds", type=float, default=None, help="seconds per evaluation trial")
    p.add_argument("--grid-step", type=int, default=None, metavar="STEPS",
                   help="a row of the learning-curve table every STEPS env steps (default: the "
                   "benchmark's --eval-freq, else a tenth of the longest run)")


def _export_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="write a run's policy for the Table I runner")
    _add_run_selection(p, "export")
    p.add_argument("--out", type=Path, required=True,
                   help="path without suffix, e.g. results/table1_ntrt/models/mdgps_full_6")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sb3_mdgps.zoo", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    for add in (_train_parser, _evaluate_parser, _export_parser, _benchmark_parser,
                _plot_parser):
        add(sub)
    return p


def _hyperparams(items: list[str] | None) -> dict:
    """``--hyperparams``: expression keys (policy_kwargs, ...) stay strings for the config
    parser (so they are saved as written); other values are literals."""
    raw = {}
    for item in items or []:
        key, _, value = item.partition(":")
        if key in EXPRESSION_KEYS:
            raw[key] = value
        else:
            raw.update(parse_key_values([item], "--hyperparams"))
    return raw


def _pair(item: str, option: str) -> tuple[str, str]:
    key, sep, value = item.partition(":")
    if not sep or not key or not value:
        raise ConfigError(f"{option} expects NAME:VALUE, got {item!r}")
    return key, value


def _pairs(items: list[str] | None, option: str) -> dict[str, str]:
    return dict(_pair(item, option) for item in items or [])


def _train_options(args: argparse.Namespace) -> TrainOptions:
    from sb3_mdgps.zoo.train import DEFAULT_THREADS, TrainOptions

    return TrainOptions(
        algo=args.algo, env=args.env, conf=args.conf, variant=args.variant,
        n_timesteps=args.n_timesteps, seed=args.seed, log_folder=args.log_folder,
        env_kwargs=parse_key_values(args.env_kwargs, "--env-kwargs"),
        hyperparams=_hyperparams(args.hyperparams), eval_freq=args.eval_freq,
        eval_trials=args.eval_trials, eval_seconds=args.eval_seconds,
        eval_seed=args.eval_seed, eval_scenario=args.eval_scenario,
        save_freq=args.save_freq, vec_env=args.vec_env, device=args.device,
        verbose=args.verbose,
        threads=DEFAULT_THREADS if args.threads is None else args.threads,
    )


def _optimize(args: argparse.Namespace) -> int:
    from sb3_mdgps.zoo.optimize import StudyOptions, run_study

    if args.resume:
        raise ConfigError("--resume continues one run; to continue a study, run the same "
                          "-optimize command again (same --study-name and --storage)")
    report = run_study(StudyOptions(
        train=_train_options(args), n_trials=args.n_trials, n_jobs=args.n_jobs,
        sampler=args.sampler, pruner=args.pruner, n_startup_trials=args.n_startup_trials,
        n_evaluations=args.n_evaluations, storage=args.storage, study_name=args.study_name,
        max_total_trials=args.max_total_trials, search_space=args.search_space,
        fail_stale_trials=args.fail_stale_trials,
    ))
    return report.exit_code


def _train(args: argparse.Namespace) -> int:
    from sb3_mdgps.zoo.train import resume, train

    if args.optimize:
        return _optimize(args)
    if args.resume:
        paths = resume(args.log_folder, args.algo, args.env, args.exp_id, args.n_timesteps,
                       threads=args.threads)
    else:
        paths = train(_train_options(args))
    print(f"run folder: {paths.root}")
    return 0


def _checkpoint(args: argparse.Namespace) -> int | str | None:
    if args.load_best and args.load_checkpoint is not None:
        raise ConfigError("--load-best and --load-checkpoint exclude each other")
    return "best" if args.load_best else args.load_checkpoint


def _export(args: argparse.Namespace) -> int:
    from sb3_mdgps.zoo.export import export_run_policy

    meta = export_run_policy(args.log_folder, args.algo, args.env, args.out, args.exp_id,
                             _checkpoint(args))
    print(f"wrote {meta} and the policy beside it")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from sb3_mdgps.zoo.evaluate import evaluate_run
    from sb3_mdgps.zoo.train import DEFAULT_THREADS, limit_threads

    checkpoint = _checkpoint(args)
    threads = DEFAULT_THREADS if args.threads is None else args.threads
    if threads < 1:
        raise ConfigError(f"--threads must be an integer >= 1, got {threads}")
    with limit_threads(threads):
        result = evaluate_run(
            args.log_folder, args.algo, args.env, args.exp_id, checkpoint, args.scenario,
            args.n_trials, args.seconds, args.seed, args.out,
        )
    for t in result.trials:
        print(f"trial {t.trial} (face {t.face}): {t.distance:.3f} m in {t.seconds:g} s")
    print(f"{result.agent} on {result.scenario}: {result.mean_distance:.3f} "
          f"+- {result.std_distance:.3f} m")
    return 0


def _runs_by_name(items: list[str], option: str) -> dict[str, list[str]]:
    """``ALGO:RUN_DIR`` items; a repeated name is more seeds, not an override."""
    runs: dict[str, list[str]] = {}
    for item in items:
        algo, run_dir = _pair(item, option)
        runs.setdefault(algo, []).append(run_dir)
    return runs


def _benchmark_spec(args: argparse.Namespace) -> BenchmarkSpec:
    from sb3_mdgps.zoo.benchmark import BenchmarkSpec

    return BenchmarkSpec(
        env=args.env, algos=tuple(args.algos), budget=args.budget, seeds=tuple(args.seeds),
        eval_freq=args.eval_freq, eval_trials=args.eval_trials, eval_seconds=args.eval_seconds,
        eval_seed=args.eval_seed, scenario=args.scenario,
        variants=_pairs(args.variant, "--variant"),
        env_kwargs=parse_key_values(args.env_kwargs, "--env-kwargs"),
        conf_dir=args.conf_dir, threads=args.threads,
    )


def _benchmark(args: argparse.Namespace, argv: list[str]) -> int:
    from sb3_mdgps.zoo.benchmark import merge_benchmarks, run_benchmark

    command = "python -m sb3_mdgps.zoo " + shlex.join(argv)
    if args.up_to is not None and not (args.merge or args.add_runs):
        raise ConfigError("--up-to needs --merge or --add-runs (the parts or runs it reads)")
    if args.merge or args.add_runs:
        # training runs alone: the protocol flags are the one they must share
        protocol = None if args.merge else _benchmark_spec(args)
        try:
            merge_benchmarks(args.merge or [], args.out,
                             _runs_by_name(args.add_runs or [], "--add-runs"), command,
                             up_to=args.up_to, protocol=protocol)
        except ValueError as exc:  # parts that do not fit together: a usage error
            raise ConfigError(str(exc)) from exc
        print((Path(args.out) / "summary.md").read_text())
        return 0
    summary = run_benchmark(_benchmark_spec(args), args.out, args.log_folder, command)
    print((Path(args.out) / "summary.md").read_text())
    return 0 if summary else 1


def _plot(args: argparse.Namespace) -> int:
    from sb3_mdgps.zoo.benchmark import summarize

    runs = _runs_by_name(args.runs, "--runs") if args.runs else None
    try:
        summarize(args.out, runs, args.reference, args.seconds, args.grid_step)
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc
    print(f"wrote {args.out / 'learning_curves.png'}, summary.md, summary.json")
    return 0


def main(argv: list[str] | None = None) -> int:
    from sb3_mdgps.zoo.train import TrainingInterrupted

    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser().parse_args(argv)
    try:
        if args.command == "train":
            return _train(args)
        if args.command == "evaluate":
            return _evaluate(args)
        if args.command == "export":
            return _export(args)
        if args.command == "benchmark":
            return _benchmark(args, argv)
        return _plot(args)
    except (ConfigError, LiteralError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except TrainingInterrupted as exc:
        print(exc, file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("interrupted; continue a run from its last checkpoint with train --resume",
              file=sys.stderr)
        return 130

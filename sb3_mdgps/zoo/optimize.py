"""Hyperparameter search: ``python -m sb3_mdgps.zoo train ... -optimize``, with Optuna.

rl-baselines3-zoo's options and conventions (``--n-trials``, ``--n-jobs``, ``--sampler``,
``--pruner``, ``--n-startup-trials``, ``--n-evaluations``, ``--storage``, ``--study-name``,
``--max-total-trials``, ``-n`` per trial).  Each trial draws hyperparameters from a search
space (:mod:`sb3_mdgps.zoo.search_spaces`) over the config entry the command names, and is a
normal training run (:func:`sb3_mdgps.zoo.train.train`) with harness evaluations every
``n_timesteps // n_evaluations`` env steps, the same trials as ``--eval-freq`` takes
(``--eval-trials``, ``--eval-seconds``, ``--eval-seed``, ``--eval-scenario``).  Each
evaluation's mean distance is reported to the pruner, which may stop the trial there (with its
model saved); the trial's value is its last evaluation's mean distance (m), maximised.  A
trial whose training raises is recorded as failed, with its error in the user attribute
``error``, and the study goes on.

Layout (``LOGDIR/optimize/<study>/``)::

    study.db                      the study (SQLite) unless --storage names another
    trial_<k>/<algo>/<env>_1/     trial k's run folder (evaluate or export it with
                                  -f LOGDIR/optimize/<study>/trial_<k>)
    best.yml                      the best trial's hyperparameters as a zoo config entry
    trials.csv, summary.json      every trial (state, value, parameters, error, run folder)
    history.png                   the optimisation history

The storage is an Optuna storage URL (``sqlite:///file.db``, ``postgresql://...``,
``mysql+pymysql://...``) or a journal file (a path ending in ``.log``, or ``journal:PATH``):
any number of processes and machines given the same ``--storage`` and ``--study-name`` work
on one study, and running the command again continues it.  ``--n-jobs N`` runs N worker
processes here.  ``--n-trials`` counts this command's trials (all its workers together);
``--max-total-trials`` the study's trials on every worker and machine (complete, pruned and
running), whichever limit comes first.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import multiprocessing
import os
import re
import shlex
import socket
import sys
import traceback
import warnings
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import yaml
from optuna.storages import BaseStorage
from optuna.trial import FrozenTrial, TrialState

from sb3_mdgps.zoo.algos import get_algo
from sb3_mdgps.zoo.config import ConfigError, RunConfig, build_config, check_integer
from sb3_mdgps.zoo.environment import agent_env_kwargs
from sb3_mdgps.zoo.runs import env_folder_name, run_ids, run_paths, write_text
from sb3_mdgps.zoo.search_spaces import SearchSpace, get_search_space
from sb3_mdgps.zoo.train import (
    TrainingInterrupted,
    TrainOptions,
    check_eval_env,
    eval_scenario,
    limit_threads,
    train,
)

SAMPLERS = ("random", "tpe")
PRUNERS = ("halving", "median", "none")
#: Trials that count towards ``--max-total-trials`` (rl-zoo's: running ones too, so that N
#: workers do not overshoot by N).
COUNTED_STATES = (TrialState.COMPLETE, TrialState.PRUNED, TrialState.RUNNING)
#: What defines a study's objective: a command whose values differ is refused on its study.
OBJECTIVE_ATTRS = ("algo", "env", "search_space", "n_timesteps", "evaluation")
#: Folder of the studies in the log folder.
STUDIES_FOLDER = "optimize"
#: Evaluations per trial when ``--n-evaluations`` is not given: one every this many env steps
#: (rl-zoo's default ``--eval-freq``), at least one.
DEFAULT_EVAL_STEPS = 25_000
#: RDB storages: a running trial sends a heartbeat every this many seconds, and a trial
#: without one for the grace period is marked failed (its process died) by the next worker
#: that starts a trial.
HEARTBEAT_S, GRACE_S = 60, 600
_STUDY_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")


class TrialFailed(Exception):
    """A trial's training raised (or gave no finite distance); the study goes on."""


@dataclass
class StudyOptions:
    """The options of ``train -optimize`` (``train`` holds the run options shared by every
    trial; its ``hyperparams`` are fixed for the study, over the drawn values)."""

    train: TrainOptions
    n_trials: int = 500
    n_jobs: int = 1
    sampler: str = "tpe"
    pruner: str = "median"
    n_startup_trials: int = 10
    n_evaluations: int | None = None
    storage: str | None = None
    study_name: str | None = None
    max_total_trials: int | None = None
    search_space: str | None = None
    fail_stale_trials: bool = False

    def check(self) -> None:
        for name, low in (("n_trials", 1), ("n_jobs", 1), ("n_startup_trials", 0),
                          ("n_evaluations", 1), ("max_total_trials", 1)):
            value = getattr(self, name)
            if value is None and name in ("n_evaluations", "max_total_trials"):
                continue
            check_integer(name, value, low)
        if self.sampler not in SAMPLERS:
            raise ConfigError(f"unknown sampler {self.sampler!r}; valid: {', '.join(SAMPLERS)}")
        if self.pruner not in PRUNERS:
            raise ConfigError(f"unknown pruner {self.pruner!r}; valid: {', '.join(PRUNERS)}")
        if self.study_name is not None and not _STUDY_NAME.match(self.study_name):
            raise ConfigError(f"study name {self.study_name!r} must be letters, digits and "
                              "_.+- (it names the study's folder)")
        if self.train.eval_freq:
            raise ConfigError("-optimize evaluates every n_timesteps // --n-evaluations env "
                              "steps; leave out --eval-freq")
        self.train.check()


@dataclass(frozen=True)
class StudyPlan:
    """A validated study: what every worker needs (cheap to rebuild from the options)."""

    options: StudyOptions
    config: RunConfig
    space: SearchSpace
    study_name: str
    folder: Path
    storage: str
    n_evaluations: int
    eval_freq: int

    @property
    def objective_attrs(self) -> dict[str, Any]:
        t = self.options.train
        return {
            "algo": t.algo, "env": t.env, "search_space": self.space.name,
            "n_timesteps": self.config.n_timesteps,
            "evaluation": {"trials": t.eval_trials, "seconds": t.eval_seconds,
                           "seed": t.eval_seed, "scenario": t.eval_scenario},
        }

    def trial_folder(self, number: int) -> Path:
        return self.folder / f"trial_{number}"


def default_study_name(options: TrainOptions) -> str:
    """``<algo>_<env>`` (``_<variant>`` added), the name a repeated command finds again."""
    name = f"{options.algo}_{env_folder_name(options.env)}"
    return name + (f"_{options.variant}" if options.variant else "")


def study_folder(log_folder: str | Path, study_name: str) -> Path:
    return Path(log_folder) / STUDIES_FOLDER / study_name


def is_journal(storage: str) -> bool:
    return storage.startswith("journal:") or storage.endswith(".log")


def _journal_path(storage: str) -> Path:
    path = storage[len("journal:"):] if storage.startswith("journal:") else storage
    return Path(path[2:] if path.startswith("//") else path)


def shown(storage: str) -> str:
    """A storage URL as printed and saved: without its password."""
    if is_journal(storage) or "://" not in storage:
        return storage
    try:
        from sqlalchemy.engine import make_url

        return make_url(storage).render_as_string(hide_password=True)
    except Exception:  # not a URL SQLAlchemy reads: show its scheme only
        return storage.split("://", 1)[0] + "://..."


def open_storage(storage: str) -> BaseStorage:
    """The Optuna storage of ``storage`` (an RDB URL or a journal file); anything it cannot
    open is a :class:`ConfigError` saying why, before any trial runs."""
    if is_journal(storage):
        path = _journal_path(storage)
        if not str(path) or path.is_dir():
            raise ConfigError(f"journal storage {storage!r} must name a file")
        if not path.parent.is_dir():
            raise ConfigError(f"journal storage {storage!r}: folder {path.parent} does not "
                              "exist")
        try:
            from optuna.storages.journal import JournalFileBackend

            return optuna.storages.JournalStorage(JournalFileBackend(str(path)))
        except Exception as exc:  # a clear error, whatever the backend raised
            raise ConfigError(f"cannot open the journal storage {storage!r}: "
                              f"{type(exc).__name__}: {exc}") from None
    if "://" not in storage:
        raise ConfigError(
            f"storage {storage!r} is neither a database URL (sqlite:///study.db, "
            "postgresql://user:password@host/db, mysql+pymysql://...) nor a journal file (a "
            "path ending in .log, or journal:PATH)"
        )
    engine_kwargs = {"connect_args": {"timeout": 60}} if storage.startswith("sqlite") else {}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return optuna.storages.RDBStorage(storage, engine_kwargs=engine_kwargs,
                                              heartbeat_interval=HEARTBEAT_S,
                                              grace_period=GRACE_S)
    except Exception as exc:  # SQLAlchemy's errors, a missing driver...
        raise ConfigError(f"cannot open the storage {shown(storage)!r}: {type(exc).__name__}: "
                          f"{str(exc).splitlines()[0] if str(exc) else ''}") from None


def sampler_seed(seed: int) -> int:
    """The sampler's seed: ``seed`` mixed with this machine and process, so that workers,
    machines and continuations of a study never draw the same random start-up trials (a
    study's draws are not reproducible; each trial's are in its parameters)."""
    host = zlib.crc32(socket.gethostname().encode())
    return int(np.random.SeedSequence([seed, host, os.getpid()]).generate_state(1)[0])


def make_sampler(name: str, n_startup_trials: int, seed: int) -> optuna.samplers.BaseSampler:
    """rl-zoo's samplers: random, or multivariate TPE after ``n_startup_trials`` random ones."""
    if name == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    if name == "tpe":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return optuna.samplers.TPESampler(n_startup_trials=n_startup_trials, seed=seed,
                                              multivariate=True)
    raise ConfigError(f"unknown sampler {name!r}; valid: {', '.join(SAMPLERS)}")


def make_pruner(name: str, n_startup_trials: int, n_evaluations: int) -> optuna.pruners.BasePruner:
    """rl-zoo's pruners: successive halving, the median rule after ``n_startup_trials`` trials
    and a third of the evaluations, or none."""
    if name == "halving":
        return optuna.pruners.SuccessiveHalvingPruner(min_resource=1, reduction_factor=4,
                                                      min_early_stopping_rate=0)
    if name == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=n_startup_trials,
                                           n_warmup_steps=n_evaluations // 3)
    if name == "none":
        return optuna.pruners.NopPruner()
    raise ConfigError(f"unknown pruner {name!r}; valid: {', '.join(PRUNERS)}")


def plan_study(options: StudyOptions) -> StudyPlan:
    """Validate the options, the config entry and the search space (one draw of it must make
    a valid config), with no env built and nothing written."""
    options.check()
    t = options.train
    space = get_search_space(options.search_space, t.algo)
    config = build_config(t.algo, t.env, t.conf, t.variant, t.hyperparams, t.env_kwargs,
                          t.n_timesteps)
    verbosity = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # no "study created" for the probe
    try:
        probe = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    finally:
        optuna.logging.set_verbosity(verbosity)
    try:
        drawn = {**space.sample(probe.ask(), config), **t.hyperparams}
    except ConfigError:
        raise
    except Exception as exc:  # a search space that cannot draw
        raise ConfigError(f"search space {space.name!r} cannot draw for {t.algo} on {t.env}: "
                          f"{type(exc).__name__}: {exc}") from exc
    try:
        build_config(t.algo, t.env, t.conf, t.variant, drawn, t.env_kwargs, t.n_timesteps)
    except ConfigError as exc:
        raise ConfigError(f"search space {space.name!r} draws hyperparameters the config "
                          f"does not take: {exc}") from None
    eval_scenario(t.env, t.eval_scenario)
    n_evaluations = options.n_evaluations or max(1, config.n_timesteps // DEFAULT_EVAL_STEPS)
    eval_freq = config.n_timesteps // n_evaluations
    if eval_freq < 1:
        raise ConfigError(f"n_evaluations={n_evaluations} exceeds the trial budget of "
                          f"{config.n_timesteps} env steps")
    name = options.study_name or default_study_name(t)
    folder = study_folder(t.log_folder, name)
    storage = options.storage
    if storage is None:
        storage = f"sqlite:///{(folder / 'study.db').resolve()}"
    return StudyPlan(options, config, space, name, folder, storage, n_evaluations, eval_freq)


def load_study(plan: StudyPlan) -> optuna.Study:
    """The plan's study on its storage, created if new; a study whose objective differs
    from the plan's is a :class:`ConfigError`."""
    if plan.options.storage is None:
        plan.folder.mkdir(parents=True, exist_ok=True)
    storage = open_storage(plan.storage)
    try:
        study = optuna.create_study(storage=storage, study_name=plan.study_name,
                                    direction="maximize", load_if_exists=True)
    except Exception as exc:  # a storage that opens but cannot hold a study
        raise ConfigError(f"cannot open the study {plan.study_name!r} on {shown(plan.storage)}: "
                          f"{type(exc).__name__}: {exc}") from None
    wanted = plan.objective_attrs
    have = {k: study.user_attrs[k] for k in OBJECTIVE_ATTRS if k in study.user_attrs}
    if not have:
        for key, value in wanted.items():
            study.set_user_attr(key, value)
        study.set_user_attr("fixed_hyperparams", plan.options.train.hyperparams)
        study.set_user_attr("command", command_line(sys.argv))
    elif have != {k: wanted[k] for k in have}:
        diff = {k: (have[k], wanted[k]) for k in have if have[k] != wanted[k]}
        raise ConfigError(
            f"study {plan.study_name!r} on {shown(plan.storage)} has another objective: "
            + "; ".join(f"{k}: the study's {a!r}, this command's {b!r}" for k, (a, b) in
                        diff.items())
            + " (use another --study-name)"
        )
    return study


def command_line(argv: list[str]) -> str:
    """The command that ran this process, as a user would type it again: ``python -m
    sb3_mdgps.zoo ...`` for the runner (whose ``argv[0]`` is its ``__main__.py``'s path on
    this machine), else ``argv`` as it is."""
    if argv and Path(argv[0]).parts[-3:] == ("sb3_mdgps", "zoo", "__main__.py"):
        return "python -m sb3_mdgps.zoo " + shlex.join(argv[1:])
    return shlex.join(argv)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def fail_abandoned_trials(study: optuna.Study, every_running: bool = False) -> list[int]:
    """Mark failed the running trials whose worker process on this machine has ended (a
    study killed mid-trial), so that they stop counting towards ``--max-total-trials``;
    returns their numbers.  (Trials of other machines: RDB storages' heartbeats do that.)

    ``every_running`` (``--fail-stale-trials``) fails every trial still marked running, on
    any machine: for a study whose workers have all stopped, such as a journal file carried
    to another machine, whose trials have no heartbeat."""
    host, failed = socket.gethostname(), []
    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        worker = trial.user_attrs.get("worker") or {}
        pid = worker.get("pid")
        if every_running:
            why = (f"still running on {worker.get('host', '?')} (pid {pid}) when "
                   "--fail-stale-trials marked it failed")
        elif worker.get("host") != host or not isinstance(pid, int) or pid == os.getpid():
            continue
        elif not _pid_alive(pid):
            why = f"its worker (pid {pid}) ended during the trial"
        else:
            continue
        storage = study._storage  # Optuna has no public call to fail another's trial
        storage.set_trial_user_attr(trial._trial_id, "error", why)
        storage.set_trial_state_values(trial._trial_id, TrialState.FAIL)
        failed.append(trial.number)
    return failed


@dataclass
class _Reporter:
    """Each harness evaluation of a trial, reported to its pruner (the step is the number of
    evaluation periods done, so trials compare at equal training; the initial policy's
    evaluation is not reported); False stops the trial's training.

    No pruning decision is made at an evaluation at or before ``first_update`` (the env steps
    before the algorithm's first gradient step): such a value measures the initial policy,
    not the hyperparameters, and rl-zoo's median rule pruned SAC trials there (docs/runner.md).
    """

    trial: optuna.Trial
    eval_freq: int
    verbose: int = 0
    first_update: int = 0
    evaluations: list[tuple[int, float]] = field(default_factory=list)
    reported: set[int] = field(default_factory=set)
    pruned: bool = False

    @property
    def last(self) -> float | None:
        return self.evaluations[-1][1] if self.evaluations else None

    def __call__(self, steps: int, mean: float) -> bool:
        self.evaluations.append((int(steps), float(mean)))
        if self.verbose:
            print(f"trial {self.trial.number}: {mean:.3f} m at {steps} env steps", flush=True)
        if steps == 0:
            return True
        step = max(1, steps // self.eval_freq)
        if step in self.reported:
            return True
        self.reported.add(step)
        self.trial.report(float(mean), step)
        if steps > self.first_update and self.trial.should_prune():
            self.pruned = True
            return False
        return True


class Objective:
    """One trial: draw, train with evaluations reported to the pruner, return the last
    evaluation's mean distance."""

    def __init__(self, plan: StudyPlan) -> None:
        self.plan = plan

    def _record_run(self, trial: optuna.Trial, reporter: _Reporter) -> None:
        """The trial's run folder (if training got that far) and its evaluations."""
        trial.set_user_attr("evaluations", reporter.evaluations)
        t = self.plan.options.train
        folder = self.plan.trial_folder(trial.number)
        ids = run_ids(folder, t.algo, t.env)
        if ids:
            trial.set_user_attr("run_folder", str(run_paths(folder, t.algo, t.env, ids[-1]).root))

    def __call__(self, trial: optuna.Trial) -> float:
        plan, t = self.plan, self.plan.options.train
        trial.set_user_attr("worker", {"host": socket.gethostname(), "pid": os.getpid()})
        hyperparams = {**plan.space.sample(trial, plan.config), **t.hyperparams}
        trial.set_user_attr("hyperparams", hyperparams)
        options = dataclasses.replace(
            t, hyperparams=hyperparams, log_folder=str(plan.trial_folder(trial.number)),
            eval_freq=plan.eval_freq, save_freq=0 if t.save_freq is None else t.save_freq,
            verbose=max(0, t.verbose - 1),
        )
        reporter = _Reporter(trial, plan.eval_freq, verbose=t.verbose)
        try:
            config = build_config(t.algo, t.env, t.conf, t.variant, hyperparams, t.env_kwargs,
                                  t.n_timesteps)
            trial.set_user_attr("config", config.raw)
            reporter.first_update = get_algo(t.algo).first_update(config.algo_kwargs,
                                                                  config.n_envs)
            train(options, on_evaluation=reporter)
        except (TrainingInterrupted, KeyboardInterrupt) as exc:
            self._record_run(trial, reporter)
            trial.set_user_attr("error", f"interrupted: {exc or type(exc).__name__}")
            raise
        except Exception as exc:  # any error fails this trial only
            self._record_run(trial, reporter)
            trial.set_user_attr("error", f"{type(exc).__name__}: {exc}")
            trial.set_user_attr("traceback", traceback.format_exc()[-4000:])
            raise TrialFailed(f"{type(exc).__name__}: {exc}") from exc
        self._record_run(trial, reporter)
        if reporter.pruned:
            steps, value = reporter.evaluations[-1]
            raise optuna.TrialPruned(f"{value:.3f} m at {steps} env steps")
        if reporter.last is None or not math.isfinite(reporter.last):
            error = f"the last evaluation's mean distance is {reporter.last}"
            trial.set_user_attr("error", error)
            raise TrialFailed(error)
        return reporter.last


def _shares(total: int, workers: int) -> list[int]:
    return [n for n in (total // workers + (i < total % workers) for i in range(workers)) if n]


def run_worker(plan: StudyPlan, n_trials: int, study: optuna.Study | None = None) -> None:
    """Run up to ``n_trials`` trials of the study (fewer once ``max_total_trials`` is
    reached)."""
    o = plan.options
    study = load_study(plan) if study is None else study
    study.sampler = make_sampler(o.sampler, o.n_startup_trials, sampler_seed(o.train.seed))
    study.pruner = make_pruner(o.pruner, o.n_startup_trials, plan.n_evaluations)
    callbacks = []
    if o.max_total_trials is not None:
        if len(study.get_trials(deepcopy=False, states=COUNTED_STATES)) >= o.max_total_trials:
            return
        callbacks.append(optuna.study.MaxTrialsCallback(o.max_total_trials,
                                                        states=COUNTED_STATES))
    with limit_threads(o.train.threads):
        study.optimize(Objective(plan), n_trials=n_trials, catch=(TrialFailed,),
                       callbacks=callbacks, gc_after_trial=True)


def _worker_main(options: StudyOptions, n_trials: int) -> None:
    """Entry point of a ``--n-jobs`` worker process."""
    _set_optuna_verbosity(options.train.verbose)
    try:
        run_worker(plan_study(options), n_trials)
    except (TrainingInterrupted, KeyboardInterrupt):
        sys.exit(130)


def _set_optuna_verbosity(verbose: int) -> None:
    optuna.logging.set_verbosity(optuna.logging.INFO if verbose else optuna.logging.WARNING)


@dataclass(frozen=True)
class StudyReport:
    """What a finished (or interrupted) command found in its study."""

    study_name: str
    storage: str
    counts: dict[str, int]
    best: FrozenTrial | None
    files: tuple[Path, ...]
    interrupted: bool = False

    @property
    def exit_code(self) -> int:
        return 130 if self.interrupted else 0


def run_study(options: StudyOptions) -> StudyReport:
    """Validate everything, open (or create) the study, run this command's trials on
    ``n_jobs`` workers, then print and write the study's report."""
    _set_optuna_verbosity(options.train.verbose)
    plan = plan_study(options)
    t = options.train
    if options.storage is not None:
        open_storage(plan.storage)  # a bad URL fails now, before the envs are built
    with limit_threads(t.threads):
        check_eval_env(eval_scenario(t.env, t.eval_scenario), agent_env_kwargs(plan.config))
    study = load_study(plan)
    abandoned = fail_abandoned_trials(study, options.fail_stale_trials)
    if abandoned:
        why = ("still marked running (--fail-stale-trials)" if options.fail_stale_trials
               else "whose processes ended during them")
        print(f"marked failed the trials {abandoned}, {why}")
    plan.folder.mkdir(parents=True, exist_ok=True)
    if t.verbose:
        print(f"study {plan.study_name} on {shown(plan.storage)}: {len(study.trials)} trials "
              f"so far; {plan.space.name} search space, {options.sampler} sampler, "
              f"{options.pruner} pruner, {plan.n_evaluations} evaluations of {t.eval_trials} x "
              f"{t.eval_seconds:g} s per trial of {plan.config.n_timesteps} env steps")
    interrupted = False
    shares = _shares(options.n_trials, options.n_jobs)
    try:
        if len(shares) == 1:
            run_worker(plan, shares[0], study)
        else:
            interrupted = _run_processes(options, shares)
    except (TrainingInterrupted, KeyboardInterrupt) as exc:
        print(f"interrupted ({exc or 'KeyboardInterrupt'}); run the same command again to "
              "continue the study", file=sys.stderr)
        interrupted = True
    return write_report(plan, study, interrupted)


def _run_processes(options: StudyOptions, shares: list[int]) -> bool:
    """``--n-jobs`` workers as processes (each trains on its own core); True if interrupted."""
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_worker_main, args=(options, n), name=f"trial-worker-{i}")
             for i, n in enumerate(shares)]
    for p in procs:
        p.start()
    interrupted = False
    try:
        for p in procs:
            p.join()
    except KeyboardInterrupt:  # the workers had the signal too: they save their trials
        interrupted = True
        print("waiting for the workers to stop their trials (signal again to stop them at "
              "once)", file=sys.stderr)
        try:
            for p in procs:
                p.join()
        except KeyboardInterrupt:
            for p in procs:
                p.terminate()
            for p in procs:
                p.join()
    for i, p in enumerate(procs):
        if p.exitcode == 130:
            interrupted = True
        elif p.exitcode:
            print(f"worker {i} ended with exit code {p.exitcode}", file=sys.stderr)
    return interrupted


# ----------------------------------------------------------------------------------- report


def _duration(trial: FrozenTrial) -> float | None:
    if trial.datetime_start is None or trial.datetime_complete is None:
        return None
    return (trial.datetime_complete - trial.datetime_start).total_seconds()


def trial_rows(trials: list[FrozenTrial]) -> list[dict[str, Any]]:
    """One flat row per trial (trials.csv)."""
    names = sorted({k for tr in trials for k in tr.params})
    rows = []
    for tr in trials:
        steps = sorted(tr.intermediate_values)
        row = {
            "number": tr.number, "state": tr.state.name, "value": tr.value,
            "last_step": steps[-1] if steps else None,
            "duration_s": _duration(tr),
            "datetime_start": tr.datetime_start.isoformat() if tr.datetime_start else None,
            "error": tr.user_attrs.get("error"),
            "run_folder": tr.user_attrs.get("run_folder"),
        }
        row.update({f"params_{k}": tr.params.get(k) for k in names})
        rows.append(row)
    return rows


def best_entry(plan: StudyPlan, best: FrozenTrial, counts: dict[str, int]) -> str:
    """The best trial's config as a zoo YAML entry under the env id, with a comment that
    says where it comes from."""
    t = plan.options.train
    entry = best.user_attrs.get("config") or best.user_attrs.get("hyperparams", {})
    evaluation = plan.objective_attrs["evaluation"]
    scenario = evaluation["scenario"] or ("normal" if t.env == "SuperBall-v0" else "default")
    summary = ", ".join(f"{n} {s.lower()}" for s, n in counts.items() if n)
    lines = [
        f"# Best trial of the study {plan.study_name}: trial {best.number}, "
        f"{best.value:.3f} m (the last",
        f"# evaluation's mean distance: {evaluation['trials']} "
        f"trial{'s' if evaluation['trials'] != 1 else ''} of "
        f"{evaluation['seconds']:g} s on {scenario}, seed {evaluation['seed']}), after "
        f"{entry.get('n_timesteps')} env steps;",
        f"# {plan.space.name} search space over {t.conf or f'zoo_configs/{t.algo}.yml'}"
        + (f" ({t.variant})" if t.variant else "") + f"; the study's trials: {summary}.",
        f"# Run folder: {best.user_attrs.get('run_folder')}",
    ]
    body = yaml.safe_dump({t.env: entry}, sort_keys=True, default_flow_style=False,
                          width=1000)
    return "\n".join(lines) + "\n" + body


def plot_history(trials: list[FrozenTrial], path: Path, title: str) -> None:
    """Each trial's value against its number (pruned: its last reported value), and the
    best so far."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    done = [tr for tr in trials if tr.state == TrialState.COMPLETE]
    pruned = [tr for tr in trials if tr.state == TrialState.PRUNED and tr.intermediate_values]
    ax.plot([tr.number for tr in done], [tr.value for tr in done], "o", label="complete")
    if pruned:
        ax.plot([tr.number for tr in pruned],
                [tr.intermediate_values[max(tr.intermediate_values)] for tr in pruned], "x",
                color="grey", label="pruned (its last evaluation)")
    if done:
        done = sorted(done, key=lambda tr: tr.number)
        best = np.maximum.accumulate([tr.value for tr in done])
        ax.step([tr.number for tr in done], best, where="post", color="C3", label="best so far")
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_xlabel("trial")
    ax.set_ylabel("distance (m)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    os.replace(tmp, path)


def write_report(plan: StudyPlan, study: optuna.Study, interrupted: bool = False) -> StudyReport:
    """Print the study's counts and best trial; write best.yml (if a trial completed),
    trials.csv, summary.json and history.png to the study's folder."""
    trials = study.get_trials(deepcopy=False)
    counts = {s.name: sum(tr.state == s for tr in trials) for s in TrialState}
    done = [tr for tr in trials if tr.state == TrialState.COMPLETE]
    best = max(done, key=lambda tr: (tr.value, -tr.number)) if done else None
    folder = plan.folder
    folder.mkdir(parents=True, exist_ok=True)
    files = []

    rows = trial_rows(trials)
    out = folder / "trials.csv"
    if rows:
        tmp = out.with_name("trials.tmp.csv")
        with open(tmp, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
        os.replace(tmp, out)
        files.append(out)
    durations = [d for d in (_duration(tr) for tr in trials) if d is not None]
    starts = [tr.datetime_start for tr in trials if tr.datetime_start]
    ends = [tr.datetime_complete for tr in trials if tr.datetime_complete]
    summary = {
        "study_name": plan.study_name, "storage": shown(plan.storage),
        **{k: study.user_attrs.get(k) for k in OBJECTIVE_ATTRS},
        "trials": {k.lower(): v for k, v in counts.items()},
        "trial_seconds": sum(durations),
        "wall_seconds": (max(ends) - min(starts)).total_seconds() if starts and ends else 0.0,
        "best": None if best is None else {
            "number": best.number, "value": best.value, "params": best.params,
            "hyperparams": best.user_attrs.get("hyperparams"),
            "run_folder": best.user_attrs.get("run_folder"),
        },
    }
    write_text(folder / "summary.json", json.dumps(summary, indent=2, default=str) + "\n")
    files.append(folder / "summary.json")
    if best is not None:
        write_text(folder / "best.yml", best_entry(plan, best, counts))
        files.append(folder / "best.yml")
    if done or any(tr.state == TrialState.PRUNED for tr in trials):
        plot_history(trials, folder / "history.png", f"{plan.study_name}")
        files.append(folder / "history.png")

    print(f"study {plan.study_name} ({shown(plan.storage)}): {len(trials)} trials: "
          + ", ".join(f"{n} {s.lower()}" for s, n in counts.items() if n))
    if best is None:
        print("no trial has completed yet")
    else:
        print(f"best trial {best.number}: {best.value:.3f} m; run folder "
              f"{best.user_attrs.get('run_folder')}")
        fixed = sorted(plan.options.train.hyperparams)
        print("hyperparameters" + (f" (fixed by --hyperparams: {', '.join(fixed)})"
                                   if fixed else "") + ":")
        for key, value in sorted(best.user_attrs.get("hyperparams", {}).items()):
            print(f"    {key}: {value}")
        print(f"zoo entry ({folder / 'best.yml'}):")
        print(best_entry(plan, best, counts))
    print("wrote " + ", ".join(str(f) for f in files))
    return StudyReport(plan.study_name, shown(plan.storage), counts, best, tuple(files),
                       interrupted)

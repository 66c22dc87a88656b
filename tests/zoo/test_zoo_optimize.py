"""Hyperparameter search (``train -optimize``) on the point mass with a centre of mass:
tiny trials (256 env steps, evaluations of 2 x 1 s), so each takes about a second."""

from __future__ import annotations

import csv
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import optuna
import pytest
import yaml
from optuna.trial import TrialState
from zoo_envs import COM_POINT_MASS

from sb3_mdgps.zoo import optimize
from sb3_mdgps.zoo.agent import load_run_agent
from sb3_mdgps.zoo.algos import get_algo
from sb3_mdgps.zoo.callbacks import load_evaluations
from sb3_mdgps.zoo.cli import main
from sb3_mdgps.zoo.config import ConfigError, build_config, default_config_dir
from sb3_mdgps.zoo.optimize import StudyOptions, open_storage, plan_study, run_study
from sb3_mdgps.zoo.runs import RunPaths
from sb3_mdgps.zoo.search_spaces import SEARCH_SPACES, SearchSpace, sample_ppo
from sb3_mdgps.zoo.train import TrainingInterrupted, TrainOptions

ROOT = Path(__file__).resolve().parents[2]
#: Fixed for every trial (``--hyperparams``): what keeps a PPO trial tiny.
TINY_PPO = {"n_steps": 64, "batch_size": 32, "n_epochs": 1,
            "policy_kwargs": "dict(net_arch=[16])"}
CONFIGS = {
    "ppo": {COM_POINT_MASS: {"policy": "MlpPolicy", "n_timesteps": 256}},
    "mdgps": {COM_POINT_MASS: {
        "policy": "MlpPolicy", "n_timesteps": 480, "n_samples": 3, "segment_steps": 20,
        "n_segments": 1, "policy_kwargs": "dict(net_arch=[16])",
    }},
}
EVAL = ["--eval-trials", "2", "--eval-seconds", "1", "--n-evaluations", "2"]
TINY_PPO_ARGS = ["-params", "n_steps:64", "batch_size:32", "n_epochs:1",
                 "policy_kwargs:dict(net_arch=[16])"]


@pytest.fixture
def conf_dir(tmp_path):
    d = tmp_path / "conf"
    d.mkdir()
    for algo, data in CONFIGS.items():
        (d / f"{algo}.yml").write_text(yaml.safe_dump(data))
    return d


def _options(tmp_path, conf_dir, algo="ppo", **kw) -> StudyOptions:
    train = TrainOptions(algo=algo, env=COM_POINT_MASS, conf=str(conf_dir / f"{algo}.yml"),
                         log_folder=str(tmp_path / "logs"), eval_trials=2, eval_seconds=1.0,
                         verbose=0, hyperparams=kw.pop("hyperparams", dict(TINY_PPO)))
    kw.setdefault("n_evaluations", 2)
    kw.setdefault("sampler", "random")
    return StudyOptions(train=train, **kw)


def _cli(tmp_path, conf_dir, *extra: str) -> list[str]:
    return ["train", "--algo", "ppo", "--env", COM_POINT_MASS, "--conf",
            str(conf_dir / "ppo.yml"), "-f", str(tmp_path / "logs"), "--verbose", "0",
            "-optimize", *EVAL, *TINY_PPO_ARGS, *extra]


def _study(folder: Path, name: str = "ppo_ComPointMass-v0") -> optuna.Study:
    return optuna.load_study(study_name=name,
                             storage=f"sqlite:///{folder / 'optimize' / name / 'study.db'}")


def test_study_completes_and_writes_its_best_entry(tmp_path, conf_dir, capsys):
    assert main(_cli(tmp_path, conf_dir, "--n-trials", "3", "--sampler", "random")) == 0
    out = capsys.readouterr().out
    folder = tmp_path / "logs" / "optimize" / "ppo_ComPointMass-v0"
    study = _study(tmp_path / "logs")
    assert [t.state for t in study.trials] == [TrialState.COMPLETE] * 3
    best = study.best_trial
    assert f"best trial {best.number}: {best.value:.3f} m" in out
    # the best entry is a ready zoo config: the file's entry, the drawn values, the fixed ones
    entry = yaml.safe_load((folder / "best.yml").read_text())[COM_POINT_MASS]
    assert entry == {**CONFIGS["ppo"][COM_POINT_MASS], **best.user_attrs["hyperparams"]}
    assert entry["learning_rate"] == best.params["learning_rate"]
    assert entry["gamma"] == pytest.approx(1 - best.params["one_minus_gamma"])
    assert entry["n_steps"] == 64  # fixed by --hyperparams over the drawn value
    config = build_config("ppo", COM_POINT_MASS, folder / "best.yml")
    assert config.algo_kwargs["learning_rate"] == best.params["learning_rate"]
    # each trial is a normal run folder, evaluated on the harness as --eval-freq would
    for trial in study.trials:
        run = Path(trial.user_attrs["run_folder"])
        assert run == folder / f"trial_{trial.number}" / "ppo" / "ComPointMass-v0_1"
        paths = RunPaths(run, COM_POINT_MASS)
        assert paths.model.is_file() and paths.best_model.is_file()
        assert yaml.safe_load(paths.config.read_text()) == trial.user_attrs["config"]
        evals = load_evaluations(paths.evaluations)
        np.testing.assert_array_equal(evals["timesteps"], [0, 128, 256])
        assert trial.value == pytest.approx(evals["results"][-1].mean())
        assert trial.intermediate_values == pytest.approx(
            {1: evals["results"][1].mean(), 2: evals["results"][2].mean()})
        load_run_agent(paths)
    assert main(["evaluate", "--algo", "ppo", "--env", COM_POINT_MASS, "-f",
                 str(folder / f"trial_{best.number}"), "--n-trials", "1", "--seconds",
                 "0.5"]) == 0
    with open(folder / "trials.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["state"] for r in rows] == ["COMPLETE"] * 3
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["trials"]["complete"] == 3 and summary["best"]["number"] == best.number
    assert (folder / "history.png").stat().st_size > 0


def test_rerun_continues_the_study_up_to_max_total_trials(tmp_path, conf_dir):
    assert run_study(_options(tmp_path, conf_dir, n_trials=2)).counts["COMPLETE"] == 2
    study = _study(tmp_path / "logs")
    # a trial whose process was killed: still "running", with a worker that has ended
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    killed = study.ask()
    killed.set_user_attr("worker", {"host": socket.gethostname(), "pid": int(dead.stdout)})
    report = run_study(_options(tmp_path, conf_dir, n_trials=10, max_total_trials=4))
    trials = _study(tmp_path / "logs").trials
    assert [t.number for t in trials] == [0, 1, 2, 3, 4]
    assert [t.state for t in trials] == [TrialState.COMPLETE] * 2 + [TrialState.FAIL] + [
        TrialState.COMPLETE] * 2
    assert "ended during the trial" in trials[2].user_attrs["error"]
    assert report.counts == {**{s.name: 0 for s in TrialState}, "COMPLETE": 4, "FAIL": 1}
    # the study has its 4 counted trials: nothing more runs
    run_study(_options(tmp_path, conf_dir, n_trials=10, max_total_trials=4))
    assert len(_study(tmp_path / "logs").trials) == 5
    assert sorted(p.name for p in (tmp_path / "logs" / "optimize" /
                                   "ppo_ComPointMass-v0").glob("trial_*")) == [
        "trial_0", "trial_1", "trial_3", "trial_4"]


def test_fail_stale_trials_frees_the_trials_of_a_machine_that_is_gone(tmp_path, conf_dir):
    """A journal study moved to another machine: its running trial (a worker on a host that
    is not this one, so no pid to check) counts until --fail-stale-trials fails it."""
    journal = str(tmp_path / "study.log")
    run_study(_options(tmp_path, conf_dir, n_trials=1, storage=journal, study_name="moved"))
    study = optuna.load_study(study_name="moved", storage=open_storage(journal))
    gone = study.ask()
    gone.set_user_attr("worker", {"host": "a-machine-that-is-gone", "pid": 1})
    run_study(_options(tmp_path, conf_dir, n_trials=5, storage=journal, study_name="moved",
                       max_total_trials=2))
    assert [t.state for t in study.trials] == [TrialState.COMPLETE, TrialState.RUNNING]
    report = run_study(_options(tmp_path, conf_dir, n_trials=5, storage=journal,
                                study_name="moved", max_total_trials=2,
                                fail_stale_trials=True))
    trials = study.trials
    assert [t.state for t in trials] == [TrialState.COMPLETE, TrialState.FAIL,
                                         TrialState.COMPLETE]
    assert "a-machine-that-is-gone (pid 1)" in trials[1].user_attrs["error"]
    assert report.counts["COMPLETE"] == 2


def test_the_study_records_its_command_as_typed_not_as_this_machines_path():
    runner = str(ROOT / "sb3_mdgps" / "zoo" / "__main__.py")
    assert optimize.command_line([runner, "train", "--algo", "sac", "-params", "gamma:0.9 x"]) == (
        "python -m sb3_mdgps.zoo train --algo sac -params 'gamma:0.9 x'")
    assert optimize.command_line(["my_script.py", "--n"]) == "my_script.py --n"


class PruneTrialOne(optuna.pruners.BasePruner):
    def prune(self, study, trial) -> bool:
        return trial.number == 1


class PruneAlways(optuna.pruners.BasePruner):
    def prune(self, study, trial) -> bool:
        return True


@pytest.mark.parametrize(("n_steps", "judged_at"), [(64, [1]), (128, [1, 2])])
def test_no_trial_is_pruned_before_its_first_gradient_step(tmp_path, conf_dir, monkeypatch,
                                                          n_steps, judged_at):
    # evaluations every 128 steps: a first rollout of 128 steps has not updated PPO at the
    # first one, so a pruner that prunes everything may stop the trial only at the second
    monkeypatch.setattr(optimize, "make_pruner", lambda *args: PruneAlways())
    hyperparams = {**TINY_PPO, "n_steps": n_steps}
    run_study(_options(tmp_path, conf_dir, n_trials=1, hyperparams=hyperparams))
    (trial,) = _study(tmp_path / "logs").trials
    assert trial.state == TrialState.PRUNED
    assert list(trial.intermediate_values) == judged_at


def test_first_update_is_learning_starts_or_the_first_rollout():
    sac, ppo, mdgps = (get_algo(name) for name in ("sac", "ppo", "mdgps"))
    assert sac.first_update({"learning_starts": 20000}) == 20000
    assert sac.first_update({}) == 100  # SB3's default
    assert ppo.first_update({"n_steps": 64}, n_envs=4) == 256
    assert mdgps.first_update({"n_samples": 5}) == 0


def _crash_on_trial_two(trial, base):
    drawn = sample_ppo(trial, base)
    if trial.number == 2:
        drawn["env_kwargs"] = {"fail_at_step": 30}
    return drawn


def test_pruned_and_failed_trials_are_recorded_and_the_study_goes_on(tmp_path, conf_dir,
                                                                     monkeypatch):
    monkeypatch.setattr(optimize, "make_pruner", lambda *args: PruneTrialOne())
    monkeypatch.setitem(SEARCH_SPACES, "ppo_crash",
                        SearchSpace("ppo_crash", "ppo", _crash_on_trial_two, "test"))
    report = run_study(_options(tmp_path, conf_dir, n_trials=4, search_space="ppo_crash"))
    trials = _study(tmp_path / "logs").trials
    assert [t.state for t in trials] == [TrialState.COMPLETE, TrialState.PRUNED,
                                         TrialState.FAIL, TrialState.COMPLETE]
    assert report.best is not None and report.best.number in (0, 3)
    # the pruned trial stopped at its first reported evaluation, with its model saved
    pruned = trials[1]
    assert list(pruned.intermediate_values) == [1]
    paths = RunPaths(Path(pruned.user_attrs["run_folder"]), COM_POINT_MASS)
    evals = load_evaluations(paths.evaluations)
    np.testing.assert_array_equal(evals["timesteps"], [0, 128])
    assert paths.model.is_file()
    # the failed trial has its error; its run folder has what it wrote before the crash
    failed = trials[2]
    assert failed.user_attrs["error"] == "RuntimeError: simulated crash at step 30"
    assert "simulated crash" in failed.user_attrs["traceback"]
    assert RunPaths(Path(failed.user_attrs["run_folder"]), COM_POINT_MASS).config.is_file()
    rows = list(csv.DictReader(open(tmp_path / "logs" / "optimize" / "ppo_ComPointMass-v0"
                                    / "trials.csv")))
    assert [r["state"] for r in rows] == ["COMPLETE", "PRUNED", "FAIL", "COMPLETE"]
    assert rows[2]["error"] == "RuntimeError: simulated crash at step 30"


def test_an_interrupted_trial_ends_the_command_with_its_report(tmp_path, conf_dir,
                                                               monkeypatch):
    real_train, calls = optimize.train, []

    def train(options, **kw):
        calls.append(options)
        if len(calls) == 2:  # what train raises after saving when Ctrl-C stopped it
            raise TrainingInterrupted(RunPaths(Path(options.log_folder), COM_POINT_MASS), 64,
                                      "SIGINT")
        return real_train(options, **kw)

    monkeypatch.setattr(optimize, "train", train)
    report = run_study(_options(tmp_path, conf_dir, n_trials=3))
    assert report.interrupted and report.exit_code == 130
    trials = _study(tmp_path / "logs").trials
    assert [t.state for t in trials] == [TrialState.COMPLETE, TrialState.FAIL]
    assert trials[1].user_attrs["error"].startswith("interrupted: SIGINT: stopped at 64")
    assert report.best.number == 0
    assert (tmp_path / "logs" / "optimize" / "ppo_ComPointMass-v0" / "best.yml").is_file()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--storage", "nosuchdb://host/x"], "cannot open the storage 'nosuchdb://host/x'"),
        (["--storage", "postgresql://user:secret@nohost/db"],
         "cannot open the storage 'postgresql://user:***@nohost/db'"),
        (["--storage", "study.db"], "neither a database URL"),
        (["--storage", "sqlite:////nonexistent/folder/s.db"], "cannot open the storage"),
        (["--storage", "/nonexistent/folder/s.log"], "folder /nonexistent/folder does not exist"),
        (["--search-space", "ppo_big"], "unknown search space 'ppo_big' for ppo; search "
                                        "spaces of ppo: ppo"),
        (["--search-space", "sac"], "search space 'sac' is for sac, not ppo"),
        (["--study-name", "a/b"], "study name 'a/b' must be"),
        (["--eval-freq", "100"], "leave out --eval-freq"),
        (["--n-trials", "0"], "n_trials must be an integer >= 1"),
        (["--resume"], "to continue a study, run the same -optimize command again"),
        (["-params", "n_stepz:3"], "unknown hyperparameters"),
    ],
)
def test_bad_storage_or_search_space_is_an_error_before_training(tmp_path, conf_dir, capsys,
                                                                 monkeypatch, extra, message):
    monkeypatch.setattr(optimize, "train", lambda *a, **k: pytest.fail("trained"))
    assert main(_cli(tmp_path, conf_dir, *extra)) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "logs").exists()


def test_env_without_the_harness_is_an_error_before_training(tmp_path, capsys):
    code = main(["train", "--algo", "ppo", "--env", "PointMass-v0", "-f", str(tmp_path / "l"),
                 "-optimize", "--n-trials", "1"])
    assert code == 2
    assert "reads the centre of mass from info['com']" in capsys.readouterr().err
    assert not (tmp_path / "l").exists()


def test_a_study_on_another_objective_is_refused(tmp_path, conf_dir):
    run_study(_options(tmp_path, conf_dir, n_trials=1))
    other = _options(tmp_path, conf_dir, n_trials=1)
    other.train.eval_seconds = 2.0
    with pytest.raises(ConfigError, match="has another objective: evaluation"):
        run_study(other)


def _subprocess_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "tests" / "zoo"), str(ROOT),
                                         env.get("PYTHONPATH", "")])
    return env


def _shared_trials(study: optuna.Study) -> list[optuna.trial.FrozenTrial]:
    trials = study.trials
    assert [t.number for t in trials] == list(range(len(trials)))
    assert all(t.state == TrialState.COMPLETE for t in trials)
    folders = {t.user_attrs["run_folder"] for t in trials}
    assert len(folders) == len(trials)  # no trial ran twice, none overwrote another
    assert len({t.params["learning_rate"] for t in trials}) == len(trials)  # nor drew the same
    return trials


@pytest.mark.slow
def test_n_jobs_workers_share_the_default_sqlite_study(tmp_path, conf_dir):
    """Two worker processes (--n-jobs 2) on one SQLite study (about 15 s)."""
    report = run_study(_options(tmp_path, conf_dir, n_trials=3, n_jobs=2))
    assert report.counts["COMPLETE"] == 3
    trials = _shared_trials(_study(tmp_path / "logs"))
    assert len(trials) == 3
    pids = [t.user_attrs["worker"]["pid"] for t in trials]
    assert sorted(pids.count(p) for p in set(pids)) == [1, 2] and os.getpid() not in pids
    assert (tmp_path / "logs" / "optimize" / "ppo_ComPointMass-v0" / "best.yml").is_file()


@pytest.mark.slow
def test_two_commands_share_a_journal_study(tmp_path, conf_dir):
    """Two commands, as on two machines, on one journal file (about 15 s)."""
    journal = tmp_path / "study.log"
    cmd = [sys.executable, "-m", "sb3_mdgps.zoo", *_cli(tmp_path, conf_dir, "--n-trials", "2",
                                                         "--storage", str(journal),
                                                         "--study-name", "shared")]
    procs = [subprocess.Popen(cmd, cwd=ROOT, env=_subprocess_env(), stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=300)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    study = optuna.load_study(study_name="shared", storage=open_storage(str(journal)))
    trials = _shared_trials(study)
    assert len(trials) == 4
    pids = [t.user_attrs["worker"]["pid"] for t in trials]
    assert sorted(pids.count(p.pid) for p in procs) == [2, 2]


def test_mdgps_trial_runs(tmp_path, conf_dir):
    fixed = {"n_samples": 3, "policy_train_steps": 50}
    report = run_study(_options(tmp_path, conf_dir, "mdgps", n_trials=1, hyperparams=fixed))
    assert report.counts["COMPLETE"] == 1
    entry = yaml.safe_load((tmp_path / "logs" / "optimize" / "mdgps_ComPointMass-v0" /
                            "best.yml").read_text())[COM_POINT_MASS]
    assert entry["n_samples"] == 3 and 0.25 <= entry["base_kl_step"] <= 4.0
    assert set(entry["dynamics_prior_kwargs"]) == {"strength"}


@pytest.mark.parametrize("algo", ["ppo", "sac", "mdgps"])
def test_search_spaces_draw_valid_superball_configs(algo):
    """Many draws of each space over zoo_configs/<algo>.yml are configs the runner takes
    (MDGPS keeps the entry's dynamics prior options beside the drawn strength)."""
    plan = plan_study(StudyOptions(TrainOptions(algo=algo, env="SuperBall-v0")))
    assert plan.space.name == algo and plan.study_name == f"{algo}_SuperBall-v0"
    assert plan.n_evaluations == plan.config.n_timesteps // 25_000
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=1))
    for _ in range(25):
        drawn = plan.space.sample(study.ask(), plan.config)
        config = build_config(algo, "SuperBall-v0", default_config_dir() / f"{algo}.yml",
                              hyperparams=drawn)
        if algo == "ppo":
            assert config.algo_kwargs["batch_size"] <= drawn["n_steps"] * config.n_envs
        if algo == "mdgps":
            assert config.algo_kwargs["dynamics_prior_kwargs"]["projection_dim"] == 16


def test_sac_cpu_space_keeps_off_the_costly_corner():
    """``sac_cpu`` draws valid SAC configs, never a batch over 512 or the 400 x 300 network,
    and otherwise spans rl-zoo's choices (its batch sizes up to 512, its other networks)."""
    plan = plan_study(StudyOptions(TrainOptions(algo="sac", env="SuperBall-v0"),
                                   search_space="sac_cpu"))
    assert plan.space.name == "sac_cpu"
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=2))
    batches, archs = set(), set()
    for _ in range(200):
        drawn = plan.space.sample(study.ask(), plan.config)
        config = build_config("sac", "SuperBall-v0", default_config_dir() / "sac.yml",
                              hyperparams=drawn)
        batches.add(config.algo_kwargs["batch_size"])
        archs.add(str(config.algo_kwargs["policy_kwargs"]["net_arch"]))
    assert batches == {16, 32, 64, 128, 256, 512}
    assert archs == {"[64, 64]", "[256, 256]", "[64, 64, 64]"}

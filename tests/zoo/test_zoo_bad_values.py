"""Every bad value of the runner's inputs is refused with its key, exit code 2 and no run
folder: hyperparameters (as YAML writes them: ``.inf``, ``.nan``), env options and the
runner's own options, for MDGPS, PPO and SAC."""

from __future__ import annotations

import re

import pytest
import yaml

from sb3_mdgps.zoo.cli import main
from sb3_mdgps.zoo.config import default_config_dir

INF, NAN = float("inf"), float("nan")

#: (algo, env, hyperparameters written into the config file, extra arguments, message)
CASES = [
    # values that used to fail only after the run folder was written
    ("mdgps", "PointMass-v0", {"base_kl_step": INF}, [], "base_kl_step must be a finite"),
    ("mdgps", "PointMass-v0", {"noise_smoothing": INF}, [], "noise_smoothing must be a finite"),
    ("ppo", "PointMass-v0", {"learning_rate": INF}, [], "learning_rate must be a finite"),
    ("ppo", "PointMass-v0", {"gamma": NAN}, [], r"gamma must be a finite number in \(0, 1\]"),
    ("sac", "PointMass-v0", {"tau": NAN}, [], r"tau must be a finite number in \(0, 1\]"),
    ("ppo", "PointMass-v0", {}, ["--eval-seconds", "inf"], "eval_seconds must be a finite"),
    ("ppo", "SuperBall-v0", {}, ["--env-kwargs", "gravity_scale:50"],
     "cannot reset: face .* is not a stable rest"),
    # values that used to be accepted silently
    ("mdgps", "PointMass-v0", {"dynamics_regularization": INF}, [],
     "dynamics_regularization must be a finite"),
    ("mdgps", "PointMass-v0", {"max_step_mult": INF}, [], "max_step_mult must be a finite"),
    ("ppo", "PointMass-v0", {"gamma": -1}, [], r"gamma must be a finite number in \(0, 1\], "
     "got -1"),
    ("ppo", "PointMass-v0", {"clip_range": NAN}, [], "clip_range must be a finite number > 0"),
    ("ppo", "PointMass-v0", {"learning_rate": "lin_inf"}, [], "must start at a finite number"),
    ("sac", "PointMass-v0", {"buffer_size": -1}, [], "buffer_size must be an integer >= 1"),
    ("sac", "PointMass-v0", {"ent_coef": "auto_-1"}, [], "ent_coef must be"),
    ("ppo", "SuperBall-v0", {}, ["--env-kwargs", "gravity_scale:True"],
     "gravity_scale must be a finite number > 0, got True"),
    ("mdgps", "PointMass-v0", {"policy_lr_decay": "no"}, [], "policy_lr_decay must be True"),
    ("ppo", "SuperBall-v0", {}, ["--env-kwargs", "safe_actions:no"],
     "safe_actions must be True or False, got 'no'"),
    # unclear errors made clear
    ("ppo", "Foo-v0", {}, [], "unknown env 'Foo-v0'.*registers .*SuperBall-v0"),
    ("ppo", "PointMass-v0", {}, ["--device", "bogus"], "device must be a torch device"),
    ("ppo", "PointMass-v0", {}, ["--threads", "0"], "threads must be an integer >= 1"),
]


def _conf(tmp_path, algo: str, env: str, overrides: dict) -> str:
    """The project's config file of ``algo`` with ``overrides`` in the env's entry."""
    data = yaml.safe_load((default_config_dir() / f"{algo}.yml").read_text())
    data.setdefault(env, {}).update(overrides)
    path = tmp_path / f"{algo}.yml"
    path.write_text(yaml.safe_dump(data))  # inf and nan as YAML's .inf and .nan
    return str(path)


@pytest.mark.parametrize(("algo", "env", "overrides", "extra", "message"), CASES,
                         ids=[f"{c[0]}-{c[4].split()[0]}" for c in CASES])
def test_bad_value_is_refused_before_the_run_folder(tmp_path, capsys, algo, env, overrides,
                                                    extra, message):
    logs = tmp_path / "logs"
    code = main(["train", "--algo", algo, "--env", env, "-f", str(logs), "-n", "64",
                 "--conf", _conf(tmp_path, algo, env, overrides), *extra])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("error: ") and "Traceback" not in err
    assert re.search(message, err), err
    assert not logs.exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--n-trials", "0"], "n_trials must be an integer >= 1, got 0"),
        (["--seconds", "nan"], "seconds must be a finite number > 0, got nan"),
        (["--env", "Foo-v0"], "unknown env 'Foo-v0'"),
    ],
)
def test_evaluate_refuses_bad_values(tmp_path, capsys, args, message):
    code = main(["evaluate", "--algo", "ppo", "-f", str(tmp_path), *args])
    assert code == 2
    assert message in capsys.readouterr().err


def test_table_runner_refuses_a_missing_models_directory(tmp_path, capsys):
    from sb3_mdgps.evaluation.__main__ import main as table_main

    with pytest.raises(SystemExit) as exc:
        table_main(["--models", str(tmp_path / "nonexistent"), "--out", str(tmp_path / "x")])
    assert exc.value.code == 2
    assert "is not a directory" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()

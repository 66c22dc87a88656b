"""Hyperparameter files: the shipped configs, entry merging, and clear errors."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch as th
import yaml
from torch import nn

from sb3_mdgps.zoo.config import (
    ConfigError,
    build_config,
    default_config_dir,
    load_file,
    parse_config,
)

ROOT = Path(__file__).resolve().parents[2]
ALGOS = ("mdgps", "ppo", "sac")


def _entries(algo: str) -> list[tuple[str, str | None]]:
    keys = load_file(default_config_dir() / f"{algo}.yml")
    out = []
    for key in keys:
        if key == "default":
            continue
        env, _, variant = key.partition("/")
        out.append((env, variant or None))
    return out


@pytest.mark.parametrize("algo", ALGOS)
def test_every_shipped_entry_is_valid(algo):
    entries = _entries(algo)
    assert ("SuperBall-v0", None) in entries
    assert {"limited", "state"} <= {v for e, v in entries if e == "SuperBall-v0"}
    for env, variant in entries:
        config = build_config(algo, env, variant=variant)
        assert config.n_timesteps >= 1
        if variant in ("limited", "state"):
            assert config.env_kwargs["observation_mode"] == variant


def test_superball_mdgps_entry_is_the_papers_schedule():
    config = build_config("mdgps", "SuperBall-v0")
    kw = config.algo_kwargs
    assert (kw["n_samples"], kw["segment_steps"], kw["n_segments"]) == (15, 50, 2)
    # the paper's 3 x 64 ReLU network, trained with the paper code's optimiser (Adam)
    assert kw["policy_kwargs"] == {"net_arch": [64, 64, 64], "activation_fn": nn.ReLU,
                                   "optimizer_class": th.optim.Adam}
    # 5 one-segment iterations then 30 two-segment ones over 6 faces (see the file)
    per_iter = [6 * 15 * 50 * (1 if k < 5 else 2) for k in range(35)]
    assert config.n_timesteps == sum(per_iter)


def _saved_config(run: str) -> dict:
    return yaml.safe_load((ROOT / "results" / "training" / run / "config.yml").read_text())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_sac_entry_builds_the_committed_tuned_runs(seed):
    # the benchmark's and Table I's SAC full runs ran the study's best trial, the env entry
    saved = _saved_config(f"ntrt_sac_full_tuned_seed_{seed}")
    tuned = build_config("sac", "SuperBall-v0", n_timesteps=int(saved["n_timesteps"]))
    assert yaml.safe_load(yaml.safe_dump(tuned.raw)) == saved
    assert saved["gamma"] == 0.995


def test_the_untuned_sac_variant_builds_the_committed_limited_run():
    # the SAC limited run predates the study; the untuned variant keeps building what it ran
    saved = _saved_config("ntrt_sac_limited_seed_0")
    untuned = build_config("sac", "SuperBall-v0", variant="untuned",
                           env_kwargs={"observation_mode": "limited"},
                           n_timesteps=int(saved["n_timesteps"]))
    assert yaml.safe_load(yaml.safe_dump(untuned.raw)) == saved
    assert saved["gamma"] == 0.99


def _write(tmp_path: Path, data: dict) -> Path:
    path = tmp_path / "conf.yml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_merge_order_default_env_variant_overrides(tmp_path):
    path = _write(
        tmp_path,
        {
            "default": {"n_timesteps": 100, "gamma": 0.9, "env_kwargs": {"a": 1, "b": 1}},
            "PointMass-v0": {"gamma": 0.95, "env_kwargs": {"b": 2, "c": 2}},
            "PointMass-v0/v": {"n_steps": 64, "env_kwargs": {"c": 3}},
        },
    )
    config = build_config(
        "ppo", "PointMass-v0", path, "v", hyperparams={"n_epochs": 3},
        env_kwargs={"d": 4}, n_timesteps=50,
    )
    assert config.n_timesteps == 50
    assert config.algo_kwargs == {"gamma": 0.95, "n_steps": 64, "n_epochs": 3}
    assert config.env_kwargs == {"a": 1, "b": 2, "c": 3, "d": 4}
    # without the variant the variant's keys are absent
    plain = build_config("ppo", "PointMass-v0", path)
    assert "n_steps" not in plain.algo_kwargs and plain.env_kwargs == {"a": 1, "b": 2, "c": 2}


def test_gym_make_options_are_kept_apart_from_env_options():
    config = build_config("ppo", "PointMass-v0", env_kwargs={"max_episode_steps": 7, "dt": 0.05})
    assert config.make_kwargs == {"max_episode_steps": 7}
    assert config.env_kwargs == {"dt": 0.05}


def test_linear_schedule():
    config = build_config("ppo", "PointMass-v0", hyperparams={"learning_rate": "lin_3e-4"})
    schedule = config.algo_kwargs["learning_rate"]
    assert schedule(1.0) == pytest.approx(3e-4)
    assert schedule(0.5) == pytest.approx(1.5e-4)
    assert schedule(0.0) == pytest.approx(0.0)


@pytest.mark.parametrize(
    ("algo", "overrides", "message"),
    [
        ("ppo", {"n_stepz": 5}, r"unknown hyperparameters \['n_stepz'\]"),
        ("ppo", {"seed": 3}, "seed: set by the runner's options"),
        ("ppo", {"n_timesteps": 0}, "n_timesteps must be an integer >= 1, got 0"),
        ("ppo", {"n_timesteps": 1.5}, "n_timesteps must be an integer >= 1, got 1.5"),
        ("ppo", {"policy": "BigPolicy"}, "unknown policy 'BigPolicy'"),
        ("ppo", {"n_envs": 0}, "n_envs must be an integer >= 1"),
        ("mdgps", {"normalize": True}, "normalize is not supported by mdgps"),
        ("ppo", {"normalize": "dict(norm_obz=True)"}, r"unknown normalize options \['norm_obz'\]"),
        ("ppo", {"learning_rate": "fast"}, "learning_rate must be a number or 'lin_<number>'"),
        ("ppo", {"policy_kwargs": "dict(activation_fn=nn.Evil)"}, "'nn.Evil' is not allowed"),
        ("ppo", {"policy_kwargs": "[1, 2]"}, "policy_kwargs must be a mapping"),
        ("ppo", {"env_wrapper": "os.path.join"}, "outside the allowed modules"),
        ("ppo", {"env_wrapper": "gymnasium.wrappers.NoSuch"}, "cannot be imported"),
        ("ppo", {"env_wrapper": "sb3_mdgps.zoo.config.RunConfig"}, "not a gymnasium.Wrapper"),
    ],
)
def test_bad_entries_name_the_bad_value(algo, overrides, message):
    base = {"n_timesteps": 10, **overrides}
    with pytest.raises(ConfigError, match=message):
        parse_config(algo, "PointMass-v0", base, "test.yml")


def test_env_wrappers_are_imported_with_their_kwargs():
    config = parse_config(
        "ppo", "PointMass-v0",
        {"n_timesteps": 10, "env_wrapper": [{"gymnasium.wrappers.ClipAction": None},
                                            "gymnasium.wrappers.RecordEpisodeStatistics"]},
        "test.yml",
    )
    from gymnasium.wrappers import ClipAction, RecordEpisodeStatistics

    assert config.env_wrappers == ((ClipAction, {}), (RecordEpisodeStatistics, {}))


def test_file_errors(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        build_config("ppo", "PointMass-v0", tmp_path / "none.yml")
    path = _write(tmp_path, {"Other-v0": {"n_timesteps": 3}})
    with pytest.raises(ConfigError, match="no entry for 'PointMass-v0' and no 'default'"):
        build_config("ppo", "PointMass-v0", path)
    with pytest.raises(ConfigError, match="no entry 'PointMass-v0/x' for variant 'x'"):
        build_config("ppo", "PointMass-v0", path, "x")
    path.write_text("- a\n- b\n")
    with pytest.raises(ConfigError, match="must map entry names"):
        build_config("ppo", "PointMass-v0", path)
    with pytest.raises(ConfigError, match="unknown algo 'ddpg'"):
        build_config("ddpg", "PointMass-v0")


def test_the_warm_started_limited_variant_is_the_papers_accelerometer_run():
    """50 iterations (427,500 env steps), 30,000 S-step minibatches, limited observation;
    the controllers' source comes from the command line."""
    config = build_config("mdgps", "SuperBall-v0", default_config_dir() / "mdgps.yml",
                          "limited_warm", hyperparams={"init_controllers": "logs/run"})
    assert config.n_timesteps == 427_500
    assert config.algo_kwargs["policy_train_steps"] == 30_000
    assert config.algo_kwargs["init_controllers"] == "logs/run"
    assert config.env_kwargs["observation_mode"] == "limited"


def test_the_randomised_variant_is_limited_warm_with_domain_randomisation():
    """limited_warm_dr: limited_warm's budget and warm start, and every reset draws a robot."""
    path = default_config_dir() / "mdgps.yml"
    warm = build_config("mdgps", "SuperBall-v0", path, "limited_warm",
                        hyperparams={"init_controllers": "logs/run"})
    dr = build_config("mdgps", "SuperBall-v0", path, "limited_warm_dr",
                      hyperparams={"init_controllers": "logs/run"})
    assert dr.env_kwargs == {**warm.env_kwargs, "domain_randomisation": True}
    assert (dr.n_timesteps, dr.algo_kwargs) == (warm.n_timesteps, warm.algo_kwargs)
    # it evaluates (and exports) for the training robot itself, not a randomised one
    from sb3_mdgps.zoo.environment import agent_env_kwargs

    assert agent_env_kwargs(dr) == agent_env_kwargs(warm) == {"observation_mode": "limited"}

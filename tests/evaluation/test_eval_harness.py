"""The evaluation harness on a roller whose distances are known in closed form."""

import numpy as np
import pytest
from eval_envs import ROLLER

from sb3_mdgps.agents import ConstantAgent
from sb3_mdgps.evaluation import EvalScenario, evaluate, run_trial, trial_seed
from sb3_mdgps.evaluation.harness import resolve_scenario

FLAT = EvalScenario("flat", {}, ROLLER)
SLIPPY = EvalScenario("slippy", {"slip": 0.01}, ROLLER)


def test_constant_velocity_travels_speed_times_time():
    # 0.3 m/s along the heading and 0.4 m/s across: 4 s of it is 1.2 m ahead, 2.0 m straight
    res = evaluate(ConstantAgent([0.3, 0.4]), FLAT, n_trials=3, seconds=4.0, seed=0)
    np.testing.assert_allclose(res.distances, 1.2, atol=1e-9)
    np.testing.assert_allclose(res.straight_distances, 2.0, atol=1e-9)
    assert res.std_distance == pytest.approx(0.0, abs=1e-12)
    for t in res.trials:
        assert t.com_path.shape == (41, 3)  # reset + 40 steps of 0.1 s
        assert t.seconds == pytest.approx(4.0)
        assert t.max_tension == pytest.approx(50.0)  # 100 N per m/s of speed 0.5 m/s


def test_backwards_is_negative_and_still_is_zero():
    back = evaluate(ConstantAgent([-0.5, 0.0]), FLAT, n_trials=1, seconds=2.0)
    assert back.mean_distance == pytest.approx(-1.0)
    assert back.trials[0].straight_distance == pytest.approx(1.0)
    still = evaluate(ConstantAgent([0.0, 0.0]), FLAT, n_trials=2, seconds=2.0)
    np.testing.assert_array_equal(still.distances, 0.0)


def test_trials_cycle_through_the_conditions():
    # trial i starts on condition i mod 3 (start (i, -i)): the path's first point says which
    res = evaluate(ConstantAgent([0.0, 0.0]), FLAT, n_trials=5, seconds=0.5)
    assert [t.face for t in res.trials] == [0, 1, 2, 0, 1]
    assert [t.com_path[0, 0] for t in res.trials] == [0.0, 1.0, 2.0, 0.0, 1.0]
    picked = evaluate(ConstantAgent([0.0, 0.0]), FLAT, n_trials=3, seconds=0.5, faces=[2])
    assert [t.face for t in picked.trials] == [2, 2, 2]


def test_deterministic_for_a_fixed_seed_and_seed_sensitive():
    agent = ConstantAgent([0.2, 0.0])
    a = evaluate(agent, SLIPPY, n_trials=3, seconds=3.0, seed=7)
    b = evaluate(agent, SLIPPY, n_trials=3, seconds=3.0, seed=7)
    c = evaluate(agent, SLIPPY, n_trials=3, seconds=3.0, seed=8)
    for ta, tb in zip(a.trials, b.trials, strict=True):
        np.testing.assert_array_equal(ta.com_path, tb.com_path)
    assert not np.array_equal(a.distances, c.distances)
    # the slip is noise around 0.6 m: the mean stays close
    assert abs(a.mean_distance - 0.6) < 0.1


def test_a_trial_does_not_depend_on_the_others():
    agent = ConstantAgent([0.2, 0.0])
    five = evaluate(agent, SLIPPY, n_trials=5, seconds=2.0, seed=3)
    alone = run_trial(agent, SLIPPY, trial=4, seconds=2.0, seed=3)
    np.testing.assert_array_equal(five.trials[4].com_path, alone.com_path)
    assert alone.seed == trial_seed(3, 4) != trial_seed(3, 3) != trial_seed(4, 3)


def test_longer_than_the_registered_episode():
    # Roller-v0 is registered with 50 steps (5 s); a 8 s trial lifts that limit
    res = evaluate(ConstantAgent([1.0, 0.0]), FLAT, n_trials=1, seconds=8.0)
    assert res.trials[0].com_path.shape[0] == 81
    assert res.mean_distance == pytest.approx(8.0)


def test_env_options_of_agent_and_scenario_merge():
    slip_agent = ConstantAgent([0.0, 0.0], env_kwargs={"slip": 0.05})
    res = evaluate(slip_agent, FLAT, n_trials=1, seconds=1.0)
    assert res.trials[0].straight_distance > 0.0  # the agent's option reached the env
    with pytest.raises(ValueError, match="slip"):
        evaluate(ConstantAgent([0.0, 0.0], {"slip": 0.5}), SLIPPY, n_trials=1, seconds=1.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"seconds": 0.0}, "seconds"),
        ({"seconds": float("nan")}, "seconds"),
        ({"n_trials": 0}, "n_trials"),
    ],
)
def test_bad_arguments_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        evaluate(ConstantAgent([0.0, 0.0]), FLAT, **{"n_trials": 1, "seconds": 1.0, **kwargs})


def test_bad_agent_and_scenario_are_named():
    with pytest.raises(TypeError, match="env_kwargs"):
        evaluate(object(), FLAT)
    with pytest.raises(ValueError, match="'flatland'"):
        resolve_scenario("flatland")
    with pytest.raises(ValueError, match="seed"):
        trial_seed(-1, 0)


def test_env_without_com_is_reported():
    no_com = EvalScenario("point", {}, "PointMass-v0")
    with pytest.raises(KeyError, match="com"):
        evaluate(ConstantAgent([0.0, 0.0]), no_com, n_trials=1, seconds=0.5)


def test_superball_scenarios_become_env_options():
    from envs.superball.scenarios import PRESETS, Scenario

    assert resolve_scenario("heavy").env_kwargs == {"scenario": "heavy"}
    assert resolve_scenario(PRESETS["hilly"]).name == "hilly"
    custom = resolve_scenario(Scenario(gravity_scale=0.3, obs_noise=0.0))
    assert custom.name == "custom"
    assert custom.env_kwargs == {"scenario": "normal", "gravity_scale": 0.3, "obs_noise": 0.0}

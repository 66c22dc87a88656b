"""The baselines and the harness on SuperBall-v0: rolling, standing still, determinism."""

import gymnasium as gym
import numpy as np
import pytest

from envs.superball.env import CONTROL_DT
from sb3_mdgps.agents import ConstantAgent, DoNothingAgent, PunctuatedRollingAgent
from sb3_mdgps.agents.faces import ground_ring_face, ring_progress
from sb3_mdgps.evaluation import evaluate
from sb3_mdgps.evaluation.harness import rollout

#: s, the longest the gait may take for one flop ("one face transition every few seconds");
#: its period is 3.5 s.
MAX_WAIT_S = 4.0


def _gait_run(face: int, seconds: float):
    agent = PunctuatedRollingAgent()
    env = gym.make("SuperBall-v0", max_episode_steps=int(seconds * 10), **agent.env_kwargs)
    try:
        run = rollout(agent, env, int(seconds * 10), seed=0, condition=face)
    finally:
        env.close()
    flops, wait = ring_progress(ground_ring_face(run.states), CONTROL_DT)
    return run, flops, wait


def _check_rolls(face: int, seconds: float, min_distance: float) -> None:
    run, flops, wait = _gait_run(face, seconds)
    distance = run.com_path[-1, 0] - run.com_path[0, 0]
    assert wait <= MAX_WAIT_S, f"face {face}: waited {wait:.1f} s for a flop"
    assert flops >= int(seconds / MAX_WAIT_S), f"face {face}: only {flops} flops"
    assert distance > min_distance, f"face {face}: rolled only {distance:.2f} m"
    # rolling keeps to the heading: the sideways drift stays well below the progress
    assert abs(run.com_path[-1, 1] - run.com_path[0, 1]) < 0.5 * distance


@pytest.mark.parametrize("face", range(6))
def test_gait_rolls_from_every_face_short(face):
    _check_rolls(face, seconds=12.0, min_distance=1.0)


@pytest.mark.slow
@pytest.mark.parametrize("face", range(6))
def test_gait_rolls_from_every_face_for_a_minute(face):
    _check_rolls(face, seconds=60.0, min_distance=10.0)  # the paper: 10.27 m


def test_ring_progress_counts_only_forward_flops():
    assert ring_progress(np.array([0, 0, 1, 1, 2, 3]), 1.0) == (3, 2.0)
    # rocking back and forth over one edge is one flop, not three
    assert ring_progress(np.array([4, 5, 4, 5, 5, 5]), 0.5) == (1, 2.0)
    assert ring_progress(np.array([5, 0, 1]), 1.0) == (2, 1.0)
    with pytest.raises(ValueError, match="non-empty"):
        ring_progress(np.array([]), 0.1)


def test_doing_nothing_goes_nowhere():
    res = evaluate(DoNothingAgent(), "normal", n_trials=6, seconds=10.0)
    assert sorted(t.face for t in res.trials) == list(range(6))
    assert np.abs(res.distances).max() < 0.05
    assert np.abs(res.straight_distances).max() < 0.05


@pytest.mark.slow
def test_doing_nothing_for_a_minute():
    res = evaluate(DoNothingAgent(), "normal", n_trials=6, seconds=60.0)
    assert np.abs(res.straight_distances).max() < 0.05


def test_harness_is_deterministic_on_superball():
    agent = PunctuatedRollingAgent()
    a = evaluate(agent, "normal", n_trials=2, seconds=4.0, seed=5)
    b = evaluate(agent, "normal", n_trials=2, seconds=4.0, seed=5)
    for ta, tb in zip(a.trials, b.trials, strict=True):
        np.testing.assert_array_equal(ta.com_path, tb.com_path)
        assert ta.max_tension == tb.max_tension > 0.0
    # an agent that sees noisy observations: same seed, same noise, same result
    noisy = ConstantAgent(np.zeros(12), {"observation_mode": "full"})
    c = evaluate(noisy, "noise_20", n_trials=1, seconds=2.0, seed=5)
    d = evaluate(noisy, "noise_20", n_trials=1, seconds=2.0, seed=5)
    np.testing.assert_array_equal(c.trials[0].com_path, d.trials[0].com_path)


def test_command_regenerates_the_table(tmp_path):
    from sb3_mdgps.evaluation.__main__ import main
    from sb3_mdgps.evaluation.table import Table

    out = tmp_path / "table1"
    (tmp_path / "no_models").mkdir()  # an empty models directory: the built-in agents only
    base = ["--models", str(tmp_path / "no_models"), "--out", str(out), "--trials", "2",
            "--seconds", "1", "--workers", "1", "--no-progress"]
    argv = [*base, "--scenarios", "normal", "end_cap_failure", "--paper"]
    assert main(argv) == 0
    table = Table.load(out)
    assert table.agents == ["hand_engineered", "do_nothing"]
    assert table.scenarios == ["normal", "end_cap_failure"]
    assert table.config["commands"][0].startswith("python -m sb3_mdgps.evaluation --models")
    assert (out / "table1_bars.png").is_file() and (out / "com_paths_normal.png").is_file()
    assert "(paper 10.27 ± 0.07)" in (out / "table1.md").read_text()
    with pytest.raises(SystemExit, match="unknown agents"):
        main([*argv, "--agents", "mdgps_full_6"])
    # a later run adds a scenario to the saved table
    main([*base, "--scenarios", "gravity_200", "--agents", "do_nothing", "--merge", "--no-plots"])
    merged = Table.load(out)
    assert merged.scenarios == ["normal", "end_cap_failure", "gravity_200"]
    assert ("do_nothing", "gravity_200") in merged.cells
    assert ("hand_engineered", "gravity_200") not in merged.cells
    assert len(merged.config["commands"]) == 2

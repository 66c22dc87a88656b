"""The run folder layout: ids, lookup, checkpoints."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mdgps.zoo.runs import (
    create_run,
    env_folder_name,
    find_run,
    monitor_t_start,
    monotone_times,
    run_ids,
)


def test_run_ids_count_up_per_algo_and_env(tmp_path):
    a = create_run(tmp_path, "ppo", "PointMass-v0")
    b = create_run(tmp_path, "ppo", "PointMass-v0")
    c = create_run(tmp_path, "sac", "PointMass-v0")
    d = create_run(tmp_path, "ppo", "PointMass-v1")
    assert a.root == tmp_path / "ppo" / "PointMass-v0_1"
    assert b.root == tmp_path / "ppo" / "PointMass-v0_2"
    assert c.root.name == "PointMass-v0_1" and d.root.name == "PointMass-v1_1"
    assert a.params_dir.is_dir() and a.config.parent == a.params_dir
    (tmp_path / "ppo" / "PointMass-v0_x").mkdir()  # not a run id
    assert run_ids(tmp_path, "ppo", "PointMass-v0") == [1, 2]
    assert find_run(tmp_path, "ppo", "PointMass-v0").root == b.root
    assert find_run(tmp_path, "ppo", "PointMass-v0", 1).root == a.root
    with pytest.raises(FileNotFoundError, match="PointMass-v0_7 does not exist"):
        find_run(tmp_path, "ppo", "PointMass-v0", 7)
    with pytest.raises(FileNotFoundError, match="no runs of mdgps on PointMass-v0"):
        find_run(tmp_path, "mdgps", "PointMass-v0")


def test_checkpoints_are_listed_by_steps(tmp_path):
    run = create_run(tmp_path, "sac", "PointMass-v0")
    for steps in (1000, 200, 30):
        run.checkpoint(steps).write_bytes(b"")
        run.checkpoint(steps, "replay_buffer_", "pkl").write_bytes(b"")
    assert run.checkpoints() == [30, 200, 1000]
    assert run.checkpoint(30).name == "rl_model_30_steps.zip"
    assert run.checkpoint(30, "vecnormalize_", "pkl").name == "rl_model_vecnormalize_30_steps.pkl"


def test_env_folder_names():
    assert env_folder_name("SuperBall-v0") == "SuperBall-v0"
    assert env_folder_name("some.module:Roller-v0") == "Roller-v0"
    with pytest.raises(ValueError, match="cannot name a run folder"):
        env_folder_name("ns/Env-v0")


def test_monotone_times_shift_each_restart_by_the_time_reached_before_it():
    # a monitor restarted twice (at 0.5 and 0.2 s): every later time moves up by the last
    assert np.allclose(monotone_times([1.0, 2.0, 3.0, 0.5, 1.5, 0.2]),
                       [1.0, 2.0, 3.0, 3.5, 4.5, 4.7])
    assert list(monotone_times([0.1, 0.1, 2.0])) == [0.1, 0.1, 2.0]
    assert monotone_times([]).shape == (0,)


def test_monitor_t_start_reads_the_json_header(tmp_path):
    path = tmp_path / "0.monitor.csv"
    path.write_text('#{"t_start": 1700000000.5, "env_id": "PointMass-v0"}\nr,l,t\n1,2,3\n')
    assert monitor_t_start(path) == 1700000000.5
    path.write_text("r,l,t\n1,2,3\n")
    assert monitor_t_start(path) is None

"""Baseline controllers: face detection, the gait's timetable, open-loop replay, SB3 I/O."""

import json

import numpy as np
import pytest
from eval_envs import ROLLER

from envs.superball.actions import motor_angles_to_action
from envs.superball.geometry import nominal_nodes
from envs.superball.params import NORMAL
from envs.superball.state import MOTOR_POS, NODE_POS, STATE_DIM
from sb3_mdgps.agents import (
    ConstantAgent,
    DoNothingAgent,
    GaitTiming,
    OpenLoopMeanAgent,
    PunctuatedRollingAgent,
    ground_ring_face,
    load_sb3_agent,
    train_sb3,
)
from sb3_mdgps.agents.faces import RING_FACE_MOTORS, RING_FACE_NODES
from sb3_mdgps.evaluation import record_mean_actions


def _rotation_to(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation matrix taking unit vector a onto unit vector b (Rodrigues)."""
    v, c = np.cross(a, b), float(a @ b)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


def _state_resting_on(face: int, yaw: float) -> np.ndarray:
    """96-D state of the nominal shape turned so ring face ``face`` faces straight down."""
    nodes = nominal_nodes(NORMAL.rod_length)
    outward = nodes[RING_FACE_NODES[face]].mean(axis=0)
    R = _rotation_to(outward / np.linalg.norm(outward), np.array([0.0, 0.0, -1.0]))
    cz, sz = np.cos(yaw), np.sin(yaw)
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    x = np.zeros(STATE_DIM)
    x[NODE_POS] = (nodes @ R.T @ Rz.T).ravel()
    return x


@pytest.mark.parametrize("face", range(6))
def test_ground_face_of_the_nominal_shape(face):
    for yaw in (0.0, 1.0, -2.5):
        assert ground_ring_face(_state_resting_on(face, yaw)) == face
    batch = np.stack([_state_resting_on(f, 0.3) for f in range(6)])
    np.testing.assert_array_equal(ground_ring_face(batch), np.arange(6))
    with pytest.raises(ValueError, match="96"):
        ground_ring_face(np.zeros(36))


def test_gait_timetable():
    timing = GaitTiming(contract_s=0.3, relax_s=0.2)
    agent = PunctuatedRollingAgent(timing)
    state = None
    seen = []
    obs = _state_resting_on(2, 0.0)
    for _ in range(11):
        action, state = agent.predict(obs, state, np.array([state is None]))
        seen.append(action)
    seen = np.array(seen)
    assert seen.shape == (11, 12) and seen.dtype == np.float32
    for step, action in enumerate(seen):
        flop, phase = divmod(step, 5)
        face = (2 + flop) % 6
        expected = np.full(12, -1.0, dtype=np.float32)
        if phase < 3:  # contract the face's one cable, then relax it
            expected[RING_FACE_MOTORS[face]] = 1.0
        np.testing.assert_array_equal(action, expected, err_msg=f"step {step}")


def test_gait_batch_matches_single_envs_and_restarts():
    agent = PunctuatedRollingAgent(GaitTiming(0.2, 0.1))
    obs = np.stack([_state_resting_on(0, 0.0), _state_resting_on(4, 0.0)])
    actions, state = agent.predict(obs)
    for _ in range(4):
        actions, state = agent.predict(obs, state, np.array([False, False]))
    np.testing.assert_array_equal(state[1], [4, 4])
    single, s0 = agent.predict(obs[1])
    for _ in range(4):
        single, s0 = agent.predict(obs[1], s0, np.array([False]))
    np.testing.assert_array_equal(actions[1], single)
    # env 0 starts a new episode on face 3: its clock and face restart, env 1 runs on
    obs[0] = _state_resting_on(3, 0.0)
    _, state = agent.predict(obs, state, np.array([True, False]))
    np.testing.assert_array_equal(state[0], [3, 4])
    np.testing.assert_array_equal(state[1], [0, 5])


def test_gait_rejects_bad_timing_and_observation():
    with pytest.raises(ValueError, match="contract_s"):
        GaitTiming(contract_s=0.0, relax_s=1.0)
    with pytest.raises(ValueError, match="relaxed_action"):
        GaitTiming(1.0, 1.0, relaxed_action=-2.0)
    with pytest.raises(ValueError, match="96-D"):
        PunctuatedRollingAgent().predict(np.zeros(36))


def test_open_loop_replays_per_face_and_wraps(tmp_path):
    seqs = {1: np.arange(36, dtype=np.float32).reshape(3, 12) / 36, 4: -np.ones((2, 12))}
    agent = OpenLoopMeanAgent(seqs)
    for face, seq in seqs.items():
        state, obs = None, _state_resting_on(face, 0.5)
        for t in range(7):
            action, state = agent.predict(obs, state, np.array([t == 0]))
            np.testing.assert_array_equal(action, seq[t % len(seq)])
    with pytest.raises(ValueError, match=r"start face\(s\) \[0\]"):
        agent.predict(_state_resting_on(0, 0.0))
    agent.save(tmp_path / "ol", recorded_from="test")
    back = OpenLoopMeanAgent.load(tmp_path / "ol")
    assert sorted(back.sequences) == [1, 4]
    np.testing.assert_array_equal(back.sequences[1], agent.sequences[1])
    assert json.loads((tmp_path / "ol.json").read_text())["kind"] == "open_loop"
    with pytest.raises(ValueError, match="non-empty"):
        OpenLoopMeanAgent({0: np.zeros((0, 12))})


def test_do_nothing_holds_the_start_angles():
    x = _state_resting_on(0, 0.0)
    x[MOTOR_POS] = np.linspace(10.0, 30.0, 12)
    agent = DoNothingAgent()
    action, state = agent.predict(x)
    np.testing.assert_allclose(action, motor_angles_to_action(x[MOTOR_POS], NORMAL), rtol=1e-6)
    x2 = x.copy()
    x2[MOTOR_POS] = 20.0  # later motor readings are ignored
    later, _ = agent.predict(x2, state, np.array([False]))
    np.testing.assert_array_equal(later, action)
    assert agent.env_kwargs["observation_mode"] == "state"


def test_record_mean_actions_of_a_constant_policy():
    const = np.linspace(-0.5, 0.5, 12)
    agent = ConstantAgent(const, {"observation_mode": "limited"})
    ol = record_mean_actions(agent, "normal", faces=(0, 3), episodes_per_face=2, seconds=0.5)
    assert sorted(ol.sequences) == [0, 3]
    for seq in ol.sequences.values():
        assert seq.shape == (5, 12)  # 0.5 s at 10 Hz
        np.testing.assert_allclose(seq, np.broadcast_to(const, (5, 12)), rtol=1e-6)


def test_sb3_agent_round_trip(tmp_path):
    agent = train_sb3(
        "ppo",
        64,
        env_kwargs={"slip": 0.0},
        env_id=ROLLER,
        save_path=tmp_path / "ppo_roller",
        algo_kwargs={"n_steps": 64, "batch_size": 32, "n_epochs": 1},
    )
    meta = json.loads((tmp_path / "ppo_roller.json").read_text())
    assert meta["algo"] == "ppo" and meta["env_kwargs"] == {"slip": 0.0}
    back = load_sb3_agent(tmp_path / "ppo_roller")
    assert back.env_kwargs == {"slip": 0.0}
    obs = np.array([[0.3, -0.2], [1.0, 2.0]], dtype=np.float32)
    np.testing.assert_array_equal(agent.predict(obs)[0], back.predict(obs)[0])
    with pytest.raises(ValueError, match="'trpo'"):
        train_sb3("trpo", 10, env_id=ROLLER)
    with pytest.raises(FileNotFoundError, match="description"):
        load_sb3_agent(tmp_path / "nothing")


def test_mdgps_global_policy_loads_like_an_sb3_model(tmp_path):
    import gymnasium as gym

    from sb3_mdgps.agents import SB3Agent, save_sb3_agent
    from sb3_mdgps.mdgps import MDGPS

    model = MDGPS(gym.make("PointMass-v0"), seed=0, device="cpu")
    save_sb3_agent(SB3Agent(model, {"obs_noise": 0.0}), "mdgps", tmp_path / "mdgps_full_6")
    back = load_sb3_agent(tmp_path / "mdgps_full_6")
    obs = np.array([[0.5, -0.2, 0.1, 0.0]], dtype=np.float32)
    np.testing.assert_array_equal(back.predict(obs)[0], model.predict(obs, deterministic=True)[0])
    assert back.env_kwargs == {"obs_noise": 0.0}


def test_gait_settings_are_under_the_safety_limit():
    """The gait's two kinds of setting (every cable at NTRT's 0 rad; one ring-face cable at
    45 rad, the rest at 0 rad) stay under the hardware's 250 N in the static tension model
    the safe set is built with, though the gait runs outside the agent's command range."""
    from envs.superball.params import NORMAL
    from envs.superball.safety.tension_model import TensionModel

    relaxed = NORMAL.angle_to_rest_length(NORMAL.spool_min_angle)
    rest = np.full((7, 12), relaxed)
    for face, motor in enumerate(RING_FACE_MOTORS):
        rest[face + 1, motor] = NORMAL.angle_to_rest_length(NORMAL.spool_max_angle)
    largest = TensionModel(NORMAL).tensions(rest).max(axis=1)
    assert (largest < NORMAL.safe_tension_limit).all()
    assert largest[1:].min() > 2 * largest[0]  # the pulled cable does carry the load

"""The hardware stand-in (issue: transfer to a robot the policy was not trained on): its
preset, the effects a simulator leaves out (lagging motors, late and lost commands, the IMU's
filter) and domain randomisation, each held to what it is documented to do."""

import dataclasses
import math

import numpy as np
import pybullet as pb
import pytest

from envs.superball.cable_routing import RoutingFriction
from envs.superball.command_link import CommandLink
from envs.superball.env import CONTROL_DT, SuperBallEnv
from envs.superball.imu_filter import AccelerometerFilter
from envs.superball.motor_lag import MotorServo
from envs.superball.params import HARDWARE, LAGGED, NORMAL, ROBOTS
from envs.superball.randomisation import DEFAULT_RANGES, DOMAINS, DomainRandomisation
from envs.superball.scenarios import ALL_PRESETS, PRESETS, Scenario, make_scenario
from envs.superball.state import MOTOR_POS
from sb3_mdgps.agents.faces import RING_FACE_MOTORS

QUIET = {"obs_noise": 0.0, "obs_dropout": 0.0, "safe_actions": False}


# --- the preset ------------------------------------------------------------------------


def test_hardware_robot_takes_the_hardwares_own_figures():
    hw = ROBOTS["hardware"]
    assert hw is HARDWARE
    assert hw.rod_length == 1.67
    assert 6 * hw.rod_mass == pytest.approx(21.0)
    assert (hw.actuated_stiffness, hw.passive_stiffness) == (2850.0, 998.0)
    assert hw.cable_damping == 70.0
    assert hw.cable_speed == 0.26
    assert hw.safe_tension_limit == 250.0
    assert (hw.motor_lag, hw.command_latency, hw.command_loss, hw.accel_filter,
            hw.routing_friction) == (0.2, 1, 0.1, 0.1, 20.0)
    assert hw.end_cap_mass_fraction == 0.6 and NORMAL.end_cap_mass_fraction == 0.0
    # the training robot has none of the hardware's effects
    assert (NORMAL.motor_lag, NORMAL.command_latency, NORMAL.command_loss,
            NORMAL.accel_filter, NORMAL.routing_friction) == (0.0, 0, 0.0, 0.0, 0.0)


def test_lagged_robot_is_the_training_robot_with_only_the_hardwares_effects():
    effects = ("motor_lag", "command_latency", "command_loss", "accel_filter",
               "routing_friction")
    assert ROBOTS["lagged"] is LAGGED
    for field in dataclasses.fields(NORMAL):
        want = HARDWARE if field.name in effects else NORMAL
        assert getattr(LAGGED, field.name) == getattr(want, field.name), field.name
    s = make_scenario("lagged")
    assert (s.robot, s.safe_set_robot, s.terrain) == ("lagged", "normal", "flat")
    assert "lagged" in ALL_PRESETS and "lagged" not in PRESETS


def test_hardware_scenario_uses_the_training_robots_safe_set():
    s = make_scenario("hardware")
    assert (s.robot, s.safe_set_robot, s.terrain) == ("hardware", "normal", "flat")
    assert (s.obs_noise, s.obs_dropout) == (0.1, 0.1)  # the paper's model of the sensors
    assert "hardware" in ALL_PRESETS and "hardware" not in PRESETS  # Table I is unchanged
    with pytest.raises(ValueError, match="unknown safe_set_robot 'nope'"):
        Scenario(safe_set_robot="nope")


def test_hardware_env_projects_onto_the_training_robots_set(make_env):
    from envs.superball.safety import load_default_projector

    env = make_env("limited", "hardware")
    assert env.params == HARDWARE
    assert env._projector is load_default_projector(NORMAL)  # shared: no set of its own


def test_hardware_stand_in_rests_at_the_hardwares_pretension():
    """Spool zero scaled with the rods: ~100 N mean rest tension, as the hardware's nominal."""
    from envs.superball.robot import settled_configuration

    eq = settled_configuration(HARDWARE, 0.005, 9.80665, 0, (HARDWARE.initial_motor_angle,) * 12)
    assert 90.0 < float(np.mean(eq.tensions)) < 110.0


def test_end_cap_mass_is_two_point_masses_at_the_rod_ends(make_env):
    """Parallel axes: a cylinder of the rest of the mass plus f*m/2 at each end, L/2 out."""
    from envs.superball.cables import rod_inertia

    m, r, length = HARDWARE.rod_mass, HARDWARE.rod_radius, HARDWARE.rod_length
    solid_t, solid_a = rod_inertia(HARDWARE.replace(end_cap_mass_fraction=0.0))
    assert solid_t == pytest.approx(m * (3 * r**2 + length**2) / 12)
    caps_t, caps_a = rod_inertia(HARDWARE.replace(end_cap_mass_fraction=0.8))
    assert caps_t == pytest.approx(0.2 * solid_t + 2 * (0.4 * m) * (length / 2) ** 2)
    assert caps_a == solid_a == pytest.approx(0.5 * m * r**2)
    # the rods in the simulator carry it
    env = make_env(scenario="hardware", **QUIET)
    inertia = pb.getDynamicsInfo(env.robot.body_ids[0], -1, physicsClientId=env.world.client)[2]
    transverse, axial = rod_inertia(HARDWARE)
    assert inertia == pytest.approx((transverse, transverse, axial))


def test_end_cap_heavy_rods_tip_more_slowly(make_env):
    """The same flop from the same start: heavier ends turn the rods, and so move the robot,
    less in the first second."""
    moved = {}
    for caps in (0.0, 1.0):
        env = make_env(scenario="hardware", domain_randomisation={
            "end_cap_mass_fraction": [caps, caps]}, **QUIET)
        env.reset(seed=0, options={"condition": 0})
        start = env.robot.com()
        action = np.full(env.action_space.shape, -1.0)
        action[RING_FACE_MOTORS[env.initial_faces[0]]] = 1.0  # the ground face's cable
        for _ in range(10):
            env.step(action)
        moved[caps] = float(np.linalg.norm((env.robot.com() - start)[:2]))
    assert moved[0.0] > 0.05  # it flops
    assert moved[1.0] < 0.9 * moved[0.0]  # measured: 0.075 against 0.091 m


@pytest.mark.parametrize("value", [-0.1, 1.5, math.nan])
def test_end_cap_mass_fraction_outside_zero_to_one_is_an_error(value):
    with pytest.raises(ValueError, match="end_cap_mass_fraction"):
        SuperBallEnv(scenario="hardware", domain_randomisation={
            "end_cap_mass_fraction": [value, 0.5]})


# --- lagging motors -----------------------------------------------------------------------


def test_servo_step_reaches_63_percent_after_its_time_constant():
    tau, dt = 0.2, 0.005
    servo = MotorServo(tau, speed=30.0, dt=dt)
    theta, command = np.zeros(12), np.full(12, 1.0)  # well inside the linear range
    for _ in range(round(tau / dt)):
        theta = servo.next_target(command, theta)
    np.testing.assert_allclose(theta, 1.0 - math.exp(-1.0), rtol=1e-12)
    for _ in range(round(2 * tau / dt)):
        theta = servo.next_target(command, theta)
    np.testing.assert_allclose(theta, 1.0 - math.exp(-3.0), rtol=1e-12)  # 95 % after 3 tau


def test_servo_large_step_moves_at_the_motor_speed():
    servo = MotorServo(0.2, speed=10.0, dt=0.005)
    theta = servo.next_target(np.full(12, 30.0), np.zeros(12))
    np.testing.assert_allclose(theta, 10.0 * 0.005)
    # no lag: the full speed straight to the target, as NTRT's motor
    fast = MotorServo(0.0, speed=10.0, dt=0.005)
    np.testing.assert_allclose(fast.next_target(np.full(12, 0.01), np.zeros(12)), 0.01)


@pytest.mark.parametrize("kwargs,match", [
    ({"time_constant": -0.1, "speed": 1.0, "dt": 0.005}, "motor_lag must be"),
    ({"time_constant": math.nan, "speed": 1.0, "dt": 0.005}, "motor_lag must be"),
    ({"time_constant": 0.1, "speed": 0.0, "dt": 0.005}, "motor speed must be"),
])
def test_servo_rejects_bad_constants(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MotorServo(**kwargs)


def test_lagged_motor_in_the_env_lags_its_command(make_env):
    """A 2 rad step (18 mm, in the linear range) reaches 63 % after tau = 0.2 s, two
    control steps; without lag the motor is there within one step."""
    step_rad = 2.0
    action = np.full(12, -1.0)
    action[0] += 2.0 * step_rad / (NORMAL.motor_max_angle - NORMAL.motor_min_angle)
    lagged = make_env("state", domain_randomisation={"motor_lag": [0.2, 0.2]}, **QUIET)
    plain = make_env("state", **QUIET)
    fractions = {}
    for name, env in (("lagged", lagged), ("plain", plain)):
        _, info = env.reset(seed=0, options={"face": 0})
        start = info["state"][MOTOR_POS][0]
        out = []
        for _ in range(6):
            _, _, _, _, info = env.step(action)
            out.append((info["state"][MOTOR_POS][0] - start) / step_rad)
        fractions[name] = np.array(out)
    assert lagged.params.motor_lag == 0.2
    np.testing.assert_allclose(fractions["plain"], 1.0, atol=1e-9)
    np.testing.assert_allclose(fractions["lagged"][1], 1.0 - math.exp(-1.0), atol=1e-6)
    np.testing.assert_allclose(fractions["lagged"][5], 1.0 - math.exp(-3.0), atol=1e-6)


# --- friction in the cable routing ------------------------------------------------------


def test_routing_play_holds_the_cable_until_the_motor_turns_its_width_past():
    routing = RoutingFriction(20.0, 2850.0, 0.009)
    w = routing.half_width
    assert w == pytest.approx(20.0 / 2850.0 / 0.009)  # 7.0 mm of rest length, 0.78 rad
    routing.reset(np.full(12, 10.0))
    cable = np.full(12, 10.0)
    path = []
    for shaft in [*np.linspace(10.0, 15.0, 11), *np.linspace(15.0, 10.0, 11)]:
        routing.shaft = np.full(12, shaft)
        cable = routing.cable_target(cable)
        path.append((shaft, cable[0]))
    shafts, cables = np.array(path).T
    # out: the cable trails the shaft by w once the play is taken up
    np.testing.assert_allclose(cables[10], 15.0 - w)
    # back: it holds until the shaft has turned 2 w, then trails it on the other side
    held = (shafts[11:] > 15.0 - 2 * w)
    np.testing.assert_allclose(cables[11:][held], 15.0 - w)
    np.testing.assert_allclose(cables[-1], 10.0 + w)
    # a loop: the same shaft angle, two cable rest lengths 2 w apart (mid-stroke)
    assert cables[5] - cables[16] == pytest.approx(-2 * w)


@pytest.mark.parametrize("args,match", [
    ((-1.0, 2850.0, 0.009), "routing_friction must be"),
    ((math.inf, 2850.0, 0.009), "routing_friction must be"),
    ((20.0, 0.0, 0.009), "actuated_stiffness must be"),
])
def test_routing_friction_rejects_bad_constants(args, match):
    with pytest.raises(ValueError, match=match):
        RoutingFriction(*args)


def test_routing_friction_in_the_env_leaves_each_cable_the_play_short_of_its_command(make_env):
    """One motor driven out and back on a resting robot: without friction its cable reaches
    each command; with it, the cable stops the play short of the command on the way out and
    the play beyond it on the way back (a loop 2 w wide, so 2 F high in the spring force)."""
    p = NORMAL
    out, back = np.full(12, -1.0), np.full(12, -1.0)
    out[0], back[0] = 0.0, -0.4
    commands = [p.motor_min_angle + (a + 1.0) / 2.0 * (p.motor_max_angle - p.motor_min_angle)
                for a in (out[0], back[0])]
    ends = {}
    for friction in (0.0, 20.0):
        env = make_env("state", domain_randomisation={"routing_friction": [friction] * 2},
                       **QUIET)
        env.reset(seed=0, options={"face": 0})
        reached = []
        for action in (out, back):
            for _ in range(10):  # long enough for the motor to arrive at the cable speed
                _, _, _, _, info = env.step(action)
            reached.append(info["state"][MOTOR_POS][0])
        ends[friction] = np.array(reached)
    w = RoutingFriction(20.0, p.actuated_stiffness, p.spool_length_per_rad).half_width
    np.testing.assert_allclose(ends[0.0], commands, atol=1e-6)
    np.testing.assert_allclose(ends[20.0], [commands[0] - w, commands[1] + w], atol=1e-6)


# --- the command link ---------------------------------------------------------------------


def test_latency_delays_commands_by_exactly_its_steps():
    rng = np.random.default_rng(0)
    for latency in (0, 1, 2):
        link = CommandLink(latency, 0.0)
        link.reset(np.full(3, -7.0))
        out = [link.send(np.full(3, float(k)), rng)[0] for k in range(5)]
        assert out == [-7.0] * latency + [float(k) for k in range(5 - latency)]


def test_lost_commands_keep_the_last_that_arrived():
    link = CommandLink(0, 0.3)
    link.reset(np.zeros(1))
    rng = np.random.default_rng(1)
    out = np.array([link.send(np.array([float(k + 1)]), rng)[0] for k in range(4000)])
    sent = np.arange(1, 4001, dtype=float)
    lost = out != sent
    assert abs(lost.mean() - 0.3) < 0.03
    # a lost step repeats the step before
    assert np.array_equal(out[1:][lost[1:]], out[:-1][lost[1:]])


@pytest.mark.parametrize("latency,loss,match", [
    (-1, 0.0, "command_latency must be"), (0.5, 0.0, "command_latency must be"),
    (0, 1.0, "command_loss must be"), (0, -0.1, "command_loss must be"),
])
def test_link_rejects_bad_values(latency, loss, match):
    with pytest.raises(ValueError, match=match):
        CommandLink(latency, loss)


def test_one_step_of_latency_in_the_env_is_the_plain_env_one_step_late(make_env):
    """The delayed robot under a0, a1, ... moves exactly as the plain one under
    (reset hold), a0, a1, ...: the hold is action -1 (every motor at its reset 7.5 rad)."""
    actions = np.random.default_rng(3).uniform(-1, 1, size=(12, 12))
    delayed = make_env("state", domain_randomisation={"command_latency": [1, 1]}, **QUIET)
    plain = make_env("state", **QUIET)
    _, info_d = delayed.reset(seed=0, options={"face": 2})
    _, info_p = plain.reset(seed=0, options={"face": 2})
    np.testing.assert_array_equal(info_d["state"], info_p["state"])
    hold = np.full(12, -1.0)
    for k, a in enumerate(actions):
        _, _, _, _, info_d = delayed.step(a)
        _, _, _, _, info_p = plain.step(hold if k == 0 else actions[k - 1])
        np.testing.assert_array_equal(info_d["state"], info_p["state"])
        # (the reset hold is the reset's angle through rest length and back: 1 ulp off)
        np.testing.assert_allclose(info_d["motor_command"], info_p["motor_command"],
                                   rtol=0, atol=1e-12)


# --- the IMU's filter ---------------------------------------------------------------------


def test_imu_filter_attenuates_the_nyquist_frequency_and_passes_dc():
    f = AccelerometerFilter(0.1, CONTROL_DT)
    f.reset(np.zeros(12))
    x = np.array([(-1.0) ** k for k in range(200)])  # 5 Hz at 10 Hz: the fastest signal
    y = np.array([f(np.full(12, v))[0] for v in x])
    amplitude = np.abs(y[-50:]).max()
    assert amplitude == pytest.approx(f.gain(5.0), rel=1e-6)
    assert amplitude < 0.5
    f.reset(np.zeros(12))
    for _ in range(100):
        y_dc = f(np.full(12, 9.81))
    np.testing.assert_allclose(y_dc, 9.81)
    slow = AccelerometerFilter(0.1, CONTROL_DT).gain(0.5)
    assert slow > 0.95  # the gait's band passes


def test_imu_filter_in_the_env_filters_the_accelerometer_stream(make_env):
    """The filtered observation is the first-order filter of the unfiltered one."""
    actions = np.random.default_rng(4).uniform(-1, 1, size=(15, 12))
    filtered = make_env("limited", domain_randomisation={"accel_filter": [0.1, 0.1]}, **QUIET)
    raw = make_env("limited", **QUIET)
    y, _ = filtered.reset(seed=0, options={"face": 1})
    x, _ = raw.reset(seed=0, options={"face": 1})
    np.testing.assert_allclose(y, x, atol=1e-5)
    alpha = 1.0 - math.exp(-1.0)
    expect = x.astype(np.float64)
    for a in actions:
        y, *_ = filtered.step(a)
        x, *_ = raw.step(a)
        expect = expect + alpha * (x - expect)
        np.testing.assert_allclose(y, expect, atol=1e-4)  # float32 observations


# --- domain randomisation -----------------------------------------------------------------


def _draws(seed, n=5):
    dr = DomainRandomisation.from_option(True)
    rng = np.random.default_rng(seed)
    return [dr.draw(NORMAL, 0.1, 0.1, rng) for _ in range(n)]


def test_draws_lie_in_their_ranges_differ_across_seeds_and_repeat_for_one():
    a, b, c = _draws(0), _draws(0), _draws(1)
    assert a == b
    for d in a + c:
        p = d.params
        values = {
            "rod_mass": p.rod_mass, "passive_stiffness": p.passive_stiffness,
            "actuated_stiffness": p.actuated_stiffness, "cable_damping": p.cable_damping,
            "cable_speed": p.cable_speed, "motor_lag": p.motor_lag,
            "rod_friction": p.rod_friction, "accel_filter": p.accel_filter,
            "obs_noise": d.obs_noise, "obs_dropout": d.obs_dropout,
        }
        assert set(values) == set(DEFAULT_RANGES)
        for name, v in values.items():
            lo, hi = DEFAULT_RANGES[name]
            assert lo <= v <= hi, name
        # what is not randomised stays the training robot's
        assert (p.rod_length, p.rod_radius, p.command_latency) == (1.74, 0.035, 0)
    for x, y in zip(a, c, strict=True):
        assert x.params.cable_speed != y.params.cable_speed
        assert x.params.rod_mass != y.params.rod_mass


def test_default_ranges_hold_the_training_robot_and_the_hardware():
    for name, (lo, hi) in DEFAULT_RANGES.items():
        if name in ("obs_noise", "obs_dropout"):
            assert lo <= 0.1 <= hi
            continue
        for p in (NORMAL, HARDWARE):
            assert lo <= getattr(p, name) <= hi, (name, p is HARDWARE)


def test_integer_parameters_draw_integers():
    dr = DomainRandomisation.from_option({"command_latency": [0, 2]})
    rng = np.random.default_rng(0)
    got = {dr.draw(NORMAL, 0.1, 0.1, rng).params.command_latency for _ in range(60)}
    assert got == {0, 1, 2}


@pytest.mark.parametrize("option,match", [
    ({"cable_speed": [0.3, 0.1]}, r"domain_randomisation\['cable_speed'\] = \[0.3, 0.1\]: "
                                  r"low 0.3 is above high 0.1"),
    ({"actuated_stiffness": [-5.0, 3000.0]}, r"low -5.0 is invalid; actuated_stiffness must "
                                              r"be a finite number > 0.0 \(N/m\)"),
    ({"obs_dropout": [0.1, 1.0]}, r"high 1.0 is invalid; obs_dropout must be"),
    ({"motor_lag": [0.0, math.inf]}, r"high inf is invalid; motor_lag"),
    ({"command_latency": [0, 1.5]}, r"high 1.5 is invalid; command_latency must be an "
                                    r"integer"),
    ({"cable_speed": 0.2}, r"\['cable_speed'\] = 0.2: a range must be two numbers"),
    ({"cable_speed": [0.1, 0.2, 0.3]}, r"a range must be two numbers"),
    ({"cable_speed": ["a", "b"]}, r"a range must be two numbers"),
    ({"rod_length": [1.6, 1.8]}, r"unknown domain_randomisation parameter 'rod_length'"),
    ({}, r"empty mapping"),
    ("yes", r"must be True, False, None or a mapping"),
])
def test_bad_ranges_are_clear_errors(option, match):
    with pytest.raises(ValueError, match=match):
        DomainRandomisation.from_option(option)


def test_env_rejects_bad_ranges_before_building_anything():
    with pytest.raises(ValueError, match=r"cable_damping.*low -1.0 is invalid"):
        SuperBallEnv("limited", domain_randomisation={"cable_damping": [-1.0, 10.0]})


def test_every_domain_has_a_description():
    for name, domain in DOMAINS.items():
        assert domain.describe(), name


def test_randomised_env_draws_a_robot_per_reset_and_applies_it(make_env):
    env = make_env("limited", domain_randomisation=True, safe_actions=False)
    env.reset(seed=5)
    first = env.params
    # the rods in the simulator carry the drawn mass and friction
    mass, friction = pb.getDynamicsInfo(env.robot.body_ids[0], -1,
                                        physicsClientId=env.world.client)[:2]
    assert mass == pytest.approx(first.rod_mass)
    assert friction == pytest.approx(first.rod_friction)
    assert env._servo is not None and env._servo.time_constant == first.motor_lag
    env.reset(seed=6)
    assert env.params != first
    env.reset(seed=5)
    assert env.params == first
    assert env.observation_space.shape == (12,)  # the spaces never change


def test_snapshot_restores_the_drawn_robot(make_env):
    """A snapshot taken on one draw continues bit for bit after a reset drew another."""
    env = make_env("state", domain_randomisation=True, safe_actions=False)
    actions = np.random.default_rng(7).uniform(-1, 1, size=(10, 12))
    env.reset(seed=11, options={"face": 0})
    for a in actions[:5]:
        env.step(a)
    snap, drawn = env.snapshot(), env.params
    straight = [env.step(a)[4]["state"] for a in actions[5:]]
    env.reset(seed=12)  # another robot
    assert env.params != drawn
    env.reset(options={"snapshot": snap})
    assert env.params == drawn
    resumed = [env.step(a)[4]["state"] for a in actions[5:]]
    np.testing.assert_allclose(np.array(resumed), np.array(straight), atol=1e-8)


def test_end_cap_failure_draws_a_cap_per_episode_that_stays_failed(make_env):
    """``end_cap_failure`` [p, p] fails one end cap, drawn uniformly, in about a fraction p
    of the episodes: its accelerometer holds its first reading and its motor its reset
    angle while the command asks for the other end of the range; a snapshot keeps it."""
    dr = DomainRandomisation.from_option({"end_cap_failure": [0.5, 0.5]})
    rng = np.random.default_rng(0)
    caps = [dr.draw(NORMAL, 0.1, 0.1, rng).failed_end_cap for _ in range(400)]
    failed = [c for c in caps if c is not None]
    assert 0.4 < len(failed) / len(caps) < 0.6
    assert set(failed) == set(range(12))
    assert all(DomainRandomisation.from_option({"end_cap_failure": [0.0, 0.0]})
               .draw(NORMAL, 0.1, 0.1, rng).failed_end_cap is None for _ in range(50))

    env = make_env("limited", domain_randomisation={"end_cap_failure": [1.0, 1.0]}, **QUIET)
    seen = set()
    for seed in range(6):
        obs0, info = env.reset(seed=seed)
        cap = env.failed_end_cap
        assert cap is not None
        seen.add(cap)
        start = info["state"][MOTOR_POS][cap]
        for _ in range(8):
            obs, *_, info = env.step(np.ones(12))
        motors = info["state"][MOTOR_POS]
        assert motors[cap] == pytest.approx(start, abs=1e-9)  # the dead motor holds
        assert np.all(np.delete(motors, cap) > start + 0.1)  # the others pull in
        assert obs[cap] == obs0[cap]  # its accelerometer is frozen
        assert np.all(np.delete(obs, cap) != np.delete(obs0, cap))
    assert len(seen) > 1
    snap = env.snapshot()
    failed = env.failed_end_cap
    env.reset(seed=100)
    while env.failed_end_cap == failed:
        env.reset()
    env.reset(options={"snapshot": snap})
    assert env.failed_end_cap == failed
    plain = make_env("limited", **QUIET)
    plain.reset(seed=0)
    assert plain.failed_end_cap is None


# --- the stand-in as a whole --------------------------------------------------------------


def _episode(env, seed, n=25):
    actions = np.random.default_rng(seed).uniform(-1, 1, size=(n, 12))
    obs, info = env.reset(seed=seed)
    out = [np.concatenate([obs, info["state"]])]
    for a in actions:
        obs, _, _, _, info = env.step(a)
        out.append(np.concatenate([obs, info["state"], info["motor_command"]]))
    return out


@pytest.mark.parametrize("scenario", ["hardware", "lagged"])
def test_stand_in_episode_is_reproducible_from_its_seed(make_env, scenario):
    env = make_env("limited", scenario)
    again = make_env("limited", scenario)
    a, b, c = _episode(env, 21), _episode(again, 21), _episode(env, 22)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert any(not np.array_equal(x, y) for x, y in zip(a[1:], c[1:], strict=True))


def test_randomised_stand_in_episode_is_reproducible_from_its_seed(make_env):
    env = make_env("limited", "hardware", domain_randomisation=True)
    a, b = _episode(env, 31, n=10), _episode(env, 31, n=10)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


def test_stand_in_and_randomised_envs_pass_the_checkers(make_env):
    """gymnasium's and stable-baselines3's env checkers (seeded resets repeat) and the MDGPS
    protocol (snapshots restore bit for bit) hold on the stand-in with randomisation on."""
    import warnings

    from gymnasium.utils.env_checker import check_env as gym_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    from sb3_mdgps.mdgps.protocol import check_env_protocol

    env = make_env("limited", "hardware", domain_randomisation=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gym_check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=False)
    check_env_protocol(env)

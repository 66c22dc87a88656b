"""Speed of one SUPERball env against the bound PyBullet itself sets.

Four loops over the same fixed open-loop command sequence (seeded random actions, 10 Hz):

* ``env``: ``gymnasium.make("SuperBall-v0", safe_actions=False)``, one ``env.step`` a control
  step (the targets are on this loop).
* ``env_safe_actions``: the same with the safe-action projection of Sec. IV.A on (for
  information: the projection's cost is the safety benchmark's subject).
* ``physics``: the World + robot layer alone (``set_motor_targets``, 0.1 s of physics,
  ``robot.state()``).
* ``pybullet_bound``: per physics step only the PyBullet calls a step needs (12 state reads,
  12 force/torque calls with the forces the physics run computed, ``stepSimulation``),
  replayed from the same start: no Python work around them.

Runs are interleaved and repeated; the figures are medians, per wall-clock second and per
CPU second of this process (the fairer figure on a shared machine), and each loop's ratio to
the bound both as the ratio of the medians and as the median of the per-run ratios.  By
default the process is pinned to one CPU core and BLAS to one thread.  Writes
benchmarks/results/bench_env.json.

    python benchmarks/bench_env.py [--runs 9] [--steps 200] [--physics-dt 0.005]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pybullet as pb  # noqa: E402

from envs.superball.actions import action_to_motor_angles  # noqa: E402
from envs.superball.params import NORMAL  # noqa: E402
from envs.superball.robot import SuperBallRobot  # noqa: E402
from envs.superball.world import DEFAULT_PHYSICS_DT, World  # noqa: E402

CONTROL_DT = 0.1  # s, the paper's 10 Hz control
RESULTS = Path(__file__).parent / "results" / "bench_env.json"
#: What each loop times, printed and written with the figures.
TIMED = {
    "env": "gymnasium.make('SuperBall-v0', safe_actions=False).step: the env as users get it, "
           "with gym.make's wrappers (TimeLimit, OrderEnforcing, PassiveEnvChecker); full "
           "observation, scenario normal (10 % noise, 10 % dropout)",
    "env_safe_actions": "the same with safe_actions=True (Sec. IV.A projection)",
    "physics": "World + robot alone: set_motor_targets, World.step_for(0.1 s), robot.state()",
    "pybullet_bound": "PyBullet calls only: per physics step 12 state reads, 12 force/torque "
                      "calls, stepSimulation",
}


def _record_wrenches(robot: SuperBallRobot, world: World, targets: np.ndarray) -> list:
    """The wrenches of every physics step over ``targets``, for the bound's replay (an
    untimed pass: recording allocates, and the garbage collector would bill the timed one)."""
    recorded: list[list[list[float]]] = []
    plain = robot._wrenches

    def recording(dt: float) -> list[list[float]]:
        out = plain(dt)
        recorded.append(out)
        return out

    robot._wrenches = recording  # type: ignore[method-assign]
    try:
        for theta in targets:
            robot.set_motor_targets(theta)
            world.step_for(CONTROL_DT)
    finally:
        del robot._wrenches  # back to the class's method
    return recorded


def _actions(steps: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (steps, 12))


class _Clock:
    """Wall-clock and CPU time of a block."""

    def __enter__(self) -> _Clock:
        self._wall, self._cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wall = time.perf_counter() - self._wall
        self.cpu = time.process_time() - self._cpu


def bench_env(actions: np.ndarray, physics_dt: float, safe_actions: bool = False) -> _Clock | None:
    """Times of SuperBall-v0 over ``actions``, or None if the env is not available.

    The target is on the env itself; the safe-action projection (Sec. IV.A), an optional
    per-control-step optimisation with its own benchmark, is timed separately.
    """
    try:
        import gymnasium

        import envs  # noqa: F401  (registers SuperBall-v0)

        env = gymnasium.make("SuperBall-v0", physics_dt=physics_dt, safe_actions=safe_actions)
    except Exception as exc:  # the env is optional for this benchmark
        print(f"SuperBall-v0 not available ({type(exc).__name__}: {exc}); env loop skipped")
        return None
    env.reset(seed=0, options={"face": 0})
    acts = actions.astype(np.float32)
    with _Clock() as clock:
        for a in acts:
            env.step(a)
    env.close()
    return clock


def bench_physics_and_bound(actions: np.ndarray, physics_dt: float) -> tuple[_Clock, _Clock]:
    """Times of the World + robot layer over ``actions``, and of the PyBullet bound."""
    world = World(physics_dt=physics_dt)
    robot = SuperBallRobot(world, NORMAL)
    robot.place_on_face(0)
    start = world.save_state()
    targets = action_to_motor_angles(actions, NORMAL)
    with _Clock() as physics:
        for theta in targets:
            robot.set_motor_targets(theta)
            world.step_for(CONTROL_DT)
            robot.state()

    world.restore_state(start)
    wrenches = _record_wrenches(robot, world, targets)
    world.restore_state(start)
    c, ids, n = world.client, robot.body_ids, len(robot.body_ids)
    pose, vel = pb.getBasePositionAndOrientation, pb.getBaseVelocity
    force, moment, frame = pb.applyExternalForce, pb.applyExternalTorque, pb.WORLD_FRAME
    step = pb.stepSimulation
    with _Clock() as bound:
        for w in wrenches:
            for body in ids:
                pose(body, physicsClientId=c)
                vel(body, physicsClientId=c)
            for i, body in enumerate(ids):
                force(body, -1, w[i], w[2 * n + i], frame, physicsClientId=c)
                moment(body, -1, w[n + i], frame, physicsClientId=c)
            step(physicsClientId=c)
    world.close()
    return physics, bound


def stage_costs(physics_dt: float, number: int = 2000) -> dict[str, float]:
    """CPU microseconds of each stage of one physics step (min of 5 repeats), mid-motion."""
    import timeit

    from envs.superball import kernel

    world = World(physics_dt=physics_dt)
    robot = SuperBallRobot(world, NORMAL)
    robot.place_on_face(0)
    robot.set_motor_targets(action_to_motor_angles(_actions(1)[0], NORMAL))
    world.step_for(0.5)
    net, rest, consts = robot._net, robot.rest_lengths, robot._consts
    flat = robot._read_flat().copy()
    rows = flat.reshape(6, 13)
    motors, out = robot._motors.copy(), np.empty(54)
    wrenches = robot._wrenches(physics_dt)
    ids, c = robot.body_ids, world.client

    def reads() -> None:
        for body in ids:
            pb.getBasePositionAndOrientation(body, physicsClientId=c)
            pb.getBaseVelocity(body, physicsClientId=c)

    def fresh_read() -> np.ndarray:
        robot._rows_version = -1  # as after a physics step
        return robot._read_flat()

    def robot_work() -> list[list[float]]:
        robot._rows_version = -1
        return robot._wrenches(physics_dt)

    stages = {
        "pybullet_reads": reads,
        "read_to_numpy": fresh_read,
        "compiled_kernel": lambda: kernel.physics_step(flat, motors, consts, physics_dt, out),
        "wrenches_to_lists": out.reshape(18, 3).tolist,
        "all_robot_python_work": robot_work,
        "pybullet_force_calls": lambda: robot._apply(wrenches),
        # the readable numpy formulation the kernel replaces, for comparison
        "numpy_reference_wrenches": lambda: net.wrenches(rows, rest, physics_dt),
    }
    out_us = {}
    for name, fn in stages.items():
        timer = timeit.Timer(fn, timer=time.process_time)
        out_us[name] = round(min(timer.repeat(number=number, repeat=5)) / number * 1e6, 2)
    world.close()
    return out_us


def env_split(actions: np.ndarray, physics_dt: float) -> dict[str, float] | None:
    """Median wall microseconds of one ``env.step`` in situ, split into its physics
    (``World.step_for``) and everything else (action checks, sensors, wrappers)."""
    try:
        import gymnasium

        import envs  # noqa: F401

        env = gymnasium.make("SuperBall-v0", physics_dt=physics_dt, safe_actions=False)
    except Exception:
        return None
    env.reset(seed=0, options={"face": 0})
    world = env.unwrapped.world
    plain, inner = world.step_for, []

    def timed(seconds: float) -> int:
        t0 = time.perf_counter()
        n = plain(seconds)
        inner.append(time.perf_counter() - t0)
        return n

    world.step_for = timed  # type: ignore[method-assign]
    total = []
    for a in actions.astype(np.float32):
        t0 = time.perf_counter()
        env.step(a)
        total.append(time.perf_counter() - t0)
    env.close()
    rest = [t - i for t, i in zip(total, inner, strict=True)]
    return {"env_step": round(statistics.median(total) * 1e6, 1),
            "physics_step_for": round(statistics.median(inner) * 1e6, 1),
            "env_work_outside_physics": round(statistics.median(rest) * 1e6, 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=9)
    parser.add_argument("--steps", type=int, default=200, help="control steps per run")
    parser.add_argument("--physics-dt", type=float, default=DEFAULT_PHYSICS_DT)
    parser.add_argument("--no-pin", action="store_true", help="do not pin to one CPU core")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    if not args.no_pin and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})

    actions = _actions(args.steps)
    loops = ("env", "env_safe_actions", "physics", "pybullet_bound")
    wall: dict[str, list[float]] = {k: [] for k in loops}
    cpu: dict[str, list[float]] = {k: [] for k in loops}
    for _ in range(args.runs):  # interleaved, so a busy machine slows all loops alike
        clocks = {"env": bench_env(actions, args.physics_dt),
                  "env_safe_actions": bench_env(actions, args.physics_dt, safe_actions=True)}
        clocks["physics"], clocks["pybullet_bound"] = bench_physics_and_bound(
            actions, args.physics_dt
        )
        for name, clock in clocks.items():
            if clock is not None:
                wall[name].append(len(actions) / clock.wall)
                cpu[name].append(len(actions) / clock.cpu)

    result: dict[str, object] = {
        "physics_dt_s": args.physics_dt,
        "control_dt_s": CONTROL_DT,
        "control_steps_per_run": args.steps,
        "runs": args.runs,
        "pinned_to_one_core": not args.no_pin,
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "cpu_count": os.cpu_count(),
        "load_average_1min": round(os.getloadavg()[0], 2) if hasattr(os, "getloadavg") else None,
        "timed": TIMED,
    }
    lines = [f"physics step {args.physics_dt * 1e3:g} ms, control 10 Hz, {args.runs} runs x "
             f"{args.steps} control steps, medians; load average {result['load_average_1min']}",
             *(f"  {k}: {v}" for k, v in TIMED.items()),
             f"{'loop':16s} {'clock':5s} {'steps/s':>9s} {'x real time':>12s} {'time/bound':>11s}"
             f" {'paired':>7s}"]
    for clock_name, runs in (("wall", wall), ("cpu", cpu)):
        med = {k: statistics.median(v) for k, v in runs.items() if v}
        # each run's own ratio to the bound measured next to it, then the median: robust to
        # the machine's load drifting between runs
        paired = {k: statistics.median(b / x for b, x in zip(runs["pybullet_bound"], v,
                                                             strict=True))
                  for k, v in runs.items() if v}
        result[clock_name] = {
            "control_steps_per_s": {k: round(v, 1) for k, v in med.items()},
            "real_time_factor": {k: round(v * CONTROL_DT, 1) for k, v in med.items()},
            # how many times longer than the bound a control step takes
            "time_over_bound": {k: round(med["pybullet_bound"] / v, 2) for k, v in med.items()},
            "time_over_bound_paired_median": {k: round(v, 2) for k, v in paired.items()},
            "all_runs_control_steps_per_s": {k: [round(x, 1) for x in v] for k, v in runs.items()},
        }
        for k, v in med.items():
            lines.append(f"{k:16s} {clock_name:5s} {v:9.1f} {v * CONTROL_DT:12.1f} "
                         f"{med['pybullet_bound'] / v:11.2f} {paired[k]:7.2f}")
    stages = stage_costs(args.physics_dt)
    steps_per_control = round(CONTROL_DT / args.physics_dt)
    for name, runs in (("pybullet_bound", cpu["pybullet_bound"]), ("physics", cpu["physics"])):
        per_step = 1e6 / (statistics.median(runs) * steps_per_control)
        stages[f"{name}_whole_physics_step"] = round(per_step, 2)
    result["stage_cpu_us_per_physics_step"] = stages
    split = env_split(actions, args.physics_dt)
    if split is not None:
        result["env_wall_us_per_control_step"] = split
        lines.append("wall us per control step (env in situ): " + ", ".join(
            f"{k} {v}" for k, v in split.items()))
    lines.append("CPU us per physics step: " + ", ".join(
        f"{k} {v}" for k, v in result["stage_cpu_us_per_physics_step"].items()))
    layer = "env" if cpu["env"] else "physics"
    targets = {}
    for clock_name in ("wall", "cpu"):
        figures = result[clock_name]
        rtf = figures["real_time_factor"][layer]
        over = figures["time_over_bound"][layer]
        over_paired = figures["time_over_bound_paired_median"][layer]
        targets[clock_name] = {"layer": layer, "real_time_factor": rtf, "rtf_target_20x": rtf >= 20,
                               "time_over_bound": over, "time_over_bound_paired": over_paired,
                               "bound_target_1.5x": over <= 1.5,
                               "bound_target_1.5x_paired": over_paired <= 1.5}
        lines.append(f"targets ({clock_name}, {layer}): {rtf}x real time (>= 20x: "
                     f"{'met' if rtf >= 20 else 'not met'}), {over}x the bound, paired "
                     f"{over_paired}x (<= 1.5x: {'met' if over <= 1.5 else 'not met'}, paired "
                     f"{'met' if over_paired <= 1.5 else 'not met'})")
    result["targets"] = targets
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print("\n".join(lines))
    print(f"written to {args.out}")


if __name__ == "__main__":
    main()

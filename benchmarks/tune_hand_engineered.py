"""How the hand-engineered punctuated rolling gait was tuned, and what it does, re-runnable.

The gait pulls the ground face's one actuated cable to NTRT's 45 rad and relaxes it
(:mod:`sb3_mdgps.agents.hand_engineered`).

1. Pull angle: from rest on each ring face, the face's cable pulled to 35-45 rad for 3 s, then
   relaxed for 3 s, the other cables at the reset angle (7.5 rad) or at NTRT's 0 rad: which
   angles tip SUPERball onto the next ring face.
2. Timing: a grid of (contract, relax) seconds, 60 s from face 0, on the normal and the heavy
   robot (half cable speed): distance and forward flops.
3. The chosen timing (``DEFAULT_TIMING``) for 60 s from every ring face, on flat ground, up
   the 0.1 rad slope and with the failed end cap: distance, the fastest spin of a rod about
   its own axis, how far the pivot end cap of each flop slides, and the largest tension.

Run: ``python benchmarks/tune_hand_engineered.py`` (about 3 min on one core). Writes
``benchmarks/results/hand_engineered_tuning.json`` and ``.md``.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers SuperBall-v0)
from envs.superball import geometry as g
from envs.superball.actions import motor_angles_to_action
from envs.superball.env import CONTROL_DT
from sb3_mdgps.agents.faces import RING_FACE_MOTORS, RING_FACE_NODES, ground_ring_face
from sb3_mdgps.agents.hand_engineered import (
    DEFAULT_TIMING,
    GAIT_ENV_KWARGS,
    RESET_ACTION,
    GaitTiming,
    PunctuatedRollingAgent,
)

RESULTS = Path(__file__).parent / "results"
PULL_ANGLES = (35.0, 40.0, 41.0, 45.0)
OTHERS = {"reset 7.5 rad": RESET_ACTION, "0 rad": -1.0}
CONTRACT_GRID_S = (1.5, 2.0, 2.5, 3.0)
RELAX_GRID_S = (0.3, 0.5, 1.0)
SECONDS = 60.0
SCENARIOS = ("normal", "uphill", "end_cap_failure", "heavy")


def _env(scenario: str = "normal") -> gym.Env:
    return gym.make("SuperBall-v0", max_episode_steps=100_000, scenario=scenario,
                    **GAIT_ENV_KWARGS)


def pull_search(env: gym.Env) -> list[dict]:
    """Step 1: for every face, pull angle and level of the other cables, whether the robot
    lands on the next face."""
    rows, params = [], env.unwrapped.params  # the motor range the actions span
    for others, level in OTHERS.items():
        for face in range(6):
            for theta in PULL_ANGLES:
                _, info = env.reset(seed=0, options={"face": face})
                start = info["com"]
                rest = np.full(12, level, dtype=np.float32)
                action = rest.copy()
                action[RING_FACE_MOTORS[face]] = motor_angles_to_action(theta, params)
                for k in range(60):
                    _, _, _, _, info = env.step(action if k < 30 else rest)
                landed = int(ground_ring_face(info["state"][None])[0])
                rows.append({"others": others, "face": face, "pull_rad": theta,
                             "lands_on_next_face": landed == (face + 1) % 6,
                             "dx": float(info["com"][0] - start[0]),
                             "max_tension": info["max_tension"]})
    return rows


def _flopping_faces(pulls: list[dict], others: str, theta: float) -> list[int]:
    return [r["face"] for r in pulls
            if r["others"] == others and r["pull_rad"] == theta and r["lands_on_next_face"]]


def gait_run(env: gym.Env, timing: GaitTiming, face: int) -> dict:
    """60 s of the gait from ``face``: distance, flops, spin, pivot slide, tensions."""
    agent = PunctuatedRollingAgent(timing)
    robot = env.unwrapped.robot
    obs, info = env.reset(seed=0, options={"face": face})
    start = info["com"]
    state, faces, spin, tension, slides = None, [face], 0.0, [], []

    def pivot_of(f: int) -> int:
        # the flop from ring face f to the next one turns about a node both faces hold
        both = set(RING_FACE_NODES[f].tolist()) & set(RING_FACE_NODES[(f + 1) % 6].tolist())
        return min(both)

    pivot = pivot_of(face)
    pivot_at = robot.node_positions()[pivot, :2].copy()
    for k in range(round(SECONDS / CONTROL_DT)):
        action, state = agent.predict(obs, state, np.array([k == 0]))
        obs, _, _, _, info = env.step(action)
        nodes = robot.node_positions()
        axes = nodes[g.RODS[:, 1]] - nodes[g.RODS[:, 0]]
        axes /= np.linalg.norm(axes, axis=1, keepdims=True)
        spin = max(spin, float(np.abs((robot.rod_velocities()[1] * axes).sum(axis=1)).max()))
        tension.append(float(robot.applied_tensions.max()))
        now = int(ground_ring_face(info["state"][None])[0])
        if now == (faces[-1] + 1) % 6:  # landed: how far did the pivot end cap slide?
            slides.append(float(np.linalg.norm(nodes[pivot, :2] - pivot_at)))
            pivot = pivot_of(now)
            pivot_at = nodes[pivot, :2].copy()
        if now != faces[-1] and now >= 0:
            faces.append(now)
    d = info["com"] - start
    flops = sum(1 for a, b in zip(faces, faces[1:], strict=False) if b == (a + 1) % 6)
    return {"contract_s": timing.contract_s, "relax_s": timing.relax_s, "face": face,
            "distance": float(d[0]), "sideways": float(d[1]), "flops": flops,
            "max_spin_rad_s": spin, "max_tension": max(tension),
            "mean_tension_peak": float(np.mean(tension)),
            "max_pivot_slide_m": max(slides) if slides else 0.0}


def main() -> None:
    t0 = time.perf_counter()
    env = _env()
    pulls = pull_search(env)
    for others in OTHERS:
        for theta in PULL_ANGLES:
            print(f"others at {others}, pull to {theta:.0f} rad: flops from faces "
                  f"{_flopping_faces(pulls, others, theta)}")
    grid = {}
    for robot in ("normal", "heavy"):
        renv = env if robot == "normal" else _env("heavy")
        grid[robot] = [gait_run(renv, GaitTiming(c, r), 0)
                       for c in CONTRACT_GRID_S for r in RELAX_GRID_S]
        if renv is not env:
            renv.close()
    env.close()
    chosen = {}
    for scenario in SCENARIOS:
        senv = _env(scenario)
        chosen[scenario] = [gait_run(senv, DEFAULT_TIMING, face) for face in range(6)]
        senv.close()
        dists = np.array([c["distance"] for c in chosen[scenario]])
        print(f"{scenario}: {dists.round(2).tolist()} m, mean {dists.mean():.2f}; max spin "
              f"{max(c['max_spin_rad_s'] for c in chosen[scenario]):.1f} rad/s, pivot slide "
              f"{max(c['max_pivot_slide_m'] for c in chosen[scenario]):.3f} m, max tension "
              f"{max(c['max_tension'] for c in chosen[scenario]):.0f} N")

    RESULTS.mkdir(exist_ok=True)
    doc = {"pull_search": pulls, "timing_grid": grid,
           "chosen_timing": dataclasses.asdict(DEFAULT_TIMING), "chosen_runs": chosen,
           "wall_s": time.perf_counter() - t0}
    (RESULTS / "hand_engineered_tuning.json").write_text(json.dumps(doc, indent=2) + "\n")
    lines = ["# Hand-engineered gait tuning (benchmarks/tune_hand_engineered.py)", "",
             "One cable a flop, pulled to NTRT's 45 rad, the others at 0 rad "
             "(command_range='motor').", "",
             "| other cables at | pull (rad) | faces that flop |", "|---|---:|---|"]
    for others in OTHERS:
        for theta in PULL_ANGLES:
            lines.append(f"| {others} | {theta:.0f} | {_flopping_faces(pulls, others, theta)} |")
    lines += ["", f"Timing grid, {SECONDS:.0f} s from face 0 (distance m / forward flops):", "",
              "| contract s | relax s | normal | heavy |", "|---:|---:|---:|---:|"]
    for g_n, g_h in zip(grid["normal"], grid["heavy"], strict=True):
        lines.append(f"| {g_n['contract_s']:.1f} | {g_n['relax_s']:.1f} | "
                     f"{g_n['distance']:.2f} / {g_n['flops']} | "
                     f"{g_h['distance']:.2f} / {g_h['flops']} |")
    lines += ["", f"Chosen timing: contract {DEFAULT_TIMING.contract_s} s, relax "
              f"{DEFAULT_TIMING.relax_s} s, {SECONDS:.0f} s from every ring face:", "",
              "| scenario | face | distance m | flops | max spin rad/s | pivot slide m | "
              "max tension N |", "|---|---:|---:|---:|---:|---:|---:|"]
    for scenario, runs in chosen.items():
        for c in runs:
            lines.append(f"| {scenario} | {c['face']} | {c['distance']:.2f} | {c['flops']} | "
                         f"{c['max_spin_rad_s']:.1f} | {c['max_pivot_slide_m']:.3f} | "
                         f"{c['max_tension']:.0f} |")
    (RESULTS / "hand_engineered_tuning.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {RESULTS / 'hand_engineered_tuning.json'} ({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()

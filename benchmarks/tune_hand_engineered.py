"""How the hand-engineered punctuated rolling gait was tuned, re-runnable.

1. Helper motors: from rest on each ring face, contract the face's cable together with each
   other motor for 3 s, relax for 4 s, and keep the motors after which SUPERball rests on the
   next ring face (all three of its nodes lowest); the one with the most progress along +x is
   the face's helper (``HELPER_MOTORS``).
2. Timing: a grid of (contract, relax) seconds, 60 s from face 0, on the normal and the heavy
   robot (half cable speed); forward flops, longest wait for one, distance.
3. The chosen timing (``DEFAULT_TIMING``) for 60 s from every ring face.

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
from envs.superball.env import CONTROL_DT
from sb3_mdgps.baselines.base import OPEN_LOOP_ENV_KWARGS
from sb3_mdgps.baselines.faces import (
    RING_FACE_MOTORS,
    RING_FACE_NODES,
    ground_ring_face,
    ring_progress,
)
from sb3_mdgps.baselines.hand_engineered import (
    DEFAULT_TIMING,
    HELPER_MOTORS,
    GaitTiming,
    PunctuatedRollingAgent,
)
from sb3_mdgps.evaluation.harness import rollout

RESULTS = Path(__file__).parent / "results"
CONTRACT_GRID_S = (1.5, 2.0, 2.5, 3.0, 3.5)
RELAX_GRID_S = (0.3, 0.5, 1.0, 2.0)
SECONDS = 60.0


def _env(robot: str = "normal") -> gym.Env:
    return gym.make("SuperBall-v0", max_episode_steps=100_000, robot=robot, **OPEN_LOOP_ENV_KWARGS)


def helper_search(env: gym.Env) -> list[dict]:
    """Step 1: for every face, every motor that flops it onto the next ring face."""
    pull, rest = round(3.0 / CONTROL_DT), round(4.0 / CONTROL_DT)
    rows = []
    for face in range(6):
        target = set(RING_FACE_NODES[(face + 1) % 6].tolist())
        for extra in range(12):
            if extra == RING_FACE_MOTORS[face]:
                continue
            _, info = env.reset(seed=0, options={"face": face})
            start = info["com"]
            action = -np.ones(12, dtype=np.float32)
            action[[RING_FACE_MOTORS[face], extra]] = 1.0
            for k in range(pull + rest):
                _, _, _, _, info = env.step(action if k < pull else -np.ones(12, np.float32))
            z = info["state"][:36].reshape(12, 3)[:, 2]
            landed = set(np.argsort(z)[:3].tolist())
            rows.append(
                {
                    "face": face,
                    "extra_motor": extra,
                    "lands_on_next_face": landed == target,
                    "lowest_nodes": sorted(landed),
                    "dx": float(info["com"][0] - start[0]),
                    "dy": float(info["com"][1] - start[1]),
                }
            )
    return rows


def gait_run(env: gym.Env, timing: GaitTiming, face: int) -> dict:
    agent = PunctuatedRollingAgent(timing)
    n = round(SECONDS / CONTROL_DT)
    run = rollout(agent, env, n, seed=0, condition=face)
    flops, wait = ring_progress(ground_ring_face(run.states), CONTROL_DT)
    d = run.com_path[-1] - run.com_path[0]
    return {
        "contract_s": timing.contract_s,
        "relax_s": timing.relax_s,
        "face": face,
        "distance": float(d[0]),
        "sideways": float(d[1]),
        "flops": flops,
        "max_wait_s": wait,
        "max_tension": run.max_tension,
    }


def main() -> None:
    t0 = time.perf_counter()
    env = _env()
    helpers = helper_search(env)
    best = []
    for face in range(6):
        ok = [r for r in helpers if r["face"] == face and r["lands_on_next_face"]]
        best.append(max(ok, key=lambda r: r["dx"])["extra_motor"] if ok else None)
    print("helper motors found:", best, " in use:", HELPER_MOTORS.tolist())
    for r in helpers:
        if r["dx"] > 0.05:
            print(f"  face {r['face']} + motor {r['extra_motor']:2d}: dx {r['dx']:+.2f} "
                  f"dy {r['dy']:+.2f} m, lands on next face: {r['lands_on_next_face']}")

    grid = {}
    for robot in ("normal", "heavy"):
        renv = env if robot == "normal" else _env(robot)
        grid[robot] = [
            gait_run(renv, GaitTiming(c, r), 0) for c in CONTRACT_GRID_S for r in RELAX_GRID_S
        ]
        if renv is not env:
            renv.close()
        print(f"timing grid, {robot} robot, {SECONDS:.0f} s from face 0:")
        for g in grid[robot]:
            print(f"  contract {g['contract_s']:.1f} s relax {g['relax_s']:.1f} s: "
                  f"{g['distance']:5.2f} m, {g['flops']:2d} flops, "
                  f"max wait {g['max_wait_s']:.1f} s")

    chosen = [gait_run(env, DEFAULT_TIMING, face) for face in range(6)]
    env.close()
    dists = np.array([c["distance"] for c in chosen])
    print(f"chosen timing {DEFAULT_TIMING}: {SECONDS:.0f} s from each face:")
    for c in chosen:
        print(f"  face {c['face']}: {c['distance']:.2f} m, {c['flops']} flops, "
              f"max wait {c['max_wait_s']:.1f} s, max tension {c['max_tension']:.0f} N")
    print(f"  mean {dists.mean():.2f} +- {dists.std():.2f} m (paper, NTRT: 10.27 m)")

    RESULTS.mkdir(exist_ok=True)
    doc = {
        "helper_search": helpers,
        "helpers_found": best,
        "helpers_in_use": HELPER_MOTORS.tolist(),
        "timing_grid": grid,
        "chosen_timing": dataclasses.asdict(DEFAULT_TIMING),
        "chosen_runs": chosen,
        "wall_s": time.perf_counter() - t0,
    }
    (RESULTS / "hand_engineered_tuning.json").write_text(json.dumps(doc, indent=2) + "\n")
    lines = [
        "# Hand-engineered gait tuning (benchmarks/tune_hand_engineered.py)",
        "",
        f"Helper motors found {best}, in use {HELPER_MOTORS.tolist()}.",
        "",
        f"Timing grid, {SECONDS:.0f} s from face 0 (distance m / forward flops / longest wait s):",
        "",
        "| contract s | relax s | normal | heavy |",
        "|---:|---:|---:|---:|",
    ]
    for g_n, g_h in zip(grid["normal"], grid["heavy"], strict=True):
        lines.append(
            f"| {g_n['contract_s']:.1f} | {g_n['relax_s']:.1f} | "
            f"{g_n['distance']:.2f} / {g_n['flops']} / {g_n['max_wait_s']:.1f} | "
            f"{g_h['distance']:.2f} / {g_h['flops']} / {g_h['max_wait_s']:.1f} |"
        )
    lines += [
        "",
        f"Chosen: contract {DEFAULT_TIMING.contract_s} s, relax {DEFAULT_TIMING.relax_s} s; "
        f"{SECONDS:.0f} s from each ring face: "
        + ", ".join(f"{c['distance']:.2f}" for c in chosen)
        + f" m (mean {dists.mean():.2f} m; paper 10.27 m in NTRT).",
        "",
    ]
    (RESULTS / "hand_engineered_tuning.md").write_text("\n".join(lines))
    print(f"wrote {RESULTS / 'hand_engineered_tuning.json'} and .md "
          f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()

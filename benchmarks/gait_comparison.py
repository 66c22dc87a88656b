"""How the learned gaits differ: rolls, step length and motor use of Table I's agents.

MDGPS's best policy rolls ~3.2 m in every 10 s window, SAC's ~4.5 m, and both hold their
pace over the whole 60 s (``mdgps_horizon.py``).  This script asks what the faster gait does
differently.  Each agent (an entry of a Table I models folder, or ``hand_engineered``) runs
deterministically for 60 s from each ring face under normal conditions (trial seeds 200 +
face, as ``mdgps_horizon.py``), and per run it records:

- rolls: changes of the support triangle (the three lowest end caps), a new triangle counted
  once it has held for ``--hold`` control steps (so a rocking cap does not count twice);
- metres per roll and seconds per roll;
- motor use: each motor's range of position over the run (rad, mean over the 12 motors) and
  the mean change of the applied action per 0.1 s step (actions in [-1, 1]);
- the fraction of action entries at a bound (|a| > 0.98), and of steps the 250 N safe set moved;
- the largest cable tension.

Writes benchmarks/results/gait_comparison.json (``--out``; one entry per agent, replaced when
measured again).

    python benchmarks/gait_comparison.py --agents mdgps_full_6 sac_full hand_engineered \\
        [--models-dir results/table1_ntrt/models] [--seed 200] [--hold 3]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
from pathlib import Path  # noqa: E402

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import envs  # noqa: E402,F401  (registers SuperBall-v0)
from envs.superball.state import MOTOR_POS, NODE_POS  # noqa: E402
from sb3_mdgps.evaluation.agents import specs_by_name  # noqa: E402

SECONDS, CONTROL_HZ, N_FACES = 60, 10, 6
AT_BOUND = 0.98


def count_rolls(support: list[frozenset], hold: int) -> int:
    """Changes of the support triangle, each new one counted once it has held ``hold`` steps."""
    rolls, current, candidate, held = 0, support[0], None, 0
    for tri in support[1:]:
        if tri == current:
            candidate, held = None, 0
            continue
        if tri == candidate:
            held += 1
        else:
            candidate, held = tri, 1
        if held >= hold:
            rolls, current, candidate, held = rolls + 1, tri, None, 0
    return rolls


def run_face(agent, env: gym.Env, face: int, seed: int, hold: int) -> dict:
    """One 60 s run from ``face``: the gait's figures (see the module's docstring)."""
    obs, info = env.reset(seed=seed + face, options={"face": face})
    start_x = info["com"][0]

    def triangle(info: dict) -> frozenset:
        z = info["state"][NODE_POS].reshape(-1, 3)[:, 2]
        return frozenset(np.argsort(z)[:3].tolist())

    support, motors, applied, moved = [triangle(info)], [info["state"][MOTOR_POS]], [], 0
    state, episode_start = None, np.ones(1, dtype=bool)
    for _ in range(SECONDS * CONTROL_HZ):
        action, state = agent.predict(obs, state=state, episode_start=episode_start,
                                      deterministic=True)
        episode_start = np.zeros(1, dtype=bool)
        obs, _, terminated, truncated, info = env.step(action)
        support.append(triangle(info))
        motors.append(info["state"][MOTOR_POS])
        applied.append(info["action_projected"])
        moved += bool(info["action_moved"])
        if terminated:
            raise RuntimeError(f"face {face}: the episode terminated")
    distance = float(info["com"][0] - start_x)
    rolls = count_rolls(support, hold)
    motors, applied = np.array(motors), np.array(applied, dtype=np.float64)
    return {
        "face": face,
        "distance_m": distance,
        "rolls": rolls,
        "m_per_roll": distance / rolls if rolls else None,
        "s_per_roll": SECONDS / rolls if rolls else None,
        "motor_range_rad": float((motors.max(axis=0) - motors.min(axis=0)).mean()),
        "action_change_per_step": float(np.abs(np.diff(applied, axis=0)).mean()),
        "action_at_bound": float((np.abs(applied) > AT_BOUND).mean()),
        "steps_moved_by_safe_set": moved / len(applied),
        "max_tension_n": float(info["max_tension"]),
    }


def summarise(runs: list[dict]) -> dict:
    keys = [k for k in runs[0] if k != "face"]
    out = {}
    for k in keys:
        vals = [r[k] for r in runs if r[k] is not None]
        out[k] = round(float(np.mean(vals)), 4) if vals else None
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agents", nargs="+", required=True)
    parser.add_argument("--models-dir", default="results/table1_ntrt/models")
    parser.add_argument("--seed", type=int, default=200)
    parser.add_argument("--hold", type=int, default=3)
    parser.add_argument("--out", default="benchmarks/results/gait_comparison.json")
    args = parser.parse_args()
    try:
        specs = specs_by_name(args.agents, args.models_dir)
    except ValueError as exc:
        parser.error(str(exc))
    if args.hold < 1:
        parser.error(f"--hold must be >= 1, got {args.hold}")
    path = Path(args.out)
    results = json.loads(path.read_text()) if path.exists() else {}
    for name in args.agents:
        agent = specs[name].build()
        env = gym.make("SuperBall-v0", **agent.env_kwargs)
        try:
            runs = [run_face(agent, env, f, args.seed, args.hold) for f in range(N_FACES)]
        finally:
            env.close()
        mean = summarise(runs)
        print(f"{name}: " + ", ".join(f"{k} {v}" for k, v in mean.items()))
        results[name] = {"models_dir": args.models_dir, "seed": args.seed, "hold": args.hold,
                         "mean": mean, "per_face": runs}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()

"""The spans SUPERball's signals cover while it rolls: the ranges the sensor noise scales with.

The paper's code set each sensor's noise as 10 % of a nominal range per signal type (its
accelerometer run: accelerations 20 m/s^2, i.e. +-1 g; motor positions their stroke), not of
the sensor's full scale.  For the signals it gives no figure for (rod angles and their
rates, and the 96-D state), this measures the span a rolling gait covers: the hand-engineered
gait, 60 s from every ring face on flat ground, the central 98 % (1st to 99th percentile) of
each signal type pooled over its channels.

Run: ``python benchmarks/sensor_spans.py``.  Writes ``benchmarks/results/sensor_spans.json``;
the constants in :mod:`envs.superball.sensors` (``*_NOISE_SPAN``) come from it.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers SuperBall-v0)
from envs.superball.env import CONTROL_DT
from envs.superball.sensors import (
    FULL_ELEVATION,
    FULL_ELEVATION_RATE,
    FULL_ROTATION,
    FULL_ROTATION_RATE,
    accelerometers,
    full_observation,
)
from envs.superball.state import MOTOR_VEL, NODE_POS, NODE_VEL
from sb3_mdgps.agents import PunctuatedRollingAgent

RESULTS = Path(__file__).parent / "results"
SECONDS = 60.0


def _span(x: np.ndarray) -> float:
    lo, hi = np.percentile(np.ravel(x), [1.0, 99.0])
    return float(hi - lo)


def main() -> None:
    t0 = time.perf_counter()
    agent = PunctuatedRollingAgent()
    env = gym.make("SuperBall-v0", max_episode_steps=100_000, **agent.env_kwargs)
    gravity = env.unwrapped.world.gravity
    states = []
    for face in range(6):
        obs, info = env.reset(seed=0, options={"face": face})
        run, state = [info["state"]], None
        for k in range(round(SECONDS / CONTROL_DT)):
            action, state = agent.predict(obs, state, np.array([k == 0]))
            obs, _, _, _, info = env.step(action)
            run.append(info["state"])
        states.append(np.array(run))
    env.close()
    pos = np.concatenate([s[1:, NODE_POS] for s in states]).reshape(-1, 12, 3)
    vel = np.concatenate([s[1:, NODE_VEL] for s in states]).reshape(-1, 12, 3)
    acc = np.concatenate([np.diff(s[:, NODE_VEL], axis=0) / CONTROL_DT for s in states])
    motor_vel = np.concatenate([s[1:, MOTOR_VEL] for s in states])
    full = full_observation(np.zeros(pos.shape[:1] + (12,)), pos, vel)
    accel = accelerometers(pos, acc.reshape(-1, 12, 3), gravity)
    spans = {
        "accelerometer": _span(accel),
        "elevation": _span(full[:, FULL_ELEVATION]),
        "rotation": _span(full[:, FULL_ROTATION]),
        "elevation_rate": _span(full[:, FULL_ELEVATION_RATE]),
        "rotation_rate": _span(full[:, FULL_ROTATION_RATE]),
        "node_position": _span(pos),
        "node_velocity": _span(vel),
        "motor_velocity": _span(motor_vel),
    }
    doc = {"what": "1st-99th percentile span of each signal type, hand-engineered gait, "
                   f"{SECONDS:.0f} s from each ring face, flat", "spans": spans,
           "accelerometer_std_per_channel": float(np.std(accel, axis=0).mean()),
           "wall_s": time.perf_counter() - t0}
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "sensor_spans.json").write_text(json.dumps(doc, indent=2) + "\n")
    for k, v in spans.items():
        print(f"{k:16s} {v:8.3f}")
    print(f"accelerometer std per channel {doc['accelerometer_std_per_channel']:.2f} m/s^2")


if __name__ == "__main__":
    main()

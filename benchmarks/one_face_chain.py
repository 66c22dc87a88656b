"""Where a one-face MDGPS run stops rolling: its chain of local controllers and its global
policy, segment by segment.

A one-face run (``--variant limited_one_face``) trains L sequential 5-s segments from ring
face 0, each starting where the one before ended (paper, Sec. IV).  This script loads a
finished run's model and, from face 0, runs

* the chain of the local controllers' mean actions (segment l+1 from segment l's exact end
  state, :func:`sb3_mdgps.experiments.chain.sample_chain`), and
* the global policy's deterministic actions for the same L x 5 s,

and prints the distance rolled along the heading at the end of each segment (cumulative, m).
Along the local chain it also records, per segment, how far the global policy's actions are
from the controllers' (rms over steps and motors, both clipped to [-1, 1], as the S-step fits
them) beside the rms of the controllers' actions themselves: the S-step's miss on the states
the controllers visit.  Writes the figures to ``--out`` (JSON) when given.

    python benchmarks/one_face_chain.py logs/mdgps/SuperBall-v0_1/SuperBall-v0.zip
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers SuperBall-v0)
from sb3_mdgps import MDGPS
from sb3_mdgps.experiments.chain import sample_chain, state_of


def policy_distances(model: MDGPS, env: gym.Env, n_segments: int, steps: int,
                     condition: int) -> list[float]:
    """Cumulative distance of the global policy's mean actions at each segment's end."""
    obs, info = env.reset(seed=0, options={"condition": condition})
    d0, out = float(info["distance"]), []
    for _ in range(n_segments):
        for _ in range(steps):
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, _, info = env.step(action)
            if terminated:
                raise RuntimeError("the episode terminated")
        out.append(float(info["distance"]) - d0)
    return out


def imitation_gap(model: MDGPS, env: gym.Env, controllers, condition: int
                  ) -> tuple[list[float], list[float]]:
    """Per segment, along the local controllers' mean chain: the rms of (global policy's
    action - controller's action) and the rms of the controller's actions."""
    obs, info = env.reset(seed=0, options={"condition": condition})
    gaps, sizes = [], []
    for seg, ctrl in enumerate(controllers):
        if seg > 0:  # a new episode from the exact end state, as the chain samples it
            snap = env.unwrapped.snapshot()
            obs, info = env.reset(options={"snapshot": snap})
        diff, local = [], []
        for t in range(ctrl.T):
            u_loc = np.clip(ctrl.act(t, state_of(info), np.zeros(ctrl.dU)), -1, 1)
            u_pol = np.clip(model.predict(obs, deterministic=True)[0], -1, 1)
            diff.append(u_pol - u_loc)
            local.append(u_loc)
            obs, _, _, _, info = env.step(u_loc.astype(np.float32))
        gaps.append(float(np.sqrt(np.mean(np.square(diff)))))
        sizes.append(float(np.sqrt(np.mean(np.square(local)))))
    return gaps, sizes


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", type=Path, help="a saved MDGPS model (.zip)")
    parser.add_argument("--condition", type=int, default=0)
    parser.add_argument("--env-kwargs", type=json.loads,
                        default={"observation_mode": "limited", "initial_faces": [0]},
                        help="the run's env_kwargs as JSON (its config.yml)")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    model = MDGPS.load(args.model, device="cpu")
    controllers = model.controllers[args.condition]
    steps = model.segment_steps
    env = gym.make("SuperBall-v0", **args.env_kwargs)
    try:
        env.reset(options={"condition": args.condition})
        start = env.unwrapped.snapshot()
        chain = sample_chain(env, start, controllers, 1, np.random.default_rng(0),
                             mean_only=True)
        local = [float(s.end_distance[0] - chain[0].start_distance[0]) for s in chain]
        policy = policy_distances(model, env, len(controllers), steps, args.condition)
        gaps, sizes = imitation_gap(model, env, controllers, args.condition)
    finally:
        env.close()
    # 10 Hz control: a segment of T steps lasts T * 0.1 s
    print("segment end (s): " + " ".join(f"{(i + 1) * steps * 0.1:6.0f}" for i in
                                         range(len(local))))
    print("local chain (m): " + " ".join(f"{d:6.2f}" for d in local))
    print("global (m):      " + " ".join(f"{d:6.2f}" for d in policy))
    print("policy miss rms: " + " ".join(f"{d:6.2f}" for d in gaps))
    print("controller rms:  " + " ".join(f"{d:6.2f}" for d in sizes))
    if args.out is not None:
        args.out.write_text(json.dumps({"model": args.model.name, "segment_steps": steps,
                                        "local_chain_m": local, "global_policy_m": policy,
                                        "policy_miss_rms": gaps, "controller_rms": sizes},
                                       indent=2) + "\n")


if __name__ == "__main__":
    main()

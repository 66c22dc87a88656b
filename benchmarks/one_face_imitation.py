"""Can a reactive network imitate a one-face chain of local controllers at all?

MDGPS's C-step keeps each local controller within a KL bound of the global policy, so a chain
the network cannot imitate is pulled back to what the network does (results/training/
README.md, "Why the one-face chain stops after 10 s").  This benchmark asks how well a
network of the global policy's shape (3 x 64 ReLU) can fit the chain's mean actions
u = K_t x + k_t, offline, from

* ``state``: the full 96-D state the controllers themselves act on (the best case for a
  reactive policy);
* ``state+segment``: the state and a one-hot segment index;
* ``state+segment+time``: and the step within the segment (t / T), the controllers' own
  time-variance.

Data: noisy samples of the chain from its face (the exploration noise of training), split
by chain: the last ``--held-out`` chains are held out.  Reports held-out R^2 and the rms miss
beside the actions' rms, per input set.

    python benchmarks/one_face_imitation.py one_face_local_chain/sequential_seed_0.zip
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from sklearn.neural_network import MLPRegressor
from sklearn.preprocessing import StandardScaler

import envs  # noqa: F401  (registers SuperBall-v0)
from sb3_mdgps import MDGPS
from sb3_mdgps.experiments.chain import sample_chain

FEATURES = ("state", "state+segment", "state+segment+time")


def chain_data(path: Path, face: int, n_chains: int, seed: int):
    """(chain, segment, t, x, mean action) of ``n_chains`` noisy samples of the chain."""
    controllers = MDGPS.load(path, device="cpu").controllers[0]
    env = gym.make("SuperBall-v0", observation_mode="state", initial_faces=[face])
    try:
        env.reset(seed=seed, options={"condition": 0})
        start = env.unwrapped.snapshot()
        rows = []
        for chain in range(n_chains):
            segs = sample_chain(env, start, controllers, 1, np.random.default_rng(seed + chain))
            for seg, (ctrl, s) in enumerate(zip(controllers, segs, strict=True)):
                for t in range(ctrl.T):
                    x = s.X[0, t]
                    rows.append((chain, seg, t / ctrl.T, x,
                                 np.clip(ctrl.act(t, x, np.zeros(ctrl.dU)), -1, 1)))
    finally:
        env.close()
    return rows, len(controllers)


def features(rows, kind: str, n_segments: int) -> np.ndarray:
    X = np.stack([r[3] for r in rows])
    if kind == "state":
        return X
    onehot = np.eye(n_segments)[[r[1] for r in rows]]
    if kind == "state+segment":
        return np.hstack([X, onehot])
    return np.hstack([X, onehot, np.array([[r[2]] for r in rows])])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("controllers", type=Path, help="an MDGPS model of one face's chain")
    parser.add_argument("--face", type=int, default=0)
    parser.add_argument("--chains", type=int, default=18)
    parser.add_argument("--held-out", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path,
                        default=Path(__file__).parent / "results" / "one_face_imitation.json")
    args = parser.parse_args(argv)
    if not 0 < args.held_out < args.chains:
        raise SystemExit(f"--held-out must be in (0, --chains), got {args.held_out}")
    t0 = time.perf_counter()
    rows, L = chain_data(args.controllers, args.face, args.chains, args.seed)
    U = np.stack([r[4] for r in rows])
    test = np.array([r[0] >= args.chains - args.held_out for r in rows])
    test_segment = np.array([r[1] for r in rows])[test]
    results = {}
    for kind in FEATURES:
        X = features(rows, kind, L)
        scaler = StandardScaler().fit(X[~test])
        net = MLPRegressor(hidden_layer_sizes=(64, 64, 64), max_iter=400, random_state=0)
        net.fit(scaler.transform(X[~test]), U[~test])
        pred = np.clip(net.predict(scaler.transform(X[test])), -1, 1)
        miss = pred - U[test]
        r2 = 1.0 - np.sum(miss**2) / np.sum((U[test] - U[test].mean(axis=0)) ** 2)
        per_seg = [float(np.sqrt(np.mean(miss[test_segment == seg] ** 2))) for seg in range(L)]
        results[kind] = {"held_out_r2": float(r2), "miss_rms": float(np.sqrt(np.mean(miss**2))),
                         "miss_rms_per_segment": per_seg}
        print(f"{kind:20s} held-out R^2 {r2:5.2f}, miss rms {np.sqrt(np.mean(miss**2)):.2f} "
              f"(per segment {' '.join(f'{m:.2f}' for m in per_seg)})", flush=True)
    action_rms = float(np.sqrt(np.mean(U[test] ** 2)))
    print(f"held-out actions rms {action_rms:.2f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({
        "benchmark": "offline imitation of a one-face chain of local controllers",
        "controllers": args.controllers.name, "face": args.face, "chains": args.chains,
        "held_out": args.held_out, "seed": args.seed, "action_rms": action_rms,
        "samples": len(rows), "wall_s": time.perf_counter() - t0, "results": results},
        indent=2) + "\n")


if __name__ == "__main__":
    main()

"""How faithfully the C-step's linearisation represents the MDGPS global policy.

The KL-constrained LQR sees the global policy only through its time-varying linear-Gaussian
fit on the state (sb3_mdgps/mdgps/linearize.py), and with a large eta the new controllers
are that fit, so each S-step pulls the network towards it.  This script loads an MDGPS
checkpoint (a zoo run's rl_model_*_steps.zip: the whole training state), samples one
iteration of its active segments with the global policy, and reports for each prior
strength how far the fit's mean action is from the network's own actions at the sampled
states (mean absolute difference per action dimension, over all samples, steps and
condition-segments; and the worst condition-segment), and the action variance the fit adds
to the network's (the residual).  Writes
benchmarks/results/mdgps_linearisation.json (``--out``).

    python benchmarks/mdgps_linearisation.py \
        --model logs/mdgps/SuperBall-v0_1/rl_model_112500_steps.zip [--label NAME]
        [--observation-mode full] [--strengths 1 0.1 0.05 0.01]
        [--out benchmarks/results/mdgps_linearisation.json]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
from model_results import record_model_run  # noqa: E402  (benchmarks/)

import envs  # noqa: E402,F401  (registers SuperBall-v0)
from sb3_mdgps import MDGPS  # noqa: E402
from sb3_mdgps.mdgps.linearize import linearize_policy  # noqa: E402


def linearisation_fidelity(model: MDGPS, strengths: list[float]) -> dict[str, dict[str, float]]:
    """Sample one iteration of ``model`` and measure its linearisation at each strength."""
    _, callback = model._setup_learn(model.steps_per_iteration(model.iteration), None)
    samples = model._collect(callback)
    var = model.policy.action_var.cpu().numpy().astype(np.float64)
    misses: dict[float, list[float]] = {s: [] for s in strengths}
    residuals: dict[float, list[float]] = {s: [] for s in strengths}
    for per_segment in samples:
        for rolls in per_segment:
            X = np.stack([r.X[:-1] for r in rolls])  # (N, T, dX)
            O = np.stack([r.O for r in rolls])
            N, T = X.shape[:2]
            U = model.policy.mean_actions_numpy(O.reshape(N * T, -1)).reshape(N, T, -1)
            for s in strengths:
                lin = linearize_policy(X, U, var, s)
                fit = lin.mean_actions(X)
                misses[s].append(float(np.mean(np.abs(fit - U))))
                cov = np.mean(np.diagonal(lin.cov, axis1=1, axis2=2), axis=0)
                residuals[s].append(float(np.mean(cov - var)))
    return {
        str(s): {
            "mean_abs_miss": float(np.mean(misses[s])),
            "worst_condition_segment_miss": float(np.max(misses[s])),
            "mean_residual_var": float(np.mean(residuals[s])),
        }
        for s in strengths
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--model", required=True, help="an MDGPS checkpoint of a zoo run (rl_model_*_steps.zip)"
    )
    parser.add_argument("--label", help="the run's name in the results file (default: --model)")
    parser.add_argument("--observation-mode", default="full")
    parser.add_argument("--strengths", type=float, nargs="+", default=[1.0, 0.1, 0.05, 0.01])
    parser.add_argument("--out", default="benchmarks/results/mdgps_linearisation.json")
    args = parser.parse_args()
    env = gym.make("SuperBall-v0", observation_mode=args.observation_mode)
    model = MDGPS.load(args.model, env=env, device="cpu")
    result = {
        "model": args.label or args.model,
        "iteration": model.iteration,
        "action_var_mean": float(model.policy.action_var.mean()),
        "by_prior_strength": linearisation_fidelity(model, args.strengths),
    }
    print(json.dumps(result, indent=2))
    record_model_run(args.out, result)


if __name__ == "__main__":
    main()

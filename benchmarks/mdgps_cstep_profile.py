"""Where in a segment the MDGPS C-step changes the controllers, and why.

SuperBall-v0's cost is linear in the state, so the KL-constrained LQR update keeps the
linearised global policy's gains and only shifts its offsets k_t, by the fitted model's
cost-to-go gradient.  That gradient is propagated backwards through the fitted closed loop
Fx + Fu K of the linearised policy; where that loop grows (spectral radius > 1) the gradient,
and with it the KL budget, piles up on the first steps of the segment, and eta must grow to
keep the KL within the bound.  This script loads an MDGPS checkpoint (a zoo run's
rl_model_*_steps.zip), samples one iteration with the global policy, and reports per
condition-segment the median spectral radius of the fitted Fx and of Fx + Fu K (K from the
network's actions as they are, and clipped to the action space as the env applies them; the
share of actions out of bounds), and for each discount of the backward pass
(``discount`` of :func:`sb3_mdgps.local.solve_kl_constrained`; once ``MDGPS(lqr_discount=...)``),
for the per-step bound (:func:`sb3_mdgps.local.solve_kl_constrained_per_step`, key
"per_step"; once ``MDGPS(kl_constraint="per_step")``) and, undiscounted, for the policy
linearised on the clipped actions (key "applied", ``MDGPS(fit_applied_actions=True)``) the
eta the update needs (per step: its
geometric mean) and its mean absolute action change at the sampled states in steps 0-9,
10-29 and 30-49 of the segment.
Writes benchmarks/results/mdgps_cstep_profile.json (``--out``).

    python benchmarks/mdgps_cstep_profile.py \
        --model logs/mdgps/SuperBall-v0_1/rl_model_148500_steps.zip [--label NAME]
        [--discounts 1 0.9 0.8] [--out benchmarks/results/mdgps_cstep_profile.json]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
from model_results import record_model_run  # noqa: E402  (benchmarks/)

import envs  # noqa: E402,F401  (registers SuperBall-v0)
import sb3_mdgps.mdgps.local_ops as local_ops  # noqa: E402
from sb3_mdgps import MDGPS  # noqa: E402
from sb3_mdgps.mdgps.linearize import linearize_policy  # noqa: E402

#: Step ranges of a 50-step segment the action change is averaged over.
WINDOWS = ((0, 10), (10, 30), (30, 50))


def spectral_radius(A: np.ndarray) -> float:
    """Median over time steps of the largest |eigenvalue| of A (T, n, n)."""
    return float(np.median([np.abs(np.linalg.eigvals(a)).max() for a in A]))


def cstep_profile(model: MDGPS, discounts: list[float], per_step: bool) -> list[dict]:
    """One iteration of samples of ``model``; the C-step of each condition-segment."""
    _, callback = model._setup_learn(model.steps_per_iteration(model.iteration), None)
    data = model._fit_models(model._collect(callback))
    var = model.policy.action_var.cpu().numpy().astype(np.float64)
    T = model.segment_steps
    rows = []
    for (c, seg), d in sorted(data.items()):
        X = d["X"][:, :T]
        N = len(X)
        # the network's own actions, unclipped (as the checkpoints before fit_applied_actions
        # were trained)
        U = model.policy.mean_actions_numpy(d["O"].reshape(N * T, -1)).reshape(N, T, -1)
        lin = linearize_policy(X, U, var, model.policy_prior_strength)
        dyn = d["dynamics"]
        low, high = model.action_space.low, model.action_space.high
        lin_applied = linearize_policy(X, np.clip(U, low, high), var, model.policy_prior_strength)
        row = {
            "condition": c,
            "segment": seg,
            "radius_Fx": spectral_radius(dyn.Fx),
            "radius_closed_loop": spectral_radius(dyn.Fx + dyn.Fu @ lin.K),
            # the same loop with the policy linearised on the actions the env applies
            "radius_closed_loop_clipped": spectral_radius(dyn.Fx + dyn.Fu @ lin_applied.K),
            "share_actions_out_of_bounds": float(np.mean((U < low) | (U > high))),
            "by_discount": {},
        }
        step_kl = model.base_kl_step  # at the step multiplier's floor
        variants = [(str(g), g, False, lin) for g in discounts]
        variants += per_step * [("per_step", 1.0, True, lin)]
        variants += [("applied", 1.0, False, lin_applied)]  # MDGPS(fit_applied_actions=True)
        for key, gamma, by_step, ref in variants:
            ctrl, eta, kl = local_ops.c_step(
                dyn, d["cost"], ref, step_kl, 1.0, discount=gamma, per_step=by_step
            )
            du = np.abs(ctrl.mean_actions(X) - ref.mean_actions(X)).mean(axis=(0, 2))
            row["by_discount"][key] = {
                "eta": float(np.exp(np.mean(np.log(eta)))),
                "kl": kl,
                "action_change": {f"{a}-{b - 1}": float(du[a:b].mean()) for a, b in WINDOWS},
            }
        rows.append(row)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", required=True, help="an MDGPS checkpoint of a zoo run")
    parser.add_argument("--label", help="the run's name in the results file (default: --model)")
    parser.add_argument("--discounts", type=float, nargs="+", default=[1.0, 0.9, 0.8])
    parser.add_argument(
        "--no-per-step", action="store_true", help="leave out the per-step KL bound"
    )
    parser.add_argument("--out", default="benchmarks/results/mdgps_cstep_profile.json")
    args = parser.parse_args()
    model = MDGPS.load(args.model, env=gym.make("SuperBall-v0"), device="cpu")
    rows = cstep_profile(model, args.discounts, per_step=not args.no_per_step)
    for r in rows:
        cells = " | ".join(
            f"{g}: η {v['eta']:.3g}, Δu "
            + " ".join(f"{x:.3f}" for x in v["action_change"].values())
            for g, v in r["by_discount"].items()
        )
        print(
            f"c{r['condition']} s{r['segment']}: radius Fx {r['radius_Fx']:.3f}, "
            f"closed loop {r['radius_closed_loop']:.3f} (clipped actions "
            f"{r['radius_closed_loop_clipped']:.3f}, {r['share_actions_out_of_bounds']:.0%} out "
            f"of bounds) | {cells}"
        )
    result = {"model": args.label or args.model, "iteration": model.iteration, "rows": rows}
    record_model_run(args.out, result)


if __name__ == "__main__":
    main()

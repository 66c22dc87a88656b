"""Speed of one round of the local-policy update at SUPERball sizes.

One round = for each of 12 conditions: GMM prior update with the new samples, dynamics fit
under the prior, KL-constrained LQR against a reference policy (paper, Algorithm 2 line 10;
dX = 96, dU = 12, T = 50, 15 samples per condition, 40 clusters of >= 40 tuples, last 20
trajectories kept, ε = kl_step · T with kl_step = 1). Target: <= 10 s.

The samples come from a synthetic nonlinear system of the same sizes (no physics here, so
the figure is the update alone), and the cost is linear in the state as SUPERball's is.
Each configuration runs after one warm-up round (so the prior holds 20 trajectories and η is
warm-started, the steady state of a training run) and reports medians over ``--rounds``.
Configurations, measured side by side in one run: the GMM in the full 204-D tuple space vs
clustering on 16 principal components. Each also reports the held-out one-step prediction
error of its fits (the price of the faster prior, if any), and process CPU time next to wall
time, since the machine is shared. The library runs its hot paths with one BLAS
thread (a multi-threaded BLAS made the round 17x slower on a busy 2-core machine).

    python benchmarks/bench_local.py [--rounds 5]

Writes benchmarks/results/bench_local.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_info

from sb3_mdgps.local import (
    GMMPrior,
    LinearGaussianPolicy,
    QuadraticCost,
    fit_dynamics,
    solve_kl_constrained,
)

DX, DU, T = 96, 12, 50
N_SAMPLES, N_CONDITIONS = 15, 12
KL_STEP = 1.0
TARGET_S = 10.0
RESULTS = Path(__file__).resolve().parent / "results" / "bench_local.json"


class SyntheticSystem:
    """x' = A x + B u + c + 0.3 tanh(2 C x) + w: time-invariant, stable, mildly nonlinear."""

    def __init__(self, rng: np.random.Generator) -> None:
        a = rng.standard_normal((DX, DX))
        self.A = a * (0.95 / np.max(np.abs(np.linalg.eigvals(a))))
        self.B = 0.3 * rng.standard_normal((DX, DU))
        self.c = 0.1 * rng.standard_normal(DX)
        self.C = rng.standard_normal((DX, DX)) / np.sqrt(DX)
        self.rng = rng

    def sample(self, x0: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
        X = np.empty((n, T + 1, DX))
        U = self.rng.standard_normal((n, T, DU))
        X[:, 0] = x0 + 0.05 * self.rng.standard_normal((n, DX))
        for t in range(T):
            X[:, t + 1] = (
                X[:, t] @ self.A.T
                + U[:, t] @ self.B.T
                + self.c
                + 0.3 * np.tanh(2 * X[:, t] @ self.C.T)
                + 0.01 * self.rng.standard_normal((n, DX))
            )
        return X, U


def one_step_error(dynamics, X: np.ndarray, U: np.ndarray) -> float:
    """Mean squared error of the mean next state on trajectories X (n, T+1, dX)."""
    pred = np.stack([dynamics.predict(t, X[:, t], U[:, t]) for t in range(T)], axis=1)
    return float(((X[:, 1:] - pred) ** 2).mean())


def run_config(projection_dim: int | None, rounds: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    system = SyntheticSystem(rng)
    x0s = rng.standard_normal((N_CONDITIONS, DX))
    cost = QuadraticCost(
        np.zeros((T, DX + DU, DX + DU)),
        np.broadcast_to(0.1 * rng.standard_normal(DX + DU), (T, DX + DU)),
        np.zeros(T),
    )
    reference = LinearGaussianPolicy(
        0.01 * rng.standard_normal((T, DU, DX)),
        np.zeros((T, DU)),
        np.broadcast_to(0.1 * np.eye(DU), (T, DU, DU)),
    )
    priors = [GMMPrior(40, 40, 20, projection_dim=projection_dim) for _ in range(N_CONDITIONS)]
    etas = np.ones(N_CONDITIONS)
    stages = {"prior_update": [], "dynamics_fit": [], "kl_lqr": [], "total": []}
    cpu_total = []
    n_passes, n_components = [], []
    held_out = [system.sample(x0s[c], 30) for c in range(N_CONDITIONS)]
    errors = {"with_prior": [], "without_prior": []}
    for r in range(rounds + 1):  # round 0 is the warm-up
        samples = [system.sample(x0s[c], N_SAMPLES) for c in range(N_CONDITIONS)]
        spent = dict.fromkeys(("prior_update", "dynamics_fit", "kl_lqr"), 0.0)
        fits = []
        passes = 0
        cpu0 = time.process_time()
        for c, (X, U) in enumerate(samples):
            t0 = time.perf_counter()
            priors[c].update(X, U)
            t1 = time.perf_counter()
            dynamics = fit_dynamics(X, U, priors[c])
            t2 = time.perf_counter()
            fits.append(dynamics)
            sol = solve_kl_constrained(dynamics, cost, reference, KL_STEP * T, eta0=etas[c])
            etas[c] = sol.eta
            passes += sol.n_passes
            t3 = time.perf_counter()
            spent["prior_update"] += t1 - t0
            spent["dynamics_fit"] += t2 - t1
            spent["kl_lqr"] += t3 - t2
        cpu = time.process_time() - cpu0
        if r == 0:
            continue
        if r == rounds:  # quality of the last round's fits (not timed)
            for c, (X, U) in enumerate(samples):
                plain = fit_dynamics(X, U)
                errors["with_prior"].append(one_step_error(fits[c], *held_out[c]))
                errors["without_prior"].append(one_step_error(plain, *held_out[c]))
        cpu_total.append(cpu)
        for key, value in spent.items():
            stages[key].append(value)
        stages["total"].append(sum(spent.values()))
        n_passes.append(passes)
        n_components.append(priors[0].n_components)
    return {
        "projection_dim": projection_dim,
        "median_s": {key: float(np.median(v)) for key, v in stages.items()},
        "runs_total_s": [float(v) for v in stages["total"]],
        # Process CPU time: close to the wall time on an idle core, less sensitive to load.
        "median_cpu_s": float(np.median(cpu_total)),
        "eta_passes_per_round_median": float(np.median(n_passes)),
        "gmm_components": int(n_components[-1]),
        # Mean squared one-step prediction error on 30 held-out samples per condition.
        "held_out_mse": {key: float(np.mean(v)) for key, v in errors.items()},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=5, help="timed rounds per configuration")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    load_at_start = os.getloadavg()
    results = []
    for projection in (None, 16):
        res = run_config(projection, args.rounds, args.seed)
        results.append(res)
        m = res["median_s"]
        print(
            "gmm_space="
            f"{'full' if projection is None else f'pca{projection}':>5}: "
            f"total {m['total']:6.2f} s = prior update {m['prior_update']:5.2f} + "
            f"dynamics fit {m['dynamics_fit']:5.2f} + KL-LQR {m['kl_lqr']:5.2f} "
            f"[cpu {res['median_cpu_s']:6.2f} s] "
            f"({res['eta_passes_per_round_median']:.0f} eta passes, "
            f"{res['gmm_components']} clusters); held-out one-step MSE "
            f"{res['held_out_mse']['with_prior']:.4f} with prior, "
            f"{res['held_out_mse']['without_prior']:.4f} without"
        )
    base = results[0]["median_s"]["total"]
    for res in results[1:]:
        res["ratio_to_first"] = res["median_s"]["total"] / base
    blas = [
        {k: info.get(k) for k in ("internal_api", "version", "num_threads")}
        for info in threadpool_info()
        if info.get("user_api") == "blas"
    ]
    out = {
        "benchmark": "one local-policy round: prior update + dynamics fit + KL-LQR",
        "sizes": {"dX": DX, "dU": DU, "T": T, "samples": N_SAMPLES, "conditions": N_CONDITIONS},
        "target_s": TARGET_S,
        "rounds": args.rounds,
        "configs": results,
        "meets_target_wall": {
            f"projection_dim={r['projection_dim']}": r["median_s"]["total"] <= TARGET_S
            for r in results
        },
        "machine": {
            "cpus": os.cpu_count(),
            "load_average_at_start": load_at_start,
            "load_average_at_end": os.getloadavg(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "blas": blas,
        },
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()

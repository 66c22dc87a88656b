"""Speed of the safety constraint: safe-set build rate, tension check and projection latency.

* ``build``: candidates screened per second by the tension model (equilibrium + tensions of
  uniform random actions), per wall-clock second and per CPU second of this process (the
  fairer figure on a shared machine), and the fraction below several tension limits.
* ``build_workers``: the whole builder's rate with one and with two worker processes.
* ``check``: latency of the single-setting tension check that lets safe commands through
  (one warm-started equilibrium solve on the compiled single-setting path), side by side
  with the same setting through the batched solve the builder uses (the check's path before
  it had a single-setting one) and with that batched solve when the BLAS thread limit is set
  up afresh per call (as the model did before it kept one controller); latency of a whole
  checked projection on the default set; and the env's step time with ``safe_actions`` off
  and on, interleaved.
* ``query``: single-query latency (p50, p99) of the nearest-member search alone (no tension
  check) of :class:`SafeActionProjector` with the inverted
  file (``ivf``, the default) and with scikit-learn's exact k-d tree (``exact``), side by side
  with a brute-force L1 scan in numpy, at 100k and 1M entries, for three kinds of query:
  ``uniform`` over the action box, ``near`` (a member plus N(0, 0.05^2) noise, clipped) and
  ``member``.  Also the inverted file's recall (fraction of queries answered with the exact
  nearest distance) and its mean extra L1 distance when it misses.

Sets of 1M real safe settings take long to build, so the query benchmark uses a synthetic set
of the same dimension and a similar shape by default: uniform actions whose mean is below
-0.19 (about a quarter of the box, towards the relaxed corner; the real set below 250 N is
smaller, about 2.5 % of the box with mean action -0.36).  ``--real`` uses a real set (built
below ``--limit`` N, default the robot's 250 N, cached) instead.

Figures are medians over ``--runs`` repetitions.  BLAS is limited to one thread.  Writes
benchmarks/results/bench_safety.json (``--sections`` rewrites only the sections it runs).

    python benchmarks/bench_safety.py [--runs 3] [--candidates 16384] [--queries 200]
        [--sections build build_workers check query]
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
from threadpoolctl import threadpool_limits  # noqa: E402

from envs.superball.actions import action_to_rest_lengths  # noqa: E402
from envs.superball.params import NORMAL  # noqa: E402
from envs.superball.safety import (  # noqa: E402
    SafeActionProjector,
    TensionCheck,
    TensionModel,
    build_safe_set,
    load_default_projector,
    load_default_safe_set,
)
from envs.superball.safety.builder import SCREEN_TOL  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "bench_safety.json"
LIMITS = (250.0, 300.0, 350.0, 400.0)
SECTIONS = ("build", "build_workers", "check", "query")


def bench_build(runs: int, candidates: int) -> dict:
    model = TensionModel(NORMAL, tol=SCREEN_TOL)  # as the builder screens
    wall, cpu, iters, max_t = [], [], [], []
    for run in range(runs):
        actions = np.random.default_rng(run).uniform(-1, 1, size=(candidates, 12))
        t0, c0 = time.perf_counter(), time.process_time()
        eq = model.equilibrium(action_to_rest_lengths(actions, NORMAL))
        wall.append(candidates / (time.perf_counter() - t0))
        cpu.append(candidates / (time.process_time() - c0))
        iters.append(float(eq.iterations.mean()))
        max_t.append(eq.tensions.max(axis=1))
        assert eq.converged.all(), "every candidate's equilibrium converges"
    mt = np.concatenate(max_t)
    return {
        "candidates_per_run": candidates,
        "rate_wall_per_s": statistics.median(wall),
        "rate_cpu_per_s": statistics.median(cpu),
        "newton_iterations_mean": statistics.median(iters),
        "max_tension_percentiles_N": {str(p): float(np.percentile(mt, p))
                                      for p in (0, 1, 50, 99, 100)},
        "safe_fraction": {f"{lim:g}N": float(np.mean(mt < lim)) for lim in LIMITS},
    }


def bench_build_workers(runs: int, batches: int) -> dict:
    """Whole-builder rate (sampling, screening, bookkeeping) with 1 and 2 worker processes,
    interleaved in one run; the 400 N limit keeps the build from ending early."""
    rates: dict[int, list[float]] = {1: [], 2: []}
    for run in range(runs):
        for workers in (1, 2):
            t0 = time.perf_counter()
            part = build_safe_set(NORMAL, 10**9, tension_limit=400.0, seed=100 + run,
                                  stop_after_batches=batches, workers=workers)
            rates[workers].append(part.meta["candidates"] / (time.perf_counter() - t0))
    return {f"workers_{w}_rate_wall_per_s": statistics.median(r) for w, r in rates.items()} | {
        "batches_per_run": batches, "batch_size": 8192,
        "speedup_2_vs_1": statistics.median(rates[2]) / statistics.median(rates[1])}


def _percentiles(lat_us: list[np.ndarray]) -> dict:
    """Median over runs of each run's p50 and p99 (us)."""
    return {"p50_us": statistics.median(float(np.percentile(x, 50)) for x in lat_us),
            "p99_us": statistics.median(float(np.percentile(x, 99)) for x in lat_us),
            "queries": int(lat_us[0].size)}


def bench_check(runs: int, n_queries: int, env_steps: int) -> dict:
    """Single-setting tension check, checked projection and env step with and without it."""
    from envs.superball.env import SuperBallEnv

    check = TensionCheck(NORMAL)
    qs = np.random.default_rng(2).uniform(-1, 1, size=(n_queries, 12))

    def batched(q):  # the builder's batched solve for one setting
        check.max_tensions(q[None])

    def fresh_limit(q):  # the same, scanning the loaded libraries on every call
        with threadpool_limits(limits=1, user_api="blas"):
            check.max_tensions(q[None])

    # Distinct queries, more than the check's cache holds: every call solves.
    kept, batch, fresh = [], [], []
    for _ in range(runs):  # interleaved, so all see the same machine load
        kept.append(_latencies(lambda q: check.is_safe(q[None]), qs))
        batch.append(_latencies(batched, qs))
        fresh.append(_latencies(fresh_limit, qs))
    t0 = time.perf_counter()
    proj = load_default_projector(NORMAL, progress=False)
    load_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    same = load_default_projector(NORMAL, progress=False)
    again_s = time.perf_counter() - t0
    assert same is proj
    projected = [_latencies(proj.project, qs) for _ in range(runs)]
    safe = proj.check.is_safe(qs)

    step_ms: dict[str, list[float]] = {"plain": [], "safe_actions": []}
    envs = {"plain": SuperBallEnv("state", "noise_0", safe_actions=False),
            "safe_actions": SuperBallEnv("state", "noise_0", safe_actions=True)}
    actions = np.random.default_rng(3).uniform(-1, 1, size=(env_steps, 12)).astype(np.float32)
    for _ in range(runs):
        for name, env in envs.items():
            env.reset(options={"face": 0})
            t0 = time.perf_counter()
            for a in actions:
                env.step(a)
            step_ms[name].append(1e3 * (time.perf_counter() - t0) / env_steps)
    for env in envs.values():
        env.close()
    plain, guarded = (statistics.median(step_ms[k]) for k in ("plain", "safe_actions"))
    return {
        "tension_check_single": _percentiles(kept),
        "tension_check_single_batched_path": _percentiles(batch),
        "batched_over_single_path_p50": statistics.median(
            float(np.median(f) / np.median(k)) for f, k in zip(batch, kept, strict=True)),
        "tension_check_single_fresh_thread_limit": _percentiles(fresh),
        "fresh_over_batched_p50": statistics.median(
            float(np.median(f) / np.median(k)) for f, k in zip(fresh, batch, strict=True)),
        "batched_confirmations": check.confirmations,
        "checked_projection_default_set": _percentiles(projected) | {
            "entries": proj.size, "safe_fraction_of_queries": float(safe.mean())},
        "default_projector_first_load_s": load_s,
        "default_projector_second_load_s": again_s,
        "env_step_ms": {"plain": plain, "safe_actions": guarded,
                        "ratio": guarded / plain, "steps_per_run": env_steps},
    }


def synthetic_set(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out, have = [], 0
    while have < n:
        x = rng.uniform(-1, 1, size=(4 * n, 12))
        x = x[x.mean(axis=1) < -0.19]
        out.append(x)
        have += len(x)
    return np.concatenate(out)[:n].astype(np.float32)


def _latencies(fn, queries: np.ndarray) -> np.ndarray:
    ts = np.empty(len(queries))
    for k, q in enumerate(queries):
        t0 = time.perf_counter()
        fn(q)
        ts[k] = time.perf_counter() - t0
    return ts * 1e6


def bench_query(points: np.ndarray, runs: int, n_queries: int, slow_queries: int) -> dict:
    rng = np.random.default_rng(1)
    n = len(points)
    t0 = time.perf_counter()
    ivf = SafeActionProjector(points, method="ivf")
    t_ivf = time.perf_counter() - t0
    t0 = time.perf_counter()
    exact = SafeActionProjector(points, method="exact")
    t_exact = time.perf_counter() - t0
    pts64 = points.astype(np.float32)

    def brute(q):
        d = np.abs(pts64 - q.astype(np.float32)).sum(axis=1)
        i = int(d.argmin())
        return pts64[i], float(d[i])

    kinds = {
        "uniform": rng.uniform(-1, 1, size=(n_queries, 12)),
        "near": np.clip(points[rng.integers(0, n, n_queries)]
                        + rng.normal(0, 0.05, size=(n_queries, 12)), -1, 1),
        "member": points[rng.integers(0, n, n_queries)].astype(np.float64),
    }
    out: dict = {"entries": n, "index_build_s": {"ivf": t_ivf, "exact": t_exact}}
    for kind, qs in kinds.items():
        row: dict = {}
        for name, fn, m in (("ivf", ivf.project, n_queries),
                            ("exact", exact.project, slow_queries),
                            ("brute_force", brute, slow_queries)):
            p50, p99 = [], []
            for _ in range(runs):
                lat = _latencies(fn, qs[:m])
                p50.append(float(np.percentile(lat, 50)))
                p99.append(float(np.percentile(lat, 99)))
            row[name] = {"p50_us": statistics.median(p50), "p99_us": statistics.median(p99),
                         "queries": m}
        d_ivf = np.array([ivf.project(q)[1] for q in qs[:slow_queries]])
        d_true = np.array([brute(q)[1] for q in qs[:slow_queries]])
        miss = d_ivf > d_true + 1e-5
        row["ivf_recall"] = float(1.0 - miss.mean())
        row["ivf_mean_extra_l1_when_missed"] = float((d_ivf - d_true)[miss].mean()) if miss.any() \
            else 0.0
        row["mean_l1_moved"] = float(d_true.mean())
        out[kind] = row
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--candidates", type=int, default=16384)
    ap.add_argument("--queries", type=int, default=300, help="queries per run (ivf)")
    ap.add_argument("--slow-queries", type=int, default=60,
                    help="queries per run for the exact tree and brute force")
    ap.add_argument("--worker-batches", type=int, default=4,
                    help="batches of 8192 per builder run")
    ap.add_argument("--sizes", type=int, nargs="+", default=[100_000, 1_000_000])
    ap.add_argument("--real", action="store_true", help="query real safe sets (slow build)")
    ap.add_argument("--limit", type=float, default=NORMAL.safe_tension_limit,
                    help="N, limit of --real sets")
    ap.add_argument("--check-queries", type=int, default=300,
                    help="single-setting tension checks per run")
    ap.add_argument("--env-steps", type=int, default=50, help="env steps per run and setting")
    ap.add_argument("--sections", nargs="+", default=list(SECTIONS), choices=SECTIONS)
    args = ap.parse_args()

    # Sections not run keep their earlier figures, each with the load it was measured under.
    results: dict = json.loads(RESULTS.read_text()) if RESULTS.is_file() else {}
    old_machine = results.get("machine", {})
    loads = results.get("load_avg_1min") or {
        name: [old_machine.get("load_avg_1min_start"), old_machine.get("load_avg_1min_end")]
        for name in SECTIONS if name in results}
    results["machine"] = {"python": platform.python_version(), "cpus": os.cpu_count()}
    results["load_avg_1min"] = loads
    for name in args.sections:
        loads[name] = [os.getloadavg()[0], None]  # the end is filled in below
    if "build" in args.sections:
        results["build"] = bench_build(args.runs, args.candidates)
        b = results["build"]
        print(f"build: {b['rate_wall_per_s']:.0f} candidates/s wall, "
              f"{b['rate_cpu_per_s']:.0f}/s per CPU second, "
              f"{b['newton_iterations_mean']:.2f} Newton steps; "
              f"safe fraction {b['safe_fraction']}")
    if "build_workers" in args.sections:
        results["build_workers"] = bench_build_workers(args.runs, args.worker_batches)
        bw = results["build_workers"]
        print(f"builder: {bw['workers_1_rate_wall_per_s']:.0f}/s with 1 worker, "
              f"{bw['workers_2_rate_wall_per_s']:.0f}/s with 2 (x{bw['speedup_2_vs_1']:.2f})")
    if "check" in args.sections:
        results["check"] = c = bench_check(args.runs, args.check_queries, args.env_steps)
        k, f = c["tension_check_single"], c["tension_check_single_batched_path"]
        p, e = c["checked_projection_default_set"], c["env_step_ms"]
        print(f"tension check, one setting: p50 {k['p50_us']:.0f} us p99 {k['p99_us']:.0f} us "
              f"(batched solve: p50 {f['p50_us']:.0f} us, "
              f"x{c['batched_over_single_path_p50']:.1f})")
        print(f"checked projection, {p['entries']} entries: p50 {p['p50_us']:.0f} us "
              f"p99 {p['p99_us']:.0f} us ({p['safe_fraction_of_queries']:.2f} of uniform "
              f"queries safe); default projector load {c['default_projector_first_load_s']:.1f}"
              f" s, again {1e6 * c['default_projector_second_load_s']:.0f} us (shared)")
        print(f"env step: {e['plain']:.1f} ms plain, {e['safe_actions']:.1f} ms with "
              f"safe_actions (x{e['ratio']:.2f})")
    if "query" in args.sections:
        results["query"] = {}
        for size in args.sizes:
            if args.real:
                points = load_default_safe_set(NORMAL, size=size,
                                               tension_limit=args.limit).actions
                source = f"real, below {args.limit:g} N"
            else:
                points, source = synthetic_set(size), "synthetic (mean action < -0.19)"
            r = bench_query(points, args.runs, args.queries, args.slow_queries)
            r["source"] = source
            results["query"][str(size)] = r
            print(f"query, {size} entries ({source}); index build ivf "
                  f"{r['index_build_s']['ivf']:.1f} s, exact {r['index_build_s']['exact']:.1f} s")
            for kind in ("uniform", "near", "member"):
                row = r[kind]
                cells = "  ".join(
                    f"{m}: p50 {row[m]['p50_us']:8.0f} us p99 {row[m]['p99_us']:8.0f} us"
                    for m in ("ivf", "exact", "brute_force"))
                print(f"  {kind:8s} {cells}  ivf recall {row['ivf_recall']:.2f}")
    for name in args.sections:
        loads[name][1] = os.getloadavg()[0]
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()

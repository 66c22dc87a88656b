"""Build the safe-action set by rejection sampling (paper, Section IV.A).

Candidates are drawn uniformly over the normalised action space [-1, 1]^12; each one's
gravity-free equilibrium tensions come from
:class:`~envs.superball.safety.tension_model.TensionModel`, and it is kept if its largest
tension is below the limit.  Batch ``i`` is drawn from the seed sequence ``(seed, i)``, so a
build is reproducible and an interrupted build resumed from its
partial file gives exactly the set an uninterrupted one would.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from envs.superball.actions import action_to_rest_lengths
from envs.superball.geometry import N_ACTUATED
from envs.superball.params import SuperBallParams
from envs.superball.safety.safe_set import (
    SafeSet,
    SafeSetError,
    check_matches,
    load_safe_set,
    make_meta,
    save_safe_set,
)
from envs.superball.safety.tension_model import TensionModel

#: Candidates per batch (and per checkpoint of a resumable build).
DEFAULT_BATCH_SIZE = 8192
#: Equilibrium tolerance of the screening (N): tensions come out within about 1e-4 N, far
#: inside any meaningful margin to the limit, one Newton step cheaper than 1e-6 N.
SCREEN_TOL = 1e-4
#: A build gives up after this many candidates per wanted safe setting.
DEFAULT_MAX_CANDIDATES_PER_ENTRY = 50
#: ... or, having found nothing at all, after this many candidates.
EMPTY_GIVE_UP = 32768


def partial_path(out: str | os.PathLike) -> Path:
    """Where a resumable build of ``out`` keeps its progress."""
    out = Path(out)
    return out.with_name(out.name + ".partial")


def sample_batch(seed: int, index: int, batch_size: int) -> np.ndarray:
    """Candidate actions (batch_size, 12) float32 of batch ``index``, uniform in [-1, 1]."""
    rng = np.random.default_rng([int(seed), int(index)])
    return rng.uniform(-1.0, 1.0, size=(batch_size, N_ACTUATED)).astype(np.float32)


def screen(
    model: TensionModel, actions: np.ndarray, tension_limit: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Largest tension of each action (N), whether it is safe (converged and below the
    limit; an equilibrium that was not found counts as unsafe) and whether it converged."""
    eq = model.equilibrium(action_to_rest_lengths(actions, model.params))
    max_t = eq.tensions.max(axis=1)
    return max_t, eq.converged & (max_t < tension_limit), eq.converged


def _screen_batch(
    model: TensionModel, limit: float, seed: int, index: int, batch_size: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Draw and screen batch ``index`` (a picklable unit of work for worker processes)."""
    cand = sample_batch(seed, index, batch_size)
    return (cand, *screen(model, cand, limit))


def build_safe_set(
    params: SuperBallParams,
    size: int,
    *,
    tension_limit: float | None = None,
    seed: int = 0,
    batch_size: int = DEFAULT_BATCH_SIZE,
    max_candidates: int | None = None,
    out: str | os.PathLike | None = None,
    progress: bool = False,
    model: TensionModel | None = None,
    stop_after_batches: int | None = None,
    log: Callable[[str], None] | None = None,
    workers: int = 1,
) -> SafeSet:
    """Collect ``size`` safe actions.

    :param tension_limit: N, default ``params.safe_tension_limit``.
    :param max_candidates: give up (:class:`SafeSetError`) after this many candidates;
        default ``DEFAULT_MAX_CANDIDATES_PER_ENTRY * size``.  A build that finds nothing in
        its first :data:`EMPTY_GIVE_UP` candidates gives up at once, reporting the smallest
        largest-tension it saw.
    :param out: if given, progress is checkpointed after every batch to
        :func:`partial_path` (resumed from there if present) and the finished set saved here.
    :param progress: show a tqdm progress bar.
    :param stop_after_batches: stop (returning the incomplete set) after this many new
        batches; for interrupting a build on purpose.
    :param workers: processes screening batches in parallel (batches are still consumed in
        order, so the set does not depend on ``workers``).
    """
    if size < 1:
        raise ValueError(f"size must be >= 1, got {size}")
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    limit = params.safe_tension_limit if tension_limit is None else float(tension_limit)
    if not limit > 0:
        raise ValueError(f"tension_limit must be > 0 N, got {limit}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if max_candidates is None:
        max_candidates = DEFAULT_MAX_CANDIDATES_PER_ENTRY * size
    model = TensionModel(params, tol=SCREEN_TOL) if model is None else model

    actions, tensions = [], []
    found, candidates, next_batch, unconverged = 0, 0, 0, 0
    smallest = math.inf
    ckpt = partial_path(out) if out is not None else None
    if ckpt is not None and ckpt.is_file():
        part = load_safe_set(ckpt, require_complete=False)
        check_matches(part.meta, params, limit, source=str(ckpt))
        for key, want in (("seed", seed), ("batch_size", batch_size)):
            if part.meta.get(key) != want:
                raise SafeSetError(
                    f"{ckpt} was started with {key}={part.meta.get(key)!r}, not {want!r}; "
                    "resume with the same settings or delete it"
                )
        actions, tensions = [part.actions], [part.max_tensions]
        found, candidates = len(part), int(part.meta["candidates"])
        next_batch, unconverged = int(part.meta["next_batch"]), int(part.meta["unconverged"])
        smallest = float(part.meta["smallest_max_tension"])

    def snapshot(complete: bool) -> SafeSet:
        acts = np.concatenate(actions) if actions else np.empty((0, N_ACTUATED), np.float32)
        tens = np.concatenate(tensions) if tensions else np.empty(0, np.float32)
        if complete:
            acts, tens = acts[:size], tens[:size]
        meta = make_meta(
            params, limit, seed, batch_size=batch_size, candidates=candidates,
            next_batch=next_batch, unconverged=unconverged, smallest_max_tension=smallest,
            complete=complete, model_tol=model.tol,
        )
        return SafeSet(acts, tens, meta)

    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=size, initial=min(found, size), unit="safe", desc="safe set")
    start, start_candidates, batches = time.perf_counter(), candidates, 0
    pool = ProcessPoolExecutor(workers) if workers > 1 else None
    try:
        while found < size:
            if candidates >= max_candidates or (found == 0 and candidates >= EMPTY_GIVE_UP):
                raise SafeSetError(
                    f"only {found} safe settings among {candidates} candidates below "
                    f"{limit:g} N (smallest largest-tension seen: {smallest:.1f} N); wanted "
                    f"{size}. The limit excludes almost every setting for these parameters."
                )
            indices = range(next_batch, next_batch + workers)
            if pool is None:
                results = [_screen_batch(model, limit, seed, next_batch, batch_size)]
            else:
                results = list(pool.map(_screen_batch, [model] * workers, [limit] * workers,
                                        [seed] * workers, indices, [batch_size] * workers))
            for cand, max_t, safe, converged in results:
                unconverged += int(np.count_nonzero(~converged))
                smallest = min(smallest, float(np.min(max_t)))
                actions.append(cand[safe])
                tensions.append(max_t[safe].astype(np.float32))
                found += int(np.count_nonzero(safe))
                candidates += batch_size
                next_batch += 1
                batches += 1
                if found >= size:
                    break  # later batches of this round are dropped: same set for any workers
            if bar is not None:
                rate = (candidates - start_candidates) / (time.perf_counter() - start)
                bar.set_postfix(candidates=candidates, rate=f"{rate:.0f}/s",
                                safe=f"{found / candidates:.2%}")
                bar.update(min(found, size) - bar.n)
            done = found >= size
            if ckpt is not None and not done:
                save_safe_set(ckpt, snapshot(complete=False))
            if stop_after_batches is not None and batches >= stop_after_batches and not done:
                return snapshot(complete=False)
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
        if bar is not None:
            bar.close()
    result = snapshot(complete=True)
    if out is not None:
        save_safe_set(out, result)
        if ckpt is not None and ckpt.is_file():
            ckpt.unlink()
    if log is not None:
        rate = (candidates - start_candidates) / max(time.perf_counter() - start, 1e-9)
        log(f"{len(result)} safe settings from {candidates} candidates ({rate:.0f}/s)")
    return result

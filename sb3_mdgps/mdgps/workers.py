"""Where MDGPS runs an iteration's independent work: in this process, or on worker processes.

Within an iteration (paper, Algorithm 2) the C x N samples are independent once their seeds
and exploration noise are drawn (lines 4-10), and so are the dynamics fits and KL-constrained
LQR updates of the condition-segments once the global policy's actions at the samples are
known (lines 11-13); only the S-step (line 15) needs all of them.  The main process draws
every seed and noise sequence and computes every network output the updates need, in the
serial order, so a task's result does not depend on which env or worker ran it: a run's
samples, controllers and policy are the same for any number of workers.

``MDGPSVecEnv`` is SB3's ``SubprocVecEnv`` whose envs also run these tasks
(``make_vec_env(env_id, n_envs=N, vec_env_cls=MDGPSVecEnv)``, or ``MDGPS(env_id,
n_envs=N)``); a ``DummyVecEnv`` runs them in this process, one after the other.
"""

from __future__ import annotations

import multiprocessing.connection as mp_connection
import pickle
import signal
import traceback
from collections.abc import Callable, Iterator, Sequence
from multiprocessing.reduction import ForkingPickler
from typing import Any

import gymnasium as gym
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

#: torch and BLAS threads of each worker process: the workers already use one core each.
WORKER_THREADS = 1
#: Name of the task method the workers' envs expose (:class:`TaskWrapper`).
TASK_METHOD = "mdgps_task"

#: fn(env, payload) -> result: one task, run on a worker's (or this process's) env.
Task = Callable[[gym.Env, Any], Any]


class WorkerError(RuntimeError):
    """A worker process died (or its pipe broke) while it ran an MDGPS task."""


class TaskWrapper(gym.Wrapper):
    """Passes everything through to the env and adds :data:`TASK_METHOD`, which runs
    ``fn(env, payload)`` on the wrapped env and returns ``(True, result)``, or ``(False,
    (exception, traceback text))`` for an exception, so the worker keeps serving."""

    def mdgps_task(self, fn: Task, payload: Any) -> tuple[bool, Any]:
        try:
            return True, fn(self.env, payload)
        except Exception as exc:  # handed to the main process, raised there
            return False, (exc, traceback.format_exc())


class _WorkerEnvFactory:
    """The env factory a worker process runs first: it ignores SIGINT and SIGTERM (the main
    process stops training at an iteration boundary on them, and a Ctrl-C reaches the whole
    process group), limits torch and BLAS to :data:`WORKER_THREADS`, then builds the env."""

    def __init__(self, env_fn: Callable[[], gym.Env]) -> None:
        self.env_fn = env_fn

    def __call__(self) -> gym.Env:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        import torch as th
        from threadpoolctl import threadpool_limits

        th.set_num_threads(WORKER_THREADS)
        # kept for the worker's lifetime (the limit lasts while the object does)
        _WorkerEnvFactory.limits = threadpool_limits(limits=WORKER_THREADS)
        return TaskWrapper(self.env_fn())


class MDGPSVecEnv(SubprocVecEnv):
    """A ``SubprocVecEnv`` (one env per worker process) whose workers also run MDGPS's tasks
    (:meth:`run_tasks`).  It is an ordinary VecEnv otherwise (``env_method``, ``get_attr``,
    Monitor files per env).  A worker that dies is a :class:`WorkerError` naming it."""

    def __init__(
        self, env_fns: list[Callable[[], gym.Env]], start_method: str | None = None
    ) -> None:
        super().__init__([_WorkerEnvFactory(fn) for fn in env_fns], start_method)
        self.broken: str | None = None  # why the workers can no longer be used

    def worker_name(self, i: int) -> str:
        """How errors name worker ``i``."""
        return f"MDGPS worker {i} (pid {self.processes[i].pid})"

    def _dead(self, i: int, doing: str) -> WorkerError:
        proc = self.processes[i]
        proc.join(timeout=1.0)
        code = proc.exitcode
        how = "is gone" if code is None else (
            f"was killed by signal {-code}" if code < 0 else f"exited with code {code}"
        )
        self.broken = f"{self.worker_name(i)} {how} while {doing}"
        self._stop_workers()
        return WorkerError(
            f"{self.broken}; the iteration cannot finish (the model in memory is partway "
            "through it): resume the run from its last checkpoint"
        )

    def run_tasks(
        self, fn: Task, payloads: Sequence[Any], describe: Callable[[int], str]
    ) -> Iterator[Any]:
        """Results of ``fn(env, payloads[j])`` in the order of ``payloads``, each task
        given to the next idle worker.  A task's exception is raised here as itself (its
        traceback in the worker is added as a note); closing the iterator early waits for
        the tasks in flight and drops their results."""
        if self.broken is not None:
            raise WorkerError(f"the workers are unusable: {self.broken}")
        if self.waiting:
            raise RuntimeError("MDGPSVecEnv: tasks cannot run while a step_async is pending")
        n = len(payloads)
        free = list(range(self.num_envs))[::-1]
        running: dict[int, int] = {}  # worker -> task index
        done: dict[int, Any] = {}
        nxt, emit = 0, 0
        try:
            while emit < n:
                while free and nxt < n:
                    i = free.pop()
                    try:
                        self.remotes[i].send(("env_method", (TASK_METHOD, (fn, payloads[nxt]), {})))
                    except (BrokenPipeError, ConnectionError, EOFError):
                        raise self._dead(i, describe(nxt)) from None
                    running[i] = nxt
                    nxt += 1
                while emit not in done:
                    self._receive(running, free, done, describe)
                worker, (ok, result) = done.pop(emit)
                if not ok:
                    exc, text = result
                    if hasattr(exc, "add_note"):  # Python >= 3.11
                        exc.add_note(f"raised in {self.worker_name(worker)}:\n{text}")
                    raise exc
                emit += 1
                yield result
        except KeyboardInterrupt:  # a second Ctrl-C stops at once: no waiting on the tasks
            if running:
                self.broken = "interrupted while tasks ran"
                self._stop_workers()
            raise
        finally:
            if self.broken is None:
                while running:  # stopped early: let the workers finish, drop their results
                    self._receive(running, free, done, describe)

    def _receive(
        self,
        running: dict[int, int],
        free: list[int],
        done: dict[int, Any],
        describe: Callable[[int], str],
    ) -> None:
        """Wait for a running worker to answer (or die) and record its result."""
        by_handle: dict[Any, int] = {}
        for i in running:
            by_handle[self.remotes[i]] = i
            by_handle[self.processes[i].sentinel] = i
        ready = mp_connection.wait(list(by_handle))
        for handle in ready:
            i = by_handle[handle]
            if i not in running:
                continue
            remote = self.remotes[i]
            try:
                if not remote.poll():
                    raise EOFError
                answer = remote.recv()
            except (EOFError, ConnectionError, OSError):
                raise self._dead(i, describe(running[i])) from None
            done[running.pop(i)] = (i, answer)
            free.append(i)

    def _stop_workers(self) -> None:
        """SIGKILL the workers left (they ignore SIGTERM, and hold nothing to save)."""
        for proc in self.processes:
            if proc.is_alive():
                proc.kill()
        for proc in self.processes:
            proc.join(timeout=5.0)
        for remote in self.remotes:
            remote.close()
        self.closed = True

    def close(self) -> None:
        """SB3's close; with a dead worker, the others are stopped instead of waited on."""
        if self.closed:
            return
        if self.broken is not None or not all(p.is_alive() for p in self.processes):
            self._stop_workers()
            return
        super().close()


def as_sent(obj: Any) -> Any:
    """``obj`` as a worker receives it: through the pipe's pickler and back.  A task here
    gets (and returns) the same freshly allocated, C-contiguous arrays a worker would,
    instead of views of the caller's arrays: numpy and BLAS may round a strided view
    differently (on PointMass-v0 a C-step's predicted cost differed in its last bit), and a
    run must not depend on where its tasks ran."""
    return pickle.loads(ForkingPickler.dumps(obj))


def run_tasks(
    venv: VecEnv, fn: Task, payloads: Sequence[Any], describe: Callable[[int], str]
) -> Iterator[Any]:
    """Results of ``fn(env, payload)`` for ``payloads`` in order: on the workers of an
    :class:`MDGPSVecEnv`, or here, on the envs of a ``DummyVecEnv`` in turn (through
    :func:`as_sent`, as a worker would)."""
    if isinstance(venv, MDGPSVecEnv):
        return venv.run_tasks(fn, payloads, describe)
    if isinstance(venv, DummyVecEnv):
        return (
            as_sent(fn(venv.envs[j % venv.num_envs], as_sent(p))) for j, p in enumerate(payloads)
        )
    raise TypeError(f"MDGPS cannot run tasks on a {type(venv).__name__}")

"""Sampling of sequential segments (paper, Algorithm 2, lines 4-10).

One sample from condition i runs the active segments l = 0 .. L'-1 back to back: segment l
starts from the exact end state of segment l-1 of the same sample, restored through the
environment's snapshot (so every segment is a fresh episode of the environment that begins
where the previous one ended).

A sample is one :class:`SampleTask`: its seed, noise and actors are decided by the main
process, so :func:`sample_task` returns the same rollouts on any env instance or worker
(:mod:`sb3_mdgps.mdgps.workers`); SB3's step callbacks are then called in the main process
from the recorded steps (:func:`replay_steps`), in the order of a serial run.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_mdgps.mdgps.protocol import ProtocolError, state_from_info

#: Largest state mismatch tolerated after a snapshot restore (the protocol asks bit-for-bit).
RESTORE_TOLERANCE = 1e-8

#: act(t, x, obs, noise) -> action: the local controller or the global policy at step t.
Actor = Callable[[int, np.ndarray, np.ndarray, np.ndarray], np.ndarray]
#: on_step(locals) -> keep going: SB3's callback hook, called after every env step.
StepHook = Callable[[dict[str, Any]], bool]


@dataclass
class SegmentRollout:
    """One segment of one sample: T actions and the T + 1 states around them."""

    X: np.ndarray  # (T + 1, dX) full states; X[T] is the state after the last action
    U: np.ndarray  # (T, dU) actions applied
    O: np.ndarray  # (T, *obs_shape) observations the actions were chosen from
    rewards: np.ndarray  # (T,) environment rewards
    last_obs: np.ndarray = field(repr=False)
    last_info: dict[str, Any] = field(repr=False)
    infos: list[dict[str, Any]] = field(default_factory=list, repr=False)  # (T,) step infos
    truncated: np.ndarray = field(default_factory=lambda: np.zeros(0, bool), repr=False)


def run_segment(
    env: gym.Env,
    obs: np.ndarray,
    info: dict[str, Any],
    actor: Actor,
    noise: np.ndarray,
    action_bounds: tuple[np.ndarray, np.ndarray] | None,
    on_step: StepHook | None,
    done_at_end: bool,
) -> SegmentRollout | None:
    """Run ``len(noise)`` steps from ``(obs, info)``; return None if ``on_step`` asked to stop
    (None: no hook; :func:`replay_steps` calls it later from the rollout).

    :param noise: (T, dU) exploration noise, already smoothed in time.
    :param action_bounds: (low, high) to clip actions to, recorded clipped (what the
        environment received), or None for no clipping.  An env that reports
        ``info["action_projected"]`` has that recorded instead.
    :param done_at_end: whether the last step ends the sample (reported as ``dones``).
    """
    name = type(env.unwrapped).__name__
    T = len(noise)
    x = state_from_info(info, name)
    X = np.empty((T + 1, len(x)))
    X[0] = x
    U = np.empty((T, noise.shape[1]))
    O = np.empty((T, *np.shape(obs)), dtype=np.asarray(obs).dtype)
    rewards = np.empty(T)
    infos: list[dict[str, Any]] = []
    truncs = np.zeros(T, dtype=bool)
    for t in range(T):
        u = np.asarray(actor(t, X[t], obs, noise[t]), dtype=np.float64)
        if action_bounds is not None:
            u = np.clip(u, *action_bounds)
        O[t], U[t] = obs, u
        obs, reward, terminated, truncated, info = env.step(u.astype(np.float32))
        if terminated:
            raise ProtocolError(
                f"{name} terminated at step {t} of a {T}-step segment; MDGPS needs "
                "fixed-length segments (fit per time step), so the environment must not "
                "terminate inside one"
            )
        X[t + 1] = state_from_info(info, name)
        applied = info.get("action_projected")
        if applied is not None:  # the env moved the action (protocol.py): record what it ran
            U[t] = applied
        rewards[t] = reward
        infos.append(info)
        truncs[t] = truncated
        if on_step is not None and not on_step(
            _hook_locals(O[t], obs, U[t : t + 1], reward, done_at_end and t == T - 1, info,
                         truncated)
        ):
            return None
    return SegmentRollout(X, U, O, rewards, obs, info, infos, truncs)


def _hook_locals(
    obs: np.ndarray, new_obs: np.ndarray, action: np.ndarray, reward: float, done: bool,
    info: dict[str, Any], truncated: bool,
) -> dict[str, Any]:
    """What SB3's step callbacks see of one step (``callback.locals``)."""
    return {
        "obs": obs,
        "new_obs": new_obs,
        "actions": action,
        "rewards": np.array([reward]),
        "dones": np.array([done]),
        "infos": [info],
        "truncated": truncated,
    }


def replay_steps(roll: SegmentRollout, done_at_end: bool, on_step: StepHook) -> bool:
    """Call ``on_step`` for each step of a finished rollout, with the locals
    :func:`run_segment` gives it live; False as soon as it asks to stop."""
    T = len(roll.U)
    for t in range(T):
        new_obs = roll.O[t + 1] if t + 1 < T else roll.last_obs
        if not on_step(
            _hook_locals(roll.O[t], new_obs, roll.U[t : t + 1], float(roll.rewards[t]),
                         done_at_end and t == T - 1, roll.infos[t], bool(roll.truncated[t]))
        ):
            return False
    return True


def restore_end_state(env: gym.Env, x_end: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
    """Start a new episode at the current simulator state (snapshot, then reset to it) and
    check the restored full state equals ``x_end``.  The snapshot is released afterwards
    through the env's optional ``discard_snapshot(s)``, so long runs do not accumulate them."""
    raw = env.unwrapped
    snap = raw.snapshot()
    obs, info = env.reset(options={"snapshot": snap})
    discard = getattr(raw, "discard_snapshot", None)
    if callable(discard):
        discard(snap)
    x = state_from_info(info, type(raw).__name__)
    err = float(np.max(np.abs(x - x_end))) if x.shape == x_end.shape else np.inf
    if not err <= RESTORE_TOLERANCE:
        raise ProtocolError(
            f"{type(raw).__name__}: reset(options={{'snapshot': s}}) did not restore the state "
            f"(max difference {err:.3g}); the protocol needs a bit-for-bit restore"
        )
    return obs, info


@dataclass
class SampleActors:
    """What a sample acts with: the global policy on the observation plus ``std`` times
    the noise (on-policy), or each segment's local controller on the full state."""

    policy: Any = None  # MDGPSPolicy (on-policy), on the CPU
    std: np.ndarray | None = None  # (dU,) the global policy's action standard deviation
    controllers: list[Any] | None = None  # LinearGaussianPolicy per active segment

    def actor(self, seg: int) -> Actor:
        if self.controllers is None:
            policy, std = self.policy, self.std
            return lambda t, x, o, eps: policy.mean_actions_numpy(o[None])[0] + std * eps
        ctrl = self.controllers[seg]
        return lambda t, x, o, eps: ctrl.act(t, x, noise=eps)


@dataclass
class SampleTask:
    """One sample of Algorithm 2 (lines 4-10): reset to ``condition`` with ``seed``, then
    run ``len(noise)`` segments back to back, segment l with ``noise[l]`` (T, dU)."""

    condition: int
    seed: int
    noise: np.ndarray  # (L, T, dU) smoothed exploration noise
    actors: SampleActors
    action_bounds: tuple[np.ndarray, np.ndarray] | None


@dataclass
class SampleResult:
    """The segments of one sample, the seconds they took (from after the reset) and the
    CPU seconds of the whole task (reset included) in the process that ran it."""

    segments: list[SegmentRollout]
    seconds: float
    cpu_s: float = 0.0


def sample_task(env: gym.Env, task: SampleTask) -> SampleResult:
    """Run one :class:`SampleTask` on ``env``."""
    cpu0 = time.process_time()
    obs, info = env.reset(seed=task.seed, options={"condition": task.condition})
    t0 = time.perf_counter()
    L = len(task.noise)
    segments: list[SegmentRollout] = []
    for seg in range(L):
        if seg > 0:
            obs, info = restore_end_state(env, segments[-1].X[-1])
        roll = run_segment(env, obs, info, task.actors.actor(seg), task.noise[seg],
                           task.action_bounds, None, done_at_end=seg == L - 1)
        assert roll is not None  # no hook, so no stop
        segments.append(roll)
    return SampleResult(segments, time.perf_counter() - t0, time.process_time() - cpu0)

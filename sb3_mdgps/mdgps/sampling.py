"""Sampling of sequential segments (paper, Algorithm 2, lines 4-10).

One sample from condition i runs the active segments l = 0 .. L'-1 back to back: segment l
starts from the exact end state of segment l-1 of the same sample, restored through the
environment's snapshot (so every segment is a fresh episode of the environment that begins
where the previous one ended).
"""

from __future__ import annotations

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


def run_segment(
    env: gym.Env,
    obs: np.ndarray,
    info: dict[str, Any],
    actor: Actor,
    noise: np.ndarray,
    action_bounds: tuple[np.ndarray, np.ndarray] | None,
    on_step: StepHook,
    done_at_end: bool,
) -> SegmentRollout | None:
    """Run ``len(noise)`` steps from ``(obs, info)``; return None if ``on_step`` asked to stop.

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
        done = done_at_end and t == T - 1
        hook_locals = {
            "obs": O[t],
            "new_obs": obs,
            "actions": U[t : t + 1],
            "rewards": np.array([reward]),
            "dones": np.array([done]),
            "infos": [info],
            "truncated": truncated,
        }
        if not on_step(hook_locals):
            return None
    return SegmentRollout(X, U, O, rewards, obs, info)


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

"""Sampling a chain of local controllers, each segment a new episode that starts from the exact
end state of the previous one (paper, Section IV, Algorithm 2 lines 4-10:
x_0^j = x_{T/L}^{j-1}).

The chaining goes through the MDGPS environment protocol: ``env.unwrapped.snapshot()`` at the
end of a segment, then ``env.reset(options={"snapshot": s})`` to begin the next one, which
restores the simulator bit for bit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_mdgps.local import LinearGaussianPolicy
from sb3_mdgps.mdgps.noise import smoothed_noise


@dataclass(frozen=True)
class SegmentSamples:
    """The N samples of one segment of a chain.

    Attributes:
        X: (N, T+1, dX) full states x_0 .. x_T (``info["state"]``).
        U: (N, T, dU) actions applied (clipped to the action bounds).
        start_distance: (N,) distance along the heading from the chain's start (m) at x_0.
        end_distance: (N,) the same at x_T.
        end_com: (N, 3) world-frame centre of mass at x_T (m; ``info["com"]``, NaN when the
            env does not report it); SUPERball's state is centred on it.
    """

    X: np.ndarray
    U: np.ndarray
    start_distance: np.ndarray
    end_distance: np.ndarray
    end_com: np.ndarray

    @property
    def distance(self) -> np.ndarray:
        """(N,) distance rolled during this segment (m)."""
        return self.end_distance - self.start_distance

    @property
    def end_spread(self) -> float:
        """Largest standard deviation over the samples of the end centre of mass along a
        horizontal axis (m): how scattered the next segment's start states are."""
        return float(self.end_com[:, :2].std(axis=0).max())


def state_of(info: dict[str, Any]) -> np.ndarray:
    """The full state from a reset/step ``info``, with a clear error if it is missing."""
    if "state" not in info:
        raise KeyError(f"the environment's info has no 'state' entry (keys: {sorted(info)})")
    return np.asarray(info["state"], dtype=np.float64)


def _com(info: dict[str, Any]) -> np.ndarray:
    return np.asarray(info.get("com", np.full(3, np.nan)), dtype=np.float64)


def continue_episode(env: gym.Env) -> dict[str, Any]:
    """Begin a new episode exactly where the current one stands and return its reset info.

    The snapshot is freed afterwards when the environment can (``discard_snapshot``), so long
    runs do not accumulate saved simulator states.
    """
    raw = env.unwrapped
    snap = raw.snapshot()
    _, info = env.reset(options={"snapshot": snap})
    discard = getattr(raw, "discard_snapshot", None)
    if discard is not None:
        discard(snap)
    return info


def rollout(
    env: gym.Env, info: dict[str, Any], controller: LinearGaussianPolicy, noise: np.ndarray
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Run ``controller`` for its T steps from the state in ``info``, clipping actions to the
    action space (recorded clipped: what the environment received).

    Args:
        env: environment positioned at the state ``info`` describes.
        info: the reset/step info the segment starts from.
        controller: u_t = K_t x_t + k_t + L_t ε_t.
        noise: (T, dU) standard-normal ε (time-smoothed); zeros give the mean controller.

    Returns:
        X (T+1, dX), U (T, dU) and the info of the last step.
    """
    T = controller.T
    if noise.shape != (T, controller.dU):
        raise ValueError(f"noise must have shape {(T, controller.dU)}, got {noise.shape}")
    x = state_of(info)
    X = np.empty((T + 1, x.size))
    U = np.empty((T, controller.dU))
    X[0] = x
    low, high = env.action_space.low, env.action_space.high
    for t in range(T):
        U[t] = np.clip(controller.act(t, X[t], noise[t]), low, high)
        _, _, terminated, _, info = env.step(U[t].astype(np.float32))
        if terminated:
            raise RuntimeError(f"the episode terminated at step {t} of a {T}-step segment")
        X[t + 1] = state_of(info)
    return X, U, info


def sample_chain(
    env: gym.Env,
    start: Any,
    controllers: Sequence[LinearGaussianPolicy],
    n_samples: int,
    rng: np.random.Generator,
    noise_sigma: float = 2.0,
    mean_only: bool = False,
) -> list[SegmentSamples]:
    """Sample ``n_samples`` chains: each resets to the snapshot ``start`` and runs the
    controllers back to back, segment l+1 a new episode from segment l's end state.

    Args:
        env: the environment (MDGPS protocol: ``snapshot`` and snapshot resets).
        start: snapshot of the initial state (e.g. taken right after a face reset).
        controllers: one linear-Gaussian controller per segment (any horizons).
        n_samples: number of chains.
        rng: source of the exploration noise.
        noise_sigma: time smoothing of the noise in steps (the reference's 2; 0: white).
        mean_only: run the mean controllers (no noise, ``rng`` unused).

    Returns:
        One :class:`SegmentSamples` per segment.
    """
    if n_samples < 1:
        raise ValueError(f"n_samples must be >= 1, got {n_samples}")
    if not controllers:
        raise ValueError("need at least one controller")
    per_seg: list[list[tuple[Any, ...]]] = [[] for _ in controllers]
    for _ in range(n_samples):
        _, info = env.reset(options={"snapshot": start})
        for seg, ctrl in enumerate(controllers):
            if seg > 0:
                info = continue_episode(env)
            shape = (ctrl.T, ctrl.dU)
            noise = np.zeros(shape) if mean_only else smoothed_noise(rng, shape, noise_sigma)
            d0 = float(info["distance"])
            X, U, info = rollout(env, info, ctrl, noise)
            per_seg[seg].append((X, U, d0, float(info["distance"]), _com(info)))
    return [
        SegmentSamples(
            X=np.stack([r[0] for r in rows]),
            U=np.stack([r[1] for r in rows]),
            start_distance=np.array([r[2] for r in rows]),
            end_distance=np.array([r[3] for r in rows]),
            end_com=np.stack([r[4] for r in rows]).astype(np.float64),
        )
        for rows in per_seg
    ]

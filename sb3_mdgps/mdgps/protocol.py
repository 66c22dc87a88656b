"""The environment protocol MDGPS needs (paper, Algorithm 2).

MDGPS trains time-varying linear-Gaussian controllers on the *full state* from several initial
conditions, runs them in sequential segments (segment l starts where segment l-1 ended), and
needs the cost with its derivatives for the LQR backward pass.  A gymnasium environment offers
this through its ``env.unwrapped``:

``n_conditions: int``
    Number of initial conditions C.
``reset(seed=..., options={"condition": i})``
    Reset to initial condition ``i`` (0 <= i < C).
``snapshot() -> object`` and ``reset(options={"snapshot": s})``
    Capture the simulator and restore it bit-for-bit (within the same env instance).  The
    restored state starts a new episode, so step counters of the episode begin at zero.
``info["state"]``
    The full state, a 1-D float array of fixed length, in the ``info`` of ``reset`` and of
    every ``step``.  The observation may differ from it (the global policy only sees the
    observation).
``info["action_projected"]`` (optional)
    The action the environment applied, when it changes the one it was given (SuperBall's
    safe-action projection): samples record it, so the dynamics and the costs are fitted to
    what the system received.
``cost(X, U) -> (l, lx, lu, lxx, luu, lux)``
    Per-step cost (lower is better) of states ``X`` (T, dX) and actions ``U`` (T, dU), with
    shapes l (T,), lx (T, dX), lu (T, dU), lxx (T, dX, dX), luu (T, dU, dU), lux (T, dU, dX).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np

CostDerivatives = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


class ProtocolError(TypeError):
    """An environment does not implement (or violates) the MDGPS environment protocol."""


@runtime_checkable
class MDGPSEnv(Protocol):
    """Static description of the protocol (see the module docstring)."""

    n_conditions: int

    def snapshot(self) -> Any: ...

    def cost(self, X: np.ndarray, U: np.ndarray) -> CostDerivatives: ...


def check_env_protocol(env: gym.Env) -> MDGPSEnv:
    """Return ``env.unwrapped`` if it offers the protocol, else raise :class:`ProtocolError`
    naming every missing member."""
    raw = env.unwrapped
    name = type(raw).__name__
    missing = []
    if not hasattr(raw, "n_conditions"):
        missing.append("n_conditions (int attribute: number of initial conditions)")
    if not callable(getattr(raw, "snapshot", None)):
        missing.append("snapshot() -> object (restored with reset(options={'snapshot': s}))")
    if not callable(getattr(raw, "cost", None)):
        missing.append("cost(X, U) -> (l, lx, lu, lxx, luu, lux)")
    if missing:
        raise ProtocolError(
            f"{name} does not implement the MDGPS environment protocol; missing: "
            + "; ".join(missing)
            + ". See sb3_mdgps.mdgps.protocol."
        )
    n = raw.n_conditions
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ProtocolError(f"{name}.n_conditions must be a positive int, got {n!r}")
    return raw


def state_from_info(info: dict[str, Any], env_name: str) -> np.ndarray:
    """The full state of ``info``, with a clear error if the environment does not provide it."""
    if "state" not in info:
        raise ProtocolError(
            f"{env_name} did not put the full state in info['state'] (info keys: "
            f"{sorted(info)}); the MDGPS protocol needs it from reset() and every step()"
        )
    x = np.asarray(info["state"], dtype=np.float64)
    if x.ndim != 1:
        raise ProtocolError(f"{env_name}: info['state'] must be 1-D, got shape {x.shape}")
    return x


def check_cost_output(out: Any, T: int, dX: int, dU: int, env_name: str) -> CostDerivatives:
    """Validate the shapes of ``cost(X, U)``'s six outputs, naming the first wrong one."""
    names = ("l", "lx", "lu", "lxx", "luu", "lux")
    shapes = ((T,), (T, dX), (T, dU), (T, dX, dX), (T, dU, dU), (T, dU, dX))
    if not isinstance(out, (tuple, list)) or len(out) != 6:
        raise ProtocolError(f"{env_name}.cost must return 6 arrays {names}, got {type(out)}")
    arrays = tuple(np.asarray(a, dtype=np.float64) for a in out)
    for name, a, shape in zip(names, arrays, shapes, strict=True):
        if a.shape != shape:
            raise ProtocolError(
                f"{env_name}.cost returned {name} of shape {a.shape}, expected {shape}"
            )
        if not np.all(np.isfinite(a)):
            raise ProtocolError(f"{env_name}.cost returned non-finite values in {name}")
    return arrays  # type: ignore[return-value]


def describe_env(env: gym.Env, seed: int | None) -> tuple[int, int]:
    """(n_conditions, size of the full state) of a protocol-checked env, reset once to
    condition 0 with ``seed`` (a task MDGPS runs on each of its envs)."""
    raw = check_env_protocol(env)
    _, info = env.reset(seed=seed, options={"condition": 0})
    return int(raw.n_conditions), len(state_from_info(info, type(raw).__name__))

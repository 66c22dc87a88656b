"""Which ring face SUPERball rests on, read from the 96-D state."""

from __future__ import annotations

import numpy as np

from envs.superball.geometry import N_NODES, RING_FACES
from envs.superball.state import NODE_POS, STATE_DIM
from sb3_mdgps.agents.base import AgentState, batch_observation, episode_starts

#: (6, 3) node indices of the ring faces, in :data:`geometry.RING_FACES` (rolling) order.
RING_FACE_NODES: np.ndarray = np.array([nodes for nodes, _ in RING_FACES], dtype=np.int64)
#: (6,) the motor whose cable is each ring face's one actuated edge.
RING_FACE_MOTORS: np.ndarray = np.array([motor for _, motor in RING_FACES], dtype=np.int64)


def ground_ring_face(states: np.ndarray) -> np.ndarray:
    """Index into ``RING_FACES`` of the ring face lowest in the world, for states (..., 96).

    The face whose three nodes have the lowest mean height is the ground face; positions in
    the state are centred on the centre of mass, which does not change which nodes are low.
    """
    x = np.asarray(states, dtype=np.float64)
    if x.shape[-1] != STATE_DIM:
        raise ValueError(f"expected {STATE_DIM}-D states, got shape {x.shape}")
    z = x[..., NODE_POS].reshape(*x.shape[:-1], N_NODES, 3)[..., 2]
    return z[..., RING_FACE_NODES].mean(axis=-1).argmin(axis=-1)


def ring_progress(faces: np.ndarray, dt: float) -> tuple[int, float]:
    """Forward flops and the longest wait for one, from ground faces sampled every ``dt`` s.

    A flop is a change to the next face of the ring (k -> k + 1 mod 6); changes back and
    forth (rocking on an edge) do not count. The longest wait runs from the start, between
    flops, and from the last flop to the end.
    """
    f = np.asarray(faces, dtype=np.int64)
    if f.ndim != 1 or f.size < 1:
        raise ValueError(f"faces must be a non-empty 1-D sequence, got shape {f.shape}")
    n_faces = len(RING_FACES)
    times, current = [0.0], int(f[0])
    for i, face in enumerate(f[1:], start=1):
        if face == (current + 1) % n_faces:
            times.append(i * dt)
            current = int(face)
        elif face != current and (current - face) % n_faces != 1:
            current = int(face)  # skipped or jumped (not a flop); follow the robot
    times.append((f.size - 1) * dt)
    return len(times) - 2, float(np.diff(times).max())


def face_clock(
    observation: np.ndarray, state: AgentState, episode_start: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, bool]:
    """The clock of an open-loop agent that plays a timetable from its episode's start face.

    Returns ``(face, step, single)``: per env the ring face its episode started on (read from
    the 96-D state observation at the episode's first step) and the control steps since then,
    carried in SB3's recurrent ``state`` as ``(face, step)``; ``single`` is whether the
    observation was unbatched.
    """
    obs, single = batch_observation(observation, STATE_DIM)
    n = obs.shape[0]
    starts = episode_starts(episode_start, n, state)
    if state is None:
        face, step = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    else:
        face, step = state[0].copy(), state[1] + 1
    face[starts] = ground_ring_face(obs[starts])
    step[starts] = 0
    return face, step, single

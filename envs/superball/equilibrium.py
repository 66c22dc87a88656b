"""Rest configurations of SUPERball on its ring faces, and their placement on a terrain.

The paper's six initial states (Section V.B) are the robot at rest on its six ring faces.
:func:`envs.superball.robot.settled_configuration` finds each by simulation (and caches it);
this module holds what a found rest is, :class:`Equilibrium`, stored in a canonical frame:
centre of mass above the origin, ground at z = 0, and the yaw that makes the natural rolling
direction +x; and :func:`place_configuration`, which puts it down on a terrain.

Rolling direction: the ring faces circle the axis through the centroids of the two fully
actuated faces; the robot rolls about it, so the net motion is horizontal and normal to that
axis, towards the next ring face (geometry.RING_FACES order).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from envs.superball import geometry as g


@dataclass(frozen=True)
class Equilibrium:
    """A settled configuration in the canonical frame (see module docstring)."""

    face: int
    motor_angles: tuple[float, ...]  # rad
    nodes: np.ndarray  # (12, 3) m, canonical frame
    centres: np.ndarray  # (6, 3) m, rod centres, canonical frame
    quats: np.ndarray  # (6, 4) rod orientations (x, y, z, w), canonical frame: with the
    # cables on the rod surface a rod's spin about its axis matters, and nodes do not hold it
    tensions: np.ndarray  # (24,) N at rest, actuated first
    kinetic_energy: float  # J left at the end of settling


def rotation_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotation matrix taking unit vector u onto unit vector v (Rodrigues)."""
    axis = np.cross(u, v)
    s, c = np.linalg.norm(axis), float(u @ v)
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.cross(u, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(u, [0.0, 1.0, 0.0])
        perp /= np.linalg.norm(perp)
        return 2.0 * np.outer(perp, perp) - np.eye(3)
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * kx + (1.0 - c) * kx @ kx


def move_poses(centres: np.ndarray, quats: np.ndarray, rot: np.ndarray,
               shift) -> tuple[np.ndarray, np.ndarray]:
    """Rod poses moved rigidly: rotated by ``rot`` (3, 3) about the origin, then shifted."""
    turned = (Rotation.from_matrix(rot) * Rotation.from_quat(quats)).as_quat()
    return centres @ rot.T + np.asarray(shift, dtype=np.float64), turned


def yaw_rotation(angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) about +z by ``angle`` rad."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rolling_direction(nodes: np.ndarray, face: int) -> np.ndarray:
    """Horizontal unit vector (3,) of the natural rolling direction from ring face ``face``."""
    full0, full1 = (nodes[list(f)].mean(axis=0) for f in g.FULLY_ACTUATED_FACES)
    axis = full1 - full0
    heading = np.cross([0.0, 0.0, 1.0], axis)
    heading /= np.linalg.norm(heading)
    here = nodes[list(g.RING_FACES[face][0])].mean(axis=0)
    ahead = nodes[list(g.RING_FACES[(face + 1) % len(g.RING_FACES)][0])].mean(axis=0)
    return heading if heading @ (ahead - here) > 0 else -heading


def place_configuration(eq: Equilibrium, world, xy: tuple[float, float]
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Rod centres (6, 3) and orientations (6, 4) of ``eq`` moved to ground point ``xy`` of
    ``world``'s terrain.

    The configuration is tilted so its ground face lies in the plane through the terrain under
    its three face nodes, then moved vertically so those nodes keep their settled clearance
    (exact on planes; on hills a close start that settles within a few physics steps).
    """
    x, y = float(xy[0]), float(xy[1])
    if not (np.isfinite(x) and np.isfinite(y)):
        raise ValueError(f"xy must be finite, got {xy!r}")
    if not world.on_terrain(x, y, margin=2.0):  # 2 m: more than the robot's radius
        raise ValueError(
            f"xy {xy!r} is off the {world.terrain} terrain, which spans {world.terrain_extent} m"
        )
    face_nodes = list(g.RING_FACES[eq.face][0])
    canon = np.array(eq.nodes)
    clearance = canon[face_nodes, 2]
    ground0 = [x, y, world.ground_height(x, y)]
    if world.terrain == "flat":
        return move_poses(eq.centres, eq.quats, np.eye(3), ground0)
    nodes = canon + ground0
    rot, shift = np.eye(3), np.asarray(ground0)
    for _ in range(3):  # the tilt moves the face nodes' xy a little: iterate to a fixed point
        pts = nodes[face_nodes].copy()
        pts[:, 2] = [world.ground_height(px, py) for px, py in pts[:, :2]]
        normal = np.cross(pts[1] - pts[0], pts[2] - pts[0])
        normal *= np.sign(normal[2]) / np.linalg.norm(normal)
        rot = rotation_between(np.array([0.0, 0.0, 1.0]), normal)
        shift = np.array([x, y, world.ground_height(x, y)])
        nodes = canon @ rot.T + shift
        ground = np.array([world.ground_height(px, py) for px, py in nodes[face_nodes, :2]])
        # keep the settled clearance along the normal (vertical gap = normal gap / n_z)
        lift = np.mean(clearance / normal[2] - (nodes[face_nodes, 2] - ground))
        nodes[:, 2] += lift
        shift[2] += lift
    return move_poses(eq.centres, eq.quats, rot, shift)

"""The PyBullet world SUPERball robots live in: one client, a terrain, gravity, the step.

Terrains (paper, Section V.B, Table I): ``flat``; ``hilly`` with 0.1 m hills; ``uphill`` /
``downhill``, planes sloped by 0.1 rad along +x (the heading).  Several robots can share one
world: :meth:`World.step` applies every robot's motor update and cable forces, then advances
PyBullet once.

The hills and the slopes are triangle heightfields, ``flat`` is Bullet's static plane.  The
rods' collision shape (robot.py) carries its end caps as spheres: with the bare capsule a rod
rolling on its side gained energy and sank into the plane (at a 10 ms step), and on the slopes
a rod end fell through after ~6 s of the gait.  A planar slope is triangulated exactly at any
cell size; we use the hills' 0.2 m grid, since capsule contacts on much larger triangles lose
accuracy (with 1 m cells a rod end sank ~7 cm under the gait uphill).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import pybullet as pb

TERRAINS = ("flat", "hilly", "uphill", "downhill")

STANDARD_GRAVITY = 9.81  # m/s^2 (NTRT uses 9.81)
#: Physics step (s).  The cable damping is implicit (robot.py), so the springs alone would allow
#: omega_max dt < 2 with omega_max ~ 123 rad/s, i.e. dt < 16 ms.  The contacts set the limit:
#: at 10 ms a learned gait that rolls fast, its rods spinning on their end caps at 30-50
#: rad/s, drove an end cap 17 cm into the ground and the robot apart (9 of 20 evaluation
#: trials; tensions ~10 kN); at 7.5 ms and 5 ms none of 50 did.  5 ms keeps a 1.5x margin.
#: tests/envs/test_physics.py replays that gait's commands, checks that a resting robot stays
#: at rest and that halving the step moves a fixed cable sequence's result by < 5 %.
DEFAULT_PHYSICS_DT = 0.005
MAX_PHYSICS_DT = 0.015  # s, just under the springs' explicit limit (16 ms; contacts: see above)
HILL_HEIGHT = 0.1  # m, peak to trough (paper, Table I "hilly": 0.1 m hills)
HILL_WAVELENGTH = 2.0  # m, about one robot diameter (our choice; the paper gives none)
#: m, heightfield cell size of the hills and slopes (10 cells a hill wavelength: facets within
#: 3 mm; slopes are exact at any size, but capsule contacts need cells near the rod's size)
TERRAIN_GRID = 0.2
#: m, x_min, x_max, y_min, y_max of the heightfield terrains (hills, slopes).  The paper's
#: fastest policy averages 0.55 m/s (downhill), 33 m in 60 s; a learned policy rolled 21 m
#: sideways down a slope and off the old +-20 m.  A robot that still leaves the terrain ends
#: its episode as truncated (env.py).  (Building the grid costs ~1 s per world.)
TERRAIN_EXTENT = (-30.0, 70.0, -35.0, 35.0)
SLOPE = 0.1  # rad (paper, Table I "uphill"/"downhill": 0.1 rad slopes)
SOLVER_ITERATIONS = 50  # PyBullet's default; contacts only (the cables are explicit forces)


class Body(Protocol):
    """What a :class:`World` asks of a robot it drives.

    ``envs.superball.robot.SuperBallRobot`` is one.  The world knows its robots only through
    this protocol, so the robot module builds on this one and not the other way round.
    """

    world: World

    def pre_step(self, dt: float) -> None:
        """Apply the motors' update and the cable forces of one physics step of ``dt`` s."""

    def drop_contacts(self) -> None:
        """Forget the robot's PyBullet contacts (before a state is restored)."""

    def get_internal_state(self) -> dict[str, Any]:
        """The robot's own state beside PyBullet's (motors, tension records)."""

    def set_internal_state(self, s: dict[str, Any]) -> None:
        """Inverse of :meth:`get_internal_state`."""


@dataclass(frozen=True)
class _Heightfield:
    """A regular grid of heights and the triangles Bullet builds from it."""

    x0: float
    y0: float
    cell: float
    heights: np.ndarray  # (ny, nx), heights[j, i] at (x0 + i cell, y0 + j cell)

    def height(self, x: float, y: float) -> float:
        """Exact height of Bullet's triangulation: each cell is split along the diagonal from
        (i+1, j) to (i, j+1) (btHeightfieldTerrainShape's default)."""
        ny, nx = self.heights.shape
        u = min(max((x - self.x0) / self.cell, 0.0), nx - 1.000001)
        v = min(max((y - self.y0) / self.cell, 0.0), ny - 1.000001)
        i, j = int(u), int(v)
        fu, fv = u - i, v - j
        h = self.heights
        if fu + fv <= 1.0:
            return float(h[j, i] + fu * (h[j, i + 1] - h[j, i]) + fv * (h[j + 1, i] - h[j, i]))
        return float(
            h[j + 1, i + 1]
            + (1.0 - fu) * (h[j + 1, i] - h[j + 1, i + 1])
            + (1.0 - fv) * (h[j, i + 1] - h[j + 1, i + 1])
        )


def hill_height(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Smooth hills, 0 to HILL_HEIGHT m, 0 at the origin: ``H/2 (1 - cos kx cos ky)``."""
    k = 2.0 * math.pi / HILL_WAVELENGTH
    return 0.5 * HILL_HEIGHT * (1.0 - np.cos(k * x) * np.cos(k * y))


class World:
    """One PyBullet client holding a terrain and any number of robots.

    Parameters
    ----------
    terrain: ``"flat"``, ``"hilly"``, ``"uphill"`` or ``"downhill"``.
    gravity_scale: multiple of standard gravity (Table I uses 0.1, 0.5, 2).
    physics_dt: physics step in s (default :data:`DEFAULT_PHYSICS_DT`, at most
        :data:`MAX_PHYSICS_DT`).
    gui: open PyBullet's GUI instead of a headless (DIRECT) client.
    """

    def __init__(
        self,
        terrain: str = "flat",
        gravity_scale: float = 1.0,
        physics_dt: float = DEFAULT_PHYSICS_DT,
        gui: bool = False,
    ) -> None:
        if terrain not in TERRAINS:
            raise ValueError(f"terrain must be one of {TERRAINS}, got {terrain!r}")
        if not (np.isfinite(gravity_scale) and gravity_scale >= 0.0):
            raise ValueError(f"gravity_scale must be finite and >= 0, got {gravity_scale!r}")
        if not (np.isfinite(physics_dt) and 0.0 < physics_dt <= MAX_PHYSICS_DT):
            raise ValueError(
                f"physics_dt must be in (0, {MAX_PHYSICS_DT}] s (stiff cables), got {physics_dt!r}"
            )
        self.terrain = terrain
        self.gravity_scale = float(gravity_scale)
        self.physics_dt = float(physics_dt)
        self.gui = bool(gui)
        self.time = 0.0
        #: Changes whenever the World changes PyBullet's state (each step, each restore):
        #: robots keep a rod read while it is unchanged.
        self.state_version = 0
        self.robots: list[Body] = []
        self._heightfield: _Heightfield | None = None
        self._slope = {"uphill": SLOPE, "downhill": -SLOPE}.get(terrain, 0.0)
        self.client = pb.connect(pb.GUI if gui else pb.DIRECT)
        c = self.client
        pb.setPhysicsEngineParameter(
            fixedTimeStep=self.physics_dt, numSolverIterations=SOLVER_ITERATIONS,
            deterministicOverlappingPairs=1, physicsClientId=c,
        )
        pb.setGravity(*self.gravity.tolist(), physicsClientId=c)
        self.ground_id = self._create_terrain()

    # ------------------------------------------------------------------ terrain
    @property
    def gravity(self) -> np.ndarray:
        """Gravity vector (3,) m/s^2, world frame (z up)."""
        return np.array([0.0, 0.0, -STANDARD_GRAVITY * self.gravity_scale])

    def _create_terrain(self) -> int:
        c = self.client
        if self.terrain == "flat":
            shape = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
            body = pb.createMultiBody(0, shape, physicsClientId=c)
        else:
            x0, x1, y0, y1 = TERRAIN_EXTENT
            nx = int(round((x1 - x0) / TERRAIN_GRID)) + 1
            ny = int(round((y1 - y0) / TERRAIN_GRID)) + 1
            xs, ys = x0 + TERRAIN_GRID * np.arange(nx), y0 + TERRAIN_GRID * np.arange(ny)
            if self.terrain == "hilly":
                heights = hill_height(xs[None, :], ys[:, None])
            else:
                heights = np.repeat(math.tan(self._slope) * xs[None, :], ny, axis=0)
            self._heightfield = _Heightfield(x0, y0, TERRAIN_GRID, heights)
            shape = pb.createCollisionShape(
                pb.GEOM_HEIGHTFIELD, meshScale=[TERRAIN_GRID, TERRAIN_GRID, 1.0],
                heightfieldData=heights.ravel().tolist(), numHeightfieldRows=nx,
                numHeightfieldColumns=ny, physicsClientId=c,
            )
            # Bullet centres the grid on its AABB: shift it back to world coordinates.
            centre = [0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * (heights.min() + heights.max())]
            body = pb.createMultiBody(0, shape, basePosition=centre, physicsClientId=c)
        pb.changeDynamics(
            body, -1, lateralFriction=self._ground_friction(), rollingFriction=0.0,
            spinningFriction=0.0, restitution=0.0, physicsClientId=c,
        )
        return body

    @staticmethod
    def _ground_friction() -> float:
        """Bullet multiplies the two bodies' friction coefficients; pick the ground's so
        that rod-ground contacts get NTRT's effective 0.5 (with NTRT's rod friction)."""
        from envs.superball.params import NORMAL

        return NORMAL.ground_friction / NORMAL.rod_friction

    @property
    def terrain_extent(self) -> tuple[float, float, float, float] | None:
        """(x_min, x_max, y_min, y_max) m of a bounded terrain (hills, slopes); None if
        unbounded (flat)."""
        return TERRAIN_EXTENT if self._heightfield is not None else None

    def on_terrain(self, x: float, y: float, margin: float = 0.0) -> bool:
        """Whether world point (x, y) lies over the terrain, ``margin`` m inside its edge
        (always True on the unbounded flat plane)."""
        extent = self.terrain_extent
        if extent is None:
            return True
        return bool(
            extent[0] + margin <= x <= extent[1] - margin
            and extent[2] + margin <= y <= extent[3] - margin
        )

    def ground_height(self, x: float, y: float) -> float:
        """Terrain height (m) at world (x, y)."""
        if self.terrain == "hilly":
            return self._heightfield.height(float(x), float(y))
        # flat or a slope: the triangulation of a plane is the plane (exact off the grid too)
        return math.tan(self._slope) * float(x)

    def ground_normal(self, x: float, y: float) -> np.ndarray:
        """Unit upward normal (3,) of the terrain at (x, y) (smooth hills: analytic)."""
        if self.terrain == "hilly":
            k = 2.0 * math.pi / HILL_WAVELENGTH
            a = 0.5 * HILL_HEIGHT * k
            gx = a * math.sin(k * x) * math.cos(k * y)
            gy = a * math.cos(k * x) * math.sin(k * y)
        else:
            gx, gy = math.tan(self._slope), 0.0
        n = np.array([-gx, -gy, 1.0])
        return n / np.linalg.norm(n)

    # ------------------------------------------------------------------ robots and stepping
    def add_robot(self, robot: Body) -> None:
        """Register ``robot`` so that :meth:`step` drives it (idempotent)."""
        if robot.world is not self:
            raise ValueError("robot was built in another World")
        if not any(r is robot for r in self.robots):
            self.robots.append(robot)

    def step(self) -> None:
        """One physics step: every robot's motors and cable forces, then PyBullet."""
        dt = self.physics_dt
        for robot in self.robots:
            robot.pre_step(dt)
        pb.stepSimulation(physicsClientId=self.client)
        self.state_version += 1
        self.time += dt

    def step_for(self, seconds: float) -> int:
        """Step for ``seconds`` (rounded to whole physics steps); returns the step count."""
        if not (np.isfinite(seconds) and seconds >= 0.0):
            raise ValueError(f"seconds must be finite and >= 0, got {seconds!r}")
        n = int(round(seconds / self.physics_dt))
        # step() unrolled, with its lookups hoisted: this loop is the simulation's hot path
        dt, client, step = self.physics_dt, self.client, pb.stepSimulation
        pre_steps = [robot.pre_step for robot in self.robots]
        for _ in range(n):
            for pre_step in pre_steps:
                pre_step(dt)
            step(physicsClientId=client)
            self.state_version += 1
            self.time += dt
        return n

    # ------------------------------------------------------------------ snapshots
    def save_state(self) -> tuple[int, float, list[dict[str, Any]]]:
        """Snapshot of the whole simulator (PyBullet state, time, every robot's motors).

        Each token holds a PyBullet in-memory state; free it with :meth:`discard_state`
        when no longer needed.
        """
        sid = pb.saveState(physicsClientId=self.client)
        token = (sid, self.time, [r.get_internal_state() for r in self.robots])
        # PyBullet restores every contact's warm start except those of the rods' compound
        # shapes on a heightfield (a hilly run differed by 1 cm within 2 s) and the contacts'
        # friction anchors: continue from the restored state here too, so that every
        # continuation is the same.  (So a run that takes a snapshot differs slightly, about
        # 3e-4 m, from one that does not: the anchors start afresh.)
        self.restore_state(token)
        return token

    def restore_state(self, token: tuple[int, float, list[dict[str, Any]]]) -> None:
        """Return bit-for-bit to a :meth:`save_state` snapshot of this world."""
        sid, t, robots = token
        if len(robots) != len(self.robots):
            raise ValueError(
                f"snapshot holds {len(robots)} robots but the world has {len(self.robots)}"
            )
        # restoreState brings back the saved contacts but keeps unsaved ones: drop them first
        for robot in self.robots:
            robot.drop_contacts()
        pb.restoreState(stateId=sid, physicsClientId=self.client)
        self.state_version += 1
        self.time = t
        for robot, s in zip(self.robots, robots, strict=True):
            robot.set_internal_state(s)

    def discard_state(self, token: tuple[int, float, list[dict[str, Any]]]) -> None:
        """Free the PyBullet memory of a snapshot (it can no longer be restored)."""
        pb.removeState(token[0], physicsClientId=self.client)

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        if self.client >= 0 and pb.isConnected(self.client):
            pb.disconnect(self.client)
        self.client = -1

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

"""Replace an unsafe commanded action by its nearest safe action under the L1 norm (Sec. IV.A).

With a :class:`~envs.superball.safety.check.TensionCheck`, a command whose static tensions are below
the limit passes through untouched and only an unsafe one is replaced by its nearest member
of the set; without one, every command is replaced by its nearest member.  Either way a
result projects onto itself (idempotence), and single and batched queries agree.

The paper looks the nearest safe setting up with FLANN's approximate search in about 200 us.
In 12 dimensions an exact k-d tree query costs milliseconds once the database holds a million
settings (it has to open most leaves), so :class:`SafeActionProjector` offers two searches:

* ``"exact"``: scikit-learn's :class:`~sklearn.neighbors.NearestNeighbors` (k-d tree, L1).
* ``"ivf"`` (default): an inverted-file index.  The set is partitioned into the cells of
  scikit-learn k-means centres; a query scans, under L1, the members of the ``n_probe`` cells
  whose centres are nearest to it.  A member of the set always finds itself (its own cell is
  the nearest), so projection is exact and idempotent on the set; elsewhere the answer is a
  safe action at most slightly farther than the exact nearest one (the benchmark measures how
  often and by how much).
"""

from __future__ import annotations

import numpy as np
from sklearn.cluster import MiniBatchKMeans
from sklearn.neighbors import NearestNeighbors

from envs.superball.geometry import N_ACTUATED
from envs.superball.safety.check import TensionCheck

#: Cells scanned per query by the inverted file.
DEFAULT_N_PROBE = 4
#: k-means is fitted on at most this many members per cell.
_KMEANS_SAMPLE_PER_CELL = 50


class SafeActionProjector:
    """Safe action nearest (L1) to a command: itself if it is safe, else a member of the set.

    Read-only after construction, so one projector can serve many envs.

    :param safe_actions: (N, 12) safe actions in [-1, 1].
    :param check: the tension check that lets safe commands through; ``None``: every command
        goes to its nearest member.
    :param method: ``"ivf"`` (approximate, fast) or ``"exact"``.
    :param n_cells: IVF: number of cells, default 2 sqrt(N).
    :param n_probe: IVF: cells scanned per query.
    :param seed: IVF: seed of the k-means partition.
    """

    def __init__(
        self,
        safe_actions: np.ndarray,
        *,
        check: TensionCheck | None = None,
        method: str = "ivf",
        n_cells: int | None = None,
        n_probe: int = DEFAULT_N_PROBE,
        seed: int = 0,
    ) -> None:
        points = np.asarray(safe_actions)
        if points.ndim != 2 or points.shape[1] != N_ACTUATED or points.shape[0] < 1:
            raise ValueError(f"safe_actions must have shape (N >= 1, 12), got {points.shape}")
        if not np.all(np.isfinite(points)):
            raise ValueError("safe_actions contain non-finite values")
        if method not in ("ivf", "exact"):
            raise ValueError(f"method must be 'ivf' or 'exact', got {method!r}")
        if (n_cells is not None and n_cells < 1) or n_probe < 1:
            raise ValueError(f"n_cells and n_probe must be >= 1, got {n_cells}, {n_probe}")
        if check is not None and not isinstance(check, TensionCheck):
            raise TypeError(f"check must be a TensionCheck or None, got {type(check).__name__}")
        self.method = method
        self.check = check
        self.points = np.ascontiguousarray(points, dtype=np.float32)
        if method == "exact":
            self._nn = NearestNeighbors(n_neighbors=1, algorithm="kd_tree", metric="manhattan")
            self._nn.fit(self.points)
        else:
            self._build_ivf(n_cells, n_probe, seed)
        for arr in vars(self).values():  # shared between envs: nothing may write to it
            if isinstance(arr, np.ndarray):
                arr.flags.writeable = False

    @property
    def size(self) -> int:
        return int(self.points.shape[0])

    # --- queries ------------------------------------------------------------------------
    def project(self, action: np.ndarray) -> tuple[np.ndarray, float]:
        """Safe action for ``action`` (12,) and the L1 distance moved (0 if it was safe)."""
        q = self._validate(action, batch=False)
        if self.check is not None and self.check.is_safe_one(q):
            return q.copy(), 0.0
        i, d = self._nearest(q)
        return self.points[i].astype(np.float64), d

    def project_batch(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Safe actions (B, 12) for ``actions`` (B, 12) and the L1 distances moved (B,);
        row by row the same answers as :meth:`project`."""
        q = self._validate(actions, batch=True)
        out, dist = q.copy(), np.zeros(q.shape[0])
        unsafe = np.arange(q.shape[0])
        if self.check is not None and q.shape[0]:
            unsafe = np.flatnonzero(~self.check.is_safe(q))
        if unsafe.size == 0:
            return out, dist
        if self.method == "exact":
            d, idx = self._nn.kneighbors(q[unsafe].astype(np.float32))
            out[unsafe], dist[unsafe] = self.points[idx[:, 0]], d[:, 0]
        else:
            for k in unsafe:
                i, dist[k] = self._ivf_query(q[k].astype(np.float32))
                out[k] = self.points[i]
        return out, dist

    # --- internals ----------------------------------------------------------------------
    def _nearest(self, q: np.ndarray) -> tuple[int, float]:
        if self.method == "exact":
            dist, idx = self._nn.kneighbors(q[None].astype(np.float32))
            return int(idx[0, 0]), float(dist[0, 0])
        return self._ivf_query(q.astype(np.float32))

    def _validate(self, x: np.ndarray, batch: bool) -> np.ndarray:
        a = np.asarray(x, dtype=np.float64)
        if not batch and a.shape == (N_ACTUATED,) and np.all(np.abs(a) <= 1.0):
            return a  # the common case in one comparison (NaN and inf fail it too)
        want = "(B, 12)" if batch else "(12,)"
        if (batch and (a.ndim != 2 or a.shape[1] != N_ACTUATED)) or (
                not batch and a.shape != (N_ACTUATED,)):
            raise ValueError(f"action must have shape {want}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action contains non-finite values: {a}")
        if np.any(np.abs(a) > 1.0):
            raise ValueError(f"action must lie in [-1, 1], got extremes {a.min():g}, {a.max():g}")
        return a

    def _build_ivf(self, n_cells: int | None, n_probe: int, seed: int) -> None:
        if n_cells is None:
            # ~2 sqrt(N) cells: scanning n_probe cells then costs about as much as ranking the
            # centres (measured fastest at 1M entries, benchmarks/bench_safety.py).
            n_cells = max(1, round(2.0 * np.sqrt(self.size)))
        n_cells = min(n_cells, self.size)
        # Centres from a subsample (k-means cost grows with N x cells); members are then filed
        # under their nearest centre.  Queries rank centres the same way, so a member's own
        # cell is always the first one scanned.
        rng = np.random.default_rng(seed)
        sub = self.points
        if self.size > _KMEANS_SAMPLE_PER_CELL * n_cells:
            sub = self.points[rng.choice(self.size, _KMEANS_SAMPLE_PER_CELL * n_cells,
                                         replace=False)]
        km = MiniBatchKMeans(n_clusters=n_cells, random_state=seed, n_init=1,
                             batch_size=4096, max_iter=10)
        km.fit(sub)
        assign = km.predict(self.points)
        order = np.argsort(assign, kind="stable")
        counts = np.bincount(assign, minlength=n_cells)
        self._centres = km.cluster_centers_.astype(np.float32)
        self._centre_sq = np.einsum("cx,cx->c", self._centres, self._centres)
        self._order = order
        self._cell_points = self.points[order]
        self._offsets = np.concatenate([[0], np.cumsum(counts)])
        self.n_probe = min(n_probe, n_cells)

    def _ivf_query(self, q: np.ndarray) -> tuple[int, float]:
        # Squared L2 to each centre, up to the constant |q|^2 (k-means cells are L2 cells).
        dc = self._centre_sq - 2.0 * (self._centres @ q)
        if self.n_probe < dc.size:
            cells = np.argpartition(dc, self.n_probe - 1)[: self.n_probe]
        else:
            cells = np.arange(dc.size)
        best_i, best_d = -1, np.inf
        for cell in cells:
            lo, hi = self._offsets[cell], self._offsets[cell + 1]
            if hi == lo:
                continue
            d = np.abs(self._cell_points[lo:hi] - q).sum(axis=1)
            j = int(d.argmin())
            if d[j] < best_d:
                best_i, best_d = lo + j, float(d[j])
        return int(self._order[best_i]), best_d

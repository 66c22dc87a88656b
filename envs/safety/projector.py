"""Replace a commanded action by its nearest safe action under the L1 norm (Section IV.A).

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

#: Cells scanned per query by the inverted file.
DEFAULT_N_PROBE = 4
#: k-means is fitted on at most this many members per cell.
_KMEANS_SAMPLE_PER_CELL = 50


class SafeActionProjector:
    """Nearest safe action (L1) in a fixed set of safe actions.

    :param safe_actions: (N, 12) safe actions in [-1, 1].
    :param method: ``"ivf"`` (approximate, fast) or ``"exact"``.
    :param n_cells: IVF: number of cells, default 2 sqrt(N).
    :param n_probe: IVF: cells scanned per query.
    :param seed: IVF: seed of the k-means partition.
    """

    def __init__(
        self,
        safe_actions: np.ndarray,
        *,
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
        self.method = method
        self.points = np.ascontiguousarray(points, dtype=np.float32)
        if method == "exact":
            self._nn = NearestNeighbors(n_neighbors=1, algorithm="kd_tree", metric="manhattan")
            self._nn.fit(self.points)
        else:
            self._build_ivf(n_cells, n_probe, seed)

    @property
    def size(self) -> int:
        return int(self.points.shape[0])

    # --- queries ------------------------------------------------------------------------
    def project(self, action: np.ndarray) -> tuple[np.ndarray, float]:
        """Nearest safe action to ``action`` (12,) and the L1 distance moved."""
        q = self._check(action, batch=False)
        if self.method == "exact":
            dist, idx = self._nn.kneighbors(q[None].astype(np.float32))
            return self.points[idx[0, 0]].astype(np.float64), float(dist[0, 0])
        i, d = self._ivf_query(q.astype(np.float32))
        return self.points[i].astype(np.float64), d

    def project_batch(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest safe actions (B, 12) to ``actions`` (B, 12) and the L1 distances (B,)."""
        q = self._check(actions, batch=True).astype(np.float32)
        if self.method == "exact":
            dist, idx = self._nn.kneighbors(q)
            return self.points[idx[:, 0]].astype(np.float64), dist[:, 0].astype(np.float64)
        out = np.empty(q.shape[0], dtype=np.int64)
        dist = np.empty(q.shape[0])
        for k, row in enumerate(q):
            out[k], dist[k] = self._ivf_query(row)
        return self.points[out].astype(np.float64), dist

    # --- internals ----------------------------------------------------------------------
    def _check(self, x: np.ndarray, batch: bool) -> np.ndarray:
        a = np.asarray(x, dtype=np.float64)
        want = "(B, 12)" if batch else "(12,)"
        if (batch and (a.ndim != 2 or a.shape[1] != N_ACTUATED)) or (
                not batch and a.shape != (N_ACTUATED,)):
            raise ValueError(f"action must have shape {want}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action contains non-finite values: {a}")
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

"""The formation: robots, undirected edges, oriented triplets and their parameters, validated.

Robots are indexed 0..N-1 in code; labels (1-based by default, as in the paper's figures) are
used in every message, table and figure a person reads.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from formation.errors import GraphError, replace_fields

__all__ = ["Formation"]


def _per_item(name: str, value, count: int, *, positive: bool, allow_zero: bool = False):
    arr = np.asarray(value, dtype=float)
    if arr.ndim > 1 or (arr.ndim == 1 and arr.size != count):
        raise GraphError(
            f"{name} has {arr.size} values for {count} items; give one number or one per item"
        )
    arr = np.broadcast_to(arr, (count,)).copy()
    if not np.all(np.isfinite(arr)):
        raise GraphError(f"{name} must be finite, got {value!r}")
    if positive and np.any(arr < 0 if allow_zero else arr <= 0):
        bound = ">= 0" if allow_zero else "> 0"
        raise GraphError(f"{name} must be {bound}, got {value!r}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Formation:
    """A formation graph with the parameters of the paper's Eq. 8-16.

    Parameters
    ----------
    n_robots : int
        Number of robots N (>= 3).
    edges : sequence of (i, j)
        Undirected edges, 0-based robot indices, no self or duplicate edges.
    triplets : sequence of (i, j, k)
        Oriented triangles; their three edges must be in ``edges``. The orientation fixes the
        sign of the signed area S_ijk (Eq. 11): positive counter-clockwise.
    k : float or sequence
        Edge parameter k_ij of Eq. 8 per edge (> 0), m.
    s_star : float or sequence
        Desired signed area S*_ijk per triplet, m^2.
    delta : float
        Safety distance delta of Eq. 8 (>= 0), m.
    alpha : float or sequence
        Inter-robot influence alpha_ij per edge (> 0).
    k_t : float or sequence
        Area gain K_T per triplet (>= 0; 0 switches the area term off).
    labels : sequence of str, optional
        Names used in messages and figures; default "1".."N".
    """

    n_robots: int
    edges: Sequence[tuple[int, int]]
    triplets: Sequence[tuple[int, int, int]]
    k: float | Sequence[float]
    s_star: float | Sequence[float]
    delta: float
    alpha: float | Sequence[float] = 1.0
    k_t: float | Sequence[float] = 1.0
    labels: Sequence[str] | None = None
    _adjacency: dict = field(init=False, repr=False)
    _edge_array: np.ndarray = field(init=False, repr=False)
    _triplet_array: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        n = self.n_robots
        if not isinstance(n, int | np.integer) or n < 3:
            raise GraphError(
                f"n_robots must be an integer >= 3 (a triplet needs three robots), got {n!r}"
            )
        set_ = object.__setattr__
        set_(self, "labels", tuple(self.labels or (str(i + 1) for i in range(n))))
        if len(self.labels) != n:
            raise GraphError(f"labels has {len(self.labels)} names for {n} robots")
        set_(self, "edges", self._check_edges(self.edges))
        set_(self, "triplets", self._check_triplets(self.triplets))
        ne, nt = len(self.edges), len(self.triplets)
        set_(self, "k", _per_item("k", self.k, ne, positive=True))
        set_(self, "alpha", _per_item("alpha", self.alpha, ne, positive=True))
        set_(self, "k_t", _per_item("k_t", self.k_t, nt, positive=True, allow_zero=True))
        set_(self, "s_star", _per_item("s_star", self.s_star, nt, positive=False))
        if not (np.isfinite(self.delta) and self.delta >= 0):
            raise GraphError(f"delta must be a finite safety distance >= 0 m, got {self.delta!r}")
        set_(self, "delta", float(self.delta))
        self._check_coverage_and_connectivity()
        # index arrays built once: the law gathers and scatters with them at every evaluation
        for name, items, width in (
            ("_edge_array", self.edges, 2),
            ("_triplet_array", self.triplets, 3),
        ):
            arr = np.asarray(items, dtype=np.intp).reshape(-1, width)
            arr.setflags(write=False)
            set_(self, name, arr)

    # --- validation ---------------------------------------------------------------------------
    def _name(self, i: int) -> str:
        return self.labels[i]

    def _check_edges(self, edges) -> tuple[tuple[int, int], ...]:
        seen: dict[frozenset, tuple[int, int]] = {}
        out = []
        for edge in edges:
            if len(edge) != 2:
                raise GraphError(f"edge {edge!r} must be a pair (i, j) of robot indices")
            i, j = (int(v) for v in edge)
            for v in (i, j):
                if not 0 <= v < self.n_robots:
                    raise GraphError(
                        f"edge {edge!r} names robot index {v}, outside "
                        f"0..{self.n_robots - 1} (indices are 0-based)"
                    )
            if i == j:
                raise GraphError(f"edge {edge!r} joins robot {self._name(i)} to itself; remove it")
            key = frozenset((i, j))
            if key in seen:
                raise GraphError(
                    f"edge {edge!r} duplicates edge {seen[key]!r} (edges are "
                    "undirected); list each pair once"
                )
            seen[key] = (i, j)
            out.append((i, j))
        object.__setattr__(self, "_adjacency", seen)
        return tuple(out)

    def _check_triplets(self, triplets) -> tuple[tuple[int, int, int], ...]:
        if len(triplets) == 0:
            raise GraphError("a formation needs at least one triplet (i, j, k)")
        seen: dict[frozenset, tuple] = {}
        out = []
        for tri in triplets:
            if len(tri) != 3:
                raise GraphError(f"triplet {tri!r} must have three robot indices")
            t = tuple(int(v) for v in tri)
            if len(set(t)) != 3 or not all(0 <= v < self.n_robots for v in t):
                raise GraphError(
                    f"triplet {tri!r} needs three distinct robot indices in 0..{self.n_robots - 1}"
                )
            for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
                if frozenset((a, b)) not in self._adjacency:
                    raise GraphError(
                        f"triplet {tri!r} uses edge ({a}, {b}) between robots {self._name(a)} "
                        f"and {self._name(b)}, which is not in edges; add the edge or drop "
                        "the triplet"
                    )
            key = frozenset(t)
            if key in seen:
                raise GraphError(
                    f"triplet {tri!r} is the same triangle as {seen[key]!r}; "
                    "list each triangle once (its orientation sets the sign)"
                )
            seen[key] = tri
            out.append(t)
        return tuple(out)

    def _check_coverage_and_connectivity(self):
        covered = {v for t in self.triplets for v in t}
        missing = [self._name(i) for i in range(self.n_robots) if i not in covered]
        if missing:
            raise GraphError(
                f"robots {', '.join(missing)} are in no triplet; every robot "
                "must belong to at least one triangle (paper, Sec. 3)"
            )
        neighbours: list[list[int]] = [[] for _ in range(self.n_robots)]
        for i, j in self.edges:
            neighbours[i].append(j)
            neighbours[j].append(i)
        reached, frontier = {0}, [0]
        while frontier:
            for b in neighbours[frontier.pop()]:
                if b not in reached:
                    reached.add(b)
                    frontier.append(b)
        if len(reached) != self.n_robots:
            cut = [self._name(i) for i in range(self.n_robots) if i not in reached]
            raise GraphError(
                f"the graph is not connected: robots {', '.join(cut)} cannot "
                f"be reached from robot {self._name(0)}; add edges"
            )

    # --- convenient views ---------------------------------------------------------------------
    @property
    def edge_array(self) -> np.ndarray:
        """(E, 2) read-only int array of edge end points, 0-based."""
        return self._edge_array

    @property
    def triplet_array(self) -> np.ndarray:
        """(Tr, 3) read-only int array of triplet vertices, 0-based."""
        return self._triplet_array

    @property
    def edge_index(self) -> tuple[np.ndarray, np.ndarray]:
        """Arrays (i, j) of edge end points."""
        e = self._edge_array
        return e[:, 0], e[:, 1]

    @property
    def triplet_index(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Arrays (i, j, k) of triplet vertices."""
        t = self._triplet_array
        return t[:, 0], t[:, 1], t[:, 2]

    def edge_names(self) -> list[str]:
        """Edge names "i-j" with robot labels.

        Returns
        -------
        list of str
            E.g. ``["1-2", "2-3"]``, in the order of ``edges``.
        """
        return [f"{self._name(i)}-{self._name(j)}" for i, j in self.edges]

    def triplet_names(self) -> list[str]:
        """Triplet names "i-j-k" with robot labels.

        Returns
        -------
        list of str
            E.g. ``["1-2-3"]``, in the order of ``triplets``.
        """
        return ["-".join(self._name(v) for v in t) for t in self.triplets]

    def with_params(self, **changes) -> Formation:
        """A copy with some parameters replaced, validated again.

        Parameters
        ----------
        **changes
            Fields to replace: k, s_star, delta, alpha, k_t (or the graph fields).

        Returns
        -------
        Formation

        Raises
        ------
        GraphError
            An unknown field or an invalid value.
        """
        return replace_fields(self, changes, GraphError)

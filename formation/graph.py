"""The formation: robots, undirected edges, oriented triplets and their parameters, validated.

Robots are indexed 0..N-1 in code; labels (1-based by default, as in the paper's figures) are
used in every message, table and figure a person reads.
"""

from __future__ import annotations

import gc
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from itertools import chain

import numpy as np

from formation.errors import GraphError, check_number, is_number, plain, replace_fields

__all__ = ["Formation"]

#: Graphs with more edges find their connected components with scipy (C), smaller ones in Python.
_UNION_FIND_MAX_EDGES = 2000


def _per_item(name: str, value, count: int, what: str, unit: str, bound: str | None = ">"):
    """``value`` (one number or one per item) as a read-only (count,) array, ``bound`` 0.

    Numbers only: numpy scalars and arrays of numbers are accepted, strings and booleans are
    not (numpy would read ``"0.85"`` as 0.85).
    """
    try:
        arr = np.asarray(value)
    except ValueError:  # a ragged nested sequence
        arr = np.asarray(None)
    if arr.dtype.kind == "O" and all(is_number(v) for v in arr.ravel().tolist()):
        arr = arr.astype(float)  # e.g. a list of Fractions or mixed numpy scalars
    if arr.dtype.kind not in "iuf":
        raise GraphError(
            f"{name} must be a number{f' in {unit}' if unit else ''} or a list of {count} "
            f"numbers (one per {what}), got {value!r}"
        )
    arr = arr.astype(float)
    if arr.ndim > 1 or (arr.ndim == 1 and arr.size != count):
        raise GraphError(
            f"{name} has {arr.size} values for {count} {what}s; give one number or one per {what}"
        )
    arr = np.broadcast_to(arr, (count,)).copy()
    if not np.all(np.isfinite(arr)):
        raise GraphError(f"{name} must be finite, got {value!r}")
    if bound is not None and np.any(arr <= 0 if bound == ">" else arr < 0):
        raise GraphError(f"{name} must be {bound} 0{f' {unit}' if unit else ''}, got {value!r}")
    arr.setflags(write=False)
    return arr


def _robot_index(value, item, kind: str, n_robots: int) -> int:
    """``value`` of the ``kind`` ``item`` as a robot index: an integer in 0..n_robots-1.

    Floats and booleans are refused, not truncated (``int(2.7)`` would silently be robot 2).
    """
    if not isinstance(value, numbers.Integral) or isinstance(value, bool | np.bool_):
        shown = tuple(plain(v) for v in item)
        raise GraphError(
            f"{kind} {shown!r} holds {plain(value)!r}, not a robot index: use integers "
            f"0..{n_robots - 1} (0-based)"
        )
    return int(value)


def _members(item, width: int, kind: str) -> tuple:
    """``item`` as a tuple of ``width`` entries, or a GraphError saying what a ``kind`` is."""
    try:
        members = tuple(item)
    except TypeError:
        members = ()
    if len(members) != width:
        what = "a pair (i, j)" if width == 2 else "a triple (i, j, k)"
        raise GraphError(f"{kind} {item!r} must be {what} of robot indices")
    return members


def _items(value, kind: str) -> list | np.ndarray:
    """The edges or triplets given, as a list, or an array of rows as it is (no copy)."""
    try:
        if isinstance(value, str | bytes):
            raise TypeError
        if isinstance(value, np.ndarray) and value.ndim:
            return value
        return list(value)
    except TypeError:
        raise GraphError(
            f"{kind} must be a sequence of robot index tuples, e.g. [(0, 1), (1, 2)], got {value!r}"
        ) from None


def _index_arrays(items) -> tuple[np.ndarray, ...]:
    """The columns of ``items`` (E, width) as read-only int arrays."""
    arr = np.array(items, dtype=np.intp)
    arr.setflags(write=False)
    return tuple(arr.T)


#: Entry types that numpy turns into int64 unchanged (not bool, which it would read as 0 or 1,
#: nor uint64 or a Python int beyond int64, which it could wrap or refuse).
_PLAIN_INTS = frozenset({int} | {np.dtype(code).type for code in "bhilqpBHI"})
_ROWS = (tuple, list, np.ndarray)


def _int_rows(value, items, width: int) -> np.ndarray | None:
    """``items`` as an (len, width) int64 array if every entry is a plain integer, else None.

    None sends the caller to its per-item loop, which says what is wrong (or accepts exotic
    integers such as an IntEnum). Type tests run over the entries at C speed (``map(type)``).
    """
    if isinstance(value, np.ndarray):
        ok = value.ndim == 2 and value.dtype.type in _PLAIN_INTS and value.shape[1] == width
        return value.astype(np.int64, copy=False) if ok else None
    if not set(map(type, items)) <= set(_ROWS):
        return None  # e.g. a generator or a number as an item: the loop handles it
    try:
        if not set(map(type, chain.from_iterable(items))) <= _PLAIN_INTS:
            return None
        arr = np.array(items, dtype=np.int64)
    except (TypeError, ValueError, OverflowError):  # ragged rows, nested sequences
        return None
    return arr if arr.shape == (len(items), width) else None


def _culprits(value, items, bad: np.ndarray, keys: np.ndarray) -> list:
    """The first flagged item, after the first earlier one it repeats (if any).

    These are all the per-item loop needs to raise what it would raise running over every item
    up to the first flagged one: the items before it are valid, so only a repeated one matters.
    """
    last = int(np.argmax(bad))
    same = keys[:last] == keys[last]
    earlier = np.flatnonzero(same if same.ndim == 1 else np.all(same, axis=1))[:1].tolist()
    rows = earlier + [last]
    return list(value[rows]) if isinstance(value, np.ndarray) else [items[r] for r in rows]


def _repeats(keys: np.ndarray) -> np.ndarray:
    """Which rows repeat an earlier row: keys (M,) or (M, width) of ints."""
    order = np.lexsort(keys.T[::-1]) if keys.ndim == 2 else np.argsort(keys, kind="stable")
    ordered = keys[order]
    same = ordered[1:] == ordered[:-1]
    out = np.zeros(len(keys), dtype=bool)
    out[order[1:][same if same.ndim == 1 else np.all(same, axis=1)]] = True
    return out


def _as_tuples(rows: np.ndarray, n_robots: int) -> tuple[tuple[int, ...], ...]:
    """Rows of robot indices as tuples of Python ints, each robot's index one shared int.

    Sharing the ints halves the memory of fresh ones (a lattice of 10^5 robots: 21 MB, not
    37 MB, for its 3 x 10^5 edges); the garbage collector is paused while the tuples are made,
    as its passes over the growing young generation would double the time.
    """
    ints = np.arange(n_robots).astype(object)
    enabled = gc.isenabled()
    gc.disable()
    try:
        return tuple(zip(*(ints[column].tolist() for column in rows.T)))
    finally:
        if enabled:
            gc.enable()


def _connected_components(n: int, edges: np.ndarray) -> np.ndarray:
    """Connected component of every robot (numbers only compared for equality)."""
    if len(edges) > _UNION_FIND_MAX_EDGES:
        from scipy.sparse import coo_matrix  # lazily: scipy costs 0.1 s at start-up
        from scipy.sparse.csgraph import connected_components

        graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
        return connected_components(graph, directed=False)[1]
    parent = list(range(n))  # union-find: small graphs need no scipy import

    def root(v: int) -> int:
        while parent[v] != v:
            parent[v] = parent[parent[v]]  # path halving
            v = parent[v]
        return v

    for a, b in edges.tolist():
        parent[root(a)] = root(b)
    return np.array([root(v) for v in range(n)])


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

    Examples
    --------
    The paper's rhombus: four sides and the diagonal 1-3, two clockwise triangles.

    >>> import formation as fm
    >>> rhombus = fm.Formation(
    ...     4,
    ...     [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)],
    ...     [(0, 1, 2), (0, 2, 3)],
    ...     k=0.85175781,
    ...     s_star=-0.43301,
    ...     delta=0.5,
    ...     k_t=5.0,
    ... )
    >>> rhombus.edge_names(), rhombus.triplet_names()
    (['1-2', '2-3', '3-4', '4-1', '1-3'], ['1-2-3', '1-3-4'])
    >>> rhombus.k.tolist()  # one number is every edge's
    [0.85175781, 0.85175781, 0.85175781, 0.85175781, 0.85175781]
    >>> rhombus.with_params(k_t=0.0).k_t.tolist()  # a copy without the area term
    [0.0, 0.0]

    Indices are 0-based; the labels of the paper's figures (1..N) are refused:

    >>> fm.Formation(3, [(1, 2), (2, 3), (3, 1)], [(1, 2, 3)], k=1.0, s_star=0.4, delta=0.5)
    Traceback (most recent call last):
    ...
    formation.errors.GraphError: edge (2, 3) names robot index 3, outside 0..2 (indices are 0-based)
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

    def __post_init__(self):
        n = self.n_robots
        if not isinstance(n, numbers.Integral) or isinstance(n, bool | np.bool_) or n < 3:
            raise GraphError(
                f"n_robots must be an integer >= 3 (a triplet needs three robots), got {n!r}"
            )
        set_ = object.__setattr__
        set_(self, "labels", tuple(self.labels or map(str, range(1, n + 1))))
        if len(self.labels) != n:
            raise GraphError(f"labels has {len(self.labels)} names for {n} robots")
        edge_rows = self._check_edges(self.edges)
        triplet_rows = self._check_triplets(self.triplets, edge_rows)
        set_(self, "edges", _as_tuples(edge_rows, n))
        set_(self, "triplets", _as_tuples(triplet_rows, n))
        n_edges, n_triplets = len(self.edges), len(self.triplets)
        set_(self, "k", _per_item("k", self.k, n_edges, "edge", "m"))
        set_(self, "alpha", _per_item("alpha", self.alpha, n_edges, "edge", ""))
        set_(self, "k_t", _per_item("k_t", self.k_t, n_triplets, "triplet", "", ">="))
        set_(self, "s_star", _per_item("s_star", self.s_star, n_triplets, "triplet", "m^2", None))
        delta = check_number("delta", self.delta, "m", strict=False, error=GraphError)
        set_(self, "delta", delta)
        self._check_coverage_and_connectivity(edge_rows, triplet_rows)
        # the index arrays the law gathers with, from the checked rows (no second conversion)
        self.__dict__["edge_index"] = _index_arrays(edge_rows)
        self.__dict__["triplet_index"] = _index_arrays(triplet_rows)

    # --- validation ---------------------------------------------------------------------------
    # Both lists are checked at once with numpy (sorting for duplicates, a sorted edge table for
    # the triplets' sides), O(E log E) at C speed. Where that flags an item, the per-item loop
    # runs over the first flagged one (after the earlier item it repeats, if any), so every
    # message is the loop's and names the same first offending item as checking one by one.
    # Entries that are not plain integers (floats, bools, IntEnum) go through the loop alone.
    def _check_edges(self, edges) -> np.ndarray:
        """The edges as an (E, 2) int array, or the GraphError of the first invalid one."""
        items = _items(edges, "edges")
        arr = _int_rows(edges, items, 2)
        if arr is None:  # not plain integer pairs: the loop says which entry is wrong
            return np.array(self._check_edges_loop(items), dtype=np.int64).reshape(-1, 2)
        n, (i, j) = int(self.n_robots), arr.T
        keys = np.minimum(i, j) * n + np.maximum(i, j)
        bad = np.any((arr < 0) | (arr >= n), axis=1) | (i == j) | _repeats(keys)
        if bad.any():
            self._check_edges_loop(_culprits(edges, items, bad, keys))
        return arr

    def _check_triplets(self, triplets, edges: np.ndarray) -> np.ndarray:
        """The triplets as a (T, 3) int array, or the GraphError of the first invalid one."""
        items = _items(triplets, "triplets")
        if len(items) == 0:
            raise GraphError("a formation needs at least one triplet (i, j, k)")
        arr = _int_rows(triplets, items, 3)
        n = int(self.n_robots)
        # sorted keys min * n + max of the edges, closed by n * n, which no edge has
        table = np.sort(np.append(np.min(edges, axis=1) * n + np.max(edges, axis=1), n * n))
        if arr is None:
            checked = self._check_triplets_loop(items, set(table.tolist()))
            return np.array(checked, dtype=np.int64).reshape(-1, 3)
        a, b, c = arr.T
        bad = np.any((arr < 0) | (arr >= n), axis=1) | (a == b) | (b == c) | (a == c)
        for u, v in ((a, b), (b, c), (c, a)):
            key = np.minimum(u, v) * n + np.maximum(u, v)
            bad |= table[np.minimum(np.searchsorted(table, key), len(table) - 1)] != key
        s = np.sort(arr, axis=1)
        keys = (s[:, 0] * n + s[:, 1]) * n + s[:, 2] if n < 1 << 20 else s  # one int64 if it fits
        bad |= _repeats(keys)
        if bad.any():
            self._check_triplets_loop(_culprits(triplets, items, bad, keys), set(table.tolist()))
        return arr

    def _check_edges_loop(self, items: list) -> tuple[tuple[int, int], ...]:
        seen: dict[frozenset, tuple[int, int]] = {}
        for edge in items:
            i, j = (_robot_index(v, edge, "edge", self.n_robots) for v in _members(edge, 2, "edge"))
            outside = [v for v in (i, j) if not 0 <= v < self.n_robots]
            if outside:
                raise GraphError(
                    f"edge {edge!r} names robot index {outside[0]}, outside "
                    f"0..{self.n_robots - 1} (indices are 0-based)"
                )
            if i == j:
                raise GraphError(f"edge {edge!r} joins robot {self.labels[i]} to itself; remove it")
            key = frozenset((i, j))
            if key in seen:
                raise GraphError(
                    f"edge {edge!r} duplicates edge {seen[key]!r} (edges are "
                    "undirected); list each pair once"
                )
            seen[key] = (i, j)
        return tuple(seen.values())

    def _check_triplets_loop(self, triplets, sides: set) -> tuple[tuple[int, int, int], ...]:
        """The per-item checks; ``sides`` holds min * N + max of every edge (i, j)."""
        n = int(self.n_robots)
        seen: dict[frozenset, tuple[int, int, int]] = {}
        for tri in triplets:
            t = tuple(
                _robot_index(v, tri, "triplet", self.n_robots) for v in _members(tri, 3, "triplet")
            )
            if len(set(t)) != 3 or not all(0 <= v < self.n_robots for v in t):
                raise GraphError(
                    f"triplet {tri!r} needs three distinct robot indices in 0..{self.n_robots - 1}"
                )
            for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
                if min(a, b) * n + max(a, b) not in sides:
                    raise GraphError(
                        f"triplet {tri!r} uses edge ({a}, {b}) between robots {self.labels[a]} "
                        f"and {self.labels[b]}, which is not in edges; add the edge or drop "
                        "the triplet"
                    )
            key = frozenset(t)
            if key in seen:
                raise GraphError(
                    f"triplet {tri!r} is the same triangle as {seen[key]!r}; "
                    "list each triangle once (its orientation sets the sign)"
                )
            seen[key] = t
        return tuple(seen.values())

    def _check_coverage_and_connectivity(self, edges: np.ndarray, triplets: np.ndarray):
        n = self.n_robots
        uncovered = np.flatnonzero(np.bincount(triplets.ravel(), minlength=n) == 0)
        if uncovered.size:
            missing = [self.labels[i] for i in uncovered.tolist()]
            raise GraphError(
                f"{'robot' if len(missing) == 1 else 'robots'} {', '.join(missing)} "
                f"{'is' if len(missing) == 1 else 'are'} in no triplet; every robot "
                "must belong to at least one triangle (paper, Sec. 3)"
            )
        component = _connected_components(n, edges)
        cut = [self.labels[v] for v in np.flatnonzero(component != component[0]).tolist()]
        if cut:
            raise GraphError(
                f"the graph is not connected: robots {', '.join(cut)} cannot "
                f"be reached from robot {self.labels[0]}; add edges"
            )

    # --- convenient views (index arrays built once: the law gathers and scatters with them)
    @cached_property
    def edge_index(self) -> tuple[np.ndarray, np.ndarray]:
        """Read-only arrays (i, j) of edge end points, 0-based."""
        return _index_arrays(self.edges)

    @cached_property
    def triplet_index(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Read-only arrays (i, j, k) of triplet vertices, 0-based."""
        return _index_arrays(self.triplets)

    def edge_names(self) -> list[str]:
        """Edge names "i-j" with robot labels.

        Returns
        -------
        list of str
            E.g. ``["1-2", "2-3"]``, in the order of ``edges``.
        """
        return [f"{self.labels[i]}-{self.labels[j]}" for i, j in self.edges]

    def triplet_names(self) -> list[str]:
        """Triplet names "i-j-k" with robot labels.

        Returns
        -------
        list of str
            E.g. ``["1-2-3"]``, in the order of ``triplets``.
        """
        return ["-".join(self.labels[v] for v in t) for t in self.triplets]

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

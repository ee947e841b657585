"""Rigidity of a formation's desired shape: edge-connected triangles and the rigidity matrix.

A formation holds its desired shape only if the shape is determined, up to a rigid motion, by
the edge lengths. Two tests are offered:

- triangles (:func:`check_rigid`, ``is_rigid(..., method="triangles")``): the triplets are
  non-flat and form one piece in which consecutive triangles share an edge. Each triangle is
  rigid and two rigid bodies sharing two distinct points move as one, so this is sufficient;
  it costs O(T log T) and scales to any size. Every builder in :mod:`formation.builders`
  runs it, and its messages say which triangle or edge to add;
- rank (:func:`rigidity_rank`, ``method="rank"``): the rigidity matrix of the edges has rank
  2N - 3 (infinitesimal rigidity, necessary and sufficient for generic positions). It also sees
  bracing edges outside the triangles, but is a dense SVD, for a few hundred robots at most.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from formation import geometry
from formation.errors import GraphError, check_choice
from formation.graph import Formation

__all__ = [
    "FLAT_TOL",
    "RANK_TEST_MAX_ROBOTS",
    "RIGIDITY_METHODS",
    "check_rigid",
    "flat_triangles",
    "is_rigid",
    "rigidity_rank",
    "robot_list",
    "triangle_components",
    "triangle_sides",
]

#: a triangle whose |area| is at most this times its longest side squared counts as flat.
FLAT_TOL = 1e-10
#: largest formation for which :func:`is_rigid` runs the dense rank test by itself.
RANK_TEST_MAX_ROBOTS = 300
#: the tests :func:`is_rigid` can run.
RIGIDITY_METHODS = ("auto", "triangles", "rank")
_MAX_NAMES = 8  # robots named in one message before "..."


def robot_list(labels: Sequence[str], indices) -> str:
    """Robot names for a message: sorted, the first few, then how many in all.

    Parameters
    ----------
    labels : sequence of str
        Name of every robot (e.g. ``formation.labels``).
    indices : iterable of int
        0-based robots to name.

    Returns
    -------
    str
        E.g. ``"1, 3, 4"`` or ``"1, 2, 3, 4, 5, 6, 7, 8, ... (12 robots)"``.
    """
    idx = sorted(int(i) for i in indices)
    shown = ", ".join(labels[i] for i in idx[:_MAX_NAMES])
    return shown + (f", ... ({len(idx)} robots)" if len(idx) > _MAX_NAMES else "")


def triangle_sides(n_robots: int, triangles) -> tuple[np.ndarray, np.ndarray]:
    """The distinct sides of a set of triangles and which side is which of every triangle.

    Parameters
    ----------
    n_robots : int
        Number of robots N (indices are 0..N-1).
    triangles : array_like of int (T, 3)
        Robot indices of the triangles.

    Returns
    -------
    sides : ndarray of int (S, 2)
        Every side once, as (i, j) with i < j, in lexicographic order.
    side_of : ndarray of int (T, 3)
        Row of ``sides`` of the sides (0, 1), (1, 2), (0, 2) of every triangle, corners sorted.
    """
    t = np.sort(np.asarray(triangles, dtype=np.int64).reshape(-1, 3), axis=1)
    pairs = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [0, 2]]])
    key, side_id = np.unique(pairs[:, 0] * n_robots + pairs[:, 1], return_inverse=True)
    sides = np.column_stack([key // n_robots, key % n_robots])
    return sides, side_id.reshape(3, len(t)).T


def flat_triangles(points, triangles) -> np.ndarray:
    """Which triangles are flat: |Eq. 17 area| <= FLAT_TOL x (longest side)^2.

    Parameters
    ----------
    points : array_like (N, 2)
        Positions, m.
    triangles : array_like of int (T, 3)
        Point indices of the triangles.

    Returns
    -------
    ndarray of bool (T,)
        True where the corners are (nearly) collinear, so the area cannot hold the shape.
    """
    tri = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    area = np.abs(geometry.signed_areas_of(points, tri))
    sides = [geometry.edge_lengths_of(points, tri[:, [a, b]]) for a, b in ((0, 1), (1, 2), (2, 0))]
    longest = np.max(np.stack(sides), axis=0)
    return area <= FLAT_TOL * longest**2


def triangle_components(n_robots: int, triplets) -> tuple[int, np.ndarray]:
    """Group triangles into pieces connected through shared edges.

    Parameters
    ----------
    n_robots : int
        Robot count N.
    triplets : array_like of int (T, 3)
        Oriented triangles (i, j, k), 0-based.

    Returns
    -------
    count : int
        Number of pieces.
    piece : ndarray of int (T,)
        Piece 0..count-1 of every triangle; pieces are numbered in order of their first
        triangle, so piece 0 holds the first triangle.
    """
    _, side_of = triangle_sides(n_robots, triplets)
    m = len(side_of)
    if m == 0:
        return 0, np.zeros(0, dtype=int)
    size = m + int(side_of.max()) + 1  # bipartite graph: triangles, then sides
    rows = np.repeat(np.arange(m), 3)
    graph = coo_matrix((np.ones(3 * m), (rows, m + side_of.ravel())), shape=(size, size))
    _, label = connected_components(graph, directed=False)
    _, first, piece = np.unique(label[:m], return_index=True, return_inverse=True)
    rank = np.argsort(np.argsort(first))  # number pieces in order of first appearance
    return len(first), rank[piece.ravel()]


def _desired(formation: Formation, positions) -> np.ndarray:
    p = np.asarray(positions, dtype=float)
    if p.shape != (formation.n_robots, 2):
        raise GraphError(
            f"desired positions must have shape ({formation.n_robots}, 2) (x, y in m), "
            f"got {p.shape}"
        )
    return p


def rigidity_rank(formation: Formation, positions) -> tuple[int, int]:
    """Rank of the rigidity matrix of the edges at ``positions``, and the rigid value 2N - 3.

    Row e of the E x 2N matrix holds P_i - P_j in the columns of robot i and P_j - P_i in
    those of robot j (the gradient of |P_i - P_j|^2 / 2). Dense SVD: O(E N^2) time, meant for
    N up to a few hundred robots.

    Parameters
    ----------
    formation : Formation
        Its edges are the bars of the framework.
    positions : array_like (N, 2)
        Desired positions, m.

    Returns
    -------
    rank : int
        Numerical rank of the rigidity matrix.
    rigid : int
        2N - 3, the rank of an infinitesimally rigid framework.
    """
    p = _desired(formation, positions)
    n = formation.n_robots
    i, j = formation.edge_index
    d = p[i] - p[j]
    rows = np.arange(len(i))
    matrix = np.zeros((len(i), 2 * n))
    matrix[rows, 2 * i], matrix[rows, 2 * i + 1] = d[:, 0], d[:, 1]
    matrix[rows, 2 * j], matrix[rows, 2 * j + 1] = -d[:, 0], -d[:, 1]
    return int(np.linalg.matrix_rank(matrix)), 2 * n - 3


def is_rigid(formation: Formation, positions, *, method: str = "auto") -> bool:
    """Whether the formation's edges hold the desired shape rigidly in the plane.

    Parameters
    ----------
    formation : Formation
        Edges and triplets to test.
    positions : array_like (N, 2)
        Desired positions, m.
    method : {"auto", "triangles", "rank"}
        ``"triangles"``: the triplets form one edge-connected piece of non-flat triangles
        (sufficient for rigidity, O(T log T), any size). ``"rank"``: the rigidity matrix has
        rank 2N - 3 (infinitesimal rigidity; necessary and sufficient, dense, small N only).
        ``"auto"``: triangles, then the rank test if that fails and N <= RANK_TEST_MAX_ROBOTS
        (extra edges outside the triangles can brace a framework too).

    Returns
    -------
    bool
        ``False`` from ``"triangles"`` (or ``"auto"`` on a large formation) means "not shown
        rigid", not "flexible".
    """
    check_choice("method", method, RIGIDITY_METHODS)
    if method == "rank":
        rank, wanted = rigidity_rank(formation, positions)
        return rank == wanted
    if _rigidity_problem(formation, positions) is None:
        return True
    if method == "auto" and formation.n_robots <= RANK_TEST_MAX_ROBOTS:
        return is_rigid(formation, positions, method="rank")
    return False


def check_rigid(formation: Formation, positions) -> None:
    """Raise unless the triangles hold the desired shape; the message says what to add.

    The test is that of ``is_rigid(..., method="triangles")``; every builder calls it.

    Parameters
    ----------
    formation, positions
        As in :func:`is_rigid`.

    Returns
    -------
    None

    Raises
    ------
    GraphError
        A triplet is flat, or the triangles fall into pieces that can move against each other
        (joined at one robot, by one edge, or not at all).
    """
    problem = _rigidity_problem(formation, positions)
    if problem is not None:
        raise GraphError(problem)


def _rigidity_problem(formation: Formation, positions) -> str | None:
    """What keeps the triangles from being rigid, as a message, or None."""
    p = _desired(formation, positions)
    tri = np.asarray(formation.triplets, dtype=np.int64).reshape(-1, 3)
    names = formation.labels
    flat = np.nonzero(flat_triangles(p, tri))[0]
    if flat.size:
        t = tri[flat[0]]
        return (
            f"triplet {'-'.join(names[v] for v in t)} is flat: its robots are (nearly) "
            "collinear at the desired positions, so its area cannot hold the shape; move one "
            f"of them off the line or drop that triangle ({flat.size} flat in all)"
        )
    count, piece = triangle_components(formation.n_robots, tri)
    if count <= 1:
        return None
    verts = [set(tri[piece == c].ravel().tolist()) for c in range(count)]
    adjacency = {frozenset(e) for e in formation.edges}
    for c in range(1, count):
        shared = verts[0] & verts[c]
        if len(shared) == 1:
            (v,) = shared
            a = next(u for u in sorted(verts[0] - {v}) if frozenset((u, v)) in adjacency)
            b = next(u for u in sorted(verts[c] - {v}) if frozenset((u, v)) in adjacency)
            return (
                f"the triangles through robots {robot_list(names, verts[0])} and those "
                f"through robots {robot_list(names, verts[c])} meet only at robot "
                f"{names[v]}, a hinge they can turn about; add a triangle across it, e.g. "
                f"edge {names[a]}-{names[b]} and triplet ({names[a]}, {names[v]}, {names[b]})"
            )
    for c in range(1, count):
        links = [(a, b) for a in sorted(verts[0]) for b in sorted(verts[c] - verts[0])]
        links = [(a, b) for a, b in links if frozenset((a, b)) in adjacency]
        if len(links) == 1:
            ((a, b),) = links
            n0 = next(u for u in sorted(verts[0] - {a}) if frozenset((u, a)) in adjacency)
            return (
                f"robots {names[a]}, {names[b]} are only joined by one edge: the triangles "
                f"through robots {robot_list(names, verts[0])} and those through robots "
                f"{robot_list(names, verts[c])} can turn about it; add a triangle on it, e.g. "
                f"edge {names[n0]}-{names[b]} and triplet ({names[n0]}, {names[a]}, {names[b]})"
            )
    pieces = "; ".join(f"robots {robot_list(names, v)}" for v in verts[:4])
    more = f" and {count - 4} more" if count > 4 else ""
    return (
        f"the triangles fall into {count} pieces that share no edge ({pieces}{more}), so the "
        "pieces can move against each other; add triangles (edges and triplets) so that "
        "every piece shares an edge of a common triangle with the next"
    )

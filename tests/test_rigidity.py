"""Rigidity of the desired shape: edge-connected triangles, the rigidity matrix, messages."""

import numpy as np
import pytest

import formation as fm
from formation import rigidity
from formation.errors import GraphError


def _two_triangles(shared_vertex: bool):
    if shared_vertex:  # a hinge at robot 3
        edges = [(0, 1), (1, 2), (2, 0), (2, 3), (3, 4), (4, 2)]
        tri = [(0, 1, 2), (2, 3, 4)]
        p = [[0, 0], [1, 0], [0.5, 1], [1.5, 1.5], [0.5, 2]]
    else:  # joined by the one edge 3-4
        edges = [(0, 1), (1, 2), (2, 0), (2, 3), (3, 4), (4, 5), (5, 3)]
        tri = [(0, 1, 2), (3, 4, 5)]
        p = [[0, 0], [1, 0], [0.5, 1], [0.5, 2], [1.5, 2], [1, 3]]
    f = fm.Formation(len(p), edges, tri, k=1.0, s_star=1.0, delta=0.1)
    return f, np.array(p, dtype=float)


def test_rigidity_messages_say_what_to_add():
    f, p = _two_triangles(shared_vertex=True)
    assert not rigidity.is_rigid(f, p) and not rigidity.is_rigid(f, p, method="rank")
    with pytest.raises(GraphError, match=r"meet only at robot 3.*add a triangle"):
        rigidity.check_rigid(f, p)
    f, p = _two_triangles(shared_vertex=False)
    assert not rigidity.is_rigid(f, p)
    with pytest.raises(GraphError, match="robots 3, 4 are only joined by one edge"):
        rigidity.check_rigid(f, p)
    braced = f.with_params(edges=[*f.edges, (1, 4), (0, 3)], k=1.0, alpha=1.0)
    assert not rigidity.is_rigid(braced, p, method="triangles")
    assert rigidity.is_rigid(braced, p)  # the rank test sees the extra bracing edges
    assert rigidity.rigidity_rank(braced, p) == (9, 9)


def test_auto_skips_the_rank_test_above_the_size_limit(monkeypatch):
    f, p = _two_triangles(shared_vertex=False)
    braced = f.with_params(edges=[*f.edges, (1, 4), (0, 3)], k=1.0, alpha=1.0)
    monkeypatch.setattr(rigidity, "RANK_TEST_MAX_ROBOTS", braced.n_robots - 1)
    assert not rigidity.is_rigid(braced, p)  # "not shown rigid": only the triangle test ran
    assert rigidity.is_rigid(braced, p, method="rank")


def test_pieces_joined_by_two_edges_are_reported():
    # two triangles and two bars between them: 8 edges < 2 N - 3 = 9, so it flexes
    edges = [(0, 1), (1, 2), (2, 0), (3, 4), (4, 5), (5, 3), (2, 3), (1, 4)]
    f = fm.Formation(6, edges, [(0, 1, 2), (3, 4, 5)], k=1.0, s_star=1.0, delta=0.1)
    p = np.array([[0, 0], [1, 0], [0.5, 1], [0.5, 2], [1.5, 2], [1, 3]], dtype=float)
    assert rigidity.rigidity_rank(f, p) == (8, 9)
    assert not rigidity.is_rigid(f, p)
    with pytest.raises(GraphError, match=r"fall into 2 pieces that share no edge"):
        rigidity.check_rigid(f, p)


def test_flat_triplet_is_reported():
    f = fm.Formation(3, [(0, 1), (1, 2), (2, 0)], [(0, 1, 2)], k=1.0, s_star=0.0, delta=0.1)
    with pytest.raises(GraphError, match="triplet 1-2-3 is flat"):
        rigidity.check_rigid(f, [[0, 0], [1, 0], [2, 0]])
    assert not rigidity.is_rigid(f, [[0, 0], [1, 0], [2, 0]], method="triangles")
    assert rigidity.is_rigid(f, [[0, 0], [1, 0], [0.5, 1]], method="triangles")


def test_flat_triangles_threshold_is_relative_to_the_longest_side():
    tol = rigidity.FLAT_TOL
    height = 10.0  # longest side 2 * 10: |area| = 10 * h, flat below h = FLAT_TOL * 40
    points = [[-height, 0], [height, 0], [0, 0.5 * tol * 40], [0, 2 * tol * 40]]
    flat = rigidity.flat_triangles(points, [(0, 1, 2), (0, 1, 3)])
    assert flat.tolist() == [True, False]


def test_triangle_components_numbering():
    count, piece = rigidity.triangle_components(7, [(4, 5, 6), (0, 1, 2), (1, 2, 3)])
    assert count == 2 and piece.tolist() == [0, 1, 1]
    assert rigidity.triangle_components(7, np.zeros((0, 3), dtype=int))[0] == 0


def test_triangle_sides_index_every_side_once():
    tri = np.array([(0, 1, 2), (2, 1, 3), (4, 3, 2)])
    sides, side_of = rigidity.triangle_sides(5, tri)
    assert sides.tolist() == [[0, 1], [0, 2], [1, 2], [1, 3], [2, 3], [2, 4], [3, 4]]
    for t, ids in zip(np.sort(tri, axis=1), side_of, strict=True):
        expected = [sorted((t[0], t[1])), sorted((t[1], t[2])), sorted((t[0], t[2]))]
        assert sides[ids].tolist() == expected


def test_robot_list_truncates_long_lists():
    labels = [str(i + 1) for i in range(12)]
    assert rigidity.robot_list(labels, [3, 0, 2]) == "1, 3, 4"
    assert rigidity.robot_list(labels, range(12)) == "1, 2, 3, 4, 5, 6, 7, 8, ... (12 robots)"


def test_rigidity_input_errors():
    f, p = _two_triangles(shared_vertex=True)
    with pytest.raises(GraphError, match=r"desired positions must have shape \(5, 2\)"):
        rigidity.is_rigid(f, p[:4])
    with pytest.raises(fm.UnknownNameError, match="unknown method 'svd'"):
        rigidity.is_rigid(f, p, method="svd")


def test_hinge_planted_in_a_large_lattice_is_named():
    from formation.builders import triangular_lattice

    f, p = triangular_lattice(20_000)
    n, v = f.n_robots, int(np.argmax(np.linalg.norm(p, axis=1)))  # a robot on the rim
    out = p[v] / np.linalg.norm(p[v])
    ear = np.array([p[v] + out + [-out[1], out[0]], p[v] + out - [-out[1], out[0]]])
    g = fm.Formation(
        n + 2,
        [*f.edges, (v, n), (n, n + 1), (n + 1, v)],
        [*f.triplets, (v, n, n + 1)],
        k=1.0,
        s_star=1.0,
        delta=0.1,
    )
    assert not rigidity.is_rigid(g, np.vstack([p, ear]))
    with pytest.raises(
        GraphError,
        match=rf"\(20000 robots\) and those through robots "
        rf"{v + 1}, {n + 1}, {n + 2} meet only at robot {v + 1}, a hinge",
    ):
        rigidity.check_rigid(g, np.vstack([p, ear]))

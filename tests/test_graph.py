"""Formation graph validation: every rule raises a GraphError that says what to change."""

import re

import numpy as np
import pytest

import formation as fm

EDGES = [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)]
TRIPLETS = [(0, 1, 2), (0, 2, 3)]


def make(**changes):
    args = dict(n_robots=4, edges=EDGES, triplets=TRIPLETS, k=1.0, s_star=-0.4, delta=0.5)
    args.update(changes)
    return fm.Formation(**args)


def test_valid_rhombus():
    f = make()
    assert f.edge_names() == ["1-2", "2-3", "3-4", "4-1", "1-3"]
    assert f.triplet_names() == ["1-2-3", "1-3-4"]
    assert f.k.shape == (5,) and f.s_star.shape == (2,)


@pytest.mark.parametrize(
    "changes, message",
    [
        (dict(edges=EDGES + [(1, 1)]), "joins robot 2 to itself"),
        (dict(edges=EDGES + [(1, 0)]), "duplicates edge"),
        (dict(edges=EDGES + [(0, 7)]), "outside 0..3"),
        (dict(edges=[(0, 1), (1, 2), (2, 3), (3, 0)]), "uses edge .* not in edges"),
        (dict(triplets=[(0, 1, 2)]), "robot 4 is in no triplet"),
        (dict(triplets=[(0, 1, 2), (1, 2, 0), (0, 2, 3)]), "same triangle"),
        (dict(triplets=[]), "at least one triplet"),
        (dict(triplets=[(0, 1, 1)]), "three distinct"),
        (dict(k=[1.0, 1.0]), "k has 2 values for 5 edges"),
        (dict(k=-1.0), "k must be > 0"),
        (dict(delta=float("nan")), "delta must be"),
        (dict(k_t=-1.0), "k_t must be >= 0"),
        (dict(n_robots=2), "n_robots must be an integer >= 3"),
    ],
)
def test_invalid_formations_raise(changes, message):
    with pytest.raises(fm.GraphError, match=message):
        make(**changes)


def test_graph_errors_are_formation_errors_and_value_errors():
    assert issubclass(fm.GraphError, fm.FormationError)
    assert issubclass(fm.GraphError, ValueError)  # code written against ValueError still works


def test_disconnected_graph_is_rejected():
    edges = [(0, 1), (1, 2), (2, 0), (3, 4), (4, 5), (5, 3)]
    with pytest.raises(fm.GraphError, match="not connected: robots 4, 5, 6"):
        fm.Formation(6, edges, [(0, 1, 2), (3, 4, 5)], k=1, s_star=0.4, delta=0.1)


def test_with_params_revalidates():
    f = make()
    assert make().with_params(k_t=0.0).k_t.tolist() == [0.0, 0.0]
    with pytest.raises(fm.GraphError, match="unknown Formation fields"):
        f.with_params(gain=2)


# --- vectorised validation: the same rules and messages at any size ---------------------------
SMALL_ERRORS = [
    (dict(edges=EDGES + [(1, 1)]), "edge (1, 1) joins robot 2 to itself; remove it"),
    (dict(edges=EDGES + [(2, 1)]), "edge (2, 1) duplicates edge (1, 2) (edges are undirected)"),
    (dict(edges=EDGES + [(0, 7)]), "edge (0, 7) names robot index 7, outside 0..3"),
    (dict(edges=EDGES + [(0, 1.0)]), "edge (0, 1.0) holds 1.0, not a robot index"),
    (dict(edges=EDGES + [(0, True)]), "edge (0, True) holds True, not a robot index"),
    (dict(edges=EDGES + [(0, 1, 2)]), "edge (0, 1, 2) must be a pair (i, j) of robot indices"),
    (dict(edges=EDGES[:-1]), "triplet (0, 1, 2) uses edge (2, 0) between robots 3 and 1, which"),
    (dict(triplets=TRIPLETS + [(2, 1, 0)]), "triplet (2, 1, 0) is the same triangle as (0, 1, 2)"),
    (dict(triplets=TRIPLETS + [(0, 1, 1)]), "triplet (0, 1, 1) needs three distinct robot"),
    (dict(triplets=TRIPLETS + [(0, 1, 9)]), "triplet (0, 1, 9) needs three distinct robot"),
    (dict(triplets=TRIPLETS + [(0, 1)]), "triplet (0, 1) must be a triple (i, j, k)"),
    (dict(triplets=[(0, 1, 2)]), "robot 4 is in no triplet"),
]


def _message(**changes) -> str:
    with pytest.raises(fm.GraphError) as info:
        make(**changes)
    return str(info.value)


@pytest.mark.parametrize("changes, message", SMALL_ERRORS)
def test_first_invalid_item_is_named(changes, message):
    assert _message(**changes).startswith(message)


@pytest.mark.parametrize("changes, message", SMALL_ERRORS)
def test_every_input_kind_gives_the_same_message(changes, message):
    """Plain ints (the numpy path) and exotic integers (the per-item loop) give one message."""
    plain = _message(**changes)
    exotic = {"edges": EDGES, "triplets": TRIPLETS, **changes}
    exotic["edges"] = list(exotic["edges"])
    exotic["edges"][0] = (np.uint64(0), np.uint64(1))  # not plain int64: the per-item loop
    assert _message(**exotic) == plain


def test_numpy_rows_are_accepted_and_give_python_ints():
    f = make(edges=np.array(EDGES), triplets=np.array(TRIPLETS, dtype=np.int32))
    assert f.edges == tuple(EDGES) and f.triplets == tuple(TRIPLETS)
    assert all(type(v) is int for item in f.edges + f.triplets for v in item)
    i, j = f.edge_index
    assert not i.flags.writeable and (i.tolist(), j.tolist()) == tuple(map(list, zip(*EDGES)))
    with pytest.raises(fm.GraphError, match="holds False, not a robot index"):
        make(edges=np.array(EDGES, dtype=bool))


LARGE = 20_000


@pytest.fixture(scope="module")
def large():
    from formation.builders import triangular_lattice

    return triangular_lattice(LARGE).formation


def _planted(f: fm.Formation, kind: str):
    """A copy of the lattice's graph with one error of ``kind`` at the end of the input."""
    n, edges, triplets = f.n_robots, list(f.edges), list(f.triplets)
    a, b, c = triplets[-1]
    joined = {frozenset(e) for e in edges}
    far = max(v for v in range(n) if frozenset((b, v)) not in joined and v not in (a, b))
    planted = {
        "missing edge": (n, edges, triplets + [(a, b, far)]),
        "duplicate edge": (n, edges + [edges[-1][::-1]], triplets),
        "self loop": (n, edges + [(n - 1, n - 1)], triplets),
        "outside": (n, edges + [(0, n)], triplets),
        "same triangle": (n, edges, triplets + [(c, b, a)]),
        "uncovered": (n + 1, edges + [(n - 1, n)], triplets),
        "disconnected": (
            n + 3,
            edges + [(n, n + 1), (n + 1, n + 2), (n + 2, n)],
            triplets + [(n, n + 1, n + 2)],
        ),
    }
    return planted[kind], (a, b, c, far)


def _as_tuple(match: re.Match) -> str:
    return "(" + ", ".join(match.group(1).replace(",", " ").split()) + ")"


@pytest.mark.parametrize(
    "kind",
    [
        "missing edge",
        "duplicate edge",
        "self loop",
        "outside",
        "same triangle",
        "uncovered",
        "disconnected",
    ],
)
def test_large_input_names_the_planted_error_as_small_inputs_do(large, kind):
    (n, edges, triplets), (a, b, c, far) = _planted(large, kind)
    last = edges[-1]
    expected = {
        "missing edge": f"triplet {(a, b, far)!r} uses edge ({b}, {far}) between robots {b + 1} "
        f"and {far + 1}, which is not in edges; add the edge or drop the triplet",
        "duplicate edge": f"edge {last!r} duplicates edge {last[::-1]!r} (edges are undirected)",
        "self loop": f"edge {last!r} joins robot {n} to itself; remove it",
        "outside": f"edge (0, {n}) names robot index {n}, outside 0..{n - 1} (indices are 0-based)",
        "same triangle": f"triplet {(c, b, a)!r} is the same triangle as {(a, b, c)!r}",
        "uncovered": f"robot {n} is in no triplet; every robot must belong to at least one",
        "disconnected": f"the graph is not connected: robots {n - 2}, {n - 1}, {n} cannot be "
        "reached from robot 1; add edges",
    }[kind]
    for e, t in ((edges, triplets), (np.array(edges), np.array(triplets))):
        with pytest.raises(fm.GraphError) as info:
            fm.Formation(n, e, t, k=1.0, s_star=0.4, delta=0.1)
        message = str(info.value)
        if isinstance(e, np.ndarray):  # numpy rows are named by their repr, as before
            message = re.sub(r"array\(\[([^\]]*)\]\)", _as_tuple, message)
        assert message.startswith(expected)


def test_large_valid_input_is_accepted_in_every_form(large):
    f = large
    for e, t in ((list(f.edges), list(f.triplets)), (np.array(f.edges), np.array(f.triplets))):
        g = fm.Formation(f.n_robots, e, t, k=f.k, s_star=f.s_star, delta=f.delta)
        assert g.edges == f.edges and g.triplets == f.triplets
        assert [a.tolist() for a in g.triplet_index] == [list(c) for c in zip(*f.triplets)]

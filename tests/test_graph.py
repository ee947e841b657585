"""Formation graph validation: every rule raises a GraphError that says what to change."""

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

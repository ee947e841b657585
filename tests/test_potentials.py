"""Potentials and control law: sympy = generated numpy = CasADi, gradients = AD = differences."""

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

import formation as fm
from derivations import potentials as pot
from formation._generated import potentials as gen
from formation._mathns import CASADI, NUMPY
from formation.scenarios import get_scenario
from tests.conftest import REL_TOL_FINITE_DIFF, REL_TOL_SAME_FORMULA, rhombus, spread_positions


def test_eq11_equals_eq17():
    assert sp.expand(pot.eq11_signed_area() - pot.eq17_signed_area()) == 0


def test_eq15_printed_is_the_gradient_of_one_edge_of_eq8():
    assert sp.simplify(pot.EQ15_PRINTED - pot.edge_force("quadratic")) == sp.zeros(2, 1)


def test_eq16_printed_is_twice_the_gradient_of_eq10():
    for printed, exact in zip(pot.eq16_printed_forces(), pot.triplet_tension_forces()):
        assert sp.simplify(printed - 2 * exact) == 0


def test_eq12_counts_edges_twice_and_triangles_three_times():
    assert pot.multiplicities() == {"edge": 2, "triplet": sp.Rational(3, 2)}
    assert gen.EDGE_WEIGHT == {"printed": 1.0, "gradient": 2.0}
    assert gen.TRIPLET_WEIGHT == {"printed": 1.0, "gradient": 1.5}


def test_eq13_is_the_minimiser_of_the_linear_attraction_only():
    assert pot.eq13_is_linear_minimiser()
    assert pot.quadratic_minus_linear_stationarity() == pot.r - 1


def _lambdified(expr, symbols):
    naive = {"coth": lambda x: 1 / np.tanh(x), "csch": lambda x: 1 / np.sinh(x)}
    return sp.lambdify(symbols, expr, modules=[naive, "numpy"])


EDGE_SYMBOLS = (pot.dx, pot.dy, pot.k, pot.delta, pot.alpha)
TRI_SYMBOLS = (pot.xi, pot.yi, pot.xj, pot.yj, pot.xk, pot.yk, pot.K_T, pot.S_star)


@pytest.mark.parametrize("name", ["quadratic", "linear"])
def test_edge_kernels_numpy_equal_sympy_and_casadi(rng, name):
    n = 50
    dx, dy = rng.uniform(0.6, 3.0, n) * rng.choice([-1, 1], n), rng.uniform(-2, 2, n)
    k, delta, alpha = rng.uniform(0.2, 9, n), rng.uniform(0, 0.5, n), rng.uniform(0.5, 2, n)
    args = (dx, dy, k, delta, alpha)
    expected = [_lambdified(e, EDGE_SYMBOLS)(*args) for e in pot.edge_force(name)]
    got = getattr(gen, f"edge_force_{name}")(NUMPY, *args)
    cas = getattr(gen, f"edge_force_{name}")(CASADI, *map(ca.DM, args))
    for e, g, c in zip(expected, got, cas):
        np.testing.assert_allclose(g, e, rtol=REL_TOL_SAME_FORMULA)
        np.testing.assert_allclose(np.array(c).ravel(), e, rtol=REL_TOL_SAME_FORMULA)
    tension = _lambdified(pot.edge_tension(name), EDGE_SYMBOLS + (pot.vmin,))(*args, 0.3)
    np.testing.assert_allclose(
        getattr(gen, f"edge_tension_{name}")(NUMPY, *args, 0.3), tension, rtol=REL_TOL_SAME_FORMULA
    )


def test_triangle_kernels_numpy_equal_sympy_and_casadi(rng):
    args = tuple(rng.normal(size=(8, 40)))
    forces = [_lambdified(e, TRI_SYMBOLS)(*args) for e in pot.eq16_printed_forces()]
    got = gen.eq16_triplet_forces(NUMPY, *args)
    cas = gen.eq16_triplet_forces(CASADI, *map(ca.DM, args))
    for e, g, c in zip(forces, got, cas):
        np.testing.assert_allclose(g, e, rtol=REL_TOL_SAME_FORMULA, atol=1e-14)
        np.testing.assert_allclose(np.array(c).ravel(), e, rtol=REL_TOL_SAME_FORMULA, atol=1e-14)
    area = _lambdified(pot.eq11_signed_area(), TRI_SYMBOLS[:6])(*args[:6])
    np.testing.assert_allclose(gen.eq17_signed_area(NUMPY, *args[:6]), area, rtol=1e-12)


def test_long_edges_do_not_overflow():
    """csch^2 of a 1 km edge underflows to 0 (a naive 1/sinh^2 gives inf/NaN gradients)."""
    fx, _ = gen.edge_force_quadratic(NUMPY, np.array([1000.0]), np.array([0.0]), 0.85, 0.5, 1.0)
    assert fx[0] == pytest.approx(-1000.0)
    d = ca.SX.sym("d")
    f = ca.Function(
        "f", [d], [ca.jacobian(gen.edge_force_quadratic(CASADI, d, 0, 0.85, 0.5, 1.0)[0], d)]
    )
    assert float(f(1000.0)) == pytest.approx(-1.0)


def _finite_difference_gradient(fun, p, h=1e-6):
    grad = np.zeros_like(p)
    for idx in np.ndindex(p.shape):
        step = np.zeros_like(p)
        step[idx] = h
        grad[idx] = (fun(p + step) - fun(p - step)) / (2 * h)
    return grad


@pytest.mark.parametrize("name", fm.LAWS)
@pytest.mark.parametrize("attraction", fm.ATTRACTIONS)
def test_control_is_minus_gradient_ad_and_finite_differences(rng, name, attraction):
    f = rhombus()
    p = spread_positions(rng)
    law = fm.Law(name, attraction)
    u = law.control(f, p)
    sym = ca.SX.sym("P", 4, 2)
    ad = ca.Function("g", [sym], [-ca.gradient(law.potential(f, sym), sym)])
    np.testing.assert_allclose(np.array(ad(p)), u, rtol=REL_TOL_SAME_FORMULA * 100, atol=1e-10)
    fd = -_finite_difference_gradient(lambda q: law.potential(f, q), p)
    np.testing.assert_allclose(fd, u, rtol=REL_TOL_FINITE_DIFF, atol=1e-6)
    casadi_u = ca.Function("u", [sym], [law.control(f, sym)])
    np.testing.assert_allclose(np.array(casadi_u(p)), u, rtol=REL_TOL_SAME_FORMULA)


def test_gradient_law_is_eq12_computed_term_by_term(rng):
    """Eq. 12 summed literally over robots (each edge in V_i and V_j) = potential(law=gradient)."""
    f = rhombus()
    p = spread_positions(rng)
    neighbours = {i: [] for i in range(4)}
    for e, (i, j) in enumerate(f.edges):
        neighbours[i].append((j, e))
        neighbours[j].append((i, e))
    vmin = fm.design.vmin(f.k, f.delta)
    total = 0.0
    for i in range(4):
        for j, e in neighbours[i]:
            r = np.linalg.norm(p[i] - p[j])
            total += f.alpha[e] * (1 / np.tanh((r - f.delta) / f.k[e]) + r**2 / 2 - vmin[e])
        for t, tri in enumerate(f.triplets):
            if i in tri:  # T_i holds each triangle through i once (cyclic closure)
                a, b, c = (p[v] for v in tri)
                s = 0.5 * ((b - a)[0] * (c - a)[1] - (b - a)[1] * (c - a)[0])
                total += 0.5 * f.k_t[t] * (s - f.s_star[t]) ** 2
    assert fm.potential(f, p, "gradient") == pytest.approx(total, rel=1e-12)


def _rotation(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


@settings(max_examples=30, deadline=None)
@given(st.floats(-np.pi, np.pi), st.floats(-5, 5), st.floats(-5, 5), st.integers(0, 10**6))
def test_potential_invariant_under_rigid_motion(angle, tx, ty, seed):
    f = rhombus()
    p = spread_positions(np.random.default_rng(seed))
    moved = p @ _rotation(angle).T + [tx, ty]
    for law in fm.LAWS:
        assert fm.potential(f, moved, law) == pytest.approx(fm.potential(f, p, law), rel=1e-9)
        # the control is equivariant: it rotates with the formation
        np.testing.assert_allclose(
            fm.control(f, moved, law),
            fm.control(f, p, law) @ _rotation(angle).T,
            rtol=1e-8,
            atol=1e-8,
        )


@settings(max_examples=20, deadline=None)
@given(st.permutations(range(4)), st.integers(0, 10**6))
def test_potential_invariant_under_relabelling(perm, seed):
    f = rhombus()
    p = spread_positions(np.random.default_rng(seed))
    new_index = {old: new for new, old in enumerate(perm)}  # robot `old` gets index new
    relabelled = fm.Formation(
        4,
        [(new_index[i], new_index[j]) for i, j in f.edges],
        [tuple(new_index[v] for v in t) for t in f.triplets],
        k=f.k,
        s_star=f.s_star,
        delta=f.delta,
        k_t=f.k_t,
    )
    q = p[list(perm)]
    assert fm.potential(relabelled, q) == pytest.approx(fm.potential(f, p), rel=1e-12)
    np.testing.assert_allclose(fm.control(relabelled, q), fm.control(f, p)[list(perm)], rtol=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10**6))
def test_control_conserves_the_centroid(seed):
    f = rhombus()
    p = spread_positions(np.random.default_rng(seed))
    for law in fm.LAWS:
        u = fm.control(f, p, law)
        scale = np.abs(u).max()
        np.testing.assert_allclose(u.sum(axis=0), 0.0, atol=1e-12 * max(scale, 1.0))


def test_signed_area_flips_sign_under_reflection(rng):
    f = rhombus()
    p = spread_positions(rng)
    mirrored = p * [1, -1]
    np.testing.assert_allclose(fm.signed_areas(f, mirrored), -fm.signed_areas(f, p))
    # counter-clockwise unit right triangle: +1/2
    assert fm.design.signed_area([0, 0], [1, 0], [0, 1]) == 0.5


def test_non_finite_and_unsafe_positions_raise(paper1):
    p = np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]])
    bad = p.copy()
    bad[2, 0] = np.nan
    with pytest.raises(fm.StateError, match="robots 3 are NaN"):
        fm.control(paper1, bad)
    close = p.copy()
    close[1] = [0.3, 0.0]
    with pytest.raises(fm.SafetyDistanceError, match="robots 1 and 2 are 0.3 m apart"):
        fm.control(paper1, close)
    with pytest.raises(fm.StateError, match=r"shape \(4, 2\)"):
        fm.potential(paper1, p[:3])
    with pytest.raises(fm.UnknownNameError, match="unknown law 'exact'"):
        fm.control(paper1, p, law="exact")


def test_batched_control_equals_one_at_a_time(rng):
    f = rhombus()
    batch = np.stack([[spread_positions(rng) for _ in range(3)] for _ in range(2)])  # (2, 3, 4, 2)
    for law in fm.LAWS:
        u = fm.control(f, batch, law)
        assert u.shape == batch.shape
        v = fm.potential(f, batch, law)
        assert v.shape == (2, 3)
        for a in range(2):
            for b in range(3):
                np.testing.assert_allclose(u[a, b], fm.control(f, batch[a, b], law), rtol=1e-14)
                assert v[a, b] == pytest.approx(fm.potential(f, batch[a, b], law), rel=1e-14)


def test_batched_errors_name_the_batch_item(rng):
    f = rhombus()
    batch = np.stack([spread_positions(rng) for _ in range(5)])
    batch[3, 1] = batch[3, 0] + [0.1, 0.0]
    with pytest.raises(fm.SafetyDistanceError, match=r"in batch item \(3,\)"):
        fm.control(f, batch)


def test_min_pair_distance_batched_equals_brute_force(rng):
    from formation.geometry import min_pair_distance

    batch = rng.normal(size=(6, 5, 2))
    dist, pair = min_pair_distance(batch)
    for b in range(6):
        brute = min(
            (np.linalg.norm(batch[b, i] - batch[b, j]), (i, j))
            for i in range(5)
            for j in range(i + 1, 5)
        )
        assert dist[b] == pytest.approx(brute[0], rel=1e-15)
        assert tuple(pair[b]) == brute[1]
        assert min_pair_distance(batch[b]) == (pytest.approx(brute[0], rel=1e-15), brute[1])


def test_min_pair_distance_k_d_tree_path_equals_dense(rng, monkeypatch):
    from formation import geometry

    p = rng.uniform(0, 10, size=(3, 90, 2))  # above the dense limit of 64 robots
    assert p.shape[1] > geometry.DENSE_PAIRS_UP_TO
    tree_dist, tree_pair = geometry.min_pair_distance(p)
    monkeypatch.setattr(geometry, "DENSE_PAIRS_UP_TO", 10**6)
    dense_dist, dense_pair = geometry.min_pair_distance(p)
    np.testing.assert_allclose(tree_dist, dense_dist, rtol=1e-14)
    np.testing.assert_array_equal(tree_pair, dense_pair)


def test_bound_function_equals_control_on_every_backend(rng):
    """Law.function (the batch evaluator the engines use) gives Law.control's values."""
    s = get_scenario("paper-2-designed")
    f = s.formation
    p = s.desired_shape + rng.normal(0, 0.05, (4, 2))
    batch = s.desired_shape + rng.normal(0, 0.05, (6, 4, 2))
    expected = fm.Law("gradient", "linear", backend="numpy").control(f, p)
    for backend in ("auto", "numpy"):
        fn = fm.Law("gradient", "linear", backend=backend).function(f)
        np.testing.assert_allclose(fn(p), expected, rtol=1e-12)
        np.testing.assert_allclose(
            fn(batch)[4], fm.Law("gradient", "linear").control(f, batch[4]), rtol=1e-12
        )
    avoid = fm.Law(avoid_radius=6.0)  # robots 2 and 4 (no edge) are 5.5 m apart
    np.testing.assert_array_equal(avoid.function(f)(p), avoid.control(f, p))
    assert np.abs(avoid.control(f, p) - fm.Law().control(f, p)).max() > 1e-6


def test_law_options_are_validated():
    f = rhombus()  # delta = 0.5 m
    p = np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]])
    with pytest.raises(fm.OptionError, match="avoid_raduis"):
        fm.Law().replace(avoid_raduis=1.0)
    with pytest.raises(fm.OptionError, match="avoid_radius must be > 0"):
        fm.Law(avoid_radius=-1.0)
    with pytest.raises(fm.OptionError, match="sensing radius > delta"):
        fm.Law(avoid_radius=0.4).control(f, p)
    with pytest.raises(fm.UnknownNameError, match="unknown attraction 'cubic'"):
        fm.Law(attraction="cubic")
    with pytest.raises(fm.OptionError, match="formation.Law"):
        fm.control(f, p, law=3)
    # a name is the Law of that name
    np.testing.assert_array_equal(fm.control(f, p, "gradient"), fm.Law("gradient").control(f, p))
    assert fm.Law.coerce(None) == fm.Law() and fm.Law.coerce("gradient") == fm.Law("gradient")

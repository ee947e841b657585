"""Claims report support: the extra equilibria it reports, and the proximity barrier.

The barrier (derivations/proximity.py) must equal its sympy derivation in numpy and CasADi,
vanish with zero slope beyond the sensing radius, and enter law.control and law.potential so
that the control stays the exact negative gradient (CasADi AD and finite differences).
"""

import warnings

import casadi as ca
import numpy as np
import pytest
import sympy as sp

import formation as fm
from derivations import potentials as pot
from derivations import proximity as px
from formation import law as law_mod
from formation._generated import proximity as gen
from formation._mathns import CASADI, NUMPY
from formation.analysis import ZERO_TOL, equilibrium, stability
from formation.scenarios import get_scenario
from formation.sweep import SweepSpec, run_sweep
from tests.conftest import REL_TOL_FINITE_DIFF, REL_TOL_SAME_FORMULA, rhombus

#: |U| at a re-solved equilibrium, m/s (the claim the report makes for every cluster).
EQUILIBRIUM_TOL = 1e-9
#: reported invariants are printed to 4 decimals; Newton must land within that rounding.
REPORTED_DIGITS_TOL = 1e-4

PROX_SYMBOLS = (pot.dx, pot.dy, px.k_p, pot.delta, px.alpha_p, px.r_s)


def _lambdified(expr):
    naive = {"coth": lambda x: 1 / np.tanh(x), "csch": lambda x: 1 / np.sinh(x)}
    return sp.lambdify(PROX_SYMBOLS, expr, modules=[naive, "numpy"])


def _pairs_inside(rng, n=60):
    """Random non-neighbour pair vectors with delta < r < R_s, and barrier parameters."""
    delta = rng.uniform(0.1, 1.0, n)
    r_s = delta + rng.uniform(0.3, 2.0, n)
    r = delta + rng.uniform(0.02, 1.0, n) * (r_s - delta)
    angle = rng.uniform(-np.pi, np.pi, n)
    k_p, alpha_p = rng.uniform(0.2, 3.0, n), rng.uniform(0.5, 2.0, n)
    return (r * np.cos(angle), r * np.sin(angle), k_p, delta, alpha_p, r_s)


# --- the derivation --------------------------------------------------------------------------


def test_barrier_value_slope_and_curvature_vanish_at_the_sensing_radius():
    assert px.matches_at_radius() == [0, 0, 0]


def test_barrier_slope_is_concave_so_the_term_is_repulsive():
    assert px.third_derivative_is_negative()
    r = np.linspace(0.52, 0.999, 200)
    fx, fy = gen.proximity_force(NUMPY, r, 0 * r, 0.85, 0.5, 1.0, 1.0)
    assert np.all(fx > 0)  # robot i at +x of j is pushed further to +x
    np.testing.assert_array_equal(fy, 0.0)
    psi = gen.proximity_tension(NUMPY, r, 0 * r, 0.85, 0.5, 1.0, 1.0)
    assert np.all(psi > 0) and np.all(np.diff(psi) < 0)


# --- generated = sympy = CasADi --------------------------------------------------------------


def test_proximity_kernels_numpy_equal_sympy_and_casadi(rng):
    args = _pairs_inside(rng)
    expected = [_lambdified(e)(*args) for e in px.proximity_force()]
    got = gen.proximity_force(NUMPY, *args)
    cas = gen.proximity_force(CASADI, *map(ca.DM, args))
    for e, g, c in zip(expected, got, cas):
        np.testing.assert_allclose(g, e, rtol=REL_TOL_SAME_FORMULA * 100, atol=1e-12)
        np.testing.assert_allclose(np.array(c).ravel(), e, rtol=REL_TOL_SAME_FORMULA * 100)
    tension = _lambdified(px.proximity_tension())(*args)
    np.testing.assert_allclose(
        gen.proximity_tension(NUMPY, *args), tension, rtol=REL_TOL_SAME_FORMULA * 100, atol=1e-12
    )


def test_proximity_force_is_minus_the_casadi_gradient_of_its_tension(rng):
    d = ca.SX.sym("d", 2)
    params = (0.85, 0.5, 1.3, 1.2)
    tension = gen.proximity_tension(CASADI, d[0], d[1], *params)
    grad = ca.Function("g", [d], [-ca.gradient(tension, d)])
    args = _pairs_inside(rng, 20)
    for n in range(20):
        r = np.hypot(args[0][n], args[1][n])
        point = np.array([args[0][n], args[1][n]]) * (0.5 + 0.65 * rng.uniform()) / r
        got = gen.proximity_force(NUMPY, point[0], point[1], *params)
        np.testing.assert_allclose(np.array(grad(point)).ravel(), got, rtol=1e-12, atol=1e-12)


# --- in the law -------------------------------------------------------------------------------


def _close_pair_positions(rng):
    """Rhombus-like positions with robots 2 and 4 (no edge) within 0.6-0.95 m of each other."""
    while True:
        p = np.array([[0, 0], [0.55, 0.5], [1.1, 0], [0.55, 0.5]]) + rng.normal(0, 0.15, (4, 2))
        p[3] = p[1] + rng.uniform(0.6, 0.95) * np.array([1.0, 0.0])
        d = np.linalg.norm(p[:, None] - p[None], axis=-1) + 9 * np.eye(4)
        if d.min() > 0.55:
            return p


@pytest.mark.parametrize("law", fm.LAWS)
def test_control_with_barrier_is_minus_gradient_ad_and_finite_differences(rng, law):
    f = rhombus()
    opts = {"avoid_radius": 1.0, "avoid_gain": 1.5, "avoid_width": 0.6}
    p = _close_pair_positions(rng)
    u = fm.control(f, p, law, **opts)
    assert np.abs(u - fm.control(f, p, law)).max() > 1e-2  # the barrier is active here
    sym = ca.SX.sym("P", 4, 2)
    ad = ca.Function("g", [sym], [-ca.gradient(fm.potential(f, sym, law, **opts), sym)])
    np.testing.assert_allclose(np.array(ad(p)), u, rtol=REL_TOL_SAME_FORMULA * 100, atol=1e-10)
    h = 1e-6
    fd = np.zeros_like(p)
    for idx in np.ndindex(p.shape):
        step = np.zeros_like(p)
        step[idx] = h
        up = fm.potential(f, p + step, law, **opts)
        fd[idx] = -(up - fm.potential(f, p - step, law, **opts)) / (2 * h)
    np.testing.assert_allclose(fd, u, rtol=REL_TOL_FINITE_DIFF, atol=1e-6)
    casadi_u = ca.Function("u", [sym], [fm.control(f, sym, law, **opts)])
    np.testing.assert_allclose(np.array(casadi_u(p)), u, rtol=REL_TOL_SAME_FORMULA)


def test_barrier_is_zero_beyond_the_radius_and_smooth_across_it(rng):
    f = rhombus()
    p = _close_pair_positions(rng)
    gap = np.linalg.norm(p[1] - p[3])
    for law in fm.LAWS:
        beyond = {"avoid_radius": 0.99 * gap}  # the only non-neighbour pair is outside R_s
        np.testing.assert_array_equal(
            fm.control(f, p, law, **beyond), fm.control(f, p, law, backend="numpy")
        )
        assert fm.potential(f, p, law, **beyond) == fm.potential(f, p, law)
        sym = ca.SX.sym("P", 4, 2)
        ad = ca.Function("g", [sym], [ca.gradient(fm.potential(f, sym, law, **beyond), sym)])
        np.testing.assert_allclose(np.array(ad(p)), -fm.control(f, p, law), rtol=1e-12)
        # just inside the radius the push grows like (R_s - r)^2: psi' and psi'' vanish at R_s
        push = [
            np.abs(fm.control(f, p, law, avoid_radius=gap + eps) - fm.control(f, p, law)).max()
            for eps in (1e-3, 5e-4)
        ]
        assert push[0] > 0 and push[0] / push[1] == pytest.approx(4.0, rel=0.02)


def test_barrier_inputs_are_checked(paper1):
    p = np.array([[0, 0], [0.55, 0.9], [1.1, 0], [0.75, 0.9]])  # robots 2 and 4 0.2 m apart
    assert np.all(np.isfinite(fm.control(paper1, p)))  # the paper's law does not look
    with pytest.raises(fm.SafetyDistanceError, match="robots 2 and 4 \\(not neighbours\\)"):
        fm.control(paper1, p, avoid_radius=1.0)
    with pytest.raises(ValueError, match="avoid_radius must be a sensing radius > delta"):
        fm.control(paper1, p + [[0, 0], [0, 0], [0, 0], [0.6, 0]], avoid_radius=0.4)
    assert law_mod.non_neighbour_pairs(paper1)[0].tolist() == [1]


def test_barrier_sweep_has_fewer_runs_closer_than_delta():
    spec = dict(runs=40, seed=1, t_final=10.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # rejected DOP853 trial steps
        plain = run_sweep(SweepSpec("paper-1", **spec), workers=1)
        guarded = run_sweep(
            SweepSpec("paper-1", law_options={"avoid_radius": 1.0}, **spec), workers=1
        )
    delta = get_scenario("paper-1").formation.delta
    close_plain = int(np.sum(plain.columns["min_pair_distance"] < delta))
    close_guarded = int(np.sum(guarded.columns["min_pair_distance"] < delta))
    assert close_plain >= 5  # the paper's law lets robots 2 and 4 collide in many runs
    assert close_guarded < close_plain
    assert close_guarded == 0


# --- the equilibria the claims report lists -------------------------------------------------

#: (K_T, edge lengths 1-2, 2-3, 3-4, 4-1, 1-3 in m, signed areas 1-2-3, 1-3-4 in m^2, saddle?)
#: as printed by reports/claims.py for paper-1 with the printed law.
REPORTED = [
    (0.0, (1.2355, 1.2355, 1.2355, 1.2355, 1.2355, 0.6609, -0.6609), False),  # folded, 2 = 4
    (0.0, (1.0112, 1.0112, 1.2355, 1.2355, 2.0224, 0.0, -0.7177), True),  # 2 on the diagonal
    (5.0, (1.1664, 1.1664, 1.1664, 1.1664, 1.0939, -0.5635, -0.5635), False),  # desired
    (5.0, (0.9845, 0.9845, 1.1949, 1.1949, 0.9481, 0.4090, -0.5200), False),  # half folded
    (5.0, (1.0093, 1.0093, 1.0093, 1.0093, 0.8453, 0.3874, 0.3874), False),  # distorted mirror
    (5.0, (0.8920, 0.8920, 1.1218, 1.1218, 1.3512, 0.3935, -0.6051), True),
]


def _rebuild(v):
    """Rhombus positions from invariants: 1 at the origin, 3 on +x, 2 and 4 from the areas."""
    e12, e23, e34, e41, e13, a123, a134 = v
    x2 = (e12**2 - e23**2 + e13**2) / (2 * e13)
    x4 = (e41**2 - e34**2 + e13**2) / (2 * e13)
    return np.array([[0, 0], [x2, -2 * a123 / e13], [e13, 0], [x4, 2 * a134 / e13]])


@pytest.mark.parametrize("k_t, values, saddle", REPORTED)
def test_reported_equilibria_have_zero_gradient_and_the_stated_stability(k_t, values, saddle):
    f = get_scenario("paper-1").formation.with_params(k_t=k_t)
    e = equilibrium(f, _rebuild(values))
    assert e.residual < EQUILIBRIUM_TOL
    got = np.r_[e.edge_lengths, e.signed_areas]
    np.testing.assert_allclose(got, values, atol=REPORTED_DIGITS_TOL)
    st = stability(f, e.positions)
    position = np.sort(np.linalg.eigvals(st.system.A[:8, :8]).real)
    assert np.sum(np.abs(position) < ZERO_TOL) == 3  # rigid motions only
    assert (position.max() > ZERO_TOL) == saddle

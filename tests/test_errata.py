"""The errata table: every row is recomputed here by an independent route.

Lengths of the linear form are checked against Eq. 13 in closed form (``math.asinh``), those of
the quadratic form against Eq. 8's stationarity r = csch^2((r - delta)/k) / k written with
``math.sinh``; neither goes through the generated kernels or the root finder under test.
"""

import math

import numpy as np
import pytest
import sympy as sp

import formation as fm
from derivations import errata
from derivations import kinematics as kin
from tests.conftest import REL_TOL_SAME_FORMULA, rhombus

#: root finding stops at ~1e-15 m; the closed forms round at ~1e-16 relative.
TOL_ROOT = 1e-12
#: central differences (h = 1e-6 m) of a potential of size ~1: truncation + rounding ~1e-8.
TOL_FINITE_DIFF = 1e-6


def eq13(k, delta):
    """Eq. 13 by hand: delta + k acsch(sqrt(k)) = delta + k asinh(1 / sqrt(k))."""
    return delta + k * math.asinh(1 / math.sqrt(k))


def quadratic_residual(r, k, delta):
    """d/dr of Eq. 8's coth((r - delta)/k) + r^2/2, written out by hand."""
    return r - 1 / (k * math.sinh((r - delta) / k) ** 2)


@pytest.fixture(scope="module")
def params():
    return {(r["experiment"], r["quantity"]): r for r in errata.parameter_findings()}


def number(params, experiment, quantity):
    return params[(f"experiment {experiment}", quantity)]["number"]


# --- parameter rows ---------------------------------------------------------------------------


def test_equilateral_side_inverts_the_area_formula():
    assert errata.equilateral_side(-math.sqrt(3) / 4) == pytest.approx(1.0, rel=1e-15)
    for s_star in (-0.43301, -4.3301):
        side = errata.equilateral_side(s_star)
        assert math.sqrt(3) / 4 * side**2 == pytest.approx(abs(s_star), rel=1e-14)


def test_sides_implied_by_the_papers_areas(params):
    # -0.43301 is sqrt(3)/4 rounded to 5 digits; -4.3301 is ten times it: side sqrt(10) m
    assert number(params, 1, "side implied by S*") == pytest.approx(1.0, abs=5e-6)
    side2 = number(params, 2, "side implied by S*")
    assert side2 == pytest.approx(math.sqrt(10) * number(params, 1, "side implied by S*"))
    assert side2 == pytest.approx(math.sqrt(10), abs=2e-5)


@pytest.mark.parametrize("exp,k,delta", [(1, 0.85175781, 0.5), (2, 8.5175781, 1.0)])
def test_edge_lengths_from_the_printed_k(params, exp, k, delta):
    linear = number(params, exp, "edge length from k (linear)")
    quadratic = number(params, exp, "edge length from k (quadratic)")
    assert linear == pytest.approx(eq13(k, delta), rel=TOL_ROOT)
    assert abs(quadratic_residual(quadratic, k, delta)) < TOL_ROOT * 1e3  # slope of d phi >= 1


def test_edge_lengths_hand_values(params):
    # experiment 1: Eq. 13 gives delta + 0.8 m; neither form gives the stated 1 m
    assert number(params, 1, "edge length from k (linear)") == pytest.approx(1.3, abs=1e-5)
    assert number(params, 1, "edge length from k (quadratic)") == pytest.approx(1.23546, abs=1e-5)
    assert number(params, 2, "edge length from k (quadratic)") == pytest.approx(2.74819, abs=1e-5)


def test_k_for_the_intended_lengths(params):
    k1 = number(params, 1, "k for the stated 1 m (linear)")
    assert eq13(k1, 0.5) == pytest.approx(1.0, rel=TOL_ROOT)
    # at r = 1 m the two stationarity conditions coincide (they differ by r - 1)
    assert number(params, 1, "k for the stated 1 m (quadratic)") == pytest.approx(k1, rel=1e-10)
    side = errata.equilateral_side(-4.3301)
    k2_lin = number(params, 2, "k for the S* side (linear)")
    k2_quad = number(params, 2, "k for the S* side (quadratic)")
    assert eq13(k2_lin, 1.0) == pytest.approx(side, rel=TOL_ROOT)
    assert abs(quadratic_residual(side, k2_quad, 1.0)) < 1e-9


def test_delta_readings(params):
    d_lin = number(params, 1, "delta that makes k give the stated 1 m (linear)")
    d_quad = number(params, 1, "delta that makes k give the stated 1 m (quadratic)")
    k1 = 0.85175781
    assert d_lin == pytest.approx(1.0 - k1 * math.asinh(1 / math.sqrt(k1)), abs=1e-13)
    assert abs(quadratic_residual(1.0, k1, d_quad)) < 1e-9
    assert d_lin == pytest.approx(0.2, abs=1e-5)
    side, k2 = errata.equilateral_side(-4.3301), 8.5175781
    d2_lin = number(params, 2, "delta that makes k give the S* side (linear)")
    d2_quad = number(params, 2, "delta that makes k give the S* side (quadratic)")
    assert d2_lin == pytest.approx(side - k2 * math.asinh(1 / math.sqrt(k2)), abs=1e-12)
    assert abs(quadratic_residual(side, k2, d2_quad)) < 1e-9


def test_delta_for_length_refuses_an_unreachable_length():
    with pytest.raises(ValueError, match="no safety distance"):
        errata.delta_for_length(8.5175781, 1.0, "linear")  # k alone already gives 2.86 m


def test_printed_k_is_eq13_at_delta_02_to_five_digits(params):
    k_exact, diff, rel = number(params, 1, "k for 1 m at delta = 0.2 m (Eq. 13)")
    assert eq13(k_exact, 0.2) == pytest.approx(1.0, rel=TOL_ROOT)
    assert diff == pytest.approx(0.85175781 - k_exact, rel=1e-12)
    assert 1e-5 < -diff < 2e-5 and rel == pytest.approx(diff / k_exact)
    quad, lin = number(params, 1, "edge from printed k at delta = 0.2 m")
    assert lin == pytest.approx(eq13(0.85175781, 0.2), rel=TOL_ROOT)
    assert abs(quadratic_residual(quad, 0.85175781, 0.2)) < 1e-9
    assert 0 < 1 - lin < 1e-5 and 0 < 1 - quad < 1e-5


def test_bisection_midpoints_by_hand():
    mids = errata.bisection_midpoints(lambda x: x - 0.3, 0.0, 1.0, 4)
    assert mids == [0.5, 0.25, 0.375, 0.3125]


def test_printed_k_is_a_dyadic_midpoint_of_0_8_to_0_9(params):
    mid, step = number(params, 1, "printed k as a bisection midpoint")
    assert step == 9
    assert mid == pytest.approx(0.8 + 0.1 * 265 / 512, abs=1e-15)
    assert f"{mid:.8f}" == "0.85175781"


def test_experiment_2_has_no_single_scale_factor(params):
    assert number(params, 2, "ratios to experiment 1: k, S*, delta") == pytest.approx(
        (10, 10, 2), rel=1e-12
    )
    c = math.sqrt(10)
    quad, lin = number(params, 2, f"scale invariance, c = sqrt(10) = {c:.5f}")
    by_hand = eq13(c * 0.85175781, c * 0.5) / (c * eq13(0.85175781, 0.5))
    assert lin == pytest.approx(by_hand, rel=TOL_ROOT)
    assert abs(quad - 1) > 0.1 and abs(lin - 1) > 0.1
    quad2, lin2 = number(params, 2, "edge from printed k at delta = 0.2 m")
    assert lin2 == pytest.approx(eq13(8.5175781, 0.2), rel=TOL_ROOT)
    assert abs(quadratic_residual(quad2, 8.5175781, 0.2)) < 1e-9


def test_parameter_rows_have_all_fields(params):
    for row in params.values():
        assert row["value"] and row["how"] and row["experiment"].startswith("experiment")


# --- equation rows ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def equation_rows():
    """Eq. 1-17 from the sympy derivations (about 5 s): derived once for this module."""
    return errata.equation_findings()


def test_equation_rows_cover_eq1_to_eq17_in_order(equation_rows):
    rows = equation_rows
    assert [r["equation"] for r in rows] == [f"Eq. {n}" for n in range(1, 18)]
    for r in rows:
        assert r["status"] and r["evidence"] and "`" in r["package uses"]


def test_package_uses_names_resolve_and_bad_names_fail():
    assert errata.resolve("formation.design.k_for_length") is fm.design.k_for_length
    assert errata.resolve("formation.MecanumGeometry.inverse") is fm.MecanumGeometry.inverse
    with pytest.raises(AttributeError):
        errata.resolve("formation.design.no_such_function")


def test_eq14_package_uses_matches_finite_differences_of_eq12():
    check = errata.eq14_numeric_check()
    # Eq. 12 counts each edge in V_i and V_j (2); each triangle in 3 V_T, Eq. 16 is 2 x grad (3/2)
    assert check["edge_ratio"] == pytest.approx(2.0, rel=TOL_FINITE_DIFF)
    assert check["area_ratio"] == pytest.approx(1.5, rel=TOL_FINITE_DIFF)
    assert check["gradient"] < TOL_FINITE_DIFF < 0.1 < check["printed"]
    text = errata.package_uses("Eq. 14")
    assert "law='printed' (default)" in text and "2 U_N + 1.5 U_T" in text


def test_eq12_literal_equals_the_package_potential(rng):
    f = rhombus()
    p = np.array([[0.0, 0.0], [0.4, 1.1], [1.3, 0.1], [0.6, -0.9]]) + rng.uniform(
        -0.05, 0.05, (4, 2)
    )
    assert errata.eq12_literal(f, p) == pytest.approx(
        fm.potential(f, p, law="gradient"), rel=REL_TOL_SAME_FORMULA
    )


# --- text errata ------------------------------------------------------------------------------


def test_eq13_text_barrier_is_one_sided():
    assert errata.barrier_one_sided_limits() == (sp.oo, -sp.oo)
    k, delta = 0.85175781, 0.5

    def phi(r):
        return 1 / math.tanh((r - delta) / k) + r**2 / 2

    assert phi(delta + 1e-6) > 1e5 and phi(delta - 1e-6) < -1e5
    slope = errata.max_slope_inside(k, delta)
    assert slope < 0
    # by hand at r = delta / 2: r - csch^2((r - delta)/k) / k, and the max is no smaller
    assert slope >= quadratic_residual(delta / 2, k, delta)


def test_eq16_index_leaves_p_k_unbound():
    from derivations import potentials as pot

    assert errata.eq16_unbound_symbols() == {pot.xk, pot.yk}


def test_eq5_printed_factor_needs_angular_speeds():
    assert errata.eq5_rim_speed_factor() == kin.R
    # by hand: (corrected Eq. 5) @ (printed Eq. 4) = R I, so Eq. 5 undoes Eq. 4 only up to R
    product = sp.simplify(kin.eq5_printed_corrected() * kin.EQ4_PRINTED)
    assert product == kin.R * sp.eye(3)


def test_text_rows_statuses():
    rows = {r["equation"]: r for r in errata.text_findings()}
    assert set(rows) == {"Eq. 5 (units)", "Eq. 13 (text)", "Eq. 14 (text)", "Eq. 16 (index), T_i"}
    for name in ("Eq. 5 (units)", "Eq. 13 (text)", "Eq. 16 (index), T_i"):
        assert rows[name]["status"] == "typo, corrected form"
    assert rows["Eq. 14 (text)"]["status"] == "inconsistent with Eq. 15-16, both implemented"


def test_all_findings_sorted_by_equation_number(equation_rows, monkeypatch):
    monkeypatch.setattr(errata, "equation_findings", lambda: equation_rows)
    rows = errata.all_findings()
    numbers = [int(r["equation"].split()[1]) for r in rows]
    assert numbers == sorted(numbers) and len(rows) == 17 + 4
    assert rows[numbers.index(13)]["equation"] == "Eq. 13"  # the numbered row comes first


def test_markdown_table_escapes_pipes():
    table = errata.markdown_table([{"a": "x | y", "b": 1}], ["a", "b"])
    assert table.splitlines() == ["| a | b |", "| --- | --- |", "| x \\| y | 1 |"]

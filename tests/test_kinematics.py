"""Mecanum kinematics: derived = printed (where the paper is right), generated = sympy = CasADi."""

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

import formation as fm
from derivations import kinematics as kin
from formation.kinematics import DEFAULT_GEOMETRY, saturate
from tests.conftest import REL_TOL_SAME_FORMULA

GEOM = fm.MecanumGeometry(wheel_radius=0.05, l1=0.15, l2=0.2)
SUBS = {kin.R: GEOM.wheel_radius, kin.L1: GEOM.l1, kin.L2: GEOM.l2}


def test_eq2_is_the_rigid_body_velocity_of_the_stated_wheel_layout():
    for wheel in range(1, 5):
        for c in range(2):
            assert sp.simplify(kin.EQ2[wheel][c] - kin.rigid_body_wheel_velocity(wheel)[c]) == 0


def test_eq3_derived_from_roller_constraints_equals_printed():
    assert sp.simplify(kin.eq3_derived() - kin.EQ3_PRINTED) == sp.zeros(4, 1)
    assert kin.eq4_derived() == kin.EQ4_PRINTED


def test_eq5_as_printed_is_4x4_and_its_fix_is_the_pseudo_inverse():
    assert kin.EQ5_PRINTED.shape == (4, 4)
    assert kin.EQ5_PRINTED.row(0) == kin.EQ5_PRINTED.row(2)
    assert sp.simplify(kin.eq5_printed_corrected() - kin.eq5_derived()) == sp.zeros(3, 4)
    # and it is a left inverse of Eq. 4 / R
    assert sp.simplify(kin.eq5_derived() * kin.eq4_wheel_speed_matrix()) == sp.eye(3)


def test_eq7_equals_eq4_composed_with_rotation_symbolically():
    assert kin.is_zero(kin.eq7_derived() - kin.EQ7_PRINTED)


def test_eq7_equals_eq4_composed_with_rotation_numerically(rng):
    printed = sp.lambdify((kin.theta, kin.L1, kin.L2), kin.EQ7_PRINTED)
    for theta in rng.uniform(-np.pi, np.pi, 10):
        rates = rng.normal(size=3)
        expected = printed(theta, GEOM.l1, GEOM.l2) @ rates / GEOM.wheel_radius
        np.testing.assert_allclose(GEOM.inverse_world(theta, rates), expected, rtol=1e-12)
        body = GEOM.world_to_body(theta, rates)
        np.testing.assert_allclose(GEOM.inverse(body), expected, rtol=1e-12)


def test_hand_checkable_cases():
    # R = 0.05 m: 1 m/s is 20 rad/s on every wheel; l1 + l2 = 0.35 m: 1 rad/s is 7 rad/s.
    np.testing.assert_allclose(GEOM.inverse([1.0, 0, 0]), [20, 20, 20, 20])
    np.testing.assert_allclose(GEOM.inverse([0, 1.0, 0]), [-20, 20, 20, -20])  # strafe left
    np.testing.assert_allclose(GEOM.inverse([0, 0, 1.0]), [-7, 7, -7, 7])  # turn left
    np.testing.assert_allclose(GEOM.forward([20, 20, 20, 20]), [1, 0, 0])


@pytest.mark.parametrize("theta", [0.0, 0.7, -2.1])
def test_numpy_equals_sympy_equals_casadi(rng, theta):
    twist = rng.normal(size=3)
    inv_sym = (kin.eq4_wheel_speed_matrix() * sp.Matrix(twist)).subs(SUBS)
    expected = np.array(inv_sym, dtype=float).ravel()
    np.testing.assert_allclose(GEOM.inverse(twist), expected, rtol=REL_TOL_SAME_FORMULA)
    wheels = rng.normal(size=4)
    fwd_sym = (kin.eq5_derived() * sp.Matrix(wheels)).subs(SUBS)
    np.testing.assert_allclose(
        GEOM.forward(wheels), np.array(fwd_sym, dtype=float).ravel(), rtol=REL_TOL_SAME_FORMULA
    )
    world_sym = kin.eq6_rotation(theta) * sp.Matrix(twist)
    np.testing.assert_allclose(
        GEOM.body_to_world(theta, twist), np.array(world_sym, dtype=float).ravel(), rtol=1e-12
    )
    for method, arg in ((GEOM.inverse, twist), (GEOM.forward, wheels)):
        sym = ca.SX.sym("u", arg.size)
        f = ca.Function("f", [sym], [method(sym)])
        np.testing.assert_allclose(np.array(f(arg)).ravel(), method(arg), rtol=1e-12)
    th, rates = ca.SX.sym("th"), ca.SX.sym("r", 3)
    f = ca.Function("f", [th, rates], [GEOM.inverse_world(th, rates)])
    np.testing.assert_allclose(
        np.array(f(theta, twist)).ravel(), GEOM.inverse_world(theta, twist), rtol=1e-12
    )


def test_vectorised_over_many_robots(rng):
    twists = rng.normal(size=(7, 3))
    stacked = GEOM.inverse(twists)
    assert stacked.shape == (7, 4)
    np.testing.assert_allclose(stacked[3], GEOM.inverse(twists[3]))
    thetas = rng.uniform(-3, 3, 7)
    np.testing.assert_allclose(
        GEOM.inverse_world(thetas, twists)[5], GEOM.inverse_world(thetas[5], twists[5])
    )


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-5, 5), min_size=3, max_size=3), st.floats(-np.pi, np.pi))
def test_forward_inverts_inverse(twist, theta):
    np.testing.assert_allclose(GEOM.forward(GEOM.inverse(twist)), twist, atol=1e-12)
    world = GEOM.body_to_world(theta, twist)
    np.testing.assert_allclose(GEOM.world_to_body(theta, world), twist, atol=1e-12)


def test_bad_geometry_and_inputs_raise_clearly():
    with pytest.raises(fm.OptionError, match="wheel_radius must be > 0 in m"):
        fm.MecanumGeometry(-0.05, 0.15, 0.2)
    with pytest.raises(fm.StateError, match=r"shape \(\.\.\., 3\)"):
        GEOM.inverse([1.0, 2.0])
    with pytest.raises(fm.StateError, match="NaN or inf"):
        GEOM.forward([1.0, np.nan, 0, 0])
    with pytest.raises(fm.StateError, match="theta"):
        GEOM.inverse_world(np.inf, [0, 0, 0])


def _rotation(theta):
    """Body-to-world rotation of a heading theta: the body x axis points at (cos, sin)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


@pytest.mark.parametrize("theta", [0.5, -1.3, 2.8])
def test_world_wheel_map_is_the_body_map_of_the_rotated_twist(rng, theta):
    """Eq. 7 at heading theta = Eq. 4 of (R(theta)^T v, thetadot); a flipped rotation fails."""
    world = rng.normal(size=3)
    body = np.concatenate([_rotation(theta).T @ world[:2], world[2:]])
    np.testing.assert_allclose(GEOM.inverse_world(theta, world), GEOM.inverse(body), rtol=1e-12)
    np.testing.assert_allclose(GEOM.world_to_body(theta, world), body, rtol=1e-12, atol=1e-15)
    back = np.concatenate([_rotation(theta) @ body[:2], body[2:]])
    np.testing.assert_allclose(GEOM.body_to_world(theta, body), back, rtol=1e-12, atol=1e-15)
    # the check discriminates: R(-theta) (the sign error) gives different wheel speeds here
    flipped = np.concatenate([_rotation(-theta).T @ world[:2], world[2:]])
    assert np.abs(GEOM.inverse_world(theta, world) - GEOM.inverse(flipped)).max() > 1e-3
    # hand-checkable: driving along the world x axis with the robot turned by +90 degrees is
    # driving to the robot's right, vy = -1 m/s: wheels (20, -20, -20, 20) rad/s (R = 0.05 m)
    np.testing.assert_allclose(
        GEOM.inverse_world(np.pi / 2, [1.0, 0.0, 0.0]), [20, -20, -20, 20], atol=1e-12
    )


def test_saturate_keeps_direction_and_caps_the_peak(rng):
    limit = 5.0
    w = rng.normal(scale=8.0, size=(9, 4))
    w[0] = [1.0, -2.0, 0.5, 3.0]  # already inside the limit: untouched
    w[1] = [0.0, 0.0, 0.0, 0.0]  # standing still: untouched, no division by zero
    w[2] = [-10.0, 4.0, 2.0, 1.0]  # peak 10 on a negative wheel: halved
    got = saturate(w, limit)
    peak = np.abs(w).max(axis=1)
    np.testing.assert_allclose(np.abs(got).max(axis=1), np.minimum(peak, limit), rtol=1e-14)
    np.testing.assert_array_equal(got[:2], w[:2])
    np.testing.assert_allclose(got[2], [-5.0, 2.0, 1.0, 0.5], rtol=1e-15)
    # one positive factor per robot: the same direction of the wheel vector, hence of the twist
    scale = np.where(peak > limit, limit / np.where(peak > 0, peak, 1.0), 1.0)
    np.testing.assert_allclose(got, w * scale[:, None], rtol=1e-14)
    twist, saturated = DEFAULT_GEOMETRY.forward(w), DEFAULT_GEOMETRY.forward(got)
    np.testing.assert_allclose(saturated, twist * scale[:, None], rtol=1e-12, atol=1e-15)
    # CasADi (wheels on the rows, robots on the columns) gives the same values
    sym = ca.SX.sym("w", 4, len(w))
    fn = ca.Function("sat", [sym], [saturate(sym, limit)])
    np.testing.assert_allclose(np.array(fn(w.T)).T, got, rtol=1e-14, atol=1e-300)

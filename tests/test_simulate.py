"""Closed loop: reduction to the single integrator, sampled vs continuous, Lyapunov decrease."""

import numpy as np
import pytest

import formation as fm
from formation.analysis import EquilibriumError, equilibrium
from formation.scenarios import get_scenario
from formation.simulate import ClosedLoop, LoopOptions, SimulationError, simulate

SCEN = get_scenario("paper-1")


def test_wheel_level_loop_reduces_to_the_single_integrator(rng):
    """No saturation, no lag: pose rates = (U, heading hold) exactly, at any heading."""
    loop = ClosedLoop(SCEN.formation, SCEN.geometry, LoopOptions(law="gradient"))
    p = SCEN.initial_poses[:, :2] + rng.normal(scale=0.05, size=(4, 2))
    theta = rng.uniform(-np.pi, np.pi, 4)
    z = np.concatenate([p[:, 0], p[:, 1], theta])
    rates = np.array(loop.rhs_continuous(z)).ravel()
    u = fm.control(SCEN.formation, p, law="gradient")
    np.testing.assert_allclose(rates[:4], u[:, 0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(rates[4:8], u[:, 1], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(rates[8:], -2.0 * theta, rtol=1e-12)


def test_saturation_keeps_direction_and_caps_every_wheel(rng):
    loop = ClosedLoop(SCEN.formation, SCEN.geometry, LoopOptions(max_wheel_speed=5.0))
    free = ClosedLoop(SCEN.formation, SCEN.geometry, LoopOptions())
    z = np.concatenate([SCEN.initial_poses[:, 0], SCEN.initial_poses[:, 1], np.zeros(4)])
    capped = np.array(loop.command_fn(z)).reshape(4, 4)
    raw = np.array(free.command_fn(z)).reshape(4, 4)
    assert np.abs(capped).max(axis=1) == pytest.approx(np.full(4, 5.0))
    np.testing.assert_allclose(
        capped / np.linalg.norm(capped, axis=1, keepdims=True),
        raw / np.linalg.norm(raw, axis=1, keepdims=True),
        rtol=1e-12,
    )


def test_continuous_and_small_period_sampled_data_agree():
    opts = dict(law="printed", max_wheel_speed=10.0)
    cont = simulate(
        SCEN.formation, SCEN.initial_poses, 4.0, options=LoopOptions(**opts), n_samples=401
    )
    zoh = simulate(
        SCEN.formation, SCEN.initial_poses, 4.0, options=LoopOptions(control_period=0.01, **opts)
    )
    np.testing.assert_allclose(zoh.time, cont.time, atol=1e-12)
    # ZOH at 10 ms lags the continuous loop by ~ period/2 * speed (0.5 m/s): a few mm
    assert np.abs(zoh.positions - cont.positions).max() < 5e-3
    np.testing.assert_allclose(zoh.edge_lengths[-1], cont.edge_lengths[-1], atol=1e-6)


@pytest.mark.parametrize("law", fm.LAWS)
def test_potential_is_non_increasing_along_continuous_trajectories(law):
    r = simulate(SCEN.formation, SCEN.initial_poses, 3.0, options=LoopOptions(law=law))
    assert np.all(np.diff(r.potential) <= 1e-9 * np.abs(r.potential[:-1]) + 1e-12)
    assert r.potential[-1] < r.potential[0]


def test_centroid_is_conserved_without_saturation():
    r = simulate(SCEN.formation, SCEN.initial_poses, 3.0, options=LoopOptions(law="gradient"))
    drift = r.positions.mean(axis=1) - r.positions[0].mean(axis=0)
    assert np.abs(drift).max() < 1e-8


@pytest.mark.parametrize("name", ["paper-1", "paper-2"])
@pytest.mark.parametrize("law", fm.LAWS)
def test_equilibrium_solver_equals_long_simulation(name, law):
    s = get_scenario(name)
    e = equilibrium(s.formation, s.desired_shape, law)
    r = simulate(s.formation, s.initial_poses, 40.0, options=LoopOptions(law=law), n_samples=41)
    np.testing.assert_allclose(r.edge_lengths[-1], e.edge_lengths, atol=1e-6)
    np.testing.assert_allclose(r.signed_areas[-1], e.signed_areas, atol=1e-6)
    assert e.residual < 1e-9


@pytest.mark.parametrize("name", ["paper-1-designed", "paper-2-designed"])
def test_designed_gains_hit_the_desired_shape(name):
    s = get_scenario(name)
    for law in fm.LAWS:
        r = simulate(s.formation, s.initial_poses, 30.0, options=LoopOptions(law=law), n_samples=31)
        assert np.abs(r.edge_lengths[-1] - s.desired_lengths).max() < 1e-6
        assert np.abs(r.signed_areas[-1] - s.desired_areas).max() < 1e-6


def test_printed_parameters_miss_the_stated_lengths():
    e = equilibrium(SCEN.formation, SCEN.desired_shape, "printed")
    assert np.all(np.abs(e.edge_lengths - 1.0) > 0.09)  # sides 1.166 m, diagonal 1.094 m


def test_results_content():
    r = simulate(
        SCEN.formation,
        SCEN.initial_poses,
        2.0,
        options=LoopOptions(motor_time_constant=0.05, max_wheel_speed=10.0),
    )
    assert r.poses.shape == (41, 4, 3) and r.wheel_speeds.shape == (41, 4, 4)
    assert not np.allclose(r.wheel_speeds[1], r.wheel_commands[1])  # the lag shows
    np.testing.assert_allclose(r.twists, SCEN.geometry.forward(r.wheel_speeds), atol=1e-12)
    assert r.min_pair_distance.min() > SCEN.formation.delta
    assert 0 < r.settling_time < 2.0


def test_bad_inputs_raise_clearly():
    start = SCEN.initial_poses.copy()
    start[1, :2] = start[0, :2] + [0.2, 0.0]
    with pytest.raises(fm.SafetyDistanceError, match="robots 1 and 2"):
        simulate(SCEN.formation, start, 1.0)
    with pytest.raises(fm.StateError, match=r"shape \(4, 3\)"):
        simulate(SCEN.formation, SCEN.initial_poses[:, :2], 1.0)
    with pytest.raises(ValueError, match="control_period must be a positive"):
        LoopOptions(control_period=-0.1)
    with pytest.raises(fm.UnknownNameError, match="unknown law"):
        LoopOptions(law="exact")
    with pytest.raises(ValueError, match="t_final"):
        simulate(SCEN.formation, SCEN.initial_poses, 0.0)


def test_divergence_is_reported_with_time_not_a_casadi_traceback():
    with pytest.raises(SimulationError, match="diverged near t = .* control period"):
        simulate(SCEN.formation, SCEN.initial_poses, 5.0, options=LoopOptions(control_period=0.05))


def test_equilibrium_from_a_bad_guess_raises():
    collinear = np.array([[0.0, 0.0], [0.7, 0.0], [1.4, 0.0], [2.1, 0.0]])
    with pytest.raises((EquilibriumError, fm.SafetyDistanceError)):
        equilibrium(SCEN.formation, collinear[[0, 0, 2, 3]] + [[0, 0], [0.1, 0], [0, 0], [0, 0]])

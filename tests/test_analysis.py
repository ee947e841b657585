"""Linear analysis: zero modes, python-control cross-checks, the safe sampling period."""

import control
import numpy as np
import pytest

from formation.analysis import equilibrium, linearize, sampled_spectral_radius, stability
from formation.cli import main
from formation.scenarios import get_scenario
from formation.simulate import LoopOptions, SimulationError, simulate


@pytest.mark.parametrize("law", ["printed", "gradient"])
def test_three_zero_modes_and_real_stable_spectrum(law):
    s = get_scenario("paper-1")
    st = stability(s.formation, s.desired_shape, law)
    assert st.zero_modes == 3  # two translations, one rotation
    assert np.all(st.eigenvalues < 1e-8)
    assert isinstance(st.system, control.StateSpace)
    assert st.system.state_labels[:2] == ["x1", "x2"]


def test_casadi_jacobian_equals_control_linearize_of_the_nonlinear_system():
    s = get_scenario("paper-2")
    e = equilibrium(s.formation, s.desired_shape)
    lin = linearize(s.formation, e.positions)
    from formation.simulate import ClosedLoop

    loop = ClosedLoop(s.formation, s.geometry, LoopOptions())
    n = loop.n_states
    nl = control.nlsys(
        lambda t, x, u, params: np.array(loop.rhs_continuous(x)).ravel() + u,
        None,
        states=n,
        inputs=n,
        outputs=n,
    )
    x0 = np.concatenate([e.positions[:, 0], e.positions[:, 1], np.zeros(4)])
    fd = control.linearize(nl, x0, np.zeros(n))  # finite differences inside python-control
    np.testing.assert_allclose(lin.A, fd.A, atol=1e-5 * np.abs(lin.A).max())


def test_ad_hoc_bound_matches_control_c2d():
    s = get_scenario("paper-1")
    st = stability(s.formation, s.desired_shape)
    assert sampled_spectral_radius(st.system, 0.98 * st.max_control_period) < 1
    assert sampled_spectral_radius(st.system, 1.02 * st.max_control_period) > 1


@pytest.mark.parametrize("name", ["paper-1", "paper-2-designed"])
def test_safe_period_brackets_nonlinear_sampled_data_behaviour(name):
    s = get_scenario(name)
    st = stability(s.formation, s.desired_shape)
    e = equilibrium(s.formation, s.desired_shape)
    rng = np.random.default_rng(1)
    start = np.column_stack([e.positions + rng.normal(scale=1e-3, size=(4, 2)), np.zeros(4)])
    below = simulate(
        s.formation, start, 6.0, options=LoopOptions(control_period=0.95 * st.max_control_period)
    )
    assert np.abs(below.edge_lengths[-1] - e.edge_lengths).max() < 1e-6
    with pytest.raises(SimulationError, match="diverged"):
        simulate(
            s.formation,
            start,
            20.0,
            options=LoopOptions(control_period=1.05 * st.max_control_period),
        )


def test_predicted_settling_time_is_consistent_with_simulation():
    s = get_scenario("paper-1-designed")
    st = stability(s.formation, s.desired_shape)
    e = equilibrium(s.formation, s.desired_shape)
    start = np.column_stack([e.positions * 1.02, np.zeros(4)])  # a small, linear-regime step
    r = simulate(s.formation, start, 5.0, n_samples=2001)
    err = np.abs(r.edge_lengths - e.edge_lengths).max(axis=1)
    t_2pct = r.time[np.nonzero(err > 0.02 * err[0])[0][-1] + 1]
    # the slowest mode bounds the 2 % decay time from above (other modes decay faster)
    assert 0.5 * st.predicted_settling_time < t_2pct <= 1.05 * st.predicted_settling_time


def test_stability_cli_json(capsys):
    import json

    assert main(["stability", "paper-1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["zero_modes"] == 3 and out["slowest_rate"] > 0 and out["fastest_rate"] > 0
    assert out["max_control_period"] == pytest.approx(2 / max(abs(v) for v in out["eigenvalues"]))


def test_law_options_reach_the_equilibrium_linearisation_and_simulation():
    """With the proximity barrier the desired rhombus (2-4 at 2.06 m > R_s) is unchanged."""
    s = get_scenario("paper-1")
    opts = {"avoid_radius": 1.0}
    plain = equilibrium(s.formation, s.desired_shape)
    barrier = equilibrium(s.formation, s.desired_shape, law_options=opts)
    np.testing.assert_allclose(barrier.edge_lengths, plain.edge_lengths, atol=1e-12)
    st = stability(s.formation, s.desired_shape, law_options=opts)
    assert st.zero_modes == 3
    squeezed = np.column_stack([s.desired_shape * [1.0, 0.3], np.zeros(4)])  # 2-4 at 0.52 m
    r = simulate(s.formation, squeezed, 3.0, options=LoopOptions(law_options=opts))
    assert r.min_pair_distance.min() > s.formation.delta


def test_sampled_margin_without_lag_is_two_over_the_fastest_rate():
    from formation.analysis import max_control_period

    s = get_scenario("paper-1")
    st = stability(s.formation, s.desired_shape)
    assert max_control_period(s.formation, s.desired_shape) == pytest.approx(
        st.max_control_period, rel=1e-9
    )


def test_motor_lag_margin_brackets_the_nonlinear_loop():
    from formation.analysis import max_control_period

    s = get_scenario("paper-1")
    margins = [
        max_control_period(s.formation, s.desired_shape, motor_time_constant=tau)
        for tau in (0.01, 0.05)
    ]
    # the lag filters the held steps: for the rhombus it *raises* the margin above 2/max|lambda|
    assert min(margins) > stability(s.formation, s.desired_shape).max_control_period
    e = equilibrium(s.formation, s.desired_shape)
    rng = np.random.default_rng(3)
    start = np.column_stack([e.positions + rng.normal(scale=1e-3, size=(4, 2)), np.zeros(4)])
    tau = 0.05
    below = simulate(
        s.formation,
        start,
        30.0,
        options=LoopOptions(control_period=0.95 * margins[1], motor_time_constant=tau),
    )
    error = np.abs(below.edge_lengths - e.edge_lengths).max(axis=1)
    assert error[-1] < 0.1 * error[0]  # decaying (slowly: the spectral radius is close to 1)
    with pytest.raises(SimulationError, match="diverged"):
        simulate(
            s.formation,
            start,
            30.0,
            options=LoopOptions(control_period=1.05 * margins[1], motor_time_constant=tau),
        )

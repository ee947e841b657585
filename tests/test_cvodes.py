"""The cvodes engine's evaluation choices: chunked zero-order hold, Adams, buffers."""

import numpy as np

import formation as fm
from formation.engines import cvodes as cv
from formation.scenarios import get_scenario

SCEN = get_scenario("paper-1")
CVODES = {"abstol": 1e-12, "reltol": 1e-10, "max_num_steps": 200000, "show_eval_warnings": False}


def test_chunked_hold_equals_one_period_per_call(monkeypatch):
    spec = SCEN.spec(control_period=0.05, max_wheel_speed=10.0)
    loop = cv.ClosedLoop(SCEN.formation, SCEN.law, spec)
    z0, grid = loop.initial_state(SCEN.initial_poses), np.arange(61) * 0.05
    chunked = cv._integrate_held(loop, z0, grid, dict(CVODES, linear_multistep_method="adams"))
    monkeypatch.setattr(cv, "CHUNK", 1)
    single = cv._integrate_held(loop, z0, grid, dict(CVODES, linear_multistep_method="adams"))
    for a, b in zip(chunked, single, strict=True):
        np.testing.assert_array_equal(a, b)


def test_adams_run_matches_a_tight_reference():
    """Adams at rtol 1e-10 against CVODES at rtol 1e-13: the sampled poses to 1e-8 m."""
    run = fm.simulate(SCEN.formation, SCEN.initial_poses, 10.0, engine="cvodes")
    tight = fm.simulate(
        SCEN.formation, SCEN.initial_poses, 10.0, engine="cvodes", rtol=1e-13, atol=1e-15
    )
    assert np.abs(run.poses - tight.poses).max() < 1e-8
    # the commands (mapped over the samples in one call) are the kinematics of the law
    u = fm.Law().control(SCEN.formation, run.positions[0, -1])
    rates = np.column_stack([u, np.zeros(4)])
    expected = SCEN.geometry.inverse_world(run.headings[0, -1], rates)
    np.testing.assert_allclose(run.wheel_commands[0, -1], expected, atol=1e-9)


def test_stiff_motor_uses_bdf_and_agrees():
    spec = SCEN.spec(motor_time_constant=0.002)
    run = fm.simulate(SCEN.formation, SCEN.initial_poses, 3.0, spec=spec, engine="cvodes")
    tight = fm.simulate(
        SCEN.formation,
        SCEN.initial_poses,
        3.0,
        spec=spec,
        engine="cvodes",
        rtol=1e-13,
        atol=1e-15,
    )
    assert spec.motor_time_constant < cv.STIFF_LAG
    assert np.abs(run.poses - tight.poses).max() < 1e-8

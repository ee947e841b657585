"""Fault simulator: exact against the CVODES sampled-data loop, and every fault acts as expected."""

import numpy as np
import pytest

from formation import law as law_mod
from formation.faults import (
    SUCCESS_TOL,
    Faults,
    outcomes,
    reference_equilibrium,
    simulate_faults,
)
from formation.scenarios import get_scenario
from formation.simulate import LoopOptions, simulate
from formation.sweep import random_starts

# Without a lag both loops take the same exact constant-velocity step (CVODES integrates a
# constant): only rounding differs.
EXACT = 1e-9
# With a lag CVODES (rtol 1e-10) integrates the exponential the closed form gives exactly;
# its local errors accumulate over 400 periods to well below this.
LAG_AGREEMENT = 1e-6
BASE_PERIOD = 0.05  # s, the paper's CoppeliaSim step
BASE_WHEEL = 10.0  # rad/s: without a cap paper-1-designed diverges at 50 ms from these starts
SCENARIO = get_scenario("paper-1-designed")


@pytest.fixture(scope="module")
def reference():
    return reference_equilibrium(SCENARIO)


@pytest.fixture(scope="module")
def starts():
    """The scenario's own start and five random ones; the first five reach the rhombus."""
    return np.concatenate([SCENARIO.initial_poses[None, :, :2], random_starts(SCENARIO, 5, 3)])


def _run(starts, faults, period=BASE_PERIOD, t_final=10.0):
    return simulate_faults(SCENARIO.formation, starts, t_final, period, faults)


@pytest.fixture(scope="module")
def baseline(starts, reference):
    run = _run(starts, Faults(max_wheel_speed=BASE_WHEEL))
    return run, outcomes(run, reference)


@pytest.mark.parametrize("tau, tol", [(None, EXACT), (0.05, LAG_AGREEMENT)])
def test_matches_the_casadi_sampled_data_loop(tau, tol):
    period, t_final = 0.005, 2.0
    ref = simulate(
        SCENARIO.formation,
        SCENARIO.initial_poses,
        t_final,
        options=LoopOptions(control_period=period, motor_time_constant=tau),
    )
    run = simulate_faults(
        SCENARIO.formation,
        SCENARIO.initial_poses[:, :2],
        t_final,
        period,
        Faults(motor_time_constant=tau),
    )
    np.testing.assert_allclose(run.time, ref.time, rtol=0, atol=1e-12)
    assert run.positions.shape == ref.positions.shape
    # the robots move far over the horizon, so agreement is not trivial
    assert np.abs(ref.positions[-1] - ref.positions[0]).max() > 0.1
    np.testing.assert_allclose(run.edge_lengths[-1], ref.edge_lengths[-1], rtol=0, atol=tol)
    np.testing.assert_allclose(run.positions, ref.positions, rtol=0, atol=tol)


def test_lag_changes_the_trajectory_against_the_ideal_motors():
    """The lag comparison above is not passing by accident: tau = 0.05 s moves the robots."""
    args = (SCENARIO.formation, SCENARIO.initial_poses[:, :2], 2.0, 0.005)
    ideal = simulate_faults(*args, Faults())
    lagged = simulate_faults(*args, Faults(motor_time_constant=0.05))
    assert np.abs(ideal.positions[:, :] - lagged.positions).max() > 1e3 * LAG_AGREEMENT


def test_no_fault_baseline_reaches_the_rhombus(baseline, reference):
    run, o = baseline
    assert o.success[:5].all() and not o.success[5]  # the last start ends in another shape
    np.testing.assert_array_less(o.max_edge_error[:5], SUCCESS_TOL)
    assert not o.diverged.any()
    assert np.all(o.min_edge_distance > SCENARIO.formation.delta)


def test_delay_slows_convergence(starts, reference, baseline):
    _, base = baseline
    ok = base.success
    for d in (1, 3):
        o = outcomes(_run(starts, Faults(max_wheel_speed=BASE_WHEEL, delay_steps=d)), reference)
        later = ~o.success[ok] | (o.settling_time[ok] >= base.settling_time[ok])
        assert later.all(), d
        assert np.nanmedian(o.settling_time[ok]) > np.median(base.settling_time[ok])
    o3 = outcomes(_run(starts, Faults(max_wheel_speed=BASE_WHEEL, delay_steps=3)), reference)
    assert o3.success.sum() < base.success.sum()  # three periods destabilise most starts


def test_noise_leaves_a_residual_that_grows_with_sigma(starts, reference, baseline):
    ok = baseline[1].success
    residual = []
    for sigma in (0.0, 0.002, 0.01, 0.05):
        run = _run(starts[ok], Faults(max_wheel_speed=BASE_WHEEL, sensor_noise=sigma, seed=4))
        tail = run.edge_lengths[:, run.time.size // 2 :] - reference.edge_lengths
        residual.append(np.sqrt(np.mean(tail**2)))
    assert residual[0] < 1e-4
    assert np.all(np.diff(residual) > 0), residual


def test_noise_is_seeded_and_per_viewer(starts, monkeypatch):
    faults = Faults(sensor_noise=0.01, seed=11, max_wheel_speed=BASE_WHEEL)
    a = _run(starts[:2], faults, t_final=0.5)
    b = _run(starts[:2], faults, t_final=0.5)
    c = _run(starts[:2], Faults(sensor_noise=0.01, seed=12, max_wheel_speed=BASE_WHEEL), 0.05, 0.5)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert np.abs(a.positions[:, -1] - c.positions[:, -1]).max() > 1e-6

    views = []
    original = law_mod.control

    def spy(formation, positions, *args, **kwargs):
        views.append(np.array(positions))
        return original(formation, positions, *args, **kwargs)

    monkeypatch.setattr(law_mod, "control", spy)
    run = _run(starts[:2], faults, t_final=0.1)
    n = SCENARIO.formation.n_robots
    first = views[0]
    assert first.shape == (2, n, n, 2)  # (run, viewer, robot, xy)
    own = first[:, np.arange(n), np.arange(n)]
    np.testing.assert_array_equal(own, run.positions[:, 0])  # own position exact
    off = ~np.eye(n, dtype=bool)
    error = first - run.positions[:, 0][:, None]
    assert np.all(np.abs(error[:, off]) > 0)
    assert np.abs(error[:, 0, 1] - error[:, 2, 1]).min() > 0  # viewers see different noise
    assert 0.003 < error[:, off].std() < 0.03  # sigma = 0.01 m


def test_delayed_views_are_old_neighbours_and_the_own_current_position(starts, monkeypatch):
    views = []
    original = law_mod.control

    def spy(formation, positions, *args, **kwargs):
        views.append(np.array(positions))
        return original(formation, positions, *args, **kwargs)

    monkeypatch.setattr(law_mod, "control", spy)
    d = 2
    run = _run(starts[:2], Faults(delay_steps=d, max_wheel_speed=BASE_WHEEL), t_final=0.3)
    n = SCENARIO.formation.n_robots
    for k, view in enumerate(views):
        old = run.positions[:, max(k - d, 0)]
        for r in range(n):
            others = [j for j in range(n) if j != r]
            np.testing.assert_array_equal(view[:, r, others], old[:, others])
            np.testing.assert_array_equal(view[:, r, r], run.positions[:, k, r])


def test_saturation_caps_wheel_speeds_and_slows_convergence(starts, reference):
    period = 0.02  # unsaturated loop is stable from these starts at 20 ms
    free = _run(starts, Faults(), period)
    capped = _run(starts, Faults(max_wheel_speed=5.0), period)
    assert not free.diverged.any()
    assert np.abs(free.wheel_speeds).max() > 5.0
    assert np.abs(capped.wheel_speeds).max() <= 5.0 * (1 + 1e-12)
    np.testing.assert_allclose(np.abs(capped.wheel_speeds).max(axis=-1)[:, 0], 5.0)  # start fast
    t_free = outcomes(free, reference).settling_time
    t_capped = outcomes(capped, reference).settling_time
    assert np.all(t_capped > t_free)


def test_motor_lag_slows_convergence(starts, reference, baseline):
    _, base = baseline
    ok = base.success
    run = _run(starts, Faults(max_wheel_speed=BASE_WHEEL, motor_time_constant=0.2))
    o = outcomes(run, reference)
    assert np.all(o.settling_time[ok] > base.settling_time[ok])
    # the motors lag their commands: actual speeds differ from the held commands
    assert np.abs(run.wheel_speeds - run.wheel_commands).max() > 1.0


def test_stopped_robot_keeps_its_position_while_the_others_adjust(starts, baseline):
    robot, t_fail = 1, 1.0
    run = _run(starts, Faults(max_wheel_speed=BASE_WHEEL, stopped_robot=robot, stop_time=t_fail))
    k = int(round(t_fail / BASE_PERIOD))
    frozen = run.positions[:, k:, robot]
    np.testing.assert_array_equal(frozen, np.broadcast_to(frozen[:, :1], frozen.shape))
    assert np.all(run.wheel_speeds[:, k:, robot] == 0.0)
    assert np.abs(run.positions[:, k, robot] - run.positions[:, 0, robot]).max() > 0.05
    others = [j for j in range(4) if j != robot]
    moved = np.abs(run.positions[:, -1, others] - run.positions[:, k, others]).max(axis=(1, 2))
    assert np.all(moved > 1e-3)
    # and the end differs from the run without the fault
    assert np.abs(run.positions[:, -1] - baseline[0].positions[:, -1]).max() > 1e-2


def test_divergence_is_reported_not_raised(starts, reference):
    run = _run(starts, Faults(), BASE_PERIOD, t_final=5.0)  # no cap at 50 ms: most blow up
    o = outcomes(run, reference)
    assert o.diverged.sum() >= 3
    assert not o.success[o.diverged].any()
    assert np.isnan(o.settling_time[o.diverged]).all()
    assert np.isnan(run.positions[o.diverged, -1]).all()
    assert np.isfinite(run.positions[~o.diverged]).all()


def test_single_start_gives_unbatched_arrays(reference):
    run = simulate_faults(SCENARIO.formation, SCENARIO.initial_poses[:, :2], 1.0, 0.05)
    assert run.positions.shape == (21, 4, 2)
    assert run.wheel_speeds.shape == (21, 4, 4)
    assert outcomes(run, reference).success.shape == (1,)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"sensor_noise": -0.1}, "sensor_noise must be a non-negative standard deviation"),
        ({"delay_steps": 1.5}, "delay_steps must be a non-negative integer"),
        ({"delay_steps": -1}, "delay_steps must be a non-negative integer"),
        ({"delay_steps": True}, "delay_steps must be a non-negative integer"),
        ({"max_wheel_speed": 0.0}, "max_wheel_speed must be a positive number in rad/s"),
        ({"motor_time_constant": -1.0}, "motor_time_constant must be a positive number in s"),
        ({"stopped_robot": -1}, "stopped_robot must be a 0-based robot index"),
        ({"stop_time": -2.0}, "stop_time must be a non-negative time"),
    ],
)
def test_invalid_faults_raise_specific_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Faults(**kwargs)


def test_unknown_stopped_robot_and_bad_times_raise():
    f, p = SCENARIO.formation, SCENARIO.initial_poses[:, :2]
    with pytest.raises(ValueError, match=r"stopped_robot 4 is not a robot .* 0\.\.3"):
        simulate_faults(f, p, 1.0, 0.05, Faults(stopped_robot=4))
    with pytest.raises(ValueError, match="period must be a positive time"):
        simulate_faults(f, p, 1.0, 0.0)
    with pytest.raises(ValueError, match="t_final must be a positive time"):
        simulate_faults(f, p, -1.0, 0.05)

"""The zoh engine: exact against the cvodes engine's sampled-data loop, every fault acts as
expected, and a fault study without faults reproduces the study table of another engine."""

import numpy as np
import pytest

from formation import metrics, simulate
from formation.analysis import equilibrium
from formation.errors import OptionError, UnsupportedError
from formation.law import Law
from formation.loop import LoopSpec
from formation.scenarios import get_scenario
from formation.studies import Study, random_starts, run_study

# Without a lag both engines take the same exact constant-velocity step (CVODES integrates a
# constant): only rounding differs.
EXACT = 1e-9
# With a lag CVODES (rtol 1e-10) integrates the exponential the closed form gives exactly;
# its local errors accumulate over 400 periods to well below this.
LAG_AGREEMENT = 1e-6
# Settling times are read off the same control grid: equal unless a sample sits within
# rounding of the 2 % band, which the starts below do not.
SETTLING_AGREEMENT = 1e-9
BASE_PERIOD = 0.05  # s, the paper's CoppeliaSim step
BASE_WHEEL = 10.0  # rad/s: without a cap paper-1-designed diverges at 50 ms from these starts
SCENARIO = get_scenario("paper-1-designed")
FORMATION = SCENARIO.formation
# Start headings, rad, chosen far from 0 and from each other (every quadrant of the rotation).
HEADINGS = np.array([0.4, -1.3, 2.6, -2.2])


@pytest.fixture(scope="module")
def reference():
    return equilibrium(FORMATION, SCENARIO.desired_shape)


@pytest.fixture(scope="module")
def starts():
    """The scenario's own start and five random ones; the first five reach the rhombus."""
    spread = 1.2 * SCENARIO.desired_lengths.max()
    randoms = random_starts(FORMATION, 5, 3, spread)
    return np.concatenate([SCENARIO.initial_poses[None, :, :2], randoms])


def _spec(period=BASE_PERIOD, **faults):
    return SCENARIO.spec(control_period=period, **faults)


def _run(starts, period=BASE_PERIOD, t_final=10.0, **faults):
    return simulate(FORMATION, starts, t_final, spec=_spec(period, **faults), engine="zoh")


def _success(run, reference):
    return metrics.classify(run, reference) == "desired"


@pytest.fixture(scope="module")
def baseline(starts):
    return _run(starts, max_wheel_speed=BASE_WHEEL)


def _poses(headings):
    return np.column_stack([SCENARIO.initial_poses[:, :2], headings])


@pytest.mark.parametrize("tau, tol", [(None, EXACT), (0.05, LAG_AGREEMENT)])
def test_matches_the_cvodes_sampled_data_loop(tau, tol):
    period, t_final = 0.005, 2.0
    spec = _spec(period, motor_time_constant=tau)
    ref = simulate(FORMATION, SCENARIO.initial_poses, t_final, spec=spec, engine="cvodes")
    run = simulate(FORMATION, SCENARIO.initial_poses[:, :2], t_final, spec=spec, engine="zoh")
    assert (ref.engine, run.engine) == ("cvodes", "zoh")
    np.testing.assert_allclose(run.time, ref.time, rtol=0, atol=1e-12)
    assert run.positions.shape == ref.positions.shape == (1, 401, 4, 2)
    # the robots move far over the horizon, so agreement is not trivial
    assert np.abs(ref.positions[0, -1] - ref.positions[0, 0]).max() > 0.1
    np.testing.assert_allclose(run.edge_lengths[:, -1], ref.edge_lengths[:, -1], rtol=0, atol=tol)
    np.testing.assert_allclose(run.positions, ref.positions, rtol=0, atol=tol)
    np.testing.assert_allclose(run.wheel_speeds, ref.wheel_speeds, rtol=0, atol=1e3 * tol)


@pytest.mark.parametrize(
    "faults, tol",
    [
        ({}, EXACT),
        ({"max_wheel_speed": 5.0}, EXACT),
        ({"max_wheel_speed": 5.0, "motor_time_constant": 0.05}, LAG_AGREEMENT),
    ],
)
def test_non_zero_start_headings_match_the_cvodes_loop(faults, tol):
    """The zoh engine holds the start headings; cvodes holds them with its heading term.

    Wheel commands depend on the heading (Eq. 7 / R), so a wrong sign of the body-to-world
    rotation in either engine breaks the agreement; with saturation the headings also change
    the positions (one factor per robot scales a heading-dependent wheel pattern).
    """
    period, t_final = 0.005, 2.0
    spec = _spec(period, **faults)
    poses = _poses(HEADINGS)
    ref = simulate(FORMATION, poses, t_final, spec=spec, engine="cvodes")
    run = simulate(FORMATION, poses, t_final, spec=spec, engine="zoh")
    np.testing.assert_allclose(run.positions, ref.positions, rtol=0, atol=tol)
    np.testing.assert_allclose(run.wheel_speeds, ref.wheel_speeds, rtol=0, atol=1e3 * tol)
    # both hold the start headings (cvodes to integration accuracy)
    np.testing.assert_array_equal(run.headings[0], np.broadcast_to(HEADINGS, run.headings[0].shape))
    np.testing.assert_allclose(ref.headings[0], run.headings[0], rtol=0, atol=1e3 * tol)
    # the headings matter: the wheels turn differently than at heading 0
    level = simulate(FORMATION, _poses(np.zeros(4)), t_final, spec=spec, engine="zoh")
    assert np.abs(level.wheel_commands - run.wheel_commands).max() > 1.0
    if "max_wheel_speed" in faults:
        assert np.abs(level.positions - run.positions).max() > 1e3 * tol
    else:  # unsaturated, Eq. 7 then Eq. 5-6 is the identity: the heading cannot move a robot
        np.testing.assert_allclose(level.positions, run.positions, rtol=0, atol=EXACT)


def test_lag_changes_the_trajectory_against_the_ideal_motors():
    """The lag comparison above is not passing by accident: tau = 0.05 s moves the robots."""
    start = SCENARIO.initial_poses[:, :2]
    ideal = _run(start, 0.005, 2.0)
    lagged = _run(start, 0.005, 2.0, motor_time_constant=0.05)
    assert np.abs(ideal.positions - lagged.positions).max() > 1e3 * LAG_AGREEMENT


def test_no_fault_baseline_reaches_the_rhombus(baseline, reference):
    ok = _success(baseline, reference)
    assert ok[:5].all() and not ok[5]  # the last start ends in another shape
    final = metrics.edge_lengths(baseline)[:, -1]
    np.testing.assert_array_less(np.abs(final[:5] - reference.edge_lengths).max(axis=1), 1e-2)
    assert not baseline.diverged.any()
    assert np.all(np.nanmin(baseline.edge_lengths, axis=(1, 2)) > FORMATION.delta)


def test_delay_slows_convergence(starts, reference, baseline):
    ok = _success(baseline, reference)
    base_settle = baseline.settling_time
    for d in (1, 3):
        run = _run(starts, max_wheel_speed=BASE_WHEEL, delay_steps=d)
        settle = run.settling_time
        later = ~_success(run, reference)[ok] | (settle[ok] >= base_settle[ok])
        assert later.all(), d
        assert np.nanmedian(settle[ok]) > np.median(base_settle[ok])
    three = _run(starts, max_wheel_speed=BASE_WHEEL, delay_steps=3)
    assert _success(three, reference).sum() < ok.sum()  # three periods destabilise most starts


def test_noise_leaves_a_residual_that_grows_with_sigma(starts, reference, baseline):
    ok = _success(baseline, reference)
    residual = []
    for sigma in (0.0, 0.002, 0.01, 0.05):
        run = _run(starts[ok], max_wheel_speed=BASE_WHEEL, sensor_noise=sigma, seed=4)
        tail = run.edge_lengths[:, run.time.size // 2 :] - reference.edge_lengths
        residual.append(np.sqrt(np.mean(tail**2)))
    assert residual[0] < 1e-4
    assert np.all(np.diff(residual) > 0), residual


def _spy_views(monkeypatch):
    """Record every batch of positions the zoh engine evaluates the law on."""
    views = []
    original = Law.function

    def function(self, formation):
        evaluate = original(self, formation)

        def spy(positions):
            views.append(np.array(positions))
            return evaluate(positions)

        return spy

    monkeypatch.setattr(Law, "function", function)
    return views


def test_noise_is_seeded_and_per_viewer(starts, monkeypatch):
    faults = {"sensor_noise": 0.01, "max_wheel_speed": BASE_WHEEL}
    a = _run(starts[:2], t_final=0.5, seed=11, **faults)
    b = _run(starts[:2], t_final=0.5, seed=11, **faults)
    c = _run(starts[:2], t_final=0.5, seed=12, **faults)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert np.abs(a.positions[:, -1] - c.positions[:, -1]).max() > 1e-6

    views = _spy_views(monkeypatch)
    run = _run(starts[:2], t_final=0.1, seed=11, **faults)
    n = FORMATION.n_robots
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
    views = _spy_views(monkeypatch)
    d = 2
    run = _run(starts[:2], t_final=0.3, delay_steps=d, max_wheel_speed=BASE_WHEEL)
    n = FORMATION.n_robots
    assert len(views) == run.time.size
    for k, view in enumerate(views):
        old = run.positions[:, max(k - d, 0)]
        for r in range(n):
            others = [j for j in range(n) if j != r]
            np.testing.assert_array_equal(view[:, r, others], old[:, others])
            np.testing.assert_array_equal(view[:, r, r], run.positions[:, k, r])


def test_saturation_caps_wheel_speeds_and_slows_convergence(starts):
    period = 0.02  # the unsaturated loop is stable from these starts at 20 ms
    free = _run(starts, period)
    capped = _run(starts, period, max_wheel_speed=5.0)
    assert not free.diverged.any()
    assert np.abs(free.wheel_speeds).max() > 5.0
    assert np.abs(capped.wheel_speeds).max() <= 5.0 * (1 + 1e-12)
    np.testing.assert_allclose(np.abs(capped.wheel_speeds).max(axis=-1)[:, 0], 5.0)  # start fast
    assert np.all(capped.settling_time > free.settling_time)


def test_motor_lag_slows_convergence(starts, reference, baseline):
    ok = _success(baseline, reference)
    run = _run(starts, max_wheel_speed=BASE_WHEEL, motor_time_constant=0.2)
    assert np.all(run.settling_time[ok] > baseline.settling_time[ok])
    # the motors lag their commands: actual speeds differ from the held commands
    assert np.abs(run.wheel_speeds - run.wheel_commands).max() > 1.0


def test_stopped_robot_keeps_its_position_while_the_others_adjust(starts, baseline):
    robot, t_fail = 1, 1.0
    run = _run(starts, max_wheel_speed=BASE_WHEEL, stopped_robot=robot, stop_time=t_fail)
    k = int(round(t_fail / BASE_PERIOD))
    frozen = run.positions[:, k:, robot]
    np.testing.assert_array_equal(frozen, np.broadcast_to(frozen[:, :1], frozen.shape))
    assert np.all(run.wheel_speeds[:, k:, robot] == 0.0)
    assert np.abs(run.positions[:, k, robot] - run.positions[:, 0, robot]).max() > 0.05
    others = [j for j in range(4) if j != robot]
    moved = np.abs(run.positions[:, -1, others] - run.positions[:, k, others]).max(axis=(1, 2))
    assert np.all(moved > 1e-3)
    # and the end differs from the run without the fault
    assert np.abs(run.positions[:, -1] - baseline.positions[:, -1]).max() > 1e-2


def test_divergence_is_reported_not_raised(starts, reference):
    run = _run(starts, t_final=5.0)  # no cap at 50 ms: most blow up
    outcome = metrics.classify(run, reference)
    assert run.diverged.sum() >= 3
    assert np.all(outcome[run.diverged] == "diverged")
    assert np.isnan(run.settling_time[run.diverged]).all()
    assert np.isnan(run.positions[run.diverged, -1]).all()
    assert np.isfinite(run.positions[~run.diverged]).all()


def test_single_start_is_a_batch_of_one(reference):
    run = _run(SCENARIO.initial_poses[:, :2], t_final=1.0)
    assert run.positions.shape == (1, 21, 4, 2)
    assert run.wheel_speeds.shape == (1, 21, 4, 4)
    assert run.headings.shape == (1, 21, 4)
    assert metrics.classify(run, reference).shape == (1,)


# --- studies on the zoh engine ------------------------------------------------------------

STUDY_T_FINAL = 10.0  # s
# Columns of a study table that do not depend on the engine beyond rounding.
DISTANCE_COLUMNS = ("min_pair_distance", "min_edge_distance", "max_edge_error", "equilibrium_error")


def _study(starts, spec, engine):
    study = Study(SCENARIO, starts=starts, spec=spec, engine=engine, t_final=STUDY_T_FINAL)
    return run_study(study, workers=1)


@pytest.fixture(scope="module")
def sampled_spec():
    return _spec(max_wheel_speed=BASE_WHEEL)


@pytest.fixture(scope="module")
def zoh_table(starts, sampled_spec):
    return _study(starts, sampled_spec, "zoh")


def test_a_fault_study_without_faults_reproduces_the_cvodes_study(starts, sampled_spec, zoh_table):
    """Same starts, same sampled spec: the exact zoh update and CVODES give the same table."""
    cvodes = _study(starts, sampled_spec, "cvodes").columns
    zoh = zoh_table.columns
    assert list(zoh) == list(cvodes)
    # the table is not trivial: five starts reach the rhombus, the last one does not
    assert list(zoh["outcome"][:5]) == 5 * ["desired"] and zoh["outcome"][5] != "desired"
    for name in ("run", "outcome", "converged", "diverged"):
        np.testing.assert_array_equal(zoh[name], cvodes[name], err_msg=name)
    np.testing.assert_allclose(
        zoh["settling_time"], cvodes["settling_time"], rtol=0, atol=SETTLING_AGREEMENT
    )
    for name in DISTANCE_COLUMNS + tuple(k for k in zoh if k.startswith(("edge_", "area_"))):
        np.testing.assert_allclose(zoh[name], cvodes[name], rtol=0, atol=EXACT, err_msg=name)


def test_faults_switched_off_reproduce_the_study_table(starts, sampled_spec, zoh_table):
    """Zero noise (any seed), no delay, a stop after the horizon: the no-fault table exactly."""
    off = sampled_spec.replace(sensor_noise=0.0, seed=99, stopped_robot=2, stop_time=50.0)
    table = _study(starts, off, "zoh").columns
    for name, column in zoh_table.columns.items():
        np.testing.assert_array_equal(table[name], column, err_msg=name)
    # whereas a robot that stops at the start changes it (the shape is the same: the others
    # build it around the stopped one, in a different time)
    stopped = _study(starts, sampled_spec.replace(stopped_robot=2), "zoh").columns
    change = np.abs(stopped["settling_time"] - zoh_table.columns["settling_time"])
    assert np.nanmax(change) > 10 * BASE_PERIOD


def test_a_fault_grid_runs_every_level_on_the_same_starts(starts, sampled_spec, zoh_table):
    study = Study(
        SCENARIO,
        starts=starts,
        spec=sampled_spec,
        engine="zoh",
        t_final=STUDY_T_FINAL,
        params={"delay_steps": [0, 3]},
    )
    table = run_study(study, workers=1)
    assert table.rows == 2 * len(starts)
    none = table.where(delay_steps=0)
    for name in ("outcome", "settling_time", "min_pair_distance"):
        np.testing.assert_array_equal(table.columns[name][none], zoh_table.columns[name])
    assert table.counts(table.where(delay_steps=3))["desired"] < table.counts(none)["desired"]


# --- validation -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"sensor_noise": -0.1}, r"sensor_noise must be >= 0 in m"),
        ({"delay_steps": 1.5}, r"delay_steps must be an integer in control periods"),
        ({"delay_steps": -1}, r"delay_steps must be >= 0 in control periods"),
        ({"delay_steps": True}, r"delay_steps must be an integer"),
        ({"max_wheel_speed": 0.0}, r"max_wheel_speed must be > 0 in rad/s"),
        ({"motor_time_constant": -1.0}, r"motor_time_constant must be > 0 in s"),
        ({"stopped_robot": -1}, r"stopped_robot must be >= 0"),
        ({"stop_time": -2.0}, r"stop_time must be >= 0 in s"),
        ({"control_period": 0.0}, r"control_period must be > 0 in s"),
    ],
)
def test_invalid_faults_raise_option_errors(kwargs, message):
    spec = {"control_period": BASE_PERIOD} | kwargs
    with pytest.raises(OptionError, match=message):
        LoopSpec(**spec)


def test_faults_of_a_sampled_loop_need_a_control_period():
    with pytest.raises(OptionError, match="set control_period"):
        LoopSpec(sensor_noise=0.01)
    with pytest.raises(OptionError, match="set control_period"):
        LoopSpec(delay_steps=2)


def test_unknown_stopped_robot_and_bad_horizons_raise():
    p = SCENARIO.initial_poses[:, :2]
    with pytest.raises(OptionError, match=r"stopped_robot 4 is not a robot .* 0\.\.3"):
        _run(p, t_final=1.0, stopped_robot=4)
    with pytest.raises(OptionError, match="t_final must be > 0 in s"):
        _run(p, t_final=-1.0)
    with pytest.raises(OptionError, match="shorter than one control_period"):
        _run(p, t_final=0.01)
    with pytest.raises(OptionError, match="drop dt"):
        simulate(FORMATION, p, 1.0, spec=_spec(), engine="zoh", dt=0.01)


@pytest.mark.parametrize(
    "engine, spec, part, able",
    [
        ("cvodes", {"control_period": 0.05, "sensor_noise": 0.01}, "sensor noise", "'zoh'"),
        ("cvodes", {"control_period": 0.05, "delay_steps": 1}, "delay", "'zoh'"),
        ("cvodes", {"control_period": 0.05, "stopped_robot": 1}, "stopped robot", "'zoh'"),
        ("batch", {"control_period": 0.05}, "zero-order hold", "'cvodes' or 'zoh'"),
        ("zoh", {}, "continuous control", "'cvodes' or 'batch'"),
    ],
)
def test_engines_refuse_what_they_cannot_simulate_and_name_one_that_can(engine, spec, part, able):
    with pytest.raises(UnsupportedError, match=f"cannot simulate the {part}; use engine {able}"):
        simulate(FORMATION, SCENARIO.initial_poses, 1.0, spec=LoopSpec(**spec), engine=engine)


def test_auto_engine_picks_zoh_for_faults():
    run = simulate(FORMATION, SCENARIO.initial_poses, 0.5, spec=_spec(sensor_noise=0.001))
    assert run.engine == "zoh"


def test_twists_of_a_diverged_run_are_nan_after_the_divergence():
    import formation as fm
    from formation.scenarios import get_scenario

    s = get_scenario("paper-1")
    traj = fm.simulate(
        s.formation, s.initial_poses, 5.0, spec=s.spec(control_period=0.05), engine="zoh"
    )
    assert traj.diverged[0]
    finite = np.isfinite(traj.wheel_speeds[0]).all(axis=(-1, -2))
    assert np.isnan(traj.twists[0, ~finite]).all() and np.isfinite(traj.twists[0, finite]).all()

"""Fault-study figures: the statistics they draw, against hand-computed values, and figures
with labelled axes, units and a legend entry for every line style."""

import io

import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

from formation import simulate
from formation.analysis import equilibrium
from formation.errors import OptionError
from formation.plots import faults as fp
from formation.scenarios import get_scenario
from formation.studies import STATISTICS, Study, StudyTable, run_study

SCENARIO = get_scenario("paper-1-designed")
FORMATION = SCENARIO.formation
PERIOD = 0.05  # s
BASE = SCENARIO.spec(control_period=PERIOD, max_wheel_speed=10.0)


def _table(**columns) -> StudyTable:
    """A study table with hand-made columns (no simulation) over the scenario's study."""
    study = Study(SCENARIO, starts=np.zeros((4, 4, 2)), spec=BASE, engine="zoh")
    desired_areas = SCENARIO.desired_areas  # both negative (clockwise triplets)
    rows = len(columns["outcome"])
    base = {
        "run": np.arange(rows),
        "converged": np.array([o in ("desired", "mirrored", "other") for o in columns["outcome"]]),
        "diverged": np.array([o == "diverged" for o in columns["outcome"]]),
        "area_1-2-3": np.full(rows, desired_areas[0]),
        "area_1-3-4": np.full(rows, desired_areas[1]),
    }
    base.update(columns)
    return StudyTable(study, base)


@pytest.fixture()
def hand_table():
    # desired, desired, jittering but in shape (not converged), mirrored, diverged
    return _table(
        outcome=np.array(["desired", "desired", "not converged", "mirrored", "diverged"]),
        final_shape=np.array(["desired", "desired", "desired", "mirrored", "other"]),
        settling_time=np.array([1.0, 3.0, np.nan, 2.0, np.nan]),
        equilibrium_error=np.array([1e-12, 2e-3, 5e-3, 1e-12, np.nan]),
        min_pair_distance=np.array([0.7, 0.4, 0.02, 0.6, np.nan]),
        min_edge_distance=np.array([0.8, 0.6, 0.55, 0.7, 0.1]),
        **{"area_1-3-4": np.array([-0.43, -0.43, -0.43, 0.43, np.nan])},
    )


def test_fault_statistics_of_a_hand_made_table(hand_table):
    s = hand_table.statistics()
    assert set(s) == set(STATISTICS)
    assert s["runs"] == 5
    assert s["desired"] == pytest.approx(40.0)
    assert s["final_shape"] == pytest.approx(60.0)  # two desired + the jittering run
    assert s["other"] == pytest.approx(20.0)  # the mirrored run
    assert s["not_converged"] == pytest.approx(20.0)
    assert s["diverged"] == pytest.approx(20.0)
    # settling over the desired runs only: 1 s and 3 s
    assert s["settle_median"] == pytest.approx(2.0)
    assert s["settle_q25"] == pytest.approx(1.5)
    assert s["settle_q75"] == pytest.approx(2.5)
    assert s["settle_p90"] == pytest.approx(2.8)
    # median error of the four runs that did not diverge: (1e-12, 1e-12, 2e-3, 5e-3) -> 1e-3
    assert s["error_median"] == pytest.approx(1e-3)
    assert s["min_pair"] == pytest.approx(0.02)
    assert s["pair_median"] == pytest.approx(0.5)  # median of 0.7, 0.4, 0.02, 0.6
    assert s["closer"] == 2  # 0.4 and 0.02 are inside delta = 0.5 m
    assert s["min_edge"] == pytest.approx(0.1)


def test_fault_statistics_of_a_subset_and_of_nothing(hand_table):
    s = hand_table.statistics(hand_table.columns["outcome"] == "desired")
    assert s["runs"] == 2 and s["desired"] == 100.0 and s["closer"] == 1
    none_desired = hand_table.statistics(np.arange(5) >= 2)
    assert np.isnan(none_desired["settle_median"]) and none_desired["desired"] == 0.0
    with pytest.raises(OptionError, match="mask must select some"):
        hand_table.statistics(np.zeros(5, bool))


@pytest.fixture(scope="module")
def starts():
    return Study(SCENARIO, runs=6, seed=1).start_states()


def _grid(starts, **params) -> StudyTable:
    """The baseline loop on ``starts`` for 8 s, over the one-parameter grid ``params``."""
    study = Study(SCENARIO, starts=starts, spec=BASE, engine="zoh", t_final=8.0, params=params)
    return run_study(study, workers=1)


@pytest.fixture(scope="module")
def delay_table(starts):
    return _grid(starts, delay_steps=[0, 3])


@pytest.fixture(scope="module")
def cap_table(starts):
    return _grid(starts, max_wheel_speed=[5.0, 20.0])


@pytest.fixture(scope="module")
def lag_table(starts):
    return _grid(starts, motor_time_constant=[None, 0.2])


def test_level_statistics_reduce_each_grid_level(delay_table):
    levels, stats = delay_table.statistics_by("delay_steps")
    assert levels == [0, 3]
    for level, s in zip(levels, stats):
        mask = delay_table.where(delay_steps=level)
        assert s == delay_table.statistics(mask)
        assert s["runs"] == 6
        counts = delay_table.counts(mask)
        assert s["desired"] == pytest.approx(100 * counts["desired"] / 6)
    assert stats[0]["desired"] > stats[1]["desired"]  # three periods of delay break it
    with pytest.raises(OptionError, match="only grid parameter is 'sensor_noise'"):
        delay_table.statistics_by("sensor_noise")


def _labels(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_plot_fault_sweep_draws_the_statistics_with_units(delay_table):
    levels, stats = delay_table.statistics_by("delay_steps")
    base = delay_table.statistics(delay_table.where(delay_steps=0))
    fig = fp.plot_fault_sweep(delay_table, "delay_steps", "delay [control periods]", base)
    assert isinstance(fig, Figure)
    shares, settling, error, distance = fig.axes
    assert shares.get_ylabel() == "runs [%]"
    assert settling.get_ylabel() == "settling time [s]"
    assert error.get_ylabel() == "final edge error [m]"
    assert distance.get_ylabel() == "smallest distance [m]"
    assert distance.get_xlabel() == "delay [control periods]"
    desired = shares.get_lines()[0]
    np.testing.assert_array_equal(desired.get_xdata(), levels)
    np.testing.assert_allclose(desired.get_ydata(), [s["desired"] for s in stats])
    median = settling.get_lines()[0]
    np.testing.assert_allclose(median.get_ydata(), [s["settle_median"] for s in stats])
    floor = np.maximum([s["error_median"] for s in stats], fp.ERROR_FLOOR)
    np.testing.assert_allclose(error.get_lines()[0].get_ydata(), floor)
    assert error.get_yscale() == "log"
    assert "baseline desired" in _labels(shares)
    assert "diverged" in _labels(shares) and "final shape within 1 cm" in _labels(shares)
    outcome_lines = {ln.get_label(): ln.get_ydata() for ln in shares.get_lines()}
    total = sum(outcome_lines[k] for k in ("desired (converged, 1 cm)", "other shape (converged)"))
    total = total + outcome_lines["not converged"] + outcome_lines["diverged"]
    np.testing.assert_allclose(total, 100.0)  # the four outcomes account for every run
    assert "safety distance delta = 0.5 m" in _labels(distance)
    assert "shape tolerance 1 cm" in _labels(error)
    for ax in fig.axes:  # every line drawn with a label has a legend entry
        named = [ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_")]
        assert set(named) <= set(_labels(ax)), (ax.get_ylabel(), named)
    assert "delay_steps varied" in fig.get_suptitle()


def test_a_level_that_is_off_is_drawn_at_none_level(lag_table, cap_table):
    fig = fp.plot_fault_sweep(lag_table, "motor_time_constant", "tau [s]", none_level=0.01)
    np.testing.assert_array_equal(fig.axes[0].get_lines()[0].get_xdata(), [0.01, 0.2])
    fig = fp.plot_fault_sweep(cap_table, "max_wheel_speed", log_x=True)
    assert fig.axes[-1].get_xscale() == "log" and fig.axes[-1].get_xlabel() == "max_wheel_speed"
    with pytest.raises(OptionError, match="logarithmic level axis needs positive levels"):
        fp.plot_fault_sweep(lag_table, "motor_time_constant", log_x=True)


def test_plot_fault_sweeps_one_column_per_fault(delay_table, cap_table, lag_table):
    sweeps = {
        "delay [control periods of 50 ms]": (delay_table, "delay_steps"),
        "max wheel speed [rad/s]": (cap_table, "max_wheel_speed"),
        "motor time constant tau [s]": (lag_table, "motor_time_constant"),
    }
    fig = fp.plot_fault_sweeps(sweeps, log_x={"max wheel speed [rad/s]"}, title="faults")
    assert len(fig.axes) == 12
    grid = np.array(fig.axes).reshape(4, 3)
    assert [ax.get_xlabel() for ax in grid[-1]] == list(sweeps)
    assert all(ax.get_legend() is not None for ax in grid[:, 0])
    assert all(ax.get_legend() is None for ax in grid[:, 1:].ravel())  # same styles: once
    assert [ax.get_xscale() for ax in grid[0]] == ["linear", "log", "linear"]
    assert [t.get_text() for t in grid[-1, 1].get_xticklabels()] == ["5", "20"]
    assert fig.get_suptitle() == "faults"
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=40)
    buffer.seek(0)
    with Image.open(buffer) as im:
        assert im.size == tuple(int(round(40 * v)) for v in fig.get_size_inches())
    with pytest.raises(OptionError, match="at least one sweep"):
        fp.plot_fault_sweeps({})
    with pytest.raises(OptionError, match="logarithmic level axis needs positive levels"):
        fp.plot_fault_sweeps(sweeps, log_x={"motor time constant tau [s]"})


@pytest.fixture(scope="module")
def stopped_runs():
    robot, t_stop = 1, 0.5
    spec = BASE.replace(stopped_robot=robot, stop_time=t_stop)
    healthy = simulate(FORMATION, SCENARIO.initial_poses, 4.0, spec=BASE, engine="zoh")
    stopped = simulate(FORMATION, SCENARIO.initial_poses, 4.0, spec=spec, engine="zoh")
    return stopped, healthy


def test_plot_stopped_robot_marks_the_stop(stopped_runs):
    stopped, healthy = stopped_runs
    reference = equilibrium(FORMATION, SCENARIO.desired_shape)
    fig = fp.plot_stopped_robot(stopped, healthy, reference, t_max=3.0)
    plane, lengths = fig.axes
    assert (plane.get_xlabel(), plane.get_ylabel()) == ("x [m]", "y [m]")
    assert (lengths.get_xlabel(), lengths.get_ylabel()) == ("time [s]", "edge length [m]")
    assert lengths.get_xlim() == (0.0, 3.0)
    assert lengths.get_title().endswith(", first 3 s of 4 s")  # says it is part of the run
    k = int(round(0.5 / PERIOD))
    where = stopped.positions[0, k, 1]
    (circle,) = [p for p in plane.patches if hasattr(p, "radius")]
    assert circle.radius == pytest.approx(FORMATION.delta)
    np.testing.assert_allclose(circle.center, where)
    crosses = [ln for ln in plane.get_lines() if ln.get_marker() == "x"]
    np.testing.assert_allclose(np.ravel([c.get_xydata() for c in crosses]), where)
    legend = _labels(plane)
    for text in (
        "trajectory, robot 2 stops at 0.5 s",
        "trajectory, no fault",
        "final graph, no fault",
        "start",
        "robot 2 stopped here",
        "safety distance delta = 0.5 m",
    ):
        assert text in legend
    edge_legend = _labels(lengths)
    assert [f"edge {e}" for e in FORMATION.edge_names()] == edge_legend[: len(FORMATION.edges)]
    for text in ("no fault (same colours)", "equilibrium length", "robot 2 stops"):
        assert text in edge_legend
    # the robot labels are written next to the final positions
    assert sorted(t.get_text() for t in plane.texts) == [f"robot {i}" for i in "1234"]


def test_plot_stopped_robot_needs_a_stopped_robot(stopped_runs):
    _, healthy = stopped_runs
    with pytest.raises(OptionError, match="needs a trajectory with a stopped robot"):
        fp.plot_stopped_robot(healthy)
    fig = fp.plot_stopped_robot(stopped_runs[0])  # healthy run and reference are optional
    assert "no fault (same colours)" not in _labels(fig.axes[1])

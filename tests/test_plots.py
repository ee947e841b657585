"""Figures: every plot function returns a labelled Figure with one line per robot/edge/wheel."""

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

import formation as fm
from formation import plots
from formation.plots import faults, outcomes, trajectories
from formation.scenarios import get_scenario

T_FINAL = 2.0  # s: long enough for the unsaturated paper-1 run to settle (~0.25 s)


@pytest.fixture(scope="module")
def scenario():
    return get_scenario("paper-1")


@pytest.fixture(scope="module")
def run(scenario):
    return fm.simulate(scenario.formation, scenario.initial_poses, T_FINAL, dt=0.025)


@pytest.fixture(scope="module")
def saturated(scenario):
    spec = scenario.spec(max_wheel_speed=10.0)
    return fm.simulate(scenario.formation, scenario.initial_poses, T_FINAL, spec=spec, dt=0.025)


def _line_labels(ax):
    return [line.get_label() for line in ax.get_lines()]


def test_plot_positions_draws_edges_trajectories_and_safety_circles(run, scenario):
    fig = plots.plot_positions(run, desired=scenario.desired_shape)
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    f = run.formation
    # edges at start, end and of the desired shape + per robot: trajectory, start, end marker
    assert len(ax.get_lines()) == 3 * len(f.edges) + 3 * f.n_robots
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    circles = [p for p in ax.patches if hasattr(p, "radius")]
    assert len(circles) == f.n_robots
    assert all(c.radius == pytest.approx(f.delta) for c in circles)
    np.testing.assert_allclose([c.center for c in circles], run.positions[0, -1])
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert f"safety distance delta = {f.delta:g} m" in legend
    texts = [t.get_text() for t in ax.texts]
    assert sorted(texts) == sorted(2 * list(f.labels))  # each robot labelled at start and end


def test_plot_positions_into_given_axes(run):
    fig = Figure()
    ax = fig.subplots()
    assert plots.plot_positions(run, ax=ax) is fig


def test_plot_velocities_three_axes_with_units(run):
    fig = plots.plot_velocities(run)
    assert len(fig.axes) == 3
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels == ["vx [m/s]", "vy [m/s]", "wz [rad/s]"]
    assert fig.axes[-1].get_xlabel() == "time [s]"
    for k, ax in enumerate(fig.axes):
        robots = [line for line in ax.get_lines() if line.get_label().startswith("robot")]
        assert [line.get_label() for line in robots] == ["robot 1", "robot 2", "robot 3", "robot 4"]
        np.testing.assert_allclose(robots[0].get_ydata(), run.twists[0, :, 0, k])


def test_plot_edge_lengths_names_desired_and_settling(run, scenario):
    fig = plots.plot_edge_lengths(run, desired=scenario.desired_lengths)
    (ax,) = fig.axes
    labels = _line_labels(ax)
    for name in run.formation.edge_names():
        assert any(label.startswith(f"edge {name} ") for label in labels)
    assert "desired 1 m" in labels  # all five desired lengths are 1 m: one dashed line
    assert any(label.startswith("settling time") for label in labels)
    assert "[m]" in ax.get_ylabel() and ax.get_xlabel() == "time [s]"


def test_plot_edge_lengths_window(run):
    fig = plots.plot_edge_lengths(run, t_max=0.5)
    x = fig.axes[0].get_lines()[0].get_xdata()
    assert x.max() <= 0.5 and len(x) < len(run.time)
    with pytest.raises(ValueError, match="t_max"):
        plots.plot_edge_lengths(run, t_max=-1.0)


def test_plot_wheel_speeds_one_axes_per_robot_and_saturation(saturated):
    fig = plots.plot_wheel_speeds(saturated)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == saturated.formation.n_robots
    for r, ax in enumerate(axes):
        wheels = [line for line in ax.get_lines() if line.get_label().startswith("wheel")]
        assert len(wheels) == 4
        np.testing.assert_allclose(wheels[2].get_ydata(), saturated.wheel_speeds[0, :, r, 2])
        assert "[rad/s]" in ax.get_ylabel()
        limits = [line for line in ax.get_lines() if not line.get_label().startswith("wheel")]
        assert sorted(line.get_ydata()[0] for line in limits) == [-10.0, 10.0]


def test_animate_writes_multi_frame_gif(run, tmp_path):
    path = plots.animate(run, tmp_path / "sub" / "run.gif", max_frames=6, t_max=1.0)
    with Image.open(path) as im:
        assert im.format == "GIF"
        assert im.n_frames == 6


def test_the_package_re_exports_every_public_name_of_its_modules():
    for module in (trajectories, outcomes, faults):
        for name in module.__all__:
            assert getattr(plots, name) is getattr(module, name), name
            assert name in plots.__all__
    assert plots.plot_stopped_robot is faults.plot_stopped_robot


def test_rigid_fit_undoes_a_rigid_motion_but_never_reflects():
    shape = np.array([[0.0, 0.0], [2.0, 0.0], [0.5, 1.0]])
    angle = 0.7
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    target = shape @ rotation.T + [3.0, -1.0]
    np.testing.assert_allclose(trajectories.rigid_fit(shape, target), target, atol=1e-12)
    np.testing.assert_allclose(trajectories.rigid_fit(shape, None).mean(axis=0), 0.0, atol=1e-15)
    mirrored = shape * [1.0, -1.0]  # no rotation maps a triangle onto its mirror image
    fit = trajectories.rigid_fit(shape, mirrored)
    assert np.abs(fit - mirrored).max() > 0.1
    np.testing.assert_allclose(np.linalg.norm(fit[0] - fit[1]), 2.0)  # still rigid


def test_draw_edges_one_segment_per_pair_and_one_legend_entry():
    ax = Figure().subplots()
    p = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    lines = trajectories.draw_edges(ax, [(0, 1), (1, 2)], p, color="k", label="edges")
    assert [line.get_label() for line in lines][0] == "edges"
    np.testing.assert_array_equal(lines[1].get_xydata(), p[[1, 2]])
    assert ax.get_legend_handles_labels()[1] == ["edges"]


def test_titles_say_when_only_part_of_the_run_is_shown(run, saturated):
    assert (
        plots.plot_velocities(run, t_max=0.5).axes[0].get_title().endswith(", first 0.5 s of 2 s")
    )
    assert plots.plot_edge_lengths(run, t_max=1.0).axes[0].get_title() == (
        "Edge lengths l_ij, first 1 s of 2 s"
    )
    assert plots.plot_wheel_speeds(saturated, t_max=1.0).get_suptitle() == (
        "Wheel speeds, first 1 s of 2 s"
    )
    whole = [plots.plot_velocities(run).axes[0], plots.plot_edge_lengths(run).axes[0]]
    assert not any("first" in ax.get_title() for ax in whole)
    assert plots.plot_wheel_speeds(saturated).get_suptitle() == "Wheel speeds"


def test_positions_leave_room_for_the_robot_numbers(run):
    """Every robot number lies inside the axes (it used to be clipped at the top)."""
    fig = plots.plot_positions(run)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    (ax,) = fig.axes
    box = ax.get_window_extent()
    for text in ax.texts:
        extent = text.get_window_extent(canvas.get_renderer())
        assert box.x0 <= extent.x0 and extent.x1 <= box.x1, text.get_text()
        assert box.y0 <= extent.y0 and extent.y1 <= box.y1, text.get_text()

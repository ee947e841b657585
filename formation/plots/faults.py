"""Figures of fault studies: success, settling and distances across fault levels, and the run
of a robot that stops responding.

A fault sweep is a :class:`formation.studies.StudyTable` whose study varies one
:class:`formation.LoopSpec` field over a grid (``params={"sensor_noise": [...]}``), every level
on the same starts. :meth:`formation.studies.StudyTable.statistics` reduces the rows of one
level to the numbers a sweep is read by (outcome shares, settling quantiles, errors, closest
approaches) and :meth:`~formation.studies.StudyTable.statistics_by` does so for every level of
a grid; the functions here only draw them.

Figures are built with :class:`matplotlib.figure.Figure` directly, as in
:mod:`formation.plots.trajectories`: headless, never registered with pyplot; in a notebook show
one with ``IPython.display.display(fig)``.

Functions
---------
plot_fault_sweep
    One fault: outcome shares, settling time, final error and distances against its level.
plot_fault_sweeps
    Several faults side by side, one column each.
plot_stopped_robot
    Trajectories and edge lengths of a run with a stopped robot, against the healthy run.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle
from matplotlib.ticker import NullFormatter

from formation.errors import OptionError
from formation.plots.trajectories import robot_colors

__all__ = [
    "ERROR_FLOOR",
    "plot_fault_sweep",
    "plot_fault_sweeps",
    "plot_stopped_robot",
]

#: Smallest final edge error drawn, m: the exact loops reach the equilibrium to ~1e-16 m, and
#: errors below this are drawn at it so the axis shows the range that matters.
ERROR_FLOOR = 1e-7


def _as_numbers(levels, none_level: float) -> np.ndarray:
    return np.array([none_level if v is None else v for v in levels], dtype=float)


def _draw_sweep(
    axes,
    table,
    key: str,
    label: str,
    baseline: dict | None,
    none_level: float,
    log_x: bool,
    legend: bool = True,
):
    """Draw one sweep into a column of four axes."""
    levels, stats = table.statistics_by(key)
    x = _as_numbers(levels, none_level)
    if log_x and not np.all(x > 0):
        raise OptionError(
            f"a logarithmic level axis needs positive levels; {label!r} has {levels} "
            f"(a level None is drawn at none_level = {none_level:g})"
        )
    tol, delta = table.study.tol, table.study.formation.delta

    def col(name):
        return np.array([s[name] for s in stats])

    ax = axes[0]
    ax.plot(x, col("desired"), "o-", color="C0", label="desired (converged, 1 cm)")
    ax.plot(x, col("final_shape"), "^:", color="C9", label="final shape within 1 cm")
    ax.plot(x, col("other"), "x-.", color="C7", label="other shape (converged)")
    ax.plot(x, col("not_converged"), "v-.", color="C8", label="not converged")
    ax.plot(x, col("diverged"), "s--", color="C3", label="diverged")
    if baseline is not None:
        ax.axhline(baseline["desired"], color="0.5", ls=":", lw=1, label="baseline desired")
    ax.set_ylim(-3, 103)
    ax.set_ylabel("runs [%]")

    ax = axes[1]
    ax.plot(x, col("settle_median"), "o-", color="C1", label="median ('desired' runs)")
    ax.fill_between(
        x, col("settle_q25"), col("settle_q75"), color="C1", alpha=0.25, label="25-75 %"
    )
    ax.plot(x, col("settle_p90"), "v--", color="C1", lw=1, label="90 %")
    ax.set_ylim(bottom=0.0)
    ax.set_ylabel("settling time [s]")

    ax = axes[2]
    error = col("error_median")
    floor = f"1e{int(np.round(np.log10(ERROR_FLOOR)))}"
    ax.plot(
        x,
        np.maximum(error, ERROR_FLOOR),
        "o-",
        color="C2",
        label=f"median (not diverged);\nbelow {floor} m drawn at {floor}",
    )
    ax.axhline(tol, color="k", ls="--", lw=1, label=f"shape tolerance {100 * tol:g} cm")
    ax.set_yscale("log")
    ax.set_ylim(0.5 * ERROR_FLOOR, 1.0)
    ax.set_ylabel("final edge error [m]")

    ax = axes[3]
    ax.plot(x, col("min_edge"), "o-", color="C4", label="closest neighbours, all runs")
    ax.plot(x, col("pair_median"), "D:", color="C5", label="closest pair (any robots),\nmedian run")
    ax.axhline(delta, color="C3", ls="--", lw=1, label=f"safety distance delta = {delta:g} m")
    ax.set_ylim(bottom=0.0)
    ax.set_ylabel("smallest distance [m]")
    ax.set_xlabel(label)

    for a in axes:
        a.grid(alpha=0.3)
        if legend:
            a.legend(fontsize=7)
        if log_x:
            a.set_xscale("log")
            a.set_xticks(x, [f"{v:g}" for v in x])
            a.xaxis.set_minor_formatter(NullFormatter())
        elif x.min() <= 0.0 <= x.max():
            a.axvline(0.0, color="0.5", lw=0.8, ls=":")
    return stats


def plot_fault_sweep(
    table,
    key: str,
    label: str | None = None,
    baseline: dict | None = None,
    *,
    none_level: float = 0.0,
    log_x: bool = False,
) -> Figure:
    """One fault against its level: outcome shares, settling time, final error, distances.

    Four stacked axes sharing the level axis: (1) runs [%] with outcome "desired", whose final
    shape is the reference's (converged or not), converged to another shape, not converged,
    and diverged; (2) settling time [s], median and quartiles of the "desired" runs, and their
    90 % quantile; (3) median final edge error
    [m] against the reference equilibrium (values below :data:`ERROR_FLOOR` drawn at it),
    with the study's shape tolerance; (4) the smallest neighbour distance over all runs and
    the median run's smallest any-pair distance [m], with the safety distance delta.

    Parameters
    ----------
    table : formation.studies.StudyTable
        Of a study whose only grid parameter is ``key``.
    key : str
        The grid parameter (a LoopSpec field such as ``"delay_steps"``).
    label : str, optional
        Level axis label with its unit, e.g. ``"sensor noise sigma [m]"`` (default ``key``).
    baseline : dict, optional
        :meth:`~formation.studies.StudyTable.statistics` of a reference study, drawn as a
        grey dotted line.
    none_level : float
        Where a level None (the field off) is drawn.
    log_x : bool
        Logarithmic level axis (e.g. wheel-speed limits); every level must be positive.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    OptionError
        ``key`` is not the study's only grid parameter, or a logarithmic axis gets a level
        <= 0.
    """
    fig = Figure(figsize=(5.0, 11.0), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    _draw_sweep(axes, table, key, label or key, baseline, none_level, log_x)
    fig.suptitle(_sweep_title(table, key))
    return fig


def _sweep_title(table, key: str | None = None) -> str:
    s = table.study
    runs = table.rows // len(s.settings())
    spec = s.spec.label()
    varied = f"; {key} varied" if key else ""
    return (
        f"{s.name}, {s.law.label()}, {spec}{varied}: {runs} starts per level, horizon "
        f"{s.t_final:g} s"
    )


def plot_fault_sweeps(
    sweeps: Mapping[str, tuple],
    baseline: dict | None = None,
    *,
    none_level: float = 0.0,
    log_x: Collection[str] = (),
    title: str | None = None,
) -> Figure:
    """Several faults side by side: one column of :func:`plot_fault_sweep` panels each.

    Parameters
    ----------
    sweeps : mapping of str to (StudyTable, str)
        Level axis label (with unit, e.g. ``"delay [control periods]"``) to the table of a
        one-parameter grid study and its grid key.
    baseline : dict, optional
        :meth:`~formation.studies.StudyTable.statistics` of the no-fault study, drawn in
        every column.
    none_level : float
        Where a level None (the field off) is drawn.
    log_x : collection of str
        Labels of the columns with a logarithmic level axis.
    title : str, optional
        Figure title (default: the first study's scenario, law, loop and run count).

    Returns
    -------
    matplotlib.figure.Figure
        4 rows (outcome shares, settling, final error, distances; as in
        :func:`plot_fault_sweep`) by ``len(sweeps)`` columns; the legends are in the first.

    Raises
    ------
    OptionError
        No sweeps, a table whose grid is not its key alone, or a logarithmic column with a
        level <= 0.
    """
    if not sweeps:
        raise OptionError("plot_fault_sweeps needs at least one sweep")
    fig = Figure(figsize=(4.2 * len(sweeps), 12.5), layout="constrained")
    axes = fig.subplots(4, len(sweeps), sharex="col", squeeze=False)
    for j, (label, (table, key)) in enumerate(sweeps.items()):
        _draw_sweep(
            axes[:, j], table, key, label, baseline, none_level, label in log_x, legend=j == 0
        )
    first = next(iter(sweeps.values()))[0]
    fig.suptitle(title or _sweep_title(first))
    return fig


def _stop_index(trajectory) -> int:
    spec = trajectory.spec
    if spec.stopped_robot is None:
        raise OptionError(
            "plot_stopped_robot needs a trajectory with a stopped robot "
            "(LoopSpec(stopped_robot=..., stop_time=...))"
        )
    return int(np.searchsorted(trajectory.time, spec.stop_time - 1e-12))


def plot_stopped_robot(
    stopped,
    healthy=None,
    reference=None,
    *,
    run: int = 0,
    t_max: float | None = 5.0,
) -> Figure:
    """A run in which one robot stops responding, against the same start without the fault.

    Left: trajectories (solid: with the stopped robot; dotted: healthy), the final graphs, start
    and end markers with robot labels, where the robot stopped and a circle of radius delta
    around it. Right: every edge length against time (solid: stopped; dotted: healthy), the
    reference equilibrium lengths and the stop time.

    Parameters
    ----------
    stopped : formation.Trajectory
        With ``spec.stopped_robot`` set (e.g. from the zoh engine).
    healthy : formation.Trajectory, optional
        The same start without the fault.
    reference : object with ``edge_lengths`` (E,), optional
        E.g. :class:`formation.analysis.Equilibrium`; its distinct lengths are drawn dashed.
    run : int
        Which run of the batches.
    t_max : float or None
        Last time of the edge-length axes, s (None: the whole run).

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    OptionError
        ``stopped`` has no stopped robot.
    """
    k_stop = _stop_index(stopped)
    f = stopped.formation
    robot, t_stop = stopped.spec.stopped_robot, stopped.spec.stop_time
    name = f"robot {f.labels[robot]}"
    colors = robot_colors(f.n_robots)
    fig = Figure(figsize=(13.5, 6.8), layout="constrained")
    ax, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.15, 1]})
    runs = [(stopped, "-", f"{name} stops at {t_stop:g} s")]
    if healthy is not None:
        runs.append((healthy, ":", "no fault"))
    handles = []
    for traj, style, what in runs:
        p = traj.positions[run]
        for r in range(f.n_robots):
            ax.plot(p[:, r, 0], p[:, r, 1], style, color=colors[r], lw=1.5 if style == "-" else 1)
        for i, j in f.edges:
            ax.plot(p[-1, [i, j], 0], p[-1, [i, j], 1], style, color="k", lw=1.2)
        handles.append(Line2D([], [], ls=style, color="0.4", label=f"trajectory, {what}"))
        handles.append(Line2D([], [], ls=style, color="k", label=f"final graph, {what}"))
    p = stopped.positions[run]
    for r in range(f.n_robots):
        ax.plot(*p[0, r], "o", color=colors[r], ms=7, mfc="white")
        ax.plot(*p[-1, r], "o", color=colors[r], ms=8)
        ax.annotate(
            f"robot {f.labels[r]}",
            p[-1, r],
            xytext=(8, -14 if r == robot else 6),
            textcoords="offset points",
            fontsize=10,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
        )
    ax.plot(*p[k_stop, robot], "x", color="k", ms=10, mew=2)
    ax.add_patch(Circle(p[k_stop, robot], f.delta, color="C3", fill=False, ls="--", lw=0.8))
    handles += [
        Line2D([], [], ls="", marker="o", color="0.4", mfc="white", label="start"),
        Line2D([], [], ls="", marker="o", color="0.4", label=f"end, {runs[0][2]}"),
        Line2D([], [], ls="", marker="x", color="k", mew=2, ms=9, label=f"{name} stopped here"),
        Line2D([], [], ls="--", color="C3", lw=0.8, label=f"safety distance delta = {f.delta:g} m"),
    ]
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("trajectories (colour: robot)")
    ax.legend(handles=handles, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2)
    ax.grid(alpha=0.3)

    _draw_edge_lengths(ax2, stopped, healthy, reference, run, t_max)
    ax2.axvline(t_stop, color="k", ls="-.", lw=1, label=f"{name} stops")
    ax2.legend(fontsize=8, ncol=2)
    return fig


def _draw_edge_lengths(ax: Axes, stopped, healthy, reference, run: int, t_max):
    f = stopped.formation
    for e, edge in enumerate(f.edge_names()):
        ax.plot(stopped.time, stopped.edge_lengths[run][:, e], color=f"C{e}", label=f"edge {edge}")
        if healthy is not None:
            ax.plot(healthy.time, healthy.edge_lengths[run][:, e], ":", color=f"C{e}")
    if healthy is not None:
        ax.plot([], [], ":", color="0.3", label="no fault (same colours)")
    if reference is not None:
        for length in np.unique(np.round(np.asarray(reference.edge_lengths, float), 9)):
            ax.axhline(length, color="k", ls="--", lw=0.8)
        ax.plot([], [], "k--", lw=0.8, label="equilibrium length")
    end = stopped.time[-1] if t_max is None else min(t_max, stopped.time[-1])
    ax.set_xlim(0.0, end)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("edge length [m]")
    ax.set_title("edge lengths (solid: with the stopped robot)")
    ax.grid(alpha=0.3)

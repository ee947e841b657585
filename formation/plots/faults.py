"""Figures of fault studies: outcome shares, settling, final error and distances across the
levels of a fault, and the run of a robot that stops responding.

A fault sweep is a :class:`formation.studies.StudyTable` whose study varies one
:class:`formation.LoopSpec` field (``params={"sensor_noise": [...]}``) on the same starts;
:meth:`~formation.studies.StudyTable.statistics_by` reduces each level to the numbers drawn
here. Figures are built without pyplot, as in :mod:`formation.plots.trajectories`.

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
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle
from matplotlib.ticker import NullFormatter

from formation.errors import OptionError
from formation.plots.trajectories import draw_edges, robot_colors

__all__ = ["ERROR_FLOOR", "plot_fault_sweep", "plot_fault_sweeps", "plot_stopped_robot"]

#: Smallest final edge error drawn, m: the exact loops reach the equilibrium to ~1e-16 m, and
#: errors below this are drawn at it so the axis shows the range that matters.
ERROR_FLOOR = 1e-7
#: Axes settings of the four panels of a sweep column (applied after drawing).
PANELS = (
    {"ylabel": "runs [%]", "ylim": (-3, 103)},
    {"ylabel": "settling time [s]", "ylim": (0.0, None)},
    {"ylabel": "final edge error [m]", "yscale": "log", "ylim": (0.5 * ERROR_FLOOR, 1.0)},
    {"ylabel": "smallest distance [m]", "ylim": (0.0, None)},
)
#: Lines of a sweep column: panel, statistic, format, colour, legend ({cm}: shape tolerance).
LINES = (
    (0, "desired", "o-", "C0", "desired (converged, {cm:g} cm)"),
    (0, "final_shape", "^:", "C9", "final shape within {cm:g} cm"),
    (0, "other", "x-.", "C7", "other shape (converged)"),
    (0, "not_converged", "v-.", "C8", "not converged"),
    (0, "diverged", "s--", "C3", "diverged"),
    (1, "settle_median", "o-", "C1", "median ('desired' runs)"),
    (1, "settle_p90", "v--", "C1", "90 % quantile"),
    (2, "error_median", "o-", "C2", f"median (not diverged);\nbelow {ERROR_FLOOR:g} m at it"),
    (3, "min_edge", "o-", "C4", "closest neighbours, all runs"),
    (3, "pair_median", "D:", "C5", "closest pair (any robots),\nmedian run"),
)


def _draw_sweep(axes, table, key, label, baseline, none_level, log_x, legend):
    """Draw one sweep into a column of four axes."""
    levels, stats = table.statistics_by(key)
    x = np.array([none_level if v is None else v for v in levels], dtype=float)
    if log_x and not np.all(x > 0):
        message = f"a logarithmic level axis needs positive levels; {label!r} has {levels}"
        raise OptionError(f"{message} (a level None is drawn at none_level = {none_level:g})")
    column = {name: np.array([s[name] for s in stats]) for name in stats[0]}
    tol, delta = table.study.tol, table.study.formation.delta
    for panel, stat, fmt, color, what in LINES:
        y = np.maximum(column[stat], ERROR_FLOOR) if stat == "error_median" else column[stat]
        axes[panel].plot(x, y, fmt, color=color, label=what.format(cm=100 * tol))
    q25, q75 = column["settle_q25"], column["settle_q75"]
    axes[1].fill_between(x, q25, q75, color="C1", alpha=0.25, label="25-75 % quantiles")
    if baseline is not None:
        axes[0].axhline(baseline["desired"], color="0.5", ls=":", lw=1, label="baseline desired")
    axes[2].axhline(tol, color="k", ls="--", lw=1, label=f"shape tolerance {100 * tol:g} cm")
    axes[3].axhline(delta, color="C3", ls="--", lw=1, label=f"safety distance delta = {delta:g} m")
    axes[3].set_xlabel(label)
    for ax, settings in zip(axes, PANELS):
        ax.set(**settings)
        ax.grid(alpha=0.3)
        if legend:
            ax.legend(fontsize=8)
        if log_x:
            ax.set_xscale("log")
            ax.set_xticks(x, [f"{v:g}" for v in x])
            ax.xaxis.set_minor_formatter(NullFormatter())


def plot_fault_sweep(
    table,
    key: str,
    label: str | None = None,
    baseline: dict | None = None,
    *,
    none_level: float = 0.0,
    log_x: bool = False,
) -> Figure:
    """One fault against its level: a single column of :func:`plot_fault_sweeps`.

    Parameters
    ----------
    table : formation.studies.StudyTable
        Of a study whose only grid parameter is ``key``.
    key : str
        The grid parameter (a LoopSpec field such as ``"delay_steps"``).
    label : str, optional
        Level axis label with its unit, e.g. ``"sensor noise sigma [m]"`` (default ``key``).
    baseline : dict, optional
        :meth:`~formation.studies.StudyTable.statistics` of a reference study.
    none_level : float
        Where a level None (the field off) is drawn.
    log_x : bool
        Logarithmic level axis; every level must be positive.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    A hand-made table of two starts per delay level (no simulation; a run study of
    ``params={"delay_steps": [0, 3]}`` gives the same columns):

    >>> import numpy as np
    >>> from formation.scenarios import get_scenario
    >>> from formation.studies import Study, StudyTable
    >>> spec = get_scenario("paper-1-designed").spec(control_period=0.05, max_wheel_speed=10.0)
    >>> study = Study("paper-1-designed", runs=2, spec=spec, params={"delay_steps": [0, 3]})
    >>> outcome = np.array(["desired", "desired", "desired", "not converged"])
    >>> columns = {"run": np.array([0, 1, 0, 1]), "param_delay_steps": np.array([0, 0, 3, 3]),
    ...            "outcome": outcome, "final_shape": outcome, "diverged": np.zeros(4, bool),
    ...            "settling_time": np.array([2.0, 3.0, 4.0, np.nan]),
    ...            "equilibrium_error": np.array([0.0, 0.0, 1e-4, 0.05]),
    ...            "min_pair_distance": np.full(4, 0.4), "min_edge_distance": np.full(4, 0.6)}
    >>> table = StudyTable(study, columns)
    >>> fig = plot_fault_sweep(table, "delay_steps", "delay [control periods]")
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['runs [%]', 'settling time [s]', 'final edge error [m]', 'smallest distance [m]']
    >>> fig.axes[-1].get_xlabel()
    'delay [control periods]'
    >>> fig.axes[0].get_lines()[0].get_ydata().tolist()  # desired share per level, %
    [100.0, 50.0]
    """
    label = label or key
    log = {label} if log_x else ()
    return plot_fault_sweeps({label: (table, key)}, baseline, none_level=none_level, log_x=log)


def plot_fault_sweeps(
    sweeps: Mapping[str, tuple],
    baseline: dict | None = None,
    *,
    none_level: float = 0.0,
    log_x: Collection[str] = (),
    title: str | None = None,
) -> Figure:
    """Several faults side by side, one column of four panels each, sharing the level axis.

    Panels: (1) runs [%] with outcome "desired", whose final shape is the reference's
    (converged or not), converged to another shape, not converged and diverged; (2) median,
    quartiles and 90 % quantile of the settling time [s] of the "desired" runs; (3) median final
    edge error [m] against the reference equilibrium (below :data:`ERROR_FLOOR` drawn at it),
    with the shape tolerance; (4) the smallest neighbour distance over all runs and the median
    run's smallest any-pair distance [m], with the safety distance delta.

    Parameters
    ----------
    sweeps : mapping of str to (StudyTable, str)
        Level axis label (with unit, e.g. ``"delay [control periods]"``) to the table of a
        one-parameter grid study and its grid key.
    baseline : dict, optional
        :meth:`~formation.studies.StudyTable.statistics` of the no-fault study, drawn as a grey
        dotted line in every column.
    none_level : float
        Where a level None (the field off) is drawn.
    log_x : collection of str
        Labels of the columns with a logarithmic level axis (every level must be positive).
    title : str, optional
        Figure title (default: the first study's scenario, law, loop and run count, and the
        grid keys varied).

    Returns
    -------
    matplotlib.figure.Figure
        4 rows by ``len(sweeps)`` columns; the legends are in the first column.

    Raises
    ------
    OptionError
        No sweeps, a table whose grid is not its key alone, or a logarithmic column with a
        level <= 0.

    Examples
    --------
    A hand-made table of two starts per delay level (no simulation; a run study of
    ``params={"delay_steps": [0, 3]}`` gives the same columns):

    >>> import numpy as np
    >>> from formation.scenarios import get_scenario
    >>> from formation.studies import Study, StudyTable
    >>> spec = get_scenario("paper-1-designed").spec(control_period=0.05, max_wheel_speed=10.0)
    >>> study = Study("paper-1-designed", runs=2, spec=spec, params={"delay_steps": [0, 3]})
    >>> outcome = np.array(["desired", "desired", "desired", "not converged"])
    >>> columns = {"run": np.array([0, 1, 0, 1]), "param_delay_steps": np.array([0, 0, 3, 3]),
    ...            "outcome": outcome, "final_shape": outcome, "diverged": np.zeros(4, bool),
    ...            "settling_time": np.array([2.0, 3.0, 4.0, np.nan]),
    ...            "equilibrium_error": np.array([0.0, 0.0, 1e-4, 0.05]),
    ...            "min_pair_distance": np.full(4, 0.4), "min_edge_distance": np.full(4, 0.6)}
    >>> table = StudyTable(study, columns)
    >>> sweeps = {"delay [control periods]": (table, "delay_steps")}
    >>> fig = plot_fault_sweeps(sweeps, table.statistics(table.where(delay_steps=0)))
    >>> len(fig.axes), [t.get_text() for t in fig.axes[3].get_legend().get_texts()][-1]
    (4, 'safety distance delta = 0.5 m')
    >>> print(fig.get_suptitle().splitlines()[-1])
    2 starts per level, horizon 30 s
    """
    if not sweeps:
        raise OptionError("plot_fault_sweeps needs at least one sweep")
    fig = Figure(figsize=(0.8 + 4.2 * len(sweeps), 12.5), layout="constrained")
    axes = fig.subplots(4, len(sweeps), sharex="col", squeeze=False)
    for j, (label, (table, key)) in enumerate(sweeps.items()):
        _draw_sweep(axes[:, j], table, key, label, baseline, none_level, label in log_x, j == 0)
    tables, keys = zip(*sweeps.values())
    s, runs = tables[0].study, tables[0].rows // len(tables[0].study.settings())
    head = f"{s.name}, {s.law.label()},\n{s.spec.label()}; {', '.join(keys)} varied:\n"
    fig.suptitle(title or f"{head}{runs} starts per level, horizon {s.t_final:g} s")
    return fig


def plot_stopped_robot(
    stopped, healthy=None, reference=None, *, run: int = 0, t_max: float | None = 5.0
) -> Figure:
    """A run in which one robot stops responding, against the same start without the fault.

    Left: trajectories (solid: with the stopped robot; dotted: healthy), the final graphs, start
    and end markers with robot labels, where the robot stopped and a circle of radius delta
    around it. Right: every edge length against time (same styles), the reference equilibrium
    lengths and the stop time.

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

    Examples
    --------
    >>> import formation as fm
    >>> from formation.scenarios import get_scenario
    >>> s = get_scenario("paper-1-designed")
    >>> spec = s.spec(control_period=0.05, max_wheel_speed=10.0)
    >>> healthy = fm.simulate(s.formation, s.initial_poses, 2.0, spec=spec, engine="zoh")
    >>> spec = spec.replace(stopped_robot=1, stop_time=0.5)
    >>> stopped = fm.simulate(s.formation, s.initial_poses, 2.0, spec=spec, engine="zoh")
    >>> fig = plot_stopped_robot(stopped, healthy, t_max=1.5)
    >>> [(ax.get_xlabel(), ax.get_ylabel()) for ax in fig.axes]
    [('x [m]', 'y [m]'), ('time [s]', 'edge length [m]')]
    >>> fig.axes[1].get_title()
    'edge lengths (solid: with the stopped robot), first 1.5 s of 2 s'
    """
    f, robot, t_stop = stopped.formation, stopped.spec.stopped_robot, stopped.spec.stop_time
    if robot is None:
        raise OptionError("needs a trajectory with a stopped robot (LoopSpec.stopped_robot)")
    name, colors = f"robot {f.labels[robot]}", robot_colors(f.n_robots)
    fig = Figure(figsize=(13.5, 6.8), layout="constrained")
    ax, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.15, 1]})
    runs = [(healthy, ":", "no fault"), (stopped, "-", f"{name} stops at {t_stop:g} s")]
    handles = []
    for traj, style, what in runs[1 if healthy is None else 0 :]:
        p, lengths = traj.positions[run], traj.edge_lengths[run]
        for r, color in enumerate(colors):
            ax.plot(p[:, r, 0], p[:, r, 1], style, color=color, lw=1.5 if style == "-" else 1)
        draw_edges(ax, f.edges, p[-1], ls=style, color="k", lw=1.2)
        for e, edge in enumerate(f.edge_names()):
            label = f"edge {edge}" if traj is stopped else None
            ax2.plot(traj.time, lengths[:, e], style, color=f"C{e}", label=label)
        handles += [Line2D([], [], ls=style, color="0.4", label=f"trajectory, {what}")]
        handles += [Line2D([], [], ls=style, color="k", label=f"final graph, {what}")]
    box = {"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8}
    for r, (color, label) in enumerate(zip(colors, f.labels)):
        ax.plot(*p[0, r], "o", color=color, ms=7, mfc="white")
        ax.plot(*p[-1, r], "o", color=color, ms=8)
        offset = (8, -14 if r == robot else 6)
        ax.annotate(f"robot {label}", p[-1, r], xytext=offset, textcoords="offset points", bbox=box)
    where = p[np.searchsorted(stopped.time, t_stop - 1e-12), robot]
    ax.plot(*where, "x", color="k", ms=10, mew=2)
    ax.add_patch(Circle(where, f.delta, color="C3", fill=False, ls="--", lw=0.8))
    handles += [
        Line2D([], [], ls="", marker="o", color="0.4", mfc="white", label="start"),
        Line2D([], [], ls="", marker="o", color="0.4", label=f"end, {runs[1][2]}"),
        Line2D([], [], ls="", marker="x", color="k", mew=2, ms=9, label=f"{name} stopped here"),
        Line2D([], [], ls="--", color="C3", lw=0.8, label=f"safety distance delta = {f.delta:g} m"),
    ]
    ax.set(aspect="equal", adjustable="datalim", xlabel="x [m]", ylabel="y [m]")
    ax.set_title(f"trajectories (colour: robot), t = 0 to {stopped.time[-1]:.3g} s")
    ax.legend(handles=handles, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2)
    if healthy is not None:
        ax2.plot([], [], ":", color="0.3", label="no fault (same colours)")
    lengths = [] if reference is None else np.unique(np.round(reference.edge_lengths, 9))
    for n, length in enumerate(lengths):
        ax2.axhline(length, color="k", ls="--", lw=0.8, label=None if n else "equilibrium length")
    ax2.axvline(t_stop, color="k", ls="-.", lw=1, label=f"{name} stops")
    end = stopped.time[-1] if t_max is None else min(t_max, stopped.time[-1])
    ax2.set(xlim=(0.0, end), xlabel="time [s]", ylabel="edge length [m]")
    span = "" if end >= stopped.time[-1] else f", first {end:.3g} s of {stopped.time[-1]:.3g} s"
    ax2.set_title(f"edge lengths (solid: with the stopped robot){span}")
    ax2.legend(fontsize=8, ncol=2)
    ax.grid(alpha=0.3)
    ax2.grid(alpha=0.3)
    return fig

"""Figures of many-start studies: outcome shares, mirror pairs, equilibria, distances, scans.

Every function takes library results (:class:`formation.studies.StudyTable`, outcome arrays,
:class:`formation.equilibria.CensusEntry` lists, a :class:`formation.Law`) and returns a
:class:`matplotlib.figure.Figure` built without pyplot (headless-safe, no figure leak); show one
in a notebook with ``IPython.display.display(fig)`` under the inline backend. Shares are counts
over the rows shown; nothing here computes a metric.

Functions
---------
plot_outcome_shares
    Bar chart: share of runs per outcome, one bar per study and grid setting.
plot_outcome_pairs
    Cross-tables of the outcomes of paired runs (e.g. a start and its mirror image).
plot_equilibria
    Gallery of equilibria (:func:`formation.equilibria.census`): graph, robot numbers,
    safety discs, outcome, share and stability verdict.
plot_closest_approach
    Histograms of the smallest distance over all pairs of robots, per grid setting.
plot_scan
    Desired share and share of close approaches against one grid parameter.
plot_proximity_barrier
    The proximity barrier a law adds between non-neighbours, against their distance.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from formation.errors import OptionError
from formation.geometry import non_neighbour_pairs
from formation.law import Law
from formation.metrics import OUTCOMES
from formation.plots.trajectories import robot_colors

__all__ = [
    "PARAMETER_NAMES",
    "SAME_PLACE",
    "SHAPE_OUTCOMES",
    "plot_closest_approach",
    "plot_equilibria",
    "plot_outcome_pairs",
    "plot_outcome_shares",
    "plot_proximity_barrier",
    "plot_scan",
    "setting_label",
]

#: The outcomes of a converged run; "not converged" and "diverged" are drawn only if they occur.
SHAPE_OUTCOMES = ("desired", "mirrored", "other")
#: How grid parameters are written in legends and axis labels: (symbol, unit, description).
PARAMETER_NAMES = {
    "k_t": ("K_T", "", "area gain"),
    "avoid_radius": ("R_s", "m", "sensing radius"),
    "avoid_gain": ("alpha_p", "", "barrier gain"),
    "control_period": ("T", "s", "control period"),
    "delay_steps": ("d", "periods", "delay"),
    "sensor_noise": ("sigma", "m", "sensor noise"),
    "max_wheel_speed": ("omega_max", "rad/s", "wheel limit"),
    "motor_time_constant": ("tau", "s", "motor time constant"),
    "delta": ("delta", "m", "safety distance"),
}


def setting_label(setting: Mapping) -> str:
    """A grid setting as text, e.g. ``{"k_t": 5.0}`` -> "K_T = 5".

    Parameters
    ----------
    setting : mapping
        Grid keys and values (:meth:`formation.studies.Study.settings`).

    Returns
    -------
    str
        Comma-separated; "" for an empty setting.
    """
    parts = []
    for key, value in setting.items():
        symbol, unit, _ = PARAMETER_NAMES.get(key, (key, "", key))
        text = f"{value:g}" if isinstance(value, int | float | np.number) else str(value)
        parts.append(f"{symbol} = {text}" + (f" {unit}" if unit else ""))
    return ", ".join(parts)


def _axis_label(key: str) -> str:
    symbol, unit, words = PARAMETER_NAMES.get(key, (key, "", key))
    return f"{words} {symbol}" + (f" [{unit}]" if unit else "")


def _groups(tables, labels) -> list[tuple[str, object, dict, np.ndarray]]:
    """(label, table, setting, mask) for every grid setting of every table."""
    if labels is not None and len(labels) != len(tables):
        raise OptionError(f"labels has {len(labels)} names for {len(tables)} tables")
    out = []
    for n, table in enumerate(tables):
        name = table.study.law.label() if labels is None else labels[n]
        for setting in table.study.settings():
            text = setting_label(setting)
            label = f"{name}, {text}" if text else name
            out.append((label, table, setting, table.where(**setting)))
    return out


def plot_outcome_shares(tables, labels=None, title: str | None = None) -> Figure:
    """Share of runs per outcome: one bar per study table and grid setting.

    Parameters
    ----------
    tables : sequence of StudyTable
        Studies to compare (e.g. the same starts with and without a barrier).
    labels : sequence of str, optional
        One name per table for the legend (default: each study's law label); the grid
        setting is appended.
    title : str, optional
        Default: the first study's name and the number of runs per setting.

    Returns
    -------
    matplotlib.figure.Figure
        Bars labelled with their share in %; "not converged" and "diverged" appear only if
        some run has them.
    """
    groups = _groups(tables, labels)
    counts = [table.counts(mask) for _, table, _, mask in groups]
    shown = list(SHAPE_OUTCOMES) + [
        o for o in OUTCOMES if o not in SHAPE_OUTCOMES and any(c[o] for c in counts)
    ]
    fig = Figure(
        figsize=(max(7.0, 1.6 * len(shown) + 0.5 * len(groups)), 4.2), layout="constrained"
    )
    ax = fig.subplots()
    width = 0.8 / len(groups)
    x = np.arange(len(shown))
    for b, ((label, _, _, mask), c) in enumerate(zip(groups, counts)):
        share = [100.0 * c[o] / max(int(mask.sum()), 1) for o in shown]
        bars = ax.bar(x + (b - (len(groups) - 1) / 2) * width, share, width, label=label)
        ax.bar_label(bars, fmt="%.1f", fontsize=7)
    ax.set_xticks(x, shown)
    ax.set_xlabel("final shape")
    ax.set_ylabel("share of runs [%]")
    ax.set_ylim(0, 105)
    rows = int(groups[0][3].sum())
    study = tables[0].study
    ax.set_title(title or f"{study.name}: final shape of {rows} runs per setting")
    ax.legend(fontsize=8)
    return fig


def plot_outcome_pairs(
    pairs: Mapping,
    outcomes: Sequence[str] = SHAPE_OUTCOMES,
    xlabel: str = "outcome of the reflected start (y -> -y)",
    ylabel: str = "outcome of the start",
) -> Figure:
    """Cross-tables of the outcomes of paired runs, one panel per pair set.

    Parameters
    ----------
    pairs : mapping of str to (array_like, array_like)
        Panel title -> (outcomes of the first runs, outcomes of their partners), same length.
    outcomes : sequence of str
        Rows and columns, in order; runs with other outcomes are not counted.
    xlabel, ylabel : str
        What the partner and the first runs are.

    Returns
    -------
    matplotlib.figure.Figure
        Cell (a, b): runs with outcome a whose partner has outcome b.
    """
    fig = Figure(figsize=(5.0 * len(pairs), 4.4), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(pairs)))
    k = len(outcomes)
    for ax, (title, (first, second)) in zip(axes, pairs.items()):
        a, b = np.asarray(first), np.asarray(second)
        if a.shape != b.shape:
            raise OptionError(f"pair {title!r}: {a.shape} first runs but {b.shape} partners")
        tab = np.array([[np.sum((a == r) & (b == c)) for c in outcomes] for r in outcomes])
        ax.imshow(tab, cmap="Blues", vmin=0, vmax=max(int(tab.max()), 1))
        for r in range(k):
            for c in range(k):
                dark = tab[r, c] > tab.max() / 2
                ax.text(c, r, str(tab[r, c]), ha="center", va="center", color="w" if dark else "k")
        ax.set_xticks(range(k), outcomes)
        ax.set_yticks(range(k), outcomes)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(f"{title}: {len(a)} pairs", fontsize=10)
    return fig


def _fit(p: np.ndarray, reference: np.ndarray | None) -> np.ndarray:
    """``p`` centred and, with a reference, rotated (proper rotation) to best match it."""
    q = p - p.mean(axis=0)
    if reference is None:
        return q
    r = reference - reference.mean(axis=0)
    u, _, vt = np.linalg.svd(q.T @ r)
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    return q @ (u @ np.diag([1.0, d]) @ vt)


#: Robots closer than this (m) share one label in :func:`plot_equilibria` ("2, 4").
SAME_PLACE = 0.02


def plot_equilibria(
    panels: Mapping,
    reference=None,
    cols: int = 4,
    count_label: str = "runs",
    title: str | None = None,
    per_class: bool = False,
) -> Figure:
    """Gallery of equilibria: one panel per census entry (or per symmetry class).

    Each panel shows the graph's edges (solid), the non-neighbour pairs (dotted), a disc of
    diameter delta around each robot (two discs overlap exactly when the robots are closer
    than delta), the robot numbers (robots on one spot share a label, "2, 4"), and in its title
    the symmetry class, outcome, share and stability verdict.

    Parameters
    ----------
    panels : mapping of str to sequence of CensusEntry
        Setting name -> entries (e.g. from :func:`formation.equilibria.census`).
    reference : array_like (N, 2), optional
        A shape (e.g. the desired equilibrium) each equilibrium is rotated to match best
        (no reflection), so equal shapes look alike; default: centred only.
    cols : int
        Panels per row.
    count_label : str
        What the shares count ("runs", "guesses").
    title : str, optional
        Figure title.
    per_class : bool
        One panel per symmetry class and outcome of each setting: its most frequent entry,
        titled with the share of all entries it stands for.

    Returns
    -------
    matplotlib.figure.Figure
    """
    items = []  # (setting name, entry drawn, share, entries it stands for)
    for name, entries in panels.items():
        if not per_class:
            items += [(name, e, e.share, 1) for e in entries]
            continue
        kinds: dict = {}
        for e in entries:
            kinds.setdefault((e.symmetry_class, e.outcome), []).append(e)
        items += [
            (name, group[0], sum(e.share for e in group), len(group)) for group in kinds.values()
        ]
    if not items:
        raise OptionError("plot_equilibria needs at least one census entry")
    ref = None if reference is None else np.asarray(reference, dtype=float)
    shapes = [_fit(item[1].positions, ref) for item in items]
    cols = max(1, min(cols, len(items)))
    rows = int(np.ceil(len(items) / cols))
    half = max(float(np.abs(np.concatenate(shapes)).max()), 0.1)
    fig = Figure(figsize=(3.2 * cols, 3.3 * rows + 0.4), layout="constrained")
    axes = np.atleast_2d(fig.subplots(rows, cols, squeeze=False))
    for n, (ax, (name, e, share, members), p) in enumerate(zip(axes.ravel(), items, shapes)):
        f = e.formation
        delta = f.delta
        for i, j in f.edges:
            ax.plot(p[[i, j], 0], p[[i, j], 1], "-", color="0.15", lw=1.5)
        for i, j in zip(*non_neighbour_pairs(f)):
            ax.plot(p[[i, j], 0], p[[i, j], 1], ":", color="tab:red", lw=1.0)
        labelled = set()
        for i, (color, (x, y)) in enumerate(zip(robot_colors(f.n_robots), p)):
            ax.add_patch(Circle((x, y), delta / 2, color=color, alpha=0.18, lw=0))
            ax.plot(x, y, "o", color=color, ms=5)
            if i in labelled:
                continue
            here = [k for k in range(f.n_robots) if np.hypot(*(p[k] - p[i])) < SAME_PLACE]
            labelled.update(here)
            text = ", ".join(f.labels[k] for k in here)
            ax.annotate(text, (x, y), xytext=(4, 4), textcoords="offset points")
        word = e.verdict if e.unstable_modes == 0 else f"{e.verdict} ({e.unstable_modes} unstable)"
        kind = f"class {e.class_label}" + (f" ({members} equilibria)" if members > 1 else "")
        ax.set_title(
            f"{name}: {kind}\n{e.outcome}, {100 * share:.1f} % of {count_label}, {word}",
            fontsize=8,
        )
        ax.set_aspect("equal")
        ax.set_xlim(-half - delta / 2, half + delta / 2)
        ax.set_ylim(-half - delta / 2, half + delta / 2)
        if n % cols == 0:
            ax.set_ylabel("y [m]")
        if n >= len(items) - cols:
            ax.set_xlabel("x [m]")
    for ax in axes.ravel()[len(items) :]:
        ax.axis("off")
    fig.suptitle(
        title
        or "Equilibria (edges solid, non-neighbours dotted; discs of diameter delta overlap when "
        "two robots are closer than delta)",
        fontsize=9,
    )
    return fig


def plot_closest_approach(tables, labels=None, floor: float = 1e-4) -> Figure:
    """Histograms of each run's smallest distance over all pairs, one panel per grid setting.

    Parameters
    ----------
    tables : sequence of StudyTable
        Studies with the same grid settings (e.g. with and without a barrier).
    labels : sequence of str, optional
        One name per table (default: the law labels).
    floor : float
        Distances below this (m) are drawn at it: the axis is logarithmic.

    Returns
    -------
    matplotlib.figure.Figure
        The safety distance delta is drawn dashed; the legend counts the runs below it.
    """
    settings = tables[0].study.settings()
    names = [t.study.law.label() for t in tables] if labels is None else list(labels)
    if len(names) != len(tables):
        raise OptionError(f"labels has {len(names)} names for {len(tables)} tables")
    delta = tables[0].study.formation.delta
    largest = max(float(np.nanmax(t.columns["min_pair_distance"])) for t in tables)
    bins = np.geomspace(floor, max(largest, delta) * 1.2, 50)
    fig = Figure(figsize=(5.6 * len(settings), 4.2), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(settings), sharey=True))
    for ax, setting in zip(axes, settings):
        for c, (name, table) in enumerate(zip(names, tables)):
            d = np.asarray(table.columns["min_pair_distance"])[table.where(**setting)]
            close = int(np.sum(d < delta))
            ax.hist(
                np.clip(d, floor, None),
                bins=bins,
                alpha=0.6,
                color=f"C{c}",
                label=f"{name}: {close} of {len(d)} runs < delta, min {np.nanmin(d):.2g} m",
            )
        ax.axvline(delta, color="k", ls="--", label=f"delta = {delta:g} m")
        ax.set_xscale("log")
        ax.set_xlabel(f"smallest distance over all pairs and times [m] (clipped at {floor:g})")
        ax.set_title(setting_label(setting) or tables[0].study.name)
        ax.legend(fontsize=7, loc="upper left")
    axes[0].set_ylabel("runs")
    return fig


def plot_scan(
    table,
    key: str,
    baseline=None,
    marks: Mapping | None = None,
    outcome: str = "desired",
    **setting,
) -> Figure:
    """Share of runs with ``outcome`` and share closer than delta against one grid parameter.

    Parameters
    ----------
    table : StudyTable
        A study with ``key`` in its grid.
    key : str
        The grid parameter on the x axis, e.g. "avoid_radius".
    baseline : (str, StudyTable, dict), optional
        Label, table and grid setting of a reference drawn as dotted horizontal lines.
    marks : mapping of str to float, optional
        Vertical reference lines, label -> x value.
    outcome : str
        The outcome whose share is drawn.
    **setting
        The other grid parameters, fixed (e.g. ``k_t=5.0``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    column = table.columns.get(f"param_{key}")
    if column is None:
        raise OptionError(f"{key!r} is not a grid parameter of this study")
    delta = table.study.formation.delta
    fixed = table.where(**setting)
    values = np.unique(column[fixed])
    masks = [fixed & (column == v) for v in values]
    share = [100 * np.mean(table.columns["outcome"][m] == outcome) for m in masks]
    close = [100 * np.mean(table.columns["min_pair_distance"][m] < delta) for m in masks]
    fig = Figure(figsize=(6.6, 4.2), layout="constrained")
    ax = fig.subplots()
    ax.plot(values, share, "o-", color="C0", label=f"{outcome}")
    ax.plot(values, close, "s-", color="C1", label="closer than delta")
    if baseline is not None:
        name, other, where = baseline
        m = other.where(**where)
        base_share = 100 * np.mean(other.columns["outcome"][m] == outcome)
        base_close = 100 * np.mean(other.columns["min_pair_distance"][m] < delta)
        ax.axhline(base_share, color="C0", ls=":", label=f"{outcome}, {name}")
        ax.axhline(base_close, color="C1", ls=":", label=f"closer than delta, {name}")
    for n, (label, x) in enumerate((marks or {}).items()):
        ax.axvline(x, color="k", ls=("--", "-.", ":")[n % 3], lw=1, label=label)
    ax.set_xlabel(_axis_label(key))
    ax.set_ylabel("share of runs [%]")
    ax.set_ylim(-3, 103)
    runs = int(masks[0].sum())
    fixed_text = setting_label(setting)
    ax.set_title(
        f"{table.study.name}" + (f", {fixed_text}" if fixed_text else "") + f": {runs} starts each"
    )
    ax.legend(fontsize=7)
    return fig


def plot_proximity_barrier(formation, law: Law, r_max: float | None = None) -> Figure:
    """What a law's proximity barrier adds between two non-neighbours, against their distance.

    Two non-neighbours (the first pair of :func:`formation.geometry.non_neighbour_pairs`) are
    placed at distance r on the x axis and every other robot far away; the barrier's share of
    the potential is the law's potential minus that of the same law without the barrier, and
    its push the difference of the two controls on the second robot, along the pair.

    Parameters
    ----------
    formation : Formation
        With at least one pair of robots that is not an edge.
    law : Law
        With ``avoid_radius`` set.
    r_max : float, optional
        Largest distance drawn, m (default 1.6 R_s).

    Returns
    -------
    matplotlib.figure.Figure
        Left: the barrier term of the potential; right: the speed it adds, away from the
        other robot; delta and R_s marked.
    """
    law = Law.coerce(law)
    settings = law.barrier(formation)
    if settings is None:
        raise OptionError("plot_proximity_barrier needs a law with avoid_radius set")
    radius, _, width = settings
    a, b = non_neighbour_pairs(formation)
    if a.size == 0:
        raise OptionError("every pair of robots is an edge: there is no proximity barrier")
    a, b = int(a[0]), int(b[0])
    delta = formation.delta
    r_max = 1.6 * radius if r_max is None else r_max
    r = np.linspace(delta + 0.01 * (radius - delta), r_max, 400)
    others = [i for i in range(formation.n_robots) if i not in (a, b)]
    far = radius * (1.0 + 1.0 / np.sin(np.pi / max(len(others), 2))) + r_max
    angle = np.pi / 2 + 2 * np.pi * np.arange(len(others)) / max(len(others), 1)
    p = np.zeros((len(r), formation.n_robots, 2))
    p[:, a, 0], p[:, b, 0] = -r / 2, r / 2
    p[:, others, 0], p[:, others, 1] = far * np.cos(angle), far * np.sin(angle)
    with_barrier, without = (
        law.replace(backend="numpy"),
        law.replace(avoid_radius=None, backend="numpy"),
    )
    term = with_barrier.potential(formation, p) - without.potential(formation, p)
    push = with_barrier.control(formation, p)[:, b, 0] - without.control(formation, p)[:, b, 0]
    fig = Figure(figsize=(10.5, 3.9), layout="constrained")
    axes = fig.subplots(1, 2)
    names = formation.labels[a], formation.labels[b]
    axes[0].plot(
        r, term, color="C0", label=f"barrier term, R_s = {radius:g} m, k_p = {width:.3f} m"
    )
    axes[1].plot(r, push, color="C1", label=f"push on robot {names[1]} away from robot {names[0]}")
    # the barrier grows without bound at delta: show it from 15 % of the way to R_s
    shown = np.searchsorted(r, delta + 0.15 * (radius - delta))
    for ax, ylabel, curve in zip(
        axes,
        ("barrier term of the potential [m^2/s]", "speed the barrier adds [m/s]"),
        (term, push),
    ):
        top = 1.1 * float(curve[shown])
        ax.axvline(delta, color="k", ls="--", lw=1, label=f"delta = {delta:g} m (barrier -> inf)")
        ax.axvline(radius, color="C2", ls=":", lw=1.5, label=f"sensing radius R_s = {radius:g} m")
        ax.set_xlabel(f"distance r between robots {names[0]} and {names[1]} (not neighbours) [m]")
        ax.set_ylabel(ylabel)
        ax.set_ylim(-0.03 * top, top)
        ax.legend(fontsize=8)
    fig.suptitle(
        f"Proximity barrier (R_s = {radius:g} m) added to the "
        f"{law.replace(avoid_radius=None).label()}: zero, with zero slope, beyond R_s",
        fontsize=10,
    )
    return fig

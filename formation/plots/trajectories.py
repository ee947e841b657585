"""Figures of simulated runs: the paper's Fig. 2-7, wheel speeds and an animation.

Every function takes a :class:`formation.Trajectory` and the index ``run`` of the run in its
batch (default 0), and returns a :class:`matplotlib.figure.Figure` built without pyplot
(headless, never registered with pyplot, rendered by Agg on ``savefig``) or writes a GIF.
Robots are named by ``formation.labels``, edges by ``formation.edge_names()``; every axis
label gives its SI unit.

Functions
---------
plot_positions
    Fig. 2 / 5: initial and final positions, graph edges, trajectories, safety distance.
plot_velocities
    Fig. 3 / 6: body twist vx, vy, wz of each robot against time.
plot_edge_lengths
    Fig. 4 / 7: every edge length against time, the desired length and the settling time.
plot_wheel_speeds
    The four wheel speeds of each robot against time (and the saturation, if any).
animate
    An animated GIF of robots, edges and trails.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
from matplotlib import colormaps
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle

from formation.errors import OptionError

__all__ = [
    "MAX_FRAMES",
    "animate",
    "plot_edge_lengths",
    "plot_positions",
    "plot_velocities",
    "plot_wheel_speeds",
    "robot_colors",
]

#: Wheel order of :mod:`formation.kinematics`: front-left, front-right, rear-left, rear-right.
WHEEL_NAMES = ("wheel 1 (FL)", "wheel 2 (FR)", "wheel 3 (RL)", "wheel 4 (RR)")
#: Smallest half-range of the vx, vy (m/s) and wz (rad/s) axes of :func:`plot_velocities`.
MIN_HALF_RANGE = (0.05, 0.05, 0.05)
#: Line styles of the four wheels (pure translations give pairs of equal wheel speeds).
WHEEL_STYLES = ("-", "--", "-.", ":")
#: Largest number of frames :func:`animate` writes (GIF size and build time).
MAX_FRAMES = 120


def robot_colors(n: int) -> list:
    """The colour of robot ``i`` is colour ``i`` of matplotlib's ``tab10`` cycle.

    Parameters
    ----------
    n : int
        How many colours (one per robot).

    Returns
    -------
    list
        ``n`` RGBA tuples.
    """
    return [colormaps["tab10"](i % 10) for i in range(n)]


def _one_run(trajectory, run: int, t_max: float | None = None):
    """Run ``run`` of a Trajectory without the batch axis, and the mask of times <= t_max."""
    one = trajectory.run(run)
    t = one.time
    if t_max is not None and not (np.isfinite(t_max) and t_max > t[0]):
        raise OptionError(f"t_max must be a time in s after the first sample, got {t_max!r}")
    keep = np.ones(t.shape, dtype=bool) if t_max is None else t <= t_max
    first = {k: getattr(one, k) for k in ("positions", "twists", "wheel_speeds", "edge_lengths")}
    r = SimpleNamespace(**{k: None if v is None else v[0] for k, v in first.items()})
    r.formation, r.spec, r.time, r.settling_time = one.formation, one.spec, t, one.settling_time[0]
    r.drawstyle = "steps-post" if one.spec.sampled else "default"  # commands held per period
    return r, keep


def _aligned(desired: np.ndarray, target: np.ndarray) -> np.ndarray:
    """``desired`` (N, 2) moved by the rigid motion (Kabsch, no scaling) best fitting ``target``."""
    a, b = desired - desired.mean(axis=0), target - target.mean(axis=0)
    u, _, vt = np.linalg.svd(a.T @ b)
    rot = u @ np.diag([1.0, np.sign(np.linalg.det(u @ vt))]) @ vt
    return a @ rot + target.mean(axis=0)


def _draw_edges(ax: Axes, formation, p: np.ndarray, **style) -> list[Line2D]:
    lines = []
    for i, j in formation.edges:
        lines += ax.plot(p[[i, j], 0], p[[i, j], 1], **style)
        style.pop("label", None)  # one legend entry per set of edges
    return lines


def plot_positions(results, ax: Axes | None = None, desired=None, run: int = 0) -> Figure:
    """Fig. 2 / 5: initial and final positions of the robots and the graph that moved.

    Draws the trajectories, the graph's edges at the start (dashed, light) and at the end
    (solid), hollow markers at the start and filled ones at the end, robot labels, and around
    each final robot a circle of radius delta (the safety distance, to scale) that no
    neighbour may enter.

    Parameters
    ----------
    results : formation.Trajectory
        The batch; run ``run`` of it is drawn.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into; a new figure is made if omitted.
    desired : array_like (N, 2), optional
        Desired shape (m, any placement). It is drawn, moved rigidly onto the final positions
        (best least-squares fit, no scaling), as a dotted grey outline.
    run : int
        Which run of the batch.

    Returns
    -------
    matplotlib.figure.Figure
    """
    results, _ = _one_run(results, run)
    f, p = results.formation, results.positions
    colors = robot_colors(f.n_robots)
    if ax is None:
        ax = Figure(figsize=(8.6, 6.0), layout="constrained").subplots()
    _draw_edges(ax, f, p[0], color="0.6", ls="--", lw=1.0, label="graph at t = 0")
    end = f"graph at t = {results.time[-1]:.3g} s"
    _draw_edges(ax, f, p[-1], color="0.15", ls="-", lw=1.6, label=end)
    if desired is not None:
        shape = np.asarray(desired, dtype=float)
        if shape.shape != p.shape[1:]:
            raise OptionError(
                f"desired must have shape {p.shape[1:]} (x, y in m per robot), got {shape.shape}"
            )
        fit = _aligned(shape, p[-1])
        _draw_edges(
            ax, f, fit, color="tab:gray", ls=":", lw=2.0, label="desired shape (rigid best fit)"
        )
    offset = 0.03 * (float(np.ptp(p.reshape(-1, 2), axis=0).max()) or 1.0)
    for r, c in enumerate(colors):
        ax.plot(p[:, r, 0], p[:, r, 1], color=c, lw=1.2, alpha=0.8)
        ax.plot(*p[0, r], "o", mfc="white", mec=c, mew=1.8, ms=8, zorder=4)
        ax.plot(*p[-1, r], "o", color=c, ms=8, zorder=5)
        ax.add_patch(Circle(p[-1, r], f.delta, fill=False, ec=c, ls="-.", lw=0.9, alpha=0.7))
        for (x, y), weight in ((p[0, r], "normal"), (p[-1, r], "bold")):
            ax.text(x + offset, y + offset, f.labels[r], fontsize=11, color=c, weight=weight)
    handles, _ = ax.get_legend_handles_labels()
    handles += [
        Line2D(
            [], [], ls="", marker="o", mfc="white", mec="k", mew=1.5, ms=8, label="initial position"
        ),
        Line2D([], [], ls="", marker="o", color="k", ms=8, label="final position"),
        Line2D([], [], color="k", lw=1.2, label="trajectory"),
        Line2D([], [], color="k", ls="-.", lw=0.9, label=f"safety distance delta = {f.delta:g} m"),
    ]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set(xlabel="x [m]", ylabel="y [m]", title="Initial (hollow) and final (filled) positions")
    ax.grid(True, alpha=0.3)
    return ax.figure


def plot_velocities(results, t_max: float | None = None, run: int = 0) -> Figure:
    """Fig. 3 / 6: the achieved body twist vx, vy (m/s) and wz (rad/s) of every robot.

    Parameters
    ----------
    results : formation.Trajectory
        The batch; run ``run`` of it is drawn.
    t_max : float, optional
        Last time shown, s (default: the whole run); the transient is often much shorter.
    run : int
        Which run of the batch.

    Returns
    -------
    matplotlib.figure.Figure
        Three stacked axes sharing the time axis.
    """
    results, keep = _one_run(results, run, t_max)
    f = results.formation
    t, tw = results.time[keep], results.twists[keep]
    fig = Figure(figsize=(7.5, 6.5), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    for k, (ax, name) in enumerate(zip(axes, ("vx [m/s]", "vy [m/s]", "wz [rad/s]"))):
        for r, c in enumerate(robot_colors(f.n_robots)):
            label = f"robot {f.labels[r]}"
            ax.plot(t, tw[:, r, k], color=c, lw=1.3, label=label, drawstyle=results.drawstyle)
        lo, hi = ax.get_ylim()
        if hi - lo < 2 * MIN_HALF_RANGE[k]:  # keep rounding noise (1e-15) from filling the axes
            ax.set_ylim(0.5 * (lo + hi) - MIN_HALF_RANGE[k], 0.5 * (lo + hi) + MIN_HALF_RANGE[k])
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
        ax.axhline(0.0, color="k", lw=0.6)
    axes[0].legend(loc="upper right", ncol=min(f.n_robots, 4), fontsize=8)
    axes[0].set_title("Body-frame velocities of each robot")
    axes[-1].set(xlabel="time [s]", xlim=(t[0], t[-1]))
    return fig


def plot_edge_lengths(
    results, desired=None, t_max: float | None = None, predicted=None, run: int = 0
) -> Figure:
    """Fig. 4 / 7: the length of every edge against time, with the desired length dashed.

    Parameters
    ----------
    results : formation.Trajectory
        The batch; run ``run`` of it is drawn.
    desired : float or array_like (E,), optional
        Desired edge lengths, m. Each distinct value is drawn as a black dashed line.
    t_max : float, optional
        Last time shown, s (default: the whole run).
    predicted : array_like (E,), optional
        Predicted equilibrium lengths (e.g. :func:`formation.analysis.equilibrium`), m, drawn
        as markers at the right edge.
    run : int
        Which run of the batch.

    Returns
    -------
    matplotlib.figure.Figure
        One axes; edge ``i-j`` is labelled with the robot labels. A vertical dotted line marks
        the settling time (2 % band) when it lies inside the window.
    """
    results, keep = _one_run(results, run, t_max)
    t, lengths = results.time[keep], results.edge_lengths[keep]
    ax = Figure(figsize=(7.5, 4.5), layout="constrained").subplots()
    for e, name in enumerate(results.formation.edge_names()):
        final = f"edge {name} (final {results.edge_lengths[-1, e]:.4f} m)"
        ax.plot(t, lengths[:, e], color=colormaps["Dark2"](e % 8), lw=1.6, label=final)
    if desired is not None:
        values = np.unique(np.round(np.atleast_1d(np.asarray(desired, dtype=float)), 9))
        for n, v in enumerate(values):
            ax.axhline(v, color="k", ls="--", lw=1.2, label=f"desired {v:.4g} m" if n < 4 else None)
    if predicted is not None:
        pred = np.asarray(predicted, dtype=float)
        ax.plot(
            np.full(len(pred), t[-1]), pred, "k<", ms=7, alpha=0.6, label="predicted equilibrium"
        )
    ts = results.settling_time
    if np.isfinite(ts) and ts <= t[-1]:
        ax.axvline(ts, color="tab:red", ls=":", lw=1.4, label=f"settling time {ts:.3g} s (2 %)")
    ax.set(xlabel="time [s]", ylabel="edge length |P_i - P_j| [m]", xlim=(t[0], t[-1]))
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8, framealpha=0.85)
    ax.set_title("Edge lengths l_ij")
    return ax.figure


def plot_wheel_speeds(results, t_max: float | None = None, run: int = 0) -> Figure:
    """The four actual wheel speeds (rad/s) of every robot against time, one axes per robot.

    Parameters
    ----------
    results : formation.Trajectory
        The batch (with wheel speeds, i.e. the wheel plant); run ``run`` of it is drawn.
    t_max : float, optional
        Last time shown, s (default: the whole run).
    run : int
        Which run of the batch.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per robot on a grid of two columns; the saturation +-max_wheel_speed is drawn
        dashed when the run used one.
    """
    results, keep = _one_run(results, run, t_max)
    t, w, n = results.time[keep], results.wheel_speeds[keep], results.formation.n_robots
    ncols = 2 if n > 1 else 1
    nrows = -(-n // ncols)
    fig = Figure(figsize=(9.0, 2.4 * nrows + 0.8), layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=True, squeeze=False)
    limit = results.spec.max_wheel_speed
    for r, ax in enumerate(axes.flat):
        ax.set_visible(r < n)
        if r >= n:
            continue
        for k, (name, ls) in enumerate(zip(WHEEL_NAMES, WHEEL_STYLES)):
            color = colormaps["tab10"](k)
            ax.plot(
                t, w[:, r, k], color=color, ls=ls, lw=1.4, label=name, drawstyle=results.drawstyle
            )
        if limit is not None:
            ax.axhline(limit, color="k", ls="--", lw=0.9, label=f"saturation +-{limit:g} rad/s")
            ax.axhline(-limit, color="k", ls="--", lw=0.9)
        peak = np.abs(w[:, r]).max()
        ax.set_title(f"robot {results.formation.labels[r]} (peak {peak:.3g} rad/s)", fontsize=10)
        ax.set_ylabel("wheel speed [rad/s]")
        ax.grid(True, alpha=0.3)
        if r >= n - ncols:
            ax.set_xlabel("time [s]")
            ax.xaxis.set_tick_params(labelbottom=True)
    handles, names = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncol=len(names), fontsize=8)
    axes.flat[0].set_xlim(t[0], t[-1])
    fig.suptitle("Wheel speeds")
    return fig


def animate(
    results,
    path,
    fps: int = 20,
    trail: bool = True,
    t_max: float | None = None,
    max_frames: int = MAX_FRAMES,
    dpi: int = 80,
    run: int = 0,
) -> Path:
    """Write an animated GIF of the robots, the graph's edges and (optionally) their trails.

    Frames are evenly spaced samples of the run (at most ``max_frames``); the title shows the
    simulated time, so the GIF is not necessarily real-time.

    Parameters
    ----------
    results : formation.Trajectory
        The batch; run ``run`` of it is animated.
    path : str or pathlib.Path
        Output file (``.gif``); parent folders are created.
    fps : int
        Frames per second of the GIF.
    trail : bool
        Draw each robot's path up to the current frame.
    t_max : float, optional
        Last time animated, s (default: the whole run).
    max_frames : int
        Upper bound on the number of frames (>= 2).
    dpi : int
        Resolution of the frames.
    run : int
        Which run of the batch.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    results, keep = _one_run(results, run, t_max)
    if max_frames < 2:
        raise OptionError(f"max_frames must be >= 2, got {max_frames!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    f, p = results.formation, results.positions
    keep = np.nonzero(keep)[0]
    frames = np.unique(np.linspace(0, len(keep) - 1, min(len(keep), max_frames)).round())
    frames = keep[frames.astype(int)]
    colors = robot_colors(f.n_robots)
    fig = Figure(figsize=(5.0, 5.0))  # fixed layout: constrained layout per frame is slow
    ax = fig.subplots()
    fig.subplots_adjust(left=0.14, right=0.97, bottom=0.1, top=0.92)
    window = p[keep].reshape(-1, 2)
    lo, hi = window.min(axis=0) - f.delta, window.max(axis=0) + f.delta
    centre, half = 0.5 * (lo + hi), 0.5 * float((hi - lo).max())
    ax.set(xlim=centre[0] + np.array([-half, half]), ylim=centre[1] + np.array([-half, half]))
    ax.set(aspect="equal", xlabel="x [m]", ylabel="y [m]")
    ax.grid(True, alpha=0.3)
    _draw_edges(ax, f, p[0], color="0.75", ls="--", lw=0.9)
    edges = _draw_edges(ax, f, p[0], color="0.2", lw=1.5)
    trails = [ax.plot([], [], color=c, lw=1.0, alpha=0.8)[0] for c in colors]
    dots = [ax.plot([], [], "o", color=c, ms=9, zorder=5)[0] for c in colors]
    circles = [
        ax.add_patch(Circle(p[0, r], f.delta, fill=False, ec=c, ls="-.", lw=0.8))
        for r, c in enumerate(colors)
    ]
    texts = [ax.text(0, 0, f.labels[r], color=c, weight="bold") for r, c in enumerate(colors)]
    title = ax.set_title("")
    offset = 0.04 * float((hi - lo).max())

    def draw(k: int):
        q = p[k]
        for line, (i, j) in zip(edges, f.edges):
            line.set_data(q[[i, j], 0], q[[i, j], 1])
        for r in range(f.n_robots):
            if trail:
                trails[r].set_data(p[: k + 1, r, 0], p[: k + 1, r, 1])
            dots[r].set_data([q[r, 0]], [q[r, 1]])
            circles[r].center = (q[r, 0], q[r, 1])
            texts[r].set_position((q[r, 0] + offset, q[r, 1] + offset))
        title.set_text(f"t = {results.time[k]:.2f} s   (circles: delta = {f.delta:g} m)")
        return [*edges, *trails, *dots, *circles, *texts, title]

    FuncAnimation(fig, draw, frames=[int(k) for k in frames], blit=False).save(
        path, writer=PillowWriter(fps=fps), dpi=dpi
    )
    return path

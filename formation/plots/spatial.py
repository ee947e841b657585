"""Figures of 3D formations (:class:`~formation.spatial.Formation3D`): shapes, trajectories, an
animation. Robot colours and numbers follow :func:`formation.plots.trajectories.robot_colors`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from mpl_toolkits.mplot3d.art3d import Line3DCollection

from formation.errors import OptionError
from formation.plots.trajectories import MAX_FRAMES, robot_colors

__all__ = ["animate_3d", "draw_solid", "plot_positions_3d"]


def _checked(positions, formation) -> np.ndarray:
    p = np.asarray(positions, dtype=float)
    if p.shape != (formation.n_robots, 3):
        raise OptionError(f"positions must have shape ({formation.n_robots}, 3) (m), got {p.shape}")
    return p


def draw_solid(ax, formation, positions, labels: bool = True, **style) -> list:
    """Draw a 3D formation's edges (and robot numbers) at ``positions`` into 3D axes.

    Parameters
    ----------
    ax : mpl_toolkits.mplot3d.Axes3D
    formation : Formation3D
    positions : array_like (N, 3)
        m.
    labels : bool
        Write each robot's number next to it.
    **style
        Line style of the edges: ``color``, ``lw``, ``ls``, ``alpha``, ``label``.

    Returns
    -------
    list of matplotlib artists
        The edges (one collection) and the robot numbers.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> from formation.plots import draw_solid
    >>> from formation.solids import tetrahedron
    >>> f, p = tetrahedron()
    >>> ax = Figure().add_subplot(projection="3d")
    >>> edges, *numbers = draw_solid(ax, f, p, color="k")  # the six edges are one collection
    >>> type(edges).__name__, [n.get_text() for n in numbers]
    ('Line3DCollection', [' 1', ' 2', ' 3', ' 4'])
    """
    p = _checked(positions, formation)
    style = {"color": "0.2", "lw": 1.4, **style}
    unknown = set(style) - {"color", "lw", "ls", "alpha", "label"}
    if unknown:
        raise OptionError(
            "draw_solid takes the edge styles color, lw, ls, alpha and label, "
            f"not {sorted(unknown)}"
        )
    # one collection for all edges: a 64-robot lattice has 279, and a line each is slow to draw
    edges = Line3DCollection(
        p[np.asarray(formation.edges)],
        colors=style["color"],
        linewidths=style["lw"],
        linestyles=style.get("ls", "-"),
        alpha=style.get("alpha"),
        label=style.get("label"),
    )
    ax.add_collection3d(edges)
    artists = [edges]
    if labels:
        for r, c in enumerate(robot_colors(formation.n_robots)):
            artists.append(ax.text(*p[r], f" {formation.labels[r]}", color=c, fontsize=9))
    return artists


def _box(ax, points: np.ndarray) -> None:
    """Equal scales on the three axes around ``points`` (..., 3)."""
    pts = points.reshape(-1, 3)
    pts = pts[np.isfinite(pts).all(axis=1)]
    centre, half = pts.mean(axis=0), 0.55 * np.ptp(pts, axis=0).max()
    ax.set(xlim=centre[0] + [-half, half], ylim=centre[1] + [-half, half])
    ax.set(zlim=centre[2] + [-half, half], xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")
    ax.set_box_aspect((1, 1, 1))


def plot_positions_3d(results, ax=None, run: int = 0) -> Figure:
    """Start (dashed graph, hollow markers), paths and end (solid graph, filled) of a 3D run.

    Parameters
    ----------
    results : formation.Trajectory
        A run of a Formation3D; run ``run`` of the batch is drawn.
    ax : mpl_toolkits.mplot3d.Axes3D, optional
        Axes to draw into; a new figure is made if omitted.
    run : int
        Which run of the batch.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import formation as fm
    >>> from formation.plots import plot_positions_3d
    >>> from formation.scenarios import get_scenario
    >>> s = get_scenario("octahedron-designed")
    >>> traj = fm.simulate(s.formation, s.initial_poses, 2.0)
    >>> ax = plot_positions_3d(traj).axes[0]
    >>> ax.get_xlabel(), ax.get_zlabel()
    ('x [m]', 'z [m]')
    """
    f, p = results.formation, results.positions[run]
    if p.shape[-1] != 3:
        raise OptionError("plot_positions_3d draws 3D runs; use plot_positions for planar ones")
    if ax is None:
        ax = Figure(figsize=(7.5, 6.5), layout="constrained").add_subplot(projection="3d")
    draw_solid(ax, f, p[0], labels=False, color="0.6", ls="--", lw=1.0, label="graph at t = 0")
    end = f"graph at t = {results.time[-1]:.3g} s"
    draw_solid(ax, f, p[-1], color="0.15", lw=1.6, label=end)
    for r, c in enumerate(robot_colors(f.n_robots)):
        ax.plot(*p[:, r].T, color=c, lw=1.0, alpha=0.8)
        ax.scatter(*p[0, r], facecolors="white", edgecolors=c, s=30, depthshade=False)
        ax.scatter(*p[-1, r], color=c, s=30, depthshade=False)
    handles = ax.get_legend_handles_labels()[0]
    handles += [
        Line2D([], [], color="k", ls="", marker="o", mfc="white", label="initial position"),
        Line2D([], [], color="k", ls="", marker="o", label="final position"),
        Line2D([], [], color="k", lw=1.0, label="path (colour: robot)"),
    ]
    ax.legend(handles=handles, loc="upper left", fontsize=8)
    _box(ax, p)
    ax.set_title(f"Start (hollow) and end (filled), t = 0 to {results.time[-1]:.3g} s")
    return ax.figure


def animate_3d(results, path, fps: int = 15, max_frames: int = MAX_FRAMES, run: int = 0) -> Path:
    """Write an animated GIF of a 3D run: the robots, the graph's edges and their trails.

    Parameters
    ----------
    results : formation.Trajectory
        A run of a Formation3D.
    path : str or pathlib.Path
        Output ``.gif``; parent folders are created.
    fps : int
        Frames per second.
    max_frames : int
        Upper bound on the number of frames (>= 2), evenly spaced samples of the run.
    run : int
        Which run of the batch.

    Returns
    -------
    pathlib.Path

    Examples
    --------
    >>> import tempfile
    >>> import formation as fm
    >>> from formation.plots import animate_3d
    >>> from formation.scenarios import get_scenario
    >>> s = get_scenario("tetrahedron")
    >>> traj = fm.simulate(s.formation, s.initial_poses, 1.0, dt=0.1)
    >>> out = animate_3d(traj, tempfile.mkdtemp() + "/tet.gif", max_frames=4)
    >>> out.suffix, out.stat().st_size > 0
    ('.gif', True)
    """
    if max_frames < 2:
        raise OptionError(f"max_frames must be >= 2, got {max_frames}")
    f, p, t = results.formation, results.positions[run], results.time
    if p.shape[-1] != 3:
        raise OptionError("animate_3d animates 3D runs; use animate for planar ones")
    frames = np.unique(np.linspace(0, len(t) - 1, min(max_frames, len(t))).round().astype(int))
    fig = Figure(figsize=(5.5, 5.0), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    colors = robot_colors(f.n_robots)

    def draw(k):
        ax.clear()
        draw_solid(ax, f, p[k], labels=True, color="0.2", lw=1.2)
        for r, c in enumerate(colors):
            ax.plot(*p[: k + 1, r].T, color=c, lw=0.8, alpha=0.7)
            ax.scatter(*p[k, r], color=c, s=20, depthshade=False)
        _box(ax, p)
        ax.set_title(f"t = {t[k]:.2f} s", fontsize=10)

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    FuncAnimation(fig, draw, frames=frames).save(out, writer=PillowWriter(fps=fps))
    return out

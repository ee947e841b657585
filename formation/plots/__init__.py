"""Figures: functions that take results (trajectories, study tables, equilibria) and return
matplotlib figures. Nothing here computes a metric; :mod:`formation.metrics` does.

- :mod:`formation.plots.trajectories`: the paper's Figs. 2-7 (positions, velocities, edge
  lengths), wheel speeds, animations;
- :mod:`formation.plots.outcomes`: outcome shares and equilibria of many-start studies;
- :mod:`formation.plots.faults`: success, settling and distances across fault levels.
"""

from formation.plots.trajectories import (
    animate,
    plot_edge_lengths,
    plot_positions,
    plot_velocities,
    plot_wheel_speeds,
    robot_colors,
)

__all__ = [
    "animate",
    "plot_edge_lengths",
    "plot_positions",
    "plot_velocities",
    "plot_wheel_speeds",
    "robot_colors",
]

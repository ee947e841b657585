"""Sampled closed loops on a :class:`formation.physics.MujocoFleet` (used by the mujoco engine)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from formation.errors import check_number
from formation.physics.fleet import MujocoFleet

__all__ = ["ClosedLoopLog", "run_closed_loop"]


@dataclass(frozen=True)
class ClosedLoopLog:
    """Samples of a closed-loop run, one per control step (K samples, N robots, W wheels at
    most: NaN where a robot of a mixed team has fewer).

    Parameters
    ----------
    t : numpy.ndarray, shape (K,)
        Sample times, s.
    poses : numpy.ndarray, shape (K, N, 3)
        World ``x, y`` (m), ``theta`` (rad) of the chassis origins.
    wheels_commanded : numpy.ndarray, shape (K, N, W)
        Wheel speed commands, rad/s, applied from ``t[k]`` to ``t[k+1]``.
    wheels_measured : numpy.ndarray, shape (K, N, W)
        Measured wheel speeds at ``t[k]``, rad/s.
    body_twists : numpy.ndarray, shape (K, N, 3)
        Body twists ``vx, vy`` (m/s), ``wz`` (rad/s) at ``t[k]``.
    wall_time : float
        Wall-clock time spent simulating, s.

    Examples
    --------
    :func:`run_closed_loop` returns one; by hand, 1 s of one robot simulated in 0.25 s:

    >>> import numpy as np
    >>> from formation.physics.experiments import ClosedLoopLog
    >>> t = np.linspace(0.0, 1.0, 21)
    >>> log = ClosedLoopLog(
    ...     t,
    ...     poses=np.zeros((21, 1, 3)),
    ...     wheels_commanded=np.zeros((21, 1, 4)),
    ...     wheels_measured=np.zeros((21, 1, 4)),
    ...     body_twists=np.zeros((21, 1, 3)),
    ...     wall_time=0.25,
    ... )
    >>> log.real_time_factor
    4.0
    """

    t: np.ndarray
    poses: np.ndarray
    wheels_commanded: np.ndarray
    wheels_measured: np.ndarray
    body_twists: np.ndarray
    wall_time: float

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second (``inf`` if no wall time was measured)."""
        span = float(self.t[-1] - self.t[0]) if len(self.t) > 1 else 0.0
        return span / self.wall_time if self.wall_time > 0 else math.inf


def run_closed_loop(
    fleet: MujocoFleet, control_fn, t_final: float, control_period: float = 0.05
) -> ClosedLoopLog:
    """Run a sampled controller on the fleet: measure poses, command wheels, hold, repeat.

    Parameters
    ----------
    fleet : MujocoFleet
        The simulated robots, stepped in place.
    control_fn : callable
        ``control_fn(t, poses) -> wheel speeds``; ``t`` in s, ``poses`` shape (N, 3) world
        ``x, y`` (m), ``theta`` (rad) of the chassis origins; returns wheel speeds, rad/s, as
        :meth:`MujocoFleet.step` takes them (shape (N, W), NaN-padded for a mixed team).
    t_final : float
        Simulated duration, s, measured from the fleet's current time.
    control_period : float
        Zero-order-hold period of the controller, s (rounded to whole physics steps).

    Returns
    -------
    ClosedLoopLog
        One sample per control step, including the final state (its command is the last one
        computed from it).

    Raises
    ------
    OptionError
        If ``t_final`` or ``control_period`` is not a positive number, or ``control_fn``
        returns wheel speeds of the wrong shape or not finite.

    Examples
    --------
    A proportional controller (gain 1/s) that drives one robot to (0.5, 0.3) m and holds its
    heading at 0, sampled every 50 ms:

    >>> import numpy as np
    >>> from formation.kinematics import DEFAULT_GEOMETRY as robot
    >>> from formation.physics import MujocoFleet, run_closed_loop
    >>> goal = np.array([0.5, 0.3])
    >>> def go_to_goal(t, poses):  # world velocity (m/s) and turn rate (rad/s) -> Eq. 7 / R
    ...     rates = np.c_[goal - poses[:, :2], -2.0 * poses[:, 2]]
    ...     return robot.inverse_world(poses[:, 2], rates)
    >>> log = run_closed_loop(MujocoFleet(robot, 1), go_to_goal, 3.0, control_period=0.05)
    >>> log.t.shape, log.poses.shape, log.wheels_commanded.shape
    ((61,), (61, 1, 3), (61, 1, 4))
    >>> np.round(log.poses[-1, 0, :2], 2).tolist()  # 95 % of the way after 3 time constants
    [0.47, 0.28]
    """
    t_final = check_number("t_final", t_final, "s")
    control_period = check_number("control_period", control_period, "s")
    n_periods = round(t_final / control_period)
    samples = []
    start = time.perf_counter()
    for k in range(n_periods + 1):
        poses = fleet.poses()
        omega = np.asarray(control_fn(fleet.time, poses), dtype=float)
        samples.append((fleet.time, poses, omega, fleet.wheel_speeds(), fleet.body_twists()))
        if k < n_periods:
            fleet.step(control_period, omega)
    wall = time.perf_counter() - start
    return ClosedLoopLog(*(np.array(column) for column in zip(*samples, strict=True)), wall)

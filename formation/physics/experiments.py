"""Closed-loop experiments on a :class:`formation.physics.MujocoFleet`.

:func:`run_closed_loop` runs any sampled controller on a fleet and logs it
(:class:`ClosedLoopLog`); the mujoco engine (:mod:`formation.engines.mujoco`) runs the package's
own closed loop with it and returns a :class:`formation.Trajectory`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from formation.errors import check_number
from formation.physics.fleet import MujocoFleet

__all__ = ["ClosedLoopLog", "run_closed_loop"]


@dataclass(frozen=True)
class ClosedLoopLog:
    """Samples of a closed-loop run, one per control step.

    Shapes use K samples and N robots; units SI.

    Parameters
    ----------
    t : numpy.ndarray, shape (K,)
        Sample times, s.
    poses : numpy.ndarray, shape (K, N, 3)
        World ``x, y`` (m), ``theta`` (rad).
    wheels_commanded : numpy.ndarray, shape (K, N, 4)
        Wheel speed commands, rad/s, applied from ``t[k]`` to ``t[k+1]``.
    wheels_measured : numpy.ndarray, shape (K, N, 4)
        Measured wheel speeds at ``t[k]``, rad/s.
    body_twists : numpy.ndarray, shape (K, N, 3)
        Body twists ``vx, vy`` (m/s), ``wz`` (rad/s) at ``t[k]``.
    wall_time : float
        Wall-clock time spent simulating, s.
    """

    t: np.ndarray  # (K,) s
    poses: np.ndarray  # (K, N, 3) world x, y (m), theta (rad)
    wheels_commanded: np.ndarray  # (K, N, 4) rad/s, applied from t[k] to t[k+1]
    wheels_measured: np.ndarray  # (K, N, 4) rad/s at t[k]
    body_twists: np.ndarray  # (K, N, 3) vx, vy (m/s), wz (rad/s) at t[k]
    wall_time: float  # s of wall-clock time spent simulating

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second.

        Returns
        -------
        float
            The factor (``inf`` if no wall-clock time was measured).
        """
        span = float(self.t[-1] - self.t[0]) if len(self.t) > 1 else 0.0
        return span / self.wall_time if self.wall_time > 0 else math.inf


def run_closed_loop(
    fleet: MujocoFleet,
    control_fn: Callable[[float, np.ndarray], np.ndarray],
    t_final: float,
    control_period: float = 0.05,
) -> ClosedLoopLog:
    """Run a sampled controller on the fleet: measure poses, command wheels, hold, repeat.

    Parameters
    ----------
    fleet : MujocoFleet
        The simulated robots, stepped in place.
    control_fn : callable
        ``control_fn(t, poses) -> wheel speeds``; ``t`` in s, ``poses`` shape (N, 3) world
        ``x, y`` (m), ``theta`` (rad); returns shape (N, 4) wheel speeds, rad/s.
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
    """
    t_final = check_number("t_final", t_final, "s")
    control_period = check_number("control_period", control_period, "s")
    n_periods = round(t_final / control_period)
    t, poses, cmd, meas, tw = [], [], [], [], []
    start = time.perf_counter()
    for k in range(n_periods + 1):
        now = fleet.time
        p = fleet.poses()
        omega = np.asarray(control_fn(now, p), dtype=float)
        t.append(now)
        poses.append(p)
        meas.append(fleet.wheel_speeds())
        tw.append(fleet.body_twists())
        cmd.append(omega)
        if k < n_periods:
            fleet.command_wheels(omega)
            fleet.step(control_period)
    wall = time.perf_counter() - start
    return ClosedLoopLog(
        t=np.array(t),
        poses=np.array(poses),
        wheels_commanded=np.array(cmd),
        wheels_measured=np.array(meas),
        body_twists=np.array(tw),
        wall_time=wall,
    )


# ---------------------------------------------------------------- scenario runs

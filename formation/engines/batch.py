"""The batch engine: many runs of continuous control integrated together by SciPy's DOP853.

The runs' positions form one (B, N, 2) state; the law is evaluated for the whole batch at once
(:meth:`formation.Law.function`: the compiled kernels, or numpy without a C compiler) and
DOP853 (an explicit 8th-order adaptive Runge-Kutta method) advances them in windows of one
second. After each window the runs whose robots all move slower than ``speed_tol`` are frozen
(their state is an equilibrium to that tolerance, so it stays put within speed_tol * t_final)
and leave the batch, so a few slow runs do not make the whole batch take small steps.

Without actuators the wheel plant moves the positions exactly like the single integrator
P_dot = U, and the heading hold keeps every heading at its start, so this engine implements
both plants; it records no wheel speeds.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from formation.errors import SimulationError, check_choice, check_number
from formation.trajectory import Trajectory

__all__ = ["METHODS", "SPEED_TOL", "WINDOW", "run"]

METHODS = ("DOP853", "RK45", "RK23")  # scipy's explicit adaptive Runge-Kutta methods
SPEED_TOL = 1e-10  # m/s: a run whose robots all move slower than this is frozen
WINDOW = 1.0  # s: how often converged runs are frozen and leave the batch


def run(
    formation,
    law,
    spec,
    poses,
    time,
    *,
    rtol,
    atol,
    method: str = "DOP853",
    speed_tol: float = SPEED_TOL,
    window: float = WINDOW,
) -> Trajectory:
    """Integrate the B runs of ``poses`` (B, N, 3) together on ``time``.

    Parameters
    ----------
    formation, law, spec, poses
        As :func:`formation.engines.simulate` passes them; poses (B, N, 3).
    time : ndarray (T,)
        Recording grid, s.
    rtol, atol : float
        Tolerances of DOP853.
    method : {"DOP853", "RK45", "RK23"}
        One of scipy's explicit solvers ("RK23" for loose tolerances on large formations).
    speed_tol : float
        Freezing threshold, m/s.
    window : float
        Freezing interval, s.

    Returns
    -------
    Trajectory
        With ``wheel_commands`` and ``wheel_speeds`` None.

    Raises
    ------
    SimulationError
        The solver failed.
    """
    check_choice("method", method, METHODS)
    speed_tol = check_number("speed_tol", speed_tol, "m/s")
    window = check_number("window", window, "s")
    b, n = poses.shape[:2]
    dt = float(time[1] - time[0])
    store = np.empty((b, n, 2, len(time)))  # time last: windows are written as whole rows
    positions = np.moveaxis(store, -1, 1)  # the (B, T, N, 2) view the Trajectory holds
    state = poses[..., :2].copy()
    store[..., 0] = state
    velocity = law.function(formation)
    active = np.arange(b)
    start_k = 0
    while start_k < len(time) - 1 and active.size:
        stop_k = min(len(time) - 1, start_k + max(1, int(round(window / dt))))
        t_eval = time[start_k : stop_k + 1]
        shape = (active.size, n, 2)

        def rhs(_, y, shape=shape):
            return velocity(y.reshape(shape)).ravel()

        with np.errstate(all="ignore"):  # rejected trial steps may leave the domain
            sol = solve_ivp(
                rhs,
                (t_eval[0], t_eval[-1]),
                state[active].ravel(),
                method=method,
                t_eval=t_eval,
                rtol=rtol,
                atol=atol,
            )
        if sol.status != 0 or not np.all(np.isfinite(sol.y)):
            raise SimulationError(
                f"{method} failed between t = {t_eval[0]:g} and {t_eval[-1]:g} s: {sol.message}"
            )
        traj = sol.y.reshape(*shape, len(t_eval))  # (B, N, 2, K)
        store[active, ..., start_k + 1 : stop_k + 1] = traj[..., 1:]
        state[active] = traj[..., -1]
        speed = np.abs(velocity(state[active])).max(axis=(1, 2))
        settled = speed < speed_tol
        if settled.any() and stop_k < len(time) - 1:  # frozen: the rest of the grid is constant
            done = active[settled]
            store[done, ..., stop_k + 1 :] = state[done][..., None]
        active = active[~settled]
        start_k = stop_k
    headings = np.broadcast_to(poses[:, None, :, 2], (b, len(time), n))
    return Trajectory(
        formation, law, spec, "batch", time, positions, headings, None, None, np.zeros(b, bool)
    )

"""The mujoco engine: the closed loop on MuJoCo robots with passive rollers (physics extra).

Each control period the poses are read from MuJoCo and the wheel commands come from the same
CasADi function as the cvodes engine (:class:`formation.engines.cvodes.ClosedLoop`): the law,
the heading hold, Eq. 7 and the optional saturation. They are held until the next period, and
MuJoCo's velocity servos drive the wheels (their dynamics are physical: a motor lag in the spec
is refused). The measured wheel speeds and body twists are recorded.
"""

from __future__ import annotations

import numpy as np

from formation.engines.cvodes import closed_loop
from formation.trajectory import Trajectory

__all__ = ["run"]


def run(formation, law, spec, poses, time, *, rtol=None, atol=None, params=None) -> Trajectory:
    """Run every start of ``poses`` (B, N, 3) in MuJoCo at the control instants ``time``.

    Parameters
    ----------
    formation, law, spec, poses, time
        As :func:`formation.engines.simulate` passes them (spec with a control period, time
        its control instants in s).
    rtol, atol : None
        Unused (MuJoCo steps at its own timestep).
    params : formation.physics.PhysicsParams, optional
        Rollers, friction, servos.

    Returns
    -------
    Trajectory
        ``wheel_speeds`` and ``measured_twists`` are measured in MuJoCo.

    Raises
    ------
    formation.errors.PhysicsUnavailableError
        MuJoCo is not installed.

    Examples
    --------
    The designed rhombus on simulated rollers (physics extra), 2 s at the paper's 50 ms, next
    to the kinematic loop of the zoh engine:

    >>> import numpy as np
    >>> from formation.engines import mujoco, starting_poses, time_grid, zoh
    >>> from formation.scenarios import get_scenario
    >>> s = get_scenario("paper-1-designed")
    >>> spec = s.spec(control_period=0.05, max_wheel_speed=10.0)
    >>> poses = starting_poses(s.formation, s.initial_poses)
    >>> grid = time_grid(2.0, spec, None)
    >>> physics = mujoco.run(s.formation, s.law, spec, poses, grid)
    >>> physics.engine, physics.positions.shape, physics.measured_twists.shape
    ('mujoco', (1, 41, 4, 2), (1, 41, 4, 3))
    >>> bool(np.abs(physics.edge_lengths[0, -1] - 1.0).max() < 0.005)  # 1 m edges, to 5 mm
    True
    >>> kinematic = zoh.run(s.formation, s.law, spec, poses, grid)
    >>> bool(np.abs(physics.positions - kinematic.positions).max() < 0.03)  # within 3 cm
    True
    """
    from formation.physics import MujocoFleet, run_closed_loop

    logs = []
    for pose in poses:
        loop = closed_loop(formation, law, spec, pose[:, 2])
        fleet = MujocoFleet(spec.geometry, formation.n_robots, pose, params=params)

        def command(_, current, loop=loop):
            z = current.T.ravel()  # x_1..x_N, y_1..y_N, theta_1..theta_N
            return np.array(loop.command_fn(z)).reshape(-1, 4)

        logs.append(run_closed_loop(fleet, command, float(time[-1]), spec.control_period))

    def stack(name):  # (B, T, N, ...) from every run's log
        return np.array([getattr(log, name)[: len(time)] for log in logs])

    pose, twists = stack("poses"), stack("body_twists")
    wheels = stack("wheels_commanded"), stack("wheels_measured")
    diverged = np.zeros(len(poses), bool)
    return Trajectory(
        formation, law, spec, "mujoco", time, pose[..., :2], pose[..., 2], *wheels, diverged, twists
    )

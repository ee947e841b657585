"""The cvodes engine: the closed loop in CasADi, integrated by CVODES, one run at a time.

Per robot the state is the world pose (x, y, theta), plus four wheel speeds with a motor lag
(wheel plant), or the position only (integrator plant). At every instant (continuous control)
or at every control period, held in between (zero-order hold):

1. the law (Eq. 14) gives the desired world velocity of each robot from all positions, and a
   proportional term holds the heading, thetadot = -heading_gain (theta - theta_0);
2. the world-frame inverse kinematics (Eq. 7 / R) turns that into wheel speed commands (rad/s);
3. optional saturation (:func:`formation.kinematics.saturate`);
4. optional first-order motor lag: d omega/dt = (omega_cmd - omega) / motor_time_constant;
5. the forward kinematics (Eq. 5) of the actual wheel speeds gives the body twist and Eq. 6
   the pose rates.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from formation import geometry, metrics
from formation.errors import SimulationError
from formation.graph import Formation
from formation.kinematics import MecanumGeometry, saturate
from formation.law import Law
from formation.loop import LoopSpec
from formation.trajectory import Trajectory

__all__ = ["ClosedLoop", "closed_loop", "run"]


class ClosedLoop:
    """The symbolic closed loop of one formation, law, spec and heading reference.

    Parameters
    ----------
    formation : Formation
    law : Law
    spec : LoopSpec
    heading_reference : array_like (N,), optional
        Headings theta_0 the heading hold keeps, rad (default 0).

    Attributes
    ----------
    n_states : int
        2N (integrator plant), 3N (poses) or 7N (poses and wheel speeds with a motor lag).
        Layout: [x_1..x_N, y_1..y_N, theta_1..theta_N, (wheel speeds, robot-major)].
    n_inputs : int
        Size of the held command: 4N wheel speeds, or 2N velocities (integrator plant).
    command_fn : casadi.Function
        State -> command (wheel speeds after saturation, robot-major, or velocities).
    rhs_continuous : casadi.Function
        State -> state rate under continuous control.

    Examples
    --------
    >>> import numpy as np
    >>> import formation as fm
    >>> from formation.engines.cvodes import ClosedLoop
    >>> from formation.scenarios import get_scenario
    >>> s = get_scenario("paper-1")
    >>> loop = ClosedLoop(s.formation, fm.Law(), s.spec())
    >>> loop.n_states, loop.n_inputs  # 4 poses; 4 robots x 4 wheel speeds
    (12, 16)
    >>> z0 = loop.initial_state(s.initial_poses)
    >>> wheels = np.array(loop.command_fn(z0)).reshape(4, 4)  # rad/s, one row per robot
    >>> np.round(wheels[0], 2).tolist()
    [262.19, 207.66, 207.66, 262.19]

    Without saturation or lag the wheels move every robot exactly with the law's velocity:

    >>> u = fm.Law().control(s.formation, s.initial_poses[:, :2])  # (4, 2) m/s
    >>> rates = np.array(loop.rhs_continuous(z0)).ravel()
    >>> bool(np.allclose(loop.positions_of(rates), u))
    True
    >>> lag = ClosedLoop(s.formation, fm.Law(), s.spec(motor_time_constant=0.02))
    >>> plain = ClosedLoop(s.formation, fm.Law(), s.spec(plant="integrator"))
    >>> lag.n_states, (plain.n_states, plain.n_inputs)  # poses + wheel speeds; positions only
    (28, (8, 8))
    """

    def __init__(self, formation: Formation, law: Law, spec: LoopSpec, heading_reference=None):
        self.formation, self.law, self.spec = formation, law, spec
        n = self.n = formation.n_robots
        self.wheels = spec.plant == "wheels"
        self.lag = spec.motor_time_constant is not None
        self.n_states = (7 if self.lag else 3) * n if self.wheels else 2 * n
        self.n_inputs = 4 * n if self.wheels else 2 * n
        ref = np.zeros(n) if heading_reference is None else np.asarray(heading_reference, float)
        self.heading_reference = ref
        z = ca.SX.sym("z", self.n_states)
        command = self._command(z)
        self.command_fn = ca.Function("command", [z], [command])
        self.rhs_continuous = ca.Function("rhs", [z], [self.rates(z, command)])
        self._integrators: dict = {}

    def _command(self, z):
        n, geometry = self.n, self.spec.geometry
        u = self.law.control(self.formation, ca.horzcat(z[0:n], z[n : 2 * n]))
        if not self.wheels:
            return ca.vec(u)
        theta = z[2 * n : 3 * n]
        thetadot = -self.spec.heading_gain * (theta - ca.DM(self.heading_reference))
        w = geometry.inverse_world(theta.T, ca.horzcat(u, thetadot).T)  # (4, N)
        if self.spec.max_wheel_speed is not None:
            w = saturate(w, self.spec.max_wheel_speed)
        return ca.reshape(w, 4 * n, 1)

    def rates(self, z, command):
        """State rates (symbolic) with ``command`` applied; the motors track it with their lag.

        Parameters
        ----------
        z : casadi.SX (n_states,)
        command : casadi.SX (n_inputs,)
            Wheel speeds (robot-major) or velocities, held or from :attr:`command_fn`.

        Returns
        -------
        casadi.SX (n_states,)
        """
        if not self.wheels:
            return command
        n = self.n
        actual = z[3 * n :] if self.lag else command
        twist = self.spec.geometry.forward(ca.reshape(actual, 4, n))  # (3, N)
        world = MecanumGeometry.body_to_world(z[2 * n : 3 * n].T, twist)  # (3, N)
        rates = [world[0, :].T, world[1, :].T, world[2, :].T]
        if self.lag:
            rates.append((command - actual) / self.spec.motor_time_constant)
        return ca.vertcat(*rates)

    def initial_state(self, pose: np.ndarray) -> np.ndarray:
        """The state vector of one run from its poses (N, 3); motors start at the command.

        Parameters
        ----------
        pose : ndarray (N, 3)

        Returns
        -------
        ndarray (n_states,)
        """
        z = pose[:, :2].T.ravel() if not self.wheels else pose.T.ravel()
        if self.lag:  # commands depend on the poses only
            w0 = np.array(self.command_fn(np.concatenate([z, np.zeros(4 * self.n)]))).ravel()
            z = np.concatenate([z, w0])
        return z

    def positions_of(self, states: np.ndarray) -> np.ndarray:
        """Positions from states.

        Parameters
        ----------
        states : ndarray (..., n_states)

        Returns
        -------
        ndarray (..., N, 2)
            m.
        """
        n = self.n
        return np.stack([states[..., :n], states[..., n : 2 * n]], axis=-1)

    def integrator(self, time: np.ndarray, cvodes: dict, held: bool = False) -> ca.Function:
        """CVODES from 0 to every ``time[1:]``, built once per grid and options.

        Parameters
        ----------
        time : ndarray (T,)
            Output grid, s, starting at 0 (uniform: it is keyed by its end and length).
        cvodes : dict
            CVODES options.
        held : bool
            The command is a parameter ``p`` held over the grid (zero-order hold), not the law.

        Returns
        -------
        casadi.Function
        """
        key = (time[-1], len(time), held, tuple(sorted(cvodes.items())))
        if key not in self._integrators:
            z, u = ca.SX.sym("z", self.n_states), ca.SX.sym("u", self.n_inputs)
            if held:
                dae = {"x": z, "p": u, "ode": self.rates(z, u)}
            else:
                dae = {"x": z, "ode": self.rhs_continuous(z)}
            self._integrators[key] = ca.integrator("loop", "cvodes", dae, 0.0, time[1:], cvodes)
        return self._integrators[key]


_LOOPS: dict = {}


def closed_loop(formation: Formation, law: Law, spec: LoopSpec, heading=None) -> ClosedLoop:
    """A :class:`ClosedLoop`, reused when built before (studies call the engine many times).

    Parameters
    ----------
    formation, law, spec
        As for :class:`ClosedLoop`.
    heading : array_like (N,), optional
        Its ``heading_reference``, rad.

    Returns
    -------
    ClosedLoop

    Examples
    --------
    >>> import formation as fm
    >>> from formation.engines.cvodes import closed_loop
    >>> from formation.scenarios import get_scenario
    >>> s = get_scenario("paper-1")
    >>> loop = closed_loop(s.formation, fm.Law(), s.spec())
    >>> loop is closed_loop(s.formation, fm.Law(), s.spec())  # equal law and spec: reused
    True
    >>> loop is closed_loop(s.formation, fm.Law("gradient"), s.spec())
    False
    """
    ref = None if heading is None else tuple(float(v) for v in heading)
    key = (id(formation), law, spec, ref)
    hit = _LOOPS.get(key)
    if hit is None or hit.formation is not formation:  # id() may be reused after collection
        if len(_LOOPS) > 64:
            _LOOPS.clear()
        hit = _LOOPS[key] = ClosedLoop(formation, law, spec, heading_reference=ref)
    return hit


def run(formation, law, spec, poses, time, *, rtol, atol) -> Trajectory:
    """Integrate every run of ``poses`` (B, N, 3) on ``time``; see :func:`formation.simulate`.

    Parameters
    ----------
    formation, law, spec, poses, time
        As :func:`formation.engines.simulate` passes them (time: the recording grid or the
        control instants, s).
    rtol, atol : float
        CVODES tolerances.

    Returns
    -------
    Trajectory

    Raises
    ------
    SimulationError
        CVODES failed or the sampled loop diverged; the message says when and where.

    Examples
    --------
    :func:`formation.simulate` checks the inputs and calls this; the same call by hand:

    >>> import formation as fm
    >>> from formation.engines import cvodes, starting_poses, time_grid
    >>> from formation.scenarios import get_scenario
    >>> s = get_scenario("paper-1")
    >>> spec = s.spec(control_period=0.05, max_wheel_speed=10.0)
    >>> poses = starting_poses(s.formation, s.initial_poses)
    >>> grid = time_grid(2.0, spec, None)  # 41 control instants
    >>> traj = cvodes.run(s.formation, s.law, spec, poses, grid, rtol=1e-10, atol=1e-12)
    >>> traj.engine, traj.positions.shape, traj.wheel_commands.shape
    ('cvodes', (1, 41, 4, 2), (1, 41, 4, 4))
    >>> print(f"{abs(traj.wheel_commands).max():.6f} rad/s")  # the wheel limit holds
    10.000000 rad/s
    >>> traj.edge_lengths[0, -1].round(3).tolist()
    [1.166, 1.166, 1.166, 1.166, 1.094]
    >>> again = fm.simulate(s.formation, s.initial_poses, 2.0, spec=spec, engine="cvodes")
    >>> bool((again.positions == traj.positions).all())
    True

    Without the wheel limit the 50 ms hold diverges from this start:

    >>> cvodes.run(s.formation, s.law, s.spec(control_period=0.05), poses, grid, rtol=1e-10,
    ...            atol=1e-12)
    Traceback (most recent call last):
        ...
    formation.errors.SimulationError: the closed loop diverged near t = 0.300 s (largest edge ...
    """
    cvodes = {"abstol": atol, "reltol": rtol, "max_num_steps": 200000, "show_eval_warnings": False}
    b, n, t_count = len(poses), formation.n_robots, len(time)
    wheels = spec.plant == "wheels"
    positions, headings = np.empty((b, t_count, n, 2)), np.empty((b, t_count, n))
    commands = np.empty((b, t_count, n, 4)) if wheels else None
    speeds = np.empty((b, t_count, n, 4)) if wheels else None
    for r, pose in enumerate(poses):
        loop = closed_loop(formation, law, spec, pose[:, 2])
        z0 = loop.initial_state(pose)
        if spec.sampled:
            states, cmd = _integrate_held(loop, z0, time, cvodes)
        else:
            states = _integrate(loop, z0, time, cvodes)
            cmd = np.array(loop.command_fn.map(t_count)(states.T)).T if wheels else None
        positions[r] = loop.positions_of(states)
        headings[r] = states[:, 2 * n : 3 * n] if wheels else pose[None, :, 2]
        if wheels:
            commands[r] = cmd.reshape(t_count, n, 4)
            speeds[r] = (states[:, 3 * n :] if loop.lag else cmd).reshape(t_count, n, 4)
    diverged = np.zeros(b, bool)
    return Trajectory(
        formation, law, spec, "cvodes", time, positions, headings, commands, speeds, diverged
    )


def _integrate(loop: ClosedLoop, z0, time, cvodes) -> np.ndarray:
    try:
        xf = np.array(loop.integrator(time, cvodes)(x0=z0)["xf"]).T
    except RuntimeError as err:
        raise _diagnose(loop, z0, time, cvodes, err) from None
    return np.vstack([z0, xf])


def _integrate_held(loop: ClosedLoop, z0, time, cvodes):
    step = loop.integrator(time[:2], cvodes, held=True)
    limit = metrics.divergence_limit(loop.formation, loop.positions_of(z0))
    states, commands = [z0], []
    for k in range(len(time)):
        if metrics.diverging(loop.formation, loop.positions_of(states[-1]), limit):
            raise _failure(loop, time[k], states[-1], "edges grew 100-fold", diverged=True)
        commands.append(np.array(loop.command_fn(states[-1])).ravel())
        if k == len(time) - 1:
            break
        try:
            states.append(np.array(step(x0=states[-1], p=commands[-1])["xf"]).ravel())
        except RuntimeError as err:
            raise _failure(loop, time[k], states[-1], err) from None
    return np.array(states), np.array(commands)


def _diagnose(loop, z0, time, cvodes, err):
    """Re-run interval by interval (the loop is autonomous) to find when and where it broke."""
    step, z = loop.integrator(time[:2], cvodes), z0
    for t0 in time[:-1]:
        try:
            z = np.array(step(x0=z)["xf"]).ravel()
        except RuntimeError:
            return _failure(loop, t0, z, err)
    return _failure(loop, time[-1], z, err)


def _failure(loop, t, z, err, diverged: bool = False) -> SimulationError:
    f = loop.formation
    lengths = geometry.edge_lengths(f, loop.positions_of(np.asarray(z)), check=False)
    cause = str(err).splitlines()[0][:120]
    if diverged or not np.all(np.isfinite(lengths)) or lengths.max() > 1e3 * max(f.delta, 1.0):
        return SimulationError(
            f"the closed loop diverged near t = {t:.3f} s (largest edge {np.nanmax(lengths):.3g} "
            "m). In sampled-data mode this means the control period is above the stability "
            "limit (see formation.analysis); use a smaller control period or wheel-speed "
            f"saturation. [{cause}]"
        )
    e = int(np.argmin(lengths))
    i, j = f.edges[e]
    return SimulationError(
        f"integration failed near t = {t:.3f} s: closest neighbours are robots {f.labels[i]} "
        f"and {f.labels[j]} at {lengths[e]:.4g} m (safety distance delta = {f.delta:g} m). "
        "Start the robots further apart, lower the gains or use a smaller control period. "
        f"[{cause}]"
    )

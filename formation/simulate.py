"""The closed loop with wheel-level kinematics, integrated by CasADi (CVODES).

Per robot the state is the world pose (x, y, theta), plus four wheel speeds when a motor lag is
set. At every instant (continuous mode) or at every control period, held in between
(sampled-data mode, zero-order hold):

1. the control law (Eq. 14; ``law="printed"`` or ``"gradient"``) gives the desired world velocity
   of each robot from all positions, and a proportional term holds the heading,
   thetadot = -heading_gain (theta - theta_0);
2. the world-frame inverse kinematics (Eq. 7 / R) turns that into wheel speed commands (rad/s);
3. optional saturation scales all four commands of a robot by one factor so that the largest is
   ``max_wheel_speed`` (the direction of motion is kept);
4. optional first-order motor lag: d omega/dt = (omega_cmd - omega) / motor_time_constant;
5. the forward kinematics (Eq. 5) of the actual wheel speeds gives the body twist and Eq. 6 the
   pose rates.

With neither saturation nor lag, 2-5 compose to the identity and the loop is exactly the single
integrator P_dot = U of the paper (tested).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np

from formation import law as law_mod
from formation.errors import StateError, check_choice
from formation.graph import Formation
from formation.kinematics import MecanumGeometry

SETTLING_BAND = 0.02  # settling: every edge within 2 % of its final length from then on


class SimulationError(RuntimeError):
    """The integrator failed; the message names the time and the robots involved."""


@dataclass(frozen=True)
class LoopOptions:
    """Closed-loop settings.

    Attributes
    ----------
    law : {"printed", "gradient"}
    potential : {"quadratic", "linear"}
    heading_gain : float
        Proportional heading hold, 1/s.
    max_wheel_speed : float or None
        Wheel-speed saturation, rad/s (None: none).
    motor_time_constant : float or None
        First-order motor lag, s (None: ideal motors).
    control_period : float or None
        Zero-order-hold period, s (None: continuous control).
    law_options : dict
        Extra keyword arguments of :func:`formation.law.control`, e.g. ``{"avoid_radius": 1.0}``
        for the proximity barrier between non-neighbours.
    """

    law: str = "printed"
    potential: str = "quadratic"
    heading_gain: float = 2.0
    max_wheel_speed: float | None = None
    motor_time_constant: float | None = None
    control_period: float | None = None
    law_options: dict = field(default_factory=dict)

    def __post_init__(self):
        check_choice("law", self.law, law_mod.LAWS)
        check_choice("potential", self.potential, law_mod.POTENTIALS)
        for name in ("max_wheel_speed", "motor_time_constant", "control_period"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number or None, got {value!r}")
        if not (np.isfinite(self.heading_gain) and self.heading_gain >= 0):
            raise ValueError(f"heading_gain must be >= 0 (1/s), got {self.heading_gain!r}")


@dataclass
class Results:
    """A simulated run. Arrays are indexed [time, robot, ...] or [time, edge/triplet].

    Attributes
    ----------
    time : (T,) s
    poses : (T, N, 3) world x (m), y (m), theta (rad)
    wheel_commands : (T, N, 4) commanded wheel speeds, rad/s (after saturation)
    wheel_speeds : (T, N, 4) actual wheel speeds, rad/s (= commands without a motor lag)
    twists : (T, N, 3) achieved body twist vx, vy (m/s), wz (rad/s)
    edge_lengths : (T, E) m
    signed_areas : (T, Tr) m^2
    potential : (T,) the function the law descends (Eq. 12 for the gradient law)
    min_pair_distance : (T,) m, over *all* robot pairs, neighbours or not
    closest_pair : (T, 2) 0-based indices of that pair
    """

    formation: Formation
    options: LoopOptions
    time: np.ndarray
    poses: np.ndarray
    wheel_commands: np.ndarray
    wheel_speeds: np.ndarray
    twists: np.ndarray

    # derived series, computed on first access (a run that only needs its poses pays nothing)
    @cached_property
    def edge_lengths(self) -> np.ndarray:
        return law_mod.edge_lengths(self.formation, self.positions)

    @cached_property
    def signed_areas(self) -> np.ndarray:
        return law_mod.signed_areas(self.formation, self.positions)

    @cached_property
    def potential(self) -> np.ndarray:
        o = self.options
        return law_mod.potential(
            self.formation, self.positions, o.law, o.potential, **o.law_options
        )

    @cached_property
    def _closest(self) -> tuple[np.ndarray, np.ndarray]:
        return law_mod.min_pair_distance(self.positions)

    @property
    def min_pair_distance(self) -> np.ndarray:
        return self._closest[0]

    @property
    def closest_pair(self) -> np.ndarray:
        return self._closest[1]

    @property
    def positions(self) -> np.ndarray:
        """(T, N, 2) robot positions, m."""
        return self.poses[..., :2]

    @property
    def world_velocities(self) -> np.ndarray:
        """(T, N, 2) achieved world velocities xdot, ydot, m/s."""
        return MecanumGeometry.body_to_world(self.poses[..., 2], self.twists)[..., :2]

    @property
    def settling_time(self) -> float:
        """First time after which every edge stays within 2 % of its final length, s.

        Measured on the recorded grid; ``nan`` if even the last sample is outside the band.
        """
        final = self.edge_lengths[-1]
        outside = np.any(np.abs(self.edge_lengths - final) > SETTLING_BAND * final, axis=1)
        if not outside.any():
            return float(self.time[0])
        last = np.nonzero(outside)[0][-1]
        return float(self.time[last + 1]) if last + 1 < len(self.time) else float("nan")

    def converged(self, speed_tol: float = 1e-4) -> bool:
        """True if every robot's final commanded speed is below ``speed_tol`` (m/s)."""
        o = self.options
        u = law_mod.control(self.formation, self.positions[-1], o.law, o.potential, **o.law_options)
        return bool(np.abs(u).max() < speed_tol)


class ClosedLoop:
    """The symbolic closed loop of one formation, geometry and set of options.

    Attributes
    ----------
    n_states : int
        3N (poses) or 7N (poses and wheel speeds with a motor lag). Layout:
        [x_1..x_N, y_1..y_N, theta_1..theta_N, (omega_1 of robots 1..N, ..., omega_4 ...)].
    """

    def __init__(
        self,
        formation: Formation,
        geometry: MecanumGeometry,
        options: LoopOptions = LoopOptions(),
        heading_reference=None,
    ):
        self.formation, self.geometry, self.options = formation, geometry, options
        n = formation.n_robots
        self.n = n
        self.lag = options.motor_time_constant is not None
        self.n_states = 7 * n if self.lag else 3 * n
        ref = np.zeros(n) if heading_reference is None else np.asarray(heading_reference, float)
        self.heading_reference = ref
        z = ca.SX.sym("z", self.n_states)
        command = self._wheel_commands(z)
        self.command_fn = ca.Function("wheel_commands", [z], [command])
        self.rhs_continuous = ca.Function("rhs", [z], [self._rates(z, command)])
        self._integrators: dict = {}  # (grid, tolerances) -> CasADi integrator
        self._maps: dict = {}  # (function name, samples) -> mapped CasADi function

    # built on first use: continuous runs without a motor lag never need them
    @cached_property
    def rhs_held(self) -> ca.Function:
        """Pose (and motor) rates with the wheel commands as a held input (sampled-data mode)."""
        z, held = ca.SX.sym("z", self.n_states), ca.SX.sym("wheel_cmd", 4 * self.n)
        return ca.Function("rhs_held", [z, held], [self._rates(z, held)])

    @cached_property
    def actual_fn(self) -> ca.Function:
        """Wheel speeds the motors deliver: the commands, or the lagged motor states."""
        z, held = ca.SX.sym("z", self.n_states), ca.SX.sym("wheel_cmd", 4 * self.n)
        return ca.Function("wheel_actual", [z, held], [self._actual(z, held)])

    def continuous_integrator(self, time: np.ndarray, cvodes: dict) -> tuple[ca.Function, dict]:
        """CVODES over the output grid ``time`` (built once per grid and options) and its DAE."""
        key = (time[-1], len(time), tuple(sorted(cvodes.items())))
        hit = self._integrators.get(key)
        if hit is None:
            dae = {"x": ca.SX.sym("z", self.n_states)}
            dae["ode"] = self.rhs_continuous(dae["x"])
            hit = ca.integrator("loop", "cvodes", dae, 0.0, time[1:], cvodes), dae
            self._integrators[key] = hit
        return hit

    def mapped(self, name: str, samples: int) -> ca.Function:
        """``command_fn`` or ``actual_fn`` evaluated on ``samples`` states at once."""
        key = (name, samples)
        if key not in self._maps:
            self._maps[key] = getattr(self, name).map(samples)
        return self._maps[key]

    def _pose(self, z):
        n = self.n
        return z[0:n], z[n : 2 * n], z[2 * n : 3 * n]

    def _wheel_commands(self, z):
        """Law -> world rates -> Eq. 7 wheel commands -> saturation. (4N,) robot-major."""
        x, y, theta = self._pose(z)
        o = self.options
        u = law_mod.control(self.formation, ca.horzcat(x, y), o.law, o.potential, **o.law_options)
        thetadot = -o.heading_gain * (theta - ca.DM(self.heading_reference))
        rates = ca.horzcat(u, thetadot).T  # (3, N)
        w = self.geometry.inverse_world(theta.T, rates)  # (4, N)
        if o.max_wheel_speed is not None:
            peak = ca.fmax(
                ca.fmax(ca.fabs(w[0, :]), ca.fabs(w[1, :])),
                ca.fmax(ca.fabs(w[2, :]), ca.fabs(w[3, :])),
            )
            scale = ca.fmin(1.0, o.max_wheel_speed / ca.fmax(peak, 1e-300))
            w = w * ca.repmat(scale, 4, 1)
        return ca.reshape(w, 4 * self.n, 1)

    def _actual(self, z, command):
        if not self.lag:
            return command
        return z[3 * self.n :]

    def _rates(self, z, command):
        _, _, theta = self._pose(z)
        actual = self._actual(z, command)
        twist = self.geometry.forward(ca.reshape(actual, 4, self.n))  # (3, N)
        world = MecanumGeometry.body_to_world(theta.T, twist)  # (3, N)
        rates = [world[0, :].T, world[1, :].T, world[2, :].T]
        if self.lag:
            rates.append((command - actual) / self.options.motor_time_constant)
        return ca.vertcat(*rates)

    def initial_state(self, poses) -> np.ndarray:
        p = np.asarray(poses, dtype=float)
        if p.shape != (self.n, 3):
            raise StateError(
                f"initial poses must have shape ({self.n}, 3) (x m, y m, theta "
                f"rad per robot), got {p.shape}"
            )
        law_mod.check_positions(self.formation, p[:, :2])
        z = np.concatenate([p[:, 0], p[:, 1], p[:, 2]])
        if self.lag:  # motors start at the first command (commands depend on poses only)
            w0 = np.array(self.command_fn(np.concatenate([z, np.zeros(4 * self.n)]))).ravel()
            z = np.concatenate([z, w0])
        return z

    def poses_of(self, states: np.ndarray) -> np.ndarray:
        """(T, N, 3) poses from (T, n_states) states."""
        n = self.n
        return np.stack([states[:, :n], states[:, n : 2 * n], states[:, 2 * n : 3 * n]], axis=-1)


_LOOPS: dict = {}


def _cached_loop(formation, geometry, options, heading) -> ClosedLoop:
    """Reuse the CasADi functions of a loop already built (sweeps call simulate many times)."""
    key = (id(formation), geometry, repr(options), heading)
    hit = _LOOPS.get(key)
    if hit is None or hit.formation is not formation:  # id() may be reused after collection
        if len(_LOOPS) > 64:
            _LOOPS.clear()
        hit = _LOOPS[key] = ClosedLoop(formation, geometry, options, heading_reference=heading)
    return hit


def simulate(
    formation: Formation,
    initial_poses,
    t_final: float,
    *,
    geometry: MecanumGeometry | None = None,
    options: LoopOptions | None = None,
    n_samples: int | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> Results:
    """Integrate the closed loop from ``initial_poses`` over [0, t_final].

    Parameters
    ----------
    formation : Formation
    initial_poses : array_like (N, 3)
        x, y (m) and theta (rad) per robot; the initial headings are held.
    t_final : float
        Horizon, s.
    geometry : MecanumGeometry, optional
        Default: :data:`formation.scenarios.DEFAULT_GEOMETRY`.
    options : LoopOptions, optional
    n_samples : int, optional
        Continuous mode: number of output samples on [0, t_final] (default 20 per second).
        Sampled-data mode records at the control instants k * control_period.
    rtol, atol : float
        CVODES tolerances.

    Raises
    ------
    SimulationError
        The integrator failed (for example a robot was driven into the barrier).
    """
    from formation.scenarios import DEFAULT_GEOMETRY

    options = options or LoopOptions()
    geometry = geometry or DEFAULT_GEOMETRY
    if not (np.isfinite(t_final) and t_final > 0):
        raise ValueError(f"t_final must be a positive time in s, got {t_final!r}")
    poses = np.asarray(initial_poses, dtype=float)
    heading = poses[:, 2] if poses.ndim == 2 and poses.shape[-1] == 3 else None
    loop = _cached_loop(formation, geometry, options, None if heading is None else tuple(heading))
    z0 = loop.initial_state(poses)
    cvodes = {"abstol": atol, "reltol": rtol, "max_num_steps": 200000, "show_eval_warnings": False}
    if options.control_period is None:
        n_samples = n_samples or int(round(20 * t_final)) + 1
        time = np.linspace(0.0, t_final, n_samples)
        integrator, dae = loop.continuous_integrator(time, cvodes)
        states = _integrate(loop, integrator, dae, z0, time, cvodes)
        commands = np.array(loop.mapped("command_fn", len(time))(states.T)).T
    else:
        period = options.control_period
        steps = int(np.floor(t_final / period + 1e-9))
        time = period * np.arange(steps + 1)
        states, commands = _integrate_sampled(loop, z0, period, steps, cvodes)
    if loop.lag:
        actual = np.array(loop.mapped("actual_fn", len(time))(states.T, commands.T)).T
    else:  # the motors deliver the commands
        actual = commands
    twists = geometry.forward(actual.reshape(len(time), loop.n, 4))
    return Results(
        formation,
        options,
        time,
        loop.poses_of(states),
        commands.reshape(len(time), loop.n, 4),
        actual.reshape(len(time), loop.n, 4),
        twists,
    )


def _integrate(loop, integrator, dae, z0, time, cvodes):
    try:
        xf = np.array(integrator(x0=z0)["xf"]).T
    except RuntimeError as err:
        raise _diagnose(loop, dae, z0, time, cvodes, err) from None
    return np.vstack([z0, xf])


def _integrate_sampled(loop, z0, period, steps, cvodes):
    z, held = ca.SX.sym("z", loop.n_states), ca.SX.sym("u", 4 * loop.n)
    dae = {"x": z, "p": held, "ode": loop.rhs_held(z, held)}
    step = ca.integrator("zoh_step", "cvodes", dae, 0.0, period, cvodes)
    states, commands = [z0], []
    scale = 100.0 * max(
        law_mod.edge_lengths(loop.formation, loop.poses_of(z0[None])[0, :, :2]).max(), 1.0
    )
    for k in range(steps + 1):
        if (
            law_mod.edge_lengths(loop.formation, loop.poses_of(states[-1][None])[0, :, :2]).max()
            > scale
        ):
            raise _failure(loop, k * period, states[-1], "edges grew 100-fold", diverged=True)
        command = np.array(loop.command_fn(states[-1])).ravel()
        commands.append(command)
        if k == steps:
            break
        try:
            states.append(np.array(step(x0=states[-1], p=command)["xf"]).ravel())
        except RuntimeError as err:
            raise _failure(loop, k * period, states[-1], err) from None
        if not np.all(np.isfinite(states[-1])):
            raise _failure(loop, (k + 1) * period, states[-2], "non-finite state")
    return np.array(states), np.array(commands)


def _diagnose(loop, dae, z0, time, cvodes, err):
    """Re-run interval by interval to find when and where the integration broke down."""
    z = z0
    for t0, t1 in zip(time[:-1], time[1:]):
        step = ca.integrator("probe", "cvodes", dae, t0, t1, cvodes)
        try:
            z = np.array(step(x0=z)["xf"]).ravel()
        except RuntimeError:
            return _failure(loop, t0, z, err)
    return _failure(loop, time[-1], z, err)


def _failure(loop, t, z, err, diverged: bool = False) -> SimulationError:
    p = loop.poses_of(np.asarray(z)[None])[0, :, :2]
    f = loop.formation
    lengths = law_mod.edge_lengths(f, p)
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

"""Fault studies: a batched, exact sampled-data simulator of the wheel-level loop (Eq. 7, 5, 6).

Model. Every control period T each robot evaluates the law (Eq. 14) on *its own view* of the
formation, holds the result for one period (zero-order hold) and drives its wheels:

1. world velocity command u_k (m/s) from the law, heading rate 0;
2. Eq. 7 / R (``MecanumGeometry.inverse_world``): wheel speed commands omega_cmd (rad/s);
3. optional saturation: all four wheels of a robot are scaled by one factor so that the largest
   is ``max_wheel_speed`` (the rule of :mod:`formation.simulate`);
4. optional first-order motor lag with time constant tau (s);
5. Eq. 5 (``forward``) and Eq. 6 (``body_to_world``): the achieved world velocity.

Exactness. With ideal heading hold the headings stay at their initial value 0 (the command has
no heading rate, and every wheel-speed vector reached by saturation or the lag is a combination
of such commands), so the map wheel speeds -> world velocity is one constant linear map W. Then

* without a lag the achieved velocity v_k = W omega_cmd is constant over the period, and
  P_{k+1} = P_k + T v_k is the *exact* solution of the held loop, not an Euler step: no
  integrator is needed;
* with a lag, d omega / dt = (omega_cmd - omega) / tau has the exact solution
  omega(t_k + s) = omega_cmd + (omega_k - omega_cmd) exp(-s / tau), hence
  omega_{k+1} = omega_cmd + (omega_k - omega_cmd) exp(-T / tau), and because W is linear and
  constant, v(t_k + s) = v_cmd + (v_k - v_cmd) exp(-s / tau) with v_cmd = W omega_cmd and
  v_k = W omega_k. Integrating over [0, T]:
  P_{k+1} = P_k + T v_cmd + tau (1 - exp(-T / tau)) (v_k - v_cmd)   (world frame).
  As in :func:`formation.simulate.simulate`, the motors start at the first command.

Both are tested against the CasADi/CVODES sampled-data loop of :mod:`formation.simulate`.

Faults (fields of :class:`Faults`, all off by default):

* sensor noise: robot r sees every *other* robot's position with independent Gaussian noise of
  standard deviation ``sensor_noise`` (m) per axis, fresh each period, from one seeded stream;
  its own position is exact. Robots see different noise, so the law is evaluated on a batch of
  views (..., N_viewer, N, 2) and robot r keeps its own command U[..., r, r, :];
* communication delay: neighbours' positions are ``delay_steps`` periods old (own position
  current); before the start the history is the start itself;
* wheel-speed saturation and motor lag (above);
* a stopped robot: from the first control instant at or after ``stop_time`` robot
  ``stopped_robot`` (0-based) stops responding: its wheels stop and its velocity is 0 from then
  on; the others still see it where it is.

Runs whose state becomes non-finite or whose edges grow 100-fold are marked ``diverged``; their
positions are NaN from then on and the remaining runs go on.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from formation import law as law_mod
from formation.analysis import Equilibrium, equilibrium
from formation.errors import check_choice
from formation.graph import Formation
from formation.kinematics import MecanumGeometry
from formation.scenarios import Scenario, get_scenario
from formation.sweep import random_starts, settling_times

SUCCESS_TOL = 1e-2  # m: final edge lengths this close to the no-fault equilibrium count as success
DIVERGENCE_FACTOR = 100.0  # an edge longer than this x max(initial largest edge, 1 m) diverged


def _is_int(value) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)


def _positive_or_none(name: str, value, unit: str) -> None:
    if value is None:
        return
    if isinstance(value, bool) or not (
        isinstance(value, int | float | np.number) and np.isfinite(value) and value > 0
    ):
        raise ValueError(f"{name} must be a positive number in {unit} or None (off), got {value!r}")


@dataclass(frozen=True)
class Faults:
    """The faults of one study; every field is off by default.

    Attributes
    ----------
    sensor_noise : float
        Standard deviation of the Gaussian error on every neighbour position a robot sees, m
        per axis (0: exact sensing).
    delay_steps : int
        Age of the neighbour positions a robot uses, in control periods (0: current).
    max_wheel_speed : float or None
        Wheel-speed saturation, rad/s (None: unlimited).
    motor_time_constant : float or None
        First-order motor lag tau, s (None: ideal motors).
    stopped_robot : int or None
        0-based index of a robot that stops responding (None: all respond).
    stop_time : float
        When it stops, s (effective at the first control instant >= stop_time).
    seed : int
        Seed of the sensor-noise stream.
    """

    sensor_noise: float = 0.0
    delay_steps: int = 0
    max_wheel_speed: float | None = None
    motor_time_constant: float | None = None
    stopped_robot: int | None = None
    stop_time: float = 0.0
    seed: int = 0

    def __post_init__(self):
        s = self.sensor_noise
        if isinstance(s, bool) or not (isinstance(s, int | float | np.number) and np.isfinite(s)):
            raise ValueError(f"sensor_noise must be a finite standard deviation in m, got {s!r}")
        if s < 0:
            raise ValueError(
                f"sensor_noise must be a non-negative standard deviation in m, got {s!r}; "
                "use 0 for exact sensing"
            )
        d = self.delay_steps
        if not (_is_int(d) and d >= 0):
            raise ValueError(
                "delay_steps must be a non-negative integer number of control periods, "
                f"got {d!r}; use 0 for no delay"
            )
        _positive_or_none("max_wheel_speed", self.max_wheel_speed, "rad/s")
        _positive_or_none("motor_time_constant", self.motor_time_constant, "s")
        r = self.stopped_robot
        if r is not None and not (_is_int(r) and r >= 0):
            raise ValueError(
                f"stopped_robot must be a 0-based robot index (0, 1, ...) or None, got {r!r}"
            )
        t = self.stop_time
        if isinstance(t, bool) or not (
            isinstance(t, int | float | np.number) and np.isfinite(t) and t >= 0
        ):
            raise ValueError(f"stop_time must be a non-negative time in s, got {t!r}")
        if not _is_int(self.seed):
            raise ValueError(f"seed must be an integer, got {self.seed!r}")

    def label(self) -> str:
        """A short description for tables and legends, e.g. ``"noise 0.02 m, delay 2"``."""
        parts = []
        if self.sensor_noise:
            parts.append(f"noise {self.sensor_noise:g} m")
        if self.delay_steps:
            parts.append(f"delay {self.delay_steps} periods")
        if self.max_wheel_speed is not None:
            parts.append(f"max wheel {self.max_wheel_speed:g} rad/s")
        if self.motor_time_constant is not None:
            parts.append(f"tau {self.motor_time_constant:g} s")
        if self.stopped_robot is not None:
            parts.append(f"robot index {self.stopped_robot} stops at {self.stop_time:g} s")
        return ", ".join(parts) or "no faults"


@dataclass
class FaultRun:
    """B simulated runs on the control grid. Robot axes are 0-based.

    Attributes
    ----------
    formation : Formation
    faults : Faults
    period : float, control period T, s
    time : (K+1,) control instants k T, s
    positions : (B, K+1, N, 2) true positions, m (NaN after a run diverged)
    commands : (B, K+1, N, 2) each robot's law output on its own view, m/s (held over [t_k,
        t_k + T); the last one is computed but not applied)
    wheel_commands : (B, K+1, N, 4) wheel speed commands after saturation, rad/s (0 for a
        stopped robot)
    wheel_speeds : (B, K+1, N, 4) actual wheel speeds at t_k, rad/s (= commands without a lag)
    diverged : (B,) bool, the run left the admissible region or blew up
    """

    formation: Formation
    faults: Faults
    period: float
    time: np.ndarray
    positions: np.ndarray
    commands: np.ndarray
    wheel_commands: np.ndarray
    wheel_speeds: np.ndarray
    diverged: np.ndarray

    @property
    def edge_lengths(self) -> np.ndarray:
        """(B, K+1, E) m."""
        return law_mod.edge_lengths(self.formation, self.positions)


@dataclass
class FaultOutcomes:
    """Per-run results of :func:`outcomes`.

    Attributes
    ----------
    success : (B,) final edges within SUCCESS_TOL of the reference and areas of the same signs
    settling_time : (B,) s, :func:`formation.sweep.settling_times` (NaN: not settled, diverged)
    min_pair_distance : (B,) m, over all pairs of robots and all control instants
    min_edge_distance : (B,) m, over the neighbours (the pairs the barrier of Eq. 8 guards);
        below delta means a sampled step jumped the barrier
    max_edge_error : (B,) m, largest final |edge - reference edge| (NaN: diverged)
    final_lengths : (B, E) m
    final_areas : (B, Tr) m^2
    diverged : (B,) bool
    """

    success: np.ndarray
    settling_time: np.ndarray
    min_pair_distance: np.ndarray
    min_edge_distance: np.ndarray
    max_edge_error: np.ndarray
    final_lengths: np.ndarray
    final_areas: np.ndarray
    diverged: np.ndarray


def _world_velocity(geometry: MecanumGeometry, theta: np.ndarray, wheels: np.ndarray):
    """Eq. 5 then Eq. 6: world velocities (..., N, 2), m/s, of wheel speeds (..., N, 4)."""
    return geometry.body_to_world(theta, geometry.forward(wheels))[..., :2]


def simulate_faults(
    formation: Formation,
    starts,
    t_final: float,
    period: float,
    faults: Faults | None = None,
    *,
    geometry: MecanumGeometry | None = None,
    law: str = "printed",
    potential: str = "quadratic",
) -> FaultRun:
    """Simulate B runs of the held wheel-level loop under ``faults``, exactly (see module doc).

    Parameters
    ----------
    formation : Formation
    starts : array_like (N, 2) or (B, N, 2)
        Initial positions, m; headings start (and stay) at 0 rad.
    t_final : float
        Horizon, s; the grid is k T for k = 0 .. floor(t_final / T).
    period : float
        Control period T, s.
    faults : Faults, optional
        Default: none.
    geometry : MecanumGeometry, optional
        Default: :data:`formation.scenarios.DEFAULT_GEOMETRY`.
    law, potential : str
        As in :func:`formation.law.control`.

    Returns
    -------
    FaultRun

    Raises
    ------
    ValueError
        Non-positive ``t_final`` or ``period``, or ``stopped_robot`` not a robot of ``formation``.
    formation.errors.StateError, formation.errors.SafetyDistanceError
        Unusable starts.
    """
    from formation.scenarios import DEFAULT_GEOMETRY

    faults = faults or Faults()
    geometry = geometry or DEFAULT_GEOMETRY
    check_choice("law", law, law_mod.LAWS)
    check_choice("potential", potential, law_mod.POTENTIALS)
    for name, value in (("t_final", t_final), ("period", period)):
        if not (isinstance(value, int | float | np.number) and np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive time in s, got {value!r}")
    n = formation.n_robots
    if faults.stopped_robot is not None and faults.stopped_robot >= n:
        raise ValueError(
            f"stopped_robot {faults.stopped_robot} is not a robot of this formation; use a "
            f"0-based index 0..{n - 1} (labels {', '.join(formation.labels)})"
        )
    p0 = law_mod.check_positions(formation, starts)
    single = p0.ndim == 2
    p = p0[None].copy() if single else p0.reshape(-1, n, 2).copy()
    b = p.shape[0]
    steps = int(np.floor(t_final / period + 1e-9))
    time = period * np.arange(steps + 1)
    theta = np.zeros((b, n))
    rng = np.random.default_rng(faults.seed)
    sigma, delay = float(faults.sensor_noise), faults.delay_steps
    tau, w_max = faults.motor_time_constant, faults.max_wheel_speed
    decay = np.exp(-period / tau) if tau is not None else 0.0
    diag = np.arange(n)
    ei, ej = formation.edge_index
    scale = DIVERGENCE_FACTOR * np.maximum(law_mod.edge_lengths(formation, p).max(axis=1), 1.0)

    positions = np.full((b, steps + 1, n, 2), np.nan)
    commands = np.full((b, steps + 1, n, 2), np.nan)
    wheel_commands = np.full((b, steps + 1, n, 4), np.nan)
    wheel_speeds = np.full((b, steps + 1, n, 4), np.nan)
    diverged = np.zeros(b, bool)
    history = deque([p.copy() for _ in range(delay + 1)], maxlen=delay + 1)
    omega = None
    zero_rate = np.zeros((b, n, 1))

    for k in range(steps + 1):
        positions[~diverged, k] = p[~diverged]
        with np.errstate(all="ignore"):  # noisy or delayed views may cross the barrier
            if sigma == 0.0 and delay == 0:
                u = law_mod.control(formation, p, law, potential, validate=False)
            else:
                views = np.repeat(history[0][:, None], n, axis=1)  # (B, viewer, N, 2)
                if sigma > 0.0:
                    views += rng.normal(0.0, sigma, size=views.shape)
                views[:, diag, diag] = p  # own position: exact and current
                u = law_mod.control(formation, views, law, potential, validate=False)
                u = u[:, diag, diag]
        bad = ~np.isfinite(u).all(axis=(1, 2))
        diverged |= bad
        u[diverged] = 0.0
        w_cmd = geometry.inverse_world(theta, np.concatenate([u, zero_rate], axis=-1))
        if w_max is not None:
            peak = np.abs(w_cmd).max(axis=-1, keepdims=True)
            w_cmd = w_cmd * np.minimum(1.0, w_max / np.maximum(peak, 1e-300))
        stopped = faults.stopped_robot is not None and time[k] >= faults.stop_time - 1e-12
        if stopped:
            w_cmd[:, faults.stopped_robot] = 0.0
        if omega is None:
            omega = w_cmd.copy()  # motors start at the first command, as in simulate.py
        if stopped:
            omega[:, faults.stopped_robot] = 0.0
        live = ~diverged
        commands[live, k], wheel_commands[live, k], wheel_speeds[live, k] = (
            u[live],
            w_cmd[live],
            (omega if tau is not None else w_cmd)[live],
        )
        if k == steps:
            break
        v_cmd = _world_velocity(geometry, theta, w_cmd)
        if tau is None:
            step = period * v_cmd
        else:
            v_now = _world_velocity(geometry, theta, omega)
            step = period * v_cmd + tau * (1.0 - decay) * (v_now - v_cmd)
            omega = w_cmd + (omega - w_cmd) * decay
        with np.errstate(all="ignore"):
            new = p + step
            d = new[:, ei] - new[:, ej]
            too_long = ~(np.hypot(d[..., 0], d[..., 1]).max(axis=1) <= scale)  # NaN -> True
        blown = too_long | ~np.isfinite(new).all(axis=(1, 2))
        diverged |= blown
        p = np.where(diverged[:, None, None], p, new)  # diverged runs freeze (recorded as NaN)
        omega[diverged] = 0.0
        history.append(p.copy())

    def shaped(a):
        return a[0] if single else a.reshape(*p0.shape[:-2], *a.shape[1:])

    return FaultRun(
        formation,
        faults,
        float(period),
        time,
        shaped(positions),
        shaped(commands),
        shaped(wheel_commands),
        shaped(wheel_speeds),
        diverged[0] if single else diverged.reshape(p0.shape[:-2]),
    )


def reference_equilibrium(
    scenario: Scenario | str, law: str = "printed", potential: str = "quadratic"
) -> Equilibrium:
    """The no-fault equilibrium of a scenario, solved from its desired shape."""
    s = get_scenario(scenario) if isinstance(scenario, str) else scenario
    return equilibrium(s.formation, s.desired_shape, law, potential)


def outcomes(run: FaultRun, reference: Equilibrium) -> FaultOutcomes:
    """Reduce a batched :class:`FaultRun` (B runs) to per-run success, settling and distances.

    Parameters
    ----------
    run : FaultRun
        From :func:`simulate_faults` with a batch of starts (positions (B, K+1, N, 2)).
    reference : formation.analysis.Equilibrium
        The no-fault equilibrium (:func:`reference_equilibrium`); success means every final
        edge within :data:`SUCCESS_TOL` of its edge lengths and every signed area of the same
        sign as its areas.
    """
    positions = run.positions
    if positions.ndim == 3:
        positions = positions[None]
    diverged = np.atleast_1d(run.diverged)
    f = run.formation
    lengths = law_mod.edge_lengths(f, positions)  # (B, K+1, E)
    final = lengths[:, -1]
    areas = law_mod.signed_areas(f, positions[:, -1])
    error = np.abs(final - reference.edge_lengths).max(axis=1)
    same_sign = np.all(np.sign(areas) == np.sign(reference.signed_areas), axis=1)
    success = ~diverged & (error < SUCCESS_TOL) & same_sign
    with np.errstate(invalid="ignore"):
        settle = settling_times(run.time, lengths)
    settle[diverged] = np.nan
    n = f.n_robots
    ia, ib = np.triu_indices(n, 1)
    pair = positions[:, :, ia] - positions[:, :, ib]
    min_pair = np.nanmin(np.hypot(pair[..., 0], pair[..., 1]), axis=(1, 2))
    min_edge = np.nanmin(lengths, axis=(1, 2))
    return FaultOutcomes(success, settle, min_pair, min_edge, error, final, areas, diverged)


def fault_study(
    scenario: Scenario | str,
    faults: Faults,
    runs: int,
    seed: int = 0,
    period: float = 0.05,
    t_final: float = 20.0,
    *,
    starts=None,
    reference: Equilibrium | None = None,
    law: str = "printed",
    potential: str = "quadratic",
) -> tuple[FaultRun, FaultOutcomes]:
    """``runs`` random starts (:func:`formation.sweep.random_starts`) of a scenario under faults.

    Parameters
    ----------
    scenario : Scenario or str
    faults : Faults
    runs, seed : int
        Number of starts and their seed (ignored when ``starts`` is given).
    period, t_final : float
        Control period and horizon, s.
    starts : array_like (B, N, 2), optional
        Reuse these starts (e.g. the same ones for every fault level).
    reference : Equilibrium, optional
        Default: :func:`reference_equilibrium` of the scenario.
    """
    s = get_scenario(scenario) if isinstance(scenario, str) else scenario
    if starts is None:
        starts = random_starts(s, runs, seed)
    reference = reference or reference_equilibrium(s, law, potential)
    run = simulate_faults(
        s.formation,
        starts,
        t_final,
        period,
        faults,
        geometry=s.geometry,
        law=law,
        potential=potential,
    )
    return run, outcomes(run, reference)


__all__ = [
    "SUCCESS_TOL",
    "FaultOutcomes",
    "FaultRun",
    "Faults",
    "fault_study",
    "outcomes",
    "reference_equilibrium",
    "simulate_faults",
]

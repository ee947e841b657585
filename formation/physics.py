"""MuJoCo stand-in for the paper's CoppeliaSim experiment: mecanum robots with passive rollers.

The paper (Sec. 4) runs its control law on CoppeliaSim's omnidirectional platform. This module
builds the closest open equivalent: N four-wheel mecanum robots whose wheels carry free
(undamped) rollers, so that the holonomic motion of Eq. 1-5 *emerges* from contact physics
instead of being imposed. It lets the package check that wheel-level commands produced by the
kinematic maps really move a robot the way the maps say.

Kinematic convention (the one of ``formation.MecanumGeometry``, derived from Eq. 1-2; body frame
x forward, y left, z up):

- wheel 1 front-left at body ``(+l2, +l1)``, wheel 2 front-right ``(+l2, -l1)``, wheel 3
  rear-left ``(-l2, +l1)``, wheel 4 rear-right ``(-l2, -l1)``;
- every wheel spins about the body +y axis and a positive wheel speed drives the robot forward;
- the free-rolling direction at the contact is ``(1, 1)/sqrt(2)`` for wheels 1 and 4 and
  ``(1, -1)/sqrt(2)`` for wheels 2 and 3, so the roller *axis* at the contact is
  ``(1, -1)/sqrt(2)`` for wheels 1 and 4 and ``(1, 1)/sqrt(2)`` for wheels 2 and 3. With this,
  ``R * omega_1 = vx - vy - (l1 + l2) wz`` and so on (Eq. 4).

Model choices (checked by ``tests/test_physics.py`` and measured in ``reports/physics.py``):

- rollers are ellipsoids sized to the ideal barrel profile (:func:`roller_profile`), which keeps
  the axle height within 0.1 mm of R for 10 rollers (:func:`wheel_envelope`); capsules of the
  same size would make it bump by about 0.6 mm;
- roller hinges are undamped and contacts use ``condim=3`` (rolling friction would brake the
  rollers), an elliptic friction cone with ``impratio=10``, ``solref=(0.005, 1)`` and a 2 ms
  step;
- the wheel motors are stiff velocity servos, integrated with ``implicitfast``; the explicit
  Euler integrator, which treats the servo damping explicitly, loses 2-3 % of the commanded
  twist at ``kv = 20`` N m s/rad. The servo torque is capped at 80 % of the traction limit:
  without the cap a command step makes the wheels slip and the robot overshoot or hop;
- with plain 45 degree rollers the wheel's lateral gain is a little *below* the ideal Eq. 5
  value, by 1.7 % for 10 rollers (seen from above, the roller in contact makes
  ``atan(1 / cos(psi))`` with the rim direction instead of 45 degrees when the wheel has turned
  by ``psi`` from that roller's lowest position; :func:`geometric_roller_tilt`). By
  default the roller axes are tilted by that geometric amount (8.4 mrad for 10 rollers) so the
  model follows Eq. 5; ``PhysicsParams(roller_tilt=0.0)`` shows the raw effect;
- robots are separate bodies; their chassis boxes (which cover the wheels in plan, like a
  bumper) collide with each other and with the ground, while wheels and rollers touch only the
  ground. Robots can push each other, but wheel-wheel contacts, which are stiff and can blow
  up, never happen.

MuJoCo is an optional dependency (``pip install 'formation[physics]'``); it is imported lazily
so ``import formation.physics`` works without it and :func:`require_mujoco` says what to install.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np

__all__ = [
    "ClosedLoopLog",
    "MujocoFleet",
    "PhysicsParams",
    "PhysicsUnavailableError",
    "TwistTracking",
    "mecanum_mjcf",
    "require_mujoco",
    "default_geometry",
    "geometric_roller_tilt",
    "roller_profile",
    "run_closed_loop",
    "track_twist",
    "wheel_envelope",
]

#: Body positions of wheels 1..4 as signs of (x / l2, y / l1).
WHEEL_SIGNS = ((1, 1), (1, -1), (-1, 1), (-1, -1))
#: Sign s of the roller axis (1, s)/sqrt(2) at the contact, body frame, for wheels 1..4.
ROLLER_AXIS_SIGN = (-1, 1, 1, -1)

_INSTALL_HINT = "pip install 'formation[physics]'"


class PhysicsUnavailableError(ImportError):
    """MuJoCo, needed by :mod:`formation.physics`, is not installed."""


def require_mujoco() -> Any:
    """Import and return the ``mujoco`` module, or say how to install it.

    Returns
    -------
    module
        The imported ``mujoco`` package.

    Raises
    ------
    PhysicsUnavailableError
        If ``mujoco`` cannot be imported; the message names the install command.
    """
    try:
        import mujoco
    except ImportError as exc:
        raise PhysicsUnavailableError(
            "formation.physics needs MuJoCo, which is not installed. "
            f"Install the optional extra with: {_INSTALL_HINT}"
        ) from exc
    return mujoco


def default_geometry() -> Any:
    """The scenarios' platform, ``formation.scenarios.DEFAULT_GEOMETRY`` (R, l1, l2 in m)."""
    from formation.scenarios import DEFAULT_GEOMETRY

    return DEFAULT_GEOMETRY


class Geometry(Protocol):
    """Anything with the mecanum dimensions of ``formation.MecanumGeometry``."""

    wheel_radius: float  # R, m
    l1: float  # lateral half-track (body y offset of the wheels), m
    l2: float  # longitudinal half-wheelbase (body x offset of the wheels), m


@dataclass(frozen=True)
class PhysicsParams:
    """Physical parameters of the simulated robots, SI units.

    The defaults describe a 20 kg platform in the spirit of CoppeliaSim's KUKA youBot-like
    omnidirectional model. Sizes of chassis and rollers are derived from the geometry.
    """

    rollers_per_wheel: int = 10  # rollers on each wheel; 10-12 keep the rim round
    roller_radius_ratio: float = 0.4  # roller mid radius / wheel radius
    # Roller axis turned from 45 deg away from the wheel axis, rad; None: geometric_roller_tilt.
    roller_tilt: float | None = None
    chassis_mass: float = 16.0  # kg
    wheel_mass: float = 1.0  # hub plus rollers, kg
    roller_mass_fraction: float = 0.3  # share of wheel_mass carried by the rollers
    friction: float = 1.0  # sliding friction coefficient roller-ground
    motor_gain: float = 5.0  # velocity servo gain kv, N m s / rad
    torque_margin: float = 0.8  # torque cap as a fraction of the traction limit
    timestep: float = 0.002  # s
    integrator: str = "implicitfast"
    impratio: float = 10.0
    solref_timeconst: float = 0.005  # contact stiffness time constant, s
    roller_armature: float = 1e-6  # reflected inertia added to roller hinges, kg m^2

    @property
    def roller_angle(self) -> float:
        """Angle between the roller axis and the wheel axis, rad (45 degrees plus the tilt)."""
        tilt = self.roller_tilt
        if tilt is None:
            tilt = geometric_roller_tilt(self.rollers_per_wheel)
        return math.pi / 4 + tilt

    def roller_dimensions(self, wheel_radius: float) -> tuple[float, float, float]:
        """``(b, L, d)`` of :func:`roller_profile` for these rollers on a wheel of radius R, m."""
        return roller_profile(wheel_radius, self.roller_radius_ratio, self.roller_angle)

    def torque_limit(self, geometry: Geometry) -> float:
        """Wheel torque cap, N m: ``torque_margin`` times the traction limit.

        The ground force of a mecanum wheel points along the roller axis, at 45 degrees to the
        rim, so a torque ``tau`` needs a force ``sqrt(2) tau / R``; with a quarter of the weight
        on each wheel the traction limit is ``mu m g R / (4 sqrt(2))``.
        """
        mass = self.chassis_mass + 4 * self.wheel_mass
        return (
            self.torque_margin
            * self.friction
            * mass
            * 9.81
            * geometry.wheel_radius
            / (4 * math.sqrt(2))
        )


def geometric_roller_tilt(rollers_per_wheel: int) -> float:
    """Roller tilt, rad, that cancels the lateral-gain loss of a wheel with discrete rollers.

    While the wheel turns by ``psi`` from a roller's lowest position, that roller's axis, seen
    from above, makes ``tan(gamma) / cos(psi)`` with the rim direction instead of
    ``tan(gamma)``. Averaged over one roller pitch (``|psi| <= pi / n``) the factor is
    ``m = ln(sec(a) + tan(a)) / a`` with ``a = pi / n``, so a 45 degree wheel moves sideways
    ``1 / m`` as fast as Eq. 5 says (1.7 % slower for 10 rollers, 1.2 % for 12). Turning the
    roller axes by ``pi / 4 - atan(1 / m)`` away from the wheel axis restores the mean.

    Parameters
    ----------
    rollers_per_wheel : int
        Number of rollers n on the wheel.

    Returns
    -------
    float
        The tilt, rad (8.3e-3 for 10 rollers).
    """
    a = math.pi / rollers_per_wheel
    mean_factor = math.log(1 / math.cos(a) + math.tan(a)) / a
    return math.pi / 4 - math.atan(1 / mean_factor)


def roller_profile(
    wheel_radius: float, radius_ratio: float = 0.4, roller_angle: float = math.pi / 4
) -> tuple[float, float, float]:
    """Ellipsoid roller matching the ideal barrel profile of a mecanum wheel.

    A roller with mid radius ``b`` whose axis sits at ``d = R - b`` from the wheel axis, at
    ``roller_angle`` (``gamma``) to it, is an ellipsoid with semi-axes ``(b, b, L)``. When the
    wheel has turned by ``psi`` from the roller's lowest position its support height is
    ``d cos(psi) + sqrt(b**2 + (L**2 - b**2) sin(gamma)**2 sin(psi)**2)``; choosing
    ``L**2 = b**2 + b d / sin(gamma)**2`` makes that equal ``R`` to second order in ``psi``
    (for 45 degrees, ``L**2 = b (2 R - b)``).

    Parameters
    ----------
    wheel_radius : float
        Wheel radius R, m.
    radius_ratio : float
        Roller mid radius as a fraction of R.
    roller_angle : float
        Angle between the roller axis and the wheel axis, rad.

    Returns
    -------
    tuple of float
        ``(b, L, d)``: roller mid radius, roller half-length along its axis, distance of the
        roller centre from the wheel axis, all in m.
    """
    b = radius_ratio * wheel_radius
    d = wheel_radius - b
    half_length = math.sqrt(b * b + b * d / math.sin(roller_angle) ** 2)
    return b, half_length, d


def _roller_frames(
    wheel_radius: float, n_rollers: int, axis_sign: int, params: PhysicsParams
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Centres and unit axes of the rollers of one wheel, in the wheel frame (m, unitless)."""
    _, _, d = params.roller_dimensions(wheel_radius)
    # Roller axis at the lowest position: (1, s, 0)/sqrt2 turned by roller_tilt away from the
    # wheel axis (y), which lowers |vy gain| per wheel speed to calibrate the lateral gain.
    gamma = params.roller_angle
    axis0 = np.array([math.sin(gamma), axis_sign * math.cos(gamma), 0.0])
    frames = []
    for k in range(n_rollers):
        phi = 2 * math.pi * k / n_rollers
        c, s = math.cos(phi), math.sin(phi)
        rot_y = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        frames.append((rot_y @ np.array([0.0, 0.0, -d]), rot_y @ axis0))
    return frames


def wheel_envelope(
    geometry: Geometry, params: PhysicsParams | None = None, n_angles: int = 721
) -> tuple[np.ndarray, np.ndarray]:
    """Height of the wheel axle above flat ground as the wheel turns (roller geometry only).

    Parameters
    ----------
    geometry : Geometry
        Mecanum dimensions (``wheel_radius`` in m).
    params : PhysicsParams, optional
        Roller count and size.
    n_angles : int
        Number of wheel angles sampled over one roller pitch.

    Returns
    -------
    angles, heights : numpy.ndarray
        Wheel angles, rad, over one roller pitch, and the axle height, m; an ideal wheel has
        ``heights == wheel_radius``.
    """
    params = params or PhysicsParams()
    b, half_length, _ = params.roller_dimensions(geometry.wheel_radius)
    frames = _roller_frames(geometry.wheel_radius, params.rollers_per_wheel, 1, params)
    angles = np.linspace(0.0, 2 * math.pi / params.rollers_per_wheel, n_angles)
    heights = np.empty_like(angles)
    for j, psi in enumerate(angles):
        # Ground normal (down) expressed in the wheel frame after turning the wheel by psi.
        down = np.array([math.sin(psi), 0.0, -math.cos(psi)])
        best = -np.inf
        for centre, axis in frames:
            along = float(down @ axis)
            support = math.sqrt(half_length**2 * along**2 + b**2 * (1 - along**2))
            best = max(best, float(centre @ down) + support)
        heights[j] = best
    return angles, heights


def _yaw_quat(theta: float) -> str:
    return f"{math.cos(theta / 2):.12g} 0 0 {math.sin(theta / 2):.12g}"


def _vec(v: Sequence[float]) -> str:
    return " ".join(f"{float(x):.12g}" for x in v)


def _chassis_overlap(a: np.ndarray, b: np.ndarray, half: tuple[float, float]) -> bool:
    """Whether two chassis rectangles (poses ``x, y, theta``; half sizes, m) overlap."""
    axes_a = np.array([[math.cos(a[2]), math.sin(a[2])], [-math.sin(a[2]), math.cos(a[2])]])
    axes_b = np.array([[math.cos(b[2]), math.sin(b[2])], [-math.sin(b[2]), math.cos(b[2])]])
    offset = b[:2] - a[:2]
    for u in (*axes_a, *axes_b):  # separating-axis test
        reach_a = half[0] * abs(u @ axes_a[0]) + half[1] * abs(u @ axes_a[1])
        reach_b = half[0] * abs(u @ axes_b[0]) + half[1] * abs(u @ axes_b[1])
        if abs(u @ offset) > reach_a + reach_b:
            return False
    return True


def _chassis_half_size(geometry: Geometry, params: PhysicsParams) -> tuple[float, float, float]:
    """Half sizes of the chassis box (covers the wheels like a bumper), m."""
    _, half_length, _ = params.roller_dimensions(geometry.wheel_radius)
    wheel_half_width = half_length * math.sin(math.pi / 4) + 0.005
    return (
        geometry.l2 + geometry.wheel_radius + 0.01,
        geometry.l1 + wheel_half_width + 0.01,
        0.6 * geometry.wheel_radius,
    )


def _default_poses(n_robots: int, spacing: float) -> np.ndarray:
    cols = math.ceil(math.sqrt(n_robots))
    return np.array([[spacing * (k % cols), spacing * (k // cols), 0.0] for k in range(n_robots)])


def mecanum_mjcf(
    geometry: Geometry,
    n_robots: int = 1,
    initial_poses: np.ndarray | Sequence[Sequence[float]] | None = None,
    *,
    params: PhysicsParams | None = None,
    rollers_per_wheel: int | None = None,
) -> str:
    """MJCF text for ``n_robots`` mecanum robots with passive rollers on a ground plane.

    Naming: robot ``n`` (0-based) has chassis body ``r{n}``, wheel hinges and velocity
    actuators ``r{n}_w{i}`` (i = 1..4 as in Eq. 4) and roller hinges ``r{n}_w{i}_roller{k}``.

    Parameters
    ----------
    geometry : Geometry
        Mecanum dimensions: ``wheel_radius`` R, ``l1`` (y offset) and ``l2`` (x offset), m.
    n_robots : int
        Number of robots.
    initial_poses : array_like, shape (n_robots, 3), optional
        World ``x, y`` (m) and heading ``theta`` (rad) of each robot. Default: a square grid
        with 1 m spacing.
    params : PhysicsParams, optional
        Physical parameters; defaults to ``PhysicsParams()``.
    rollers_per_wheel : int, optional
        Shortcut that overrides ``params.rollers_per_wheel``.

    Returns
    -------
    str
        The MJCF model.

    Raises
    ------
    ValueError
        If the poses have the wrong shape or are not finite, or two robots' chassis boxes
        (which cover the wheels) overlap.
    """
    params = params or PhysicsParams()
    if rollers_per_wheel is not None:
        params = replace(params, rollers_per_wheel=rollers_per_wheel)
    if n_robots < 1:
        raise ValueError(f"n_robots must be at least 1, got {n_robots}")
    if params.rollers_per_wheel < 6:
        raise ValueError("use at least 6 rollers per wheel (10-12 keep the wheel round)")
    hx, hy, hz = _chassis_half_size(geometry, params)
    if initial_poses is None:
        poses = _default_poses(n_robots, max(1.0, 2.5 * max(hx, hy)))
    else:
        poses = np.asarray(initial_poses, dtype=float)
        if poses.shape != (n_robots, 3) or not np.all(np.isfinite(poses)):
            raise ValueError(
                f"initial_poses must be finite with shape ({n_robots}, 3), got {poses.shape}"
            )
    for a in range(n_robots):
        for c in range(a):
            if _chassis_overlap(poses[a], poses[c], (hx, hy)):
                gap = float(np.hypot(*(poses[a, :2] - poses[c, :2])))
                raise ValueError(
                    f"robots {c} and {a} are {gap:.3f} m apart and their chassis "
                    f"({2 * hx:.3f} m x {2 * hy:.3f} m) overlap; move them apart"
                )

    R = geometry.wheel_radius
    b, half_length, _ = params.roller_dimensions(R)
    n_r = params.rollers_per_wheel
    roller_mass = params.wheel_mass * params.roller_mass_fraction / n_r
    hub_mass = params.wheel_mass - n_r * roller_mass
    tau = params.torque_limit(geometry)
    # Contact softness: time constant (s) and damping ratio.
    solref = f"{params.solref_timeconst:g} 1"

    lines = [
        '<mujoco model="mecanum_fleet">',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{params.timestep:g}" integrator="{params.integrator}" '
        f'cone="elliptic" impratio="{params.impratio:g}"/>',
        "  <default>",
        f'    <geom condim="3" friction="{params.friction:g} 0 0" solref="{solref}"/>',
        "  </default>",
        "  <worldbody>",
        # contype/conaffinity: ground 1/6, rollers 2/0, chassis 4/4. Rollers touch only the
        # ground, chassis boxes touch the ground and each other.
        '    <geom name="ground" type="plane" size="0 0 1" contype="1" conaffinity="6"/>',
    ]
    for n in range(n_robots):
        x, y, theta = poses[n]
        lines += [
            f'    <body name="r{n}" pos="{_vec((x, y, R + 0.001))}" quat="{_yaw_quat(theta)}">',
            f'      <freejoint name="r{n}_free"/>',
            f'      <geom name="r{n}_chassis" type="box" size="{_vec((hx, hy, hz))}" '
            f'pos="0 0 {hz:.12g}" mass="{params.chassis_mass:g}" contype="4" conaffinity="4"/>',
        ]
        for i, ((sx, sy), axis_sign) in enumerate(
            zip(WHEEL_SIGNS, ROLLER_AXIS_SIGN, strict=True), start=1
        ):
            wname = f"r{n}_w{i}"
            wheel_pos = _vec((sx * geometry.l2, sy * geometry.l1, 0))
            lines += [
                f'      <body name="{wname}" pos="{wheel_pos}">',
                f'        <joint name="{wname}" type="hinge" axis="0 1 0"/>',
                f'        <geom name="{wname}_hub" type="cylinder" size="{0.5 * R:.12g} '
                f'{0.5 * half_length:.12g}" zaxis="0 1 0" mass="{hub_mass:.12g}" '
                'contype="0" conaffinity="0"/>',
            ]
            for k, (centre, axis) in enumerate(_roller_frames(R, n_r, axis_sign, params)):
                rname = f"{wname}_roller{k}"
                lines += [
                    f'        <body name="{rname}" pos="{_vec(centre)}" zaxis="{_vec(axis)}">',
                    f'          <joint name="{rname}" type="hinge" axis="0 0 1" '
                    f'armature="{params.roller_armature:g}"/>',
                    f'          <geom type="ellipsoid" size="{_vec((b, b, half_length))}" '
                    f'mass="{roller_mass:.12g}" contype="2" conaffinity="0"/>',
                    "        </body>",
                ]
            lines.append("      </body>")
        lines.append("    </body>")
    lines += ["  </worldbody>", "  <actuator>"]
    for n in range(n_robots):
        for i in range(1, 5):
            lines.append(
                f'    <velocity name="r{n}_w{i}" joint="r{n}_w{i}" kv="{params.motor_gain:g}" '
                f'forcerange="{-tau:.12g} {tau:.12g}"/>'
            )
    lines += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(lines)


class MujocoFleet:
    """N simulated mecanum robots: MuJoCo model and data with robot-level accessors.

    Parameters
    ----------
    geometry : Geometry
        Mecanum dimensions (m).
    n_robots : int
        Number of robots.
    initial_poses : array_like, shape (n_robots, 3), optional
        World ``x, y`` (m), ``theta`` (rad) of each robot.
    params : PhysicsParams, optional
        Physical parameters.
    settle : float
        Simulated time, s, to let the robots settle on their wheels before time is reset to 0.
    """

    def __init__(
        self,
        geometry: Geometry,
        n_robots: int = 1,
        initial_poses: np.ndarray | Sequence[Sequence[float]] | None = None,
        *,
        params: PhysicsParams | None = None,
        settle: float = 0.2,
    ) -> None:
        mj = require_mujoco()
        self._mj = mj
        self.geometry = geometry
        self.params = params or PhysicsParams()
        self.n_robots = n_robots
        self.xml = mecanum_mjcf(geometry, n_robots, initial_poses, params=self.params)
        self.model = mj.MjModel.from_xml_string(self.xml)
        self.data = mj.MjData(self.model)
        name = mj.mjtObj
        self._body = np.array(
            [mj.mj_name2id(self.model, name.mjOBJ_BODY, f"r{n}") for n in range(n_robots)]
        )
        wheel_joints = [
            [mj.mj_name2id(self.model, name.mjOBJ_JOINT, f"r{n}_w{i}") for i in range(1, 5)]
            for n in range(n_robots)
        ]
        self._wheel_dof = self.model.jnt_dofadr[np.array(wheel_joints)]
        self._actuator = np.array(
            [
                [mj.mj_name2id(self.model, name.mjOBJ_ACTUATOR, f"r{n}_w{i}") for i in range(1, 5)]
                for n in range(n_robots)
            ]
        )
        self._vel = np.zeros(6)
        mj.mj_forward(self.model, self.data)
        if settle > 0:
            self.step(settle)
        self.data.time = 0.0

    @property
    def time(self) -> float:
        """Simulated time, s (0 after settling)."""
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        """Physics step, s."""
        return float(self.model.opt.timestep)

    def poses(self) -> np.ndarray:
        """World poses, shape (N, 3): ``x, y`` of the chassis origin (m) and heading (rad)."""
        xy = self.data.xpos[self._body, :2]
        q = self.data.xquat[self._body]  # w, x, y, z
        theta = np.arctan2(
            2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), 1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2)
        )
        return np.column_stack([xy, theta])

    def body_twists(self) -> np.ndarray:
        """Body-frame twists, shape (N, 3): ``vx, vy`` (m/s) and ``wz`` (rad/s) of each chassis.

        Uses ``mj_objectVelocity`` on the body's own frame (``mjOBJ_XBODY``, not the inertial
        frame ``mjOBJ_BODY``, whose axes MuJoCo may permute) with local orientation; a free
        joint's ``qvel`` would mix a world-frame linear part with a body-frame angular part.
        """
        out = np.empty((self.n_robots, 3))
        for n, body in enumerate(self._body):
            self._mj.mj_objectVelocity(
                self.model, self.data, self._mj.mjtObj.mjOBJ_XBODY, int(body), self._vel, 1
            )
            out[n] = self._vel[3], self._vel[4], self._vel[2]
        return out

    def wheel_speeds(self) -> np.ndarray:
        """Measured wheel angular speeds, shape (N, 4), rad/s, wheels ordered 1..4."""
        return self.data.qvel[self._wheel_dof].copy()

    def command_wheels(self, omega: np.ndarray) -> None:
        """Set the wheel speed set-points, shape (N, 4), rad/s, held until the next command.

        Raises
        ------
        ValueError
            If the shape is wrong or a value is not finite.
        """
        omega = np.asarray(omega, dtype=float)
        if omega.shape != (self.n_robots, 4) or not np.all(np.isfinite(omega)):
            raise ValueError(
                f"wheel speeds must be finite with shape ({self.n_robots}, 4), got {omega.shape}"
            )
        self.data.ctrl[self._actuator] = omega

    def step(self, duration: float) -> None:
        """Advance the simulation by ``duration`` s (rounded to whole physics steps)."""
        n_steps = max(1, round(duration / self.timestep))
        self._mj.mj_step(self.model, self.data, nstep=n_steps)


@dataclass(frozen=True)
class TwistTracking:
    """Commanded versus achieved body twist of one robot (``vx, vy`` m/s, ``wz`` rad/s)."""

    commanded: np.ndarray  # (3,) body twist asked for
    achieved: np.ndarray  # (3,) body twist averaged over the measurement window
    wheels_commanded: np.ndarray  # (4,) rad/s
    wheels_measured: np.ndarray  # (4,) rad/s, averaged over the window
    lever: float  # l1 + l2, m: converts wz to a rim speed for the error norm

    @property
    def relative_error(self) -> float:
        """``|achieved - commanded| / |commanded|`` with ``wz`` weighted by ``l1 + l2``.

        The weighting puts every component in m/s of wheel rim speed (Eq. 4).
        """
        w = np.array([1.0, 1.0, self.lever])
        return float(
            np.linalg.norm((self.achieved - self.commanded) * w)
            / np.linalg.norm(self.commanded * w)
        )


def track_twist(
    geometry: Geometry,
    twist: Sequence[float] | np.ndarray,
    duration: float = 1.5,
    *,
    measure_from: float = 0.5,
    params: PhysicsParams | None = None,
) -> TwistTracking:
    """Drive one robot with the Eq. 4 wheel speeds of a constant body twist and measure it.

    Parameters
    ----------
    geometry : Geometry
        Mecanum dimensions (m).
    twist : array_like, shape (3,)
        Commanded body twist ``vx, vy`` (m/s), ``wz`` (rad/s).
    duration : float
        Simulated time, s.
    measure_from : float
        Start of the averaging window, s (skips the start-up transient).
    params : PhysicsParams, optional
        Physical parameters.

    Returns
    -------
    TwistTracking
        Commanded and achieved twists and wheel speeds.
    """
    if not 0 <= measure_from < duration:
        raise ValueError("need 0 <= measure_from < duration")
    twist = np.asarray(twist, dtype=float)
    fleet = MujocoFleet(geometry, 1, params=params)
    omega = geometry.inverse(twist)
    fleet.command_wheels(omega[None, :])
    fleet.step(measure_from)
    twists, wheels = [], []
    n_samples = max(1, round((duration - measure_from) / fleet.timestep))
    for _ in range(n_samples):
        fleet.step(fleet.timestep)
        twists.append(fleet.body_twists()[0])
        wheels.append(fleet.wheel_speeds()[0])
    return TwistTracking(
        commanded=twist,
        achieved=np.mean(twists, axis=0),
        wheels_commanded=omega,
        wheels_measured=np.mean(wheels, axis=0),
        lever=geometry.l1 + geometry.l2,
    )


@dataclass(frozen=True)
class ClosedLoopLog:
    """Samples of a closed-loop run, one per control step.

    Shapes use K samples and N robots; units SI.
    """

    t: np.ndarray  # (K,) s
    poses: np.ndarray  # (K, N, 3) world x, y (m), theta (rad)
    wheels_commanded: np.ndarray  # (K, N, 4) rad/s, applied from t[k] to t[k+1]
    wheels_measured: np.ndarray  # (K, N, 4) rad/s at t[k]
    body_twists: np.ndarray  # (K, N, 3) vx, vy (m/s), wz (rad/s) at t[k]
    wall_time: float  # s of wall-clock time spent simulating

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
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
    """
    if control_period <= 0 or t_final <= 0:
        raise ValueError("control_period and t_final must be positive")
    n_periods = round(t_final / control_period)
    t, poses, cmd, meas, tw = [], [], [], [], []
    start = _time.perf_counter()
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
    wall = _time.perf_counter() - start
    return ClosedLoopLog(
        t=np.array(t),
        poses=np.array(poses),
        wheels_commanded=np.array(cmd),
        wheels_measured=np.array(meas),
        body_twists=np.array(tw),
        wall_time=wall,
    )


def simulate_mujoco(scenario, t_final: float, options=None, params: PhysicsParams | None = None):
    """Run a scenario in MuJoCo with the package's own closed loop, at its control period.

    Each control period the poses are read from MuJoCo, and the wheel commands come from the
    same CasADi function as the kinematic simulator (:class:`formation.simulate.ClosedLoop`):
    the control law, the heading hold, Eq. 7 and the optional saturation. They are held until
    the next period. The log is returned as :class:`formation.simulate.Results`, so the plots
    and the CLI work on both engines. A motor lag option is ignored: the servos are physical.

    Parameters
    ----------
    scenario : formation.scenarios.Scenario
    t_final : float
        Simulated time, s.
    options : formation.simulate.LoopOptions, optional
        ``control_period`` defaults to 0.05 s (the paper's CoppeliaSim step).
    params : PhysicsParams, optional
    """
    from formation.simulate import ClosedLoop, LoopOptions, Results

    options = options or LoopOptions()
    if options.control_period is None:
        options = replace(options, control_period=0.05)
    if options.motor_time_constant is not None:
        options = replace(options, motor_time_constant=None)
    loop = ClosedLoop(
        scenario.formation,
        scenario.geometry,
        options,
        heading_reference=scenario.initial_poses[:, 2],
    )
    loop.initial_state(scenario.initial_poses)  # validates the start
    fleet = MujocoFleet(
        scenario.geometry, scenario.formation.n_robots, scenario.initial_poses, params=params
    )

    def control(_, poses):
        z = np.concatenate([poses[:, 0], poses[:, 1], poses[:, 2]])
        return np.array(loop.command_fn(z)).reshape(-1, 4)

    log = run_closed_loop(fleet, control, t_final, options.control_period)
    return Results(
        scenario.formation,
        options,
        log.t,
        log.poses,
        log.wheels_commanded,
        log.wheels_measured,
        log.body_twists,
    )

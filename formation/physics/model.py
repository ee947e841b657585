"""The MJCF model of mecanum robots with passive rollers, and the roller geometry behind it.

Everything here is plain numpy and text: building the model needs no MuJoCo, only loading it
does (:func:`require_mujoco`, used by :class:`formation.physics.MujocoFleet`). The conventions
(wheel order, roller axes, model choices) are those of :mod:`formation.physics`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np

from formation.errors import OptionError, PhysicsUnavailableError, StateError, check_number

__all__ = [
    "INSTALL_HINT",
    "MIN_ROLLERS_PER_WHEEL",
    "ROLLER_AXIS_SIGN",
    "WHEEL_SIGNS",
    "Geometry",
    "PhysicsParams",
    "default_geometry",
    "geometric_roller_tilt",
    "mecanum_mjcf",
    "require_mujoco",
    "roller_frames",
    "roller_profile",
    "wheel_envelope",
]

#: Body positions of wheels 1..4 as signs of (x / l2, y / l1).
WHEEL_SIGNS = ((1, 1), (1, -1), (-1, 1), (-1, -1))
#: Sign s of the roller axis (1, s)/sqrt(2) at the contact, body frame, for wheels 1..4.
ROLLER_AXIS_SIGN = (-1, 1, 1, -1)
#: Fewest rollers per wheel :func:`mecanum_mjcf` accepts; 10-12 keep the rim round.
MIN_ROLLERS_PER_WHEEL = 6
#: How to install MuJoCo, named by :class:`formation.errors.PhysicsUnavailableError`.
INSTALL_HINT = "pip install 'formation[physics]'"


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
            f"Install the optional extra with: {INSTALL_HINT}"
        ) from exc
    return mujoco


def default_geometry() -> Any:
    """The scenarios' platform, ``formation.scenarios.DEFAULT_GEOMETRY``.

    Returns
    -------
    formation.MecanumGeometry
        Wheel radius R, ``l1`` and ``l2``, m.
    """
    from formation.scenarios import DEFAULT_GEOMETRY

    return DEFAULT_GEOMETRY


class Geometry(Protocol):
    """Anything with the mecanum dimensions of ``formation.MecanumGeometry`` (Eq. 1-2).

    Parameters
    ----------
    wheel_radius : float
        Wheel radius R, m.
    l1 : float
        Lateral half-track (body y offset of the wheels), m.
    l2 : float
        Longitudinal half-wheelbase (body x offset of the wheels), m.
    """

    wheel_radius: float  # R, m
    l1: float  # lateral half-track (body y offset of the wheels), m
    l2: float  # longitudinal half-wheelbase (body x offset of the wheels), m


@dataclass(frozen=True)
class PhysicsParams:
    """Physical parameters of the simulated robots, SI units.

    The defaults describe a 20 kg platform in the spirit of CoppeliaSim's KUKA youBot-like
    omnidirectional model. Sizes of chassis and rollers are derived from the geometry.

    Parameters
    ----------
    rollers_per_wheel : int
        Rollers on each wheel; 10-12 keep the rim round.
    roller_radius_ratio : float
        Roller mid radius / wheel radius.
    roller_tilt : float or None
        Roller axis turned from 45 degrees away from the wheel axis, rad; None: the
        :func:`geometric_roller_tilt` of ``rollers_per_wheel``.
    chassis_mass : float
        Chassis mass, kg.
    wheel_mass : float
        Mass of a hub plus its rollers, kg.
    roller_mass_fraction : float
        Share of ``wheel_mass`` carried by the rollers.
    friction : float
        Sliding friction coefficient roller-ground.
    motor_gain : float
        Velocity servo gain kv, N m s / rad.
    torque_margin : float
        Torque cap as a fraction of the traction limit.
    timestep : float
        Physics step, s.
    integrator : str
        MuJoCo integrator name.
    impratio : float
        Ratio of frictional to normal constraint impedance (MuJoCo ``impratio``).
    solref_timeconst : float
        Contact stiffness time constant, s.
    roller_armature : float
        Reflected inertia added to roller hinges, kg m^2.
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
        """Angle between the roller axis and the wheel axis, rad (45 degrees plus the tilt).

        Returns
        -------
        float
            ``pi / 4 + roller_tilt``, rad.
        """
        tilt = self.roller_tilt
        if tilt is None:
            tilt = geometric_roller_tilt(self.rollers_per_wheel)
        return math.pi / 4 + tilt

    def roller_dimensions(self, wheel_radius: float) -> tuple[float, float, float]:
        """``(b, L, d)`` of :func:`roller_profile` for these rollers on a wheel of radius R.

        Parameters
        ----------
        wheel_radius : float
            Wheel radius R, m.

        Returns
        -------
        tuple of float
            Roller mid radius, half-length and centre distance from the wheel axis, m.
        """
        return roller_profile(wheel_radius, self.roller_radius_ratio, self.roller_angle)

    def torque_limit(self, geometry: Geometry) -> float:
        """Wheel torque cap, N m: ``torque_margin`` times the traction limit.

        The ground force of a mecanum wheel points along the roller axis, at 45 degrees to the
        rim, so a torque ``tau`` needs a force ``sqrt(2) tau / R``; with a quarter of the weight
        on each wheel the traction limit is ``mu m g R / (4 sqrt(2))``.

        Parameters
        ----------
        geometry : Geometry
            Mecanum dimensions (``wheel_radius`` R in m).

        Returns
        -------
        float
            The torque cap, N m.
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
        Number of rollers n on the wheel, at least 3.

    Returns
    -------
    float
        The tilt, rad (8.4e-3 for 10 rollers).

    Raises
    ------
    OptionError
        If ``rollers_per_wheel`` is not an integer of at least 3.
    """
    n = check_number("rollers_per_wheel", rollers_per_wheel, "", minimum=2, integer=True)
    a = math.pi / n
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


def roller_frames(
    wheel_radius: float, axis_sign: int, params: PhysicsParams
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Centres and unit axes of the rollers of one wheel, in the wheel frame.

    Roller ``k`` sits at wheel angle ``2 pi k / n`` about the wheel axis (body +y); roller 0 is
    the lowest one. Its axis at the lowest position is ``(sin(gamma), s cos(gamma), 0)`` with
    ``gamma`` = :attr:`PhysicsParams.roller_angle`: ``(1, s, 0) / sqrt(2)`` turned by the roller
    tilt away from the wheel axis, which calibrates the lateral gain.

    Parameters
    ----------
    wheel_radius : float
        Wheel radius R, m.
    axis_sign : int
        Sign ``s`` of the roller axis at the contact, ``+1`` or ``-1`` (:data:`ROLLER_AXIS_SIGN`).
    params : PhysicsParams
        Roller count, size and angle.

    Returns
    -------
    list of (numpy.ndarray, numpy.ndarray)
        For each of the ``params.rollers_per_wheel`` rollers, its centre (3,), m, and its unit
        axis (3,), in the wheel frame.
    """
    _, _, d = params.roller_dimensions(wheel_radius)
    gamma = params.roller_angle
    axis0 = np.array([math.sin(gamma), axis_sign * math.cos(gamma), 0.0])
    n_rollers = params.rollers_per_wheel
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

    Raises
    ------
    OptionError
        If ``n_angles`` is not a positive integer.
    """
    params = params or PhysicsParams()
    n_angles = check_number("n_angles", n_angles, "", minimum=0, integer=True)
    b, half_length, _ = params.roller_dimensions(geometry.wheel_radius)
    frames = roller_frames(geometry.wheel_radius, 1, params)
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
    """MJCF ``quat`` text (w x y z) of a rotation by ``theta`` rad about z."""
    return f"{math.cos(theta / 2):.12g} 0 0 {math.sin(theta / 2):.12g}"


def _vec(v: Sequence[float]) -> str:
    """MJCF text of a vector, 12 significant digits."""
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
    """Poses (n_robots, 3) on a square grid with ``spacing`` m, all headings 0."""
    cols = math.ceil(math.sqrt(n_robots))
    return np.array([[spacing * (k % cols), spacing * (k // cols), 0.0] for k in range(n_robots)])


def _check_poses(initial_poses, n_robots: int, half: tuple[float, float]) -> np.ndarray:
    """The poses as an (n_robots, 3) array, after checking shape, finiteness and overlaps."""
    poses = np.asarray(initial_poses, dtype=float)
    if poses.shape != (n_robots, 3) or not np.all(np.isfinite(poses)):
        raise StateError(
            f"initial_poses must be finite with shape ({n_robots}, 3) (x, y in m, theta in rad "
            f"per robot), got shape {poses.shape}"
        )
    hx, hy = half
    for a in range(n_robots):
        for c in range(a):
            if _chassis_overlap(poses[a], poses[c], half):
                gap = float(np.hypot(*(poses[a, :2] - poses[c, :2])))
                raise StateError(
                    f"robots {c} and {a} are {gap:.3f} m apart and their chassis "
                    f"({2 * hx:.3f} m x {2 * hy:.3f} m) overlap; move them apart"
                )
    return poses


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
        Number of robots, at least 1.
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
    OptionError
        If ``n_robots`` is not a positive integer or there are fewer than
        :data:`MIN_ROLLERS_PER_WHEEL` rollers per wheel.
    StateError
        If the poses have the wrong shape or are not finite, or two robots' chassis boxes
        (which cover the wheels) overlap.
    """
    params = params or PhysicsParams()
    if rollers_per_wheel is not None:
        params = replace(params, rollers_per_wheel=rollers_per_wheel)
    n_robots = check_number("n_robots", n_robots, "", minimum=1, strict=False, integer=True)
    n_r = check_number(
        "rollers_per_wheel", params.rollers_per_wheel, "", minimum=None, integer=True
    )
    if n_r < MIN_ROLLERS_PER_WHEEL:
        raise OptionError(
            f"rollers_per_wheel is {n_r}; use at least {MIN_ROLLERS_PER_WHEEL} rollers per "
            "wheel (10-12 keep the wheel round)"
        )
    hx, hy, hz = _chassis_half_size(geometry, params)
    if initial_poses is None:
        poses = _default_poses(n_robots, max(1.0, 2.5 * max(hx, hy)))
    else:
        poses = _check_poses(initial_poses, n_robots, (hx, hy))

    R = geometry.wheel_radius
    b, half_length, _ = params.roller_dimensions(R)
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
            for k, (centre, axis) in enumerate(roller_frames(R, axis_sign, params)):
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

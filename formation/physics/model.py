"""The MJCF model of mecanum robots with passive rollers, and the roller geometry behind it.

Plain numpy and text: building the model needs no MuJoCo. Conventions are those of
:mod:`formation.kinematics` (Eq. 1-4): wheel 1 front-left at body ``(+l2, +l1)``, 2 front-right,
3 rear-left, 4 rear-right; every wheel spins about body +y. The roller axis at the contact is
``(1, -1)/sqrt(2)`` for wheels 1 and 4 and ``(1, 1)/sqrt(2)`` for wheels 2 and 3, which gives
``R * omega_1 = vx - vy - (l1 + l2) wz`` and so on.

Model choices (checked by ``tests/test_physics.py``, measured in ``reports/physics.py``):

- rollers are ellipsoids sized to the ideal barrel profile, which keeps the axle height within
  0.1 mm of R for 10 rollers (:func:`wheel_envelope`); capsules would bump by about 0.6 mm;
- roller hinges are undamped; contacts use ``condim=3`` (rolling friction would brake the
  rollers), an elliptic cone with ``impratio=10``, ``solref=(0.005, 1)`` and a 2 ms step;
- the wheel motors are stiff velocity servos integrated with ``implicitfast`` (explicit Euler
  loses 2-3 % of the twist at ``kv = 20``), their torque capped at 80 % of the traction limit
  (without the cap a command step makes the wheels slip and the robot overshoot or hop);
- plain 45 degree rollers give 1.7 % less lateral gain than Eq. 5 for 10 rollers, so by default
  the roller axes are tilted by :func:`geometric_roller_tilt`; ``roller_tilt=0.0`` shows the
  raw effect;
- chassis boxes (covering the wheels in plan, like a bumper) collide with each other and the
  ground; wheels and rollers touch only the ground, so stiff wheel-wheel contacts never happen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from formation.errors import StateError, check_number
from formation.kinematics import MecanumGeometry

__all__ = ["PhysicsParams", "geometric_roller_tilt", "mecanum_mjcf", "wheel_envelope"]

_WHEEL_SIGNS = ((1, 1), (1, -1), (-1, 1), (-1, -1))  # wheels 1..4: signs of (x / l2, y / l1)


@dataclass(frozen=True)
class PhysicsParams:
    """Physical parameters of the simulated robots, SI units (a 20 kg youBot-like platform).

    Parameters
    ----------
    rollers_per_wheel : int
        Rollers on each wheel, at least 6; 10-12 keep the rim round.
    roller_radius_ratio : float
        Roller mid radius / wheel radius.
    roller_tilt : float or None
        Roller axis turned from 45 degrees away from the wheel axis, rad; None:
        :func:`geometric_roller_tilt`.
    chassis_mass, wheel_mass : float
        kg; a wheel is a hub plus its rollers.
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
        MuJoCo ``impratio`` (frictional / normal constraint impedance).
    solref_timeconst : float
        Contact stiffness time constant, s.
    roller_armature : float
        Reflected inertia added to roller hinges, kg m^2.

    Examples
    --------
    >>> import math
    >>> from formation.kinematics import DEFAULT_GEOMETRY
    >>> from formation.physics import PhysicsParams
    >>> params = PhysicsParams()
    >>> params.rollers_per_wheel, params.timestep, params.friction
    (10, 0.002, 1.0)
    >>> print(f"{params.roller_angle:.4f} rad")  # pi / 4 plus the geometric roller tilt
    0.7938 rad
    >>> print(f"{params.torque_limit(DEFAULT_GEOMETRY):.3f} N m")  # 80 % of the traction limit
    1.387 N m
    >>> PhysicsParams(roller_tilt=0.0).roller_angle == math.pi / 4  # plain 45 degree rollers
    True
    >>> PhysicsParams(rollers_per_wheel=4)
    Traceback (most recent call last):
        ...
    formation.errors.OptionError: rollers_per_wheel must be >= 6, got 4
    """

    rollers_per_wheel: int = 10
    roller_radius_ratio: float = 0.4
    roller_tilt: float | None = None
    chassis_mass: float = 16.0
    wheel_mass: float = 1.0
    roller_mass_fraction: float = 0.3
    friction: float = 1.0
    motor_gain: float = 5.0
    torque_margin: float = 0.8
    timestep: float = 0.002
    integrator: str = "implicitfast"
    impratio: float = 10.0
    solref_timeconst: float = 0.005
    roller_armature: float = 1e-6

    def __post_init__(self):
        n = self.rollers_per_wheel
        check_number("rollers_per_wheel", n, "", minimum=6, strict=False, integer=True)

    @property
    def roller_angle(self) -> float:
        """Angle between roller axis and wheel axis, rad: ``pi / 4`` plus the tilt."""
        tilt = self.roller_tilt
        if tilt is None:
            tilt = geometric_roller_tilt(self.rollers_per_wheel)
        return math.pi / 4 + tilt

    def torque_limit(self, geometry: MecanumGeometry) -> float:
        """Wheel torque cap, N m: ``torque_margin`` times the traction limit.

        The ground force of a mecanum wheel points along the roller axis, at 45 degrees to the
        rim, so a torque ``tau`` needs ``sqrt(2) tau / R``; with a quarter of the weight on each
        wheel the traction limit is ``mu m g R / (4 sqrt(2))``.

        Parameters
        ----------
        geometry : MecanumGeometry
            Wheel radius R, m.

        Returns
        -------
        float
            The torque cap, N m.
        """
        weight = (self.chassis_mass + 4 * self.wheel_mass) * 9.81
        return self.torque_margin * self.friction * weight * geometry.wheel_radius / 4 / 2**0.5


def geometric_roller_tilt(rollers_per_wheel: int) -> float:
    """Roller tilt, rad, that cancels the lateral-gain loss of a wheel with discrete rollers.

    While the wheel turns by ``psi`` from a roller's lowest position, that roller's axis, seen
    from above, makes ``tan(gamma) / cos(psi)`` with the rim direction instead of ``tan(gamma)``.
    Averaged over one roller pitch (``|psi| <= pi / n``) the factor is
    ``m = ln(sec(a) + tan(a)) / a`` with ``a = pi / n``, so a 45 degree wheel moves sideways
    ``1 / m`` as fast as Eq. 5 says. Turning the roller axes by ``pi / 4 - atan(1 / m)`` away
    from the wheel axis restores the mean.

    Parameters
    ----------
    rollers_per_wheel : int
        Number of rollers n on the wheel, at least 3.

    Returns
    -------
    float
        The tilt, rad (8.4e-3 for 10 rollers).

    Examples
    --------
    >>> from formation.physics import geometric_roller_tilt
    >>> print(f"{geometric_roller_tilt(10):.2e} rad")
    8.36e-03 rad
    >>> print(f"{geometric_roller_tilt(6):.4f} rad")  # fewer rollers, a rougher rim: more tilt
    0.0240 rad
    """
    n = check_number("rollers_per_wheel", rollers_per_wheel, "", minimum=2, integer=True)
    a = math.pi / n
    return math.pi / 4 - math.atan(a / math.log(1 / math.cos(a) + math.tan(a)))


def _roller_shape(wheel_radius: float, params: PhysicsParams) -> tuple[float, float, float]:
    """``(b, L, d)``, m: mid radius, half-length and axle distance of ellipsoid rollers.

    A roller of mid radius ``b`` at ``d = R - b`` from the wheel axis and at ``gamma`` to it
    supports the wheel, turned by ``psi``, at ``d cos(psi) + sqrt(b**2 + (L**2 - b**2)
    sin(gamma)**2 sin(psi)**2)``; ``L**2 = b**2 + b d / sin(gamma)**2`` makes that ``R`` to
    second order in ``psi``.
    """
    b = params.roller_radius_ratio * wheel_radius
    d = wheel_radius - b
    return b, math.sqrt(b * b + b * d / math.sin(params.roller_angle) ** 2), d


def _roller_frames(wheel_radius: float, axis_sign: int, params: PhysicsParams):
    """Centres and unit axes (n, 3) of the rollers in the wheel frame; roller 0 is the lowest.

    Roller ``k`` sits at wheel angle ``2 pi k / n`` about body +y; at the lowest position its
    axis is ``(sin(gamma), s cos(gamma), 0)`` with ``gamma`` = ``params.roller_angle``.
    """
    d, gamma = _roller_shape(wheel_radius, params)[2], params.roller_angle
    phi = 2 * np.pi * np.arange(params.rollers_per_wheel) / params.rollers_per_wheel
    c, s, zero = np.cos(phi), np.sin(phi), np.zeros_like(phi)
    centres = np.column_stack([-d * s, zero, -d * c])  # rot_y(phi) @ (0, 0, -d)
    axes = np.column_stack(
        [math.sin(gamma) * c, np.full_like(phi, axis_sign * math.cos(gamma)), -math.sin(gamma) * s]
    )
    return centres, axes


def wheel_envelope(geometry: MecanumGeometry, params=None) -> tuple[np.ndarray, np.ndarray]:
    """Height of the wheel axle above flat ground as the wheel turns (roller geometry only).

    Parameters
    ----------
    geometry : MecanumGeometry
        Wheel radius R, m.
    params : PhysicsParams, optional
        Roller count and size.

    Returns
    -------
    angles, heights : numpy.ndarray
        721 wheel angles over one roller pitch, rad, and the axle height there, m (an ideal
        wheel has ``heights == R``).

    Examples
    --------
    With 10 ellipsoid rollers the axle stays within 0.1 mm of the wheel radius; with 6 it
    bumps by more than half a millimetre:

    >>> from formation.kinematics import DEFAULT_GEOMETRY
    >>> from formation.physics import PhysicsParams, wheel_envelope
    >>> angles, heights = wheel_envelope(DEFAULT_GEOMETRY)
    >>> angles.shape, float(heights.max()) == DEFAULT_GEOMETRY.wheel_radius
    ((721,), True)
    >>> print(f"{1e3 * (DEFAULT_GEOMETRY.wheel_radius - heights.min()):.3f} mm")
    0.084 mm
    >>> _, heights = wheel_envelope(DEFAULT_GEOMETRY, PhysicsParams(rollers_per_wheel=6))
    >>> print(f"{1e3 * (DEFAULT_GEOMETRY.wheel_radius - heights.min()):.3f} mm")
    0.567 mm
    """
    params = params or PhysicsParams()
    b, half_length, _ = _roller_shape(geometry.wheel_radius, params)
    centres, axes = _roller_frames(geometry.wheel_radius, 1, params)
    angles = np.linspace(0.0, 2 * math.pi / params.rollers_per_wheel, 721)
    # Ground normal (down) in the wheel frame once the wheel has turned by each angle.
    down = np.column_stack([np.sin(angles), np.zeros_like(angles), -np.cos(angles)])
    along = down @ axes.T
    support = np.sqrt(half_length**2 * along**2 + b**2 * (1 - along**2))
    return angles, np.max(down @ centres.T + support, axis=1)


def _vec(v) -> str:
    """MJCF text of a vector, 12 significant digits."""
    return " ".join(f"{float(x):.12g}" for x in v)


def _overlap(a: np.ndarray, b: np.ndarray, half: tuple[float, float]) -> bool:
    """Whether two chassis rectangles (poses ``x, y, theta``; half sizes, m) overlap."""
    axes = [np.array([[np.cos(t), np.sin(t)], [-np.sin(t), np.cos(t)]]) for t in (a[2], b[2])]
    for u in np.vstack(axes):  # separating-axis test
        reach = sum(half[0] * abs(u @ ax[0]) + half[1] * abs(u @ ax[1]) for ax in axes)
        if abs(u @ (b[:2] - a[:2])) > reach:
            return False
    return True


def _poses(initial_poses, n_robots: int, half: tuple[float, float]) -> np.ndarray:
    """The poses (n_robots, 3), default a square grid, checked for shape and overlaps."""
    if initial_poses is None:
        cols, gap = math.ceil(math.sqrt(n_robots)), max(1.0, 2.5 * max(half))
        return np.array([[gap * (k % cols), gap * (k // cols), 0.0] for k in range(n_robots)])
    poses = np.asarray(initial_poses, dtype=float)
    if poses.shape != (n_robots, 3) or not np.all(np.isfinite(poses)):
        raise StateError(
            f"initial_poses must be finite with shape ({n_robots}, 3) (x, y in m, theta in rad "
            f"per robot), got shape {poses.shape}"
        )
    for a in range(n_robots):
        for c in range(a):
            if _overlap(poses[a], poses[c], half):
                raise StateError(
                    f"robots {c} and {a} are {np.hypot(*(poses[a, :2] - poses[c, :2])):.3f} m "
                    f"apart and their chassis ({2 * half[0]:.3f} m x {2 * half[1]:.3f} m) "
                    "overlap; move them apart"
                )
    return poses


def mecanum_mjcf(geometry: MecanumGeometry, n_robots=1, initial_poses=None, *, params=None) -> str:
    """MJCF text for ``n_robots`` mecanum robots with passive rollers on a ground plane.

    Robot ``n`` (0-based) has chassis body ``r{n}``, wheel hinges and velocity actuators
    ``r{n}_w{i}`` (i = 1..4 as in Eq. 4) and roller bodies and hinges ``r{n}_w{i}_roller{k}``.

    Parameters
    ----------
    geometry : MecanumGeometry
        Wheel radius R, ``l1`` (y offset) and ``l2`` (x offset), m.
    n_robots : int
        Number of robots, at least 1.
    initial_poses : array_like, shape (n_robots, 3), optional
        World ``x, y`` (m) and heading (rad) of each robot; default a square grid.
    params : PhysicsParams, optional
        Physical parameters.

    Returns
    -------
    str
        The MJCF model.

    Raises
    ------
    OptionError
        ``n_robots`` is not a positive integer.
    StateError
        The poses have the wrong shape or are not finite, or two chassis boxes overlap.

    Examples
    --------
    >>> import numpy as np
    >>> from formation.kinematics import DEFAULT_GEOMETRY
    >>> from formation.physics import mecanum_mjcf
    >>> xml = mecanum_mjcf(DEFAULT_GEOMETRY, 2, [[0.0, 0.0, 0.0], [1.0, 0.0, np.pi / 2]])
    >>> print(xml.splitlines()[0])
    <mujoco model="mecanum_fleet">
    >>> xml.count("<velocity "), xml.count('type="ellipsoid"')  # 4 servos, 40 rollers a robot
    (8, 80)
    >>> print(next(line.strip() for line in xml.splitlines() if '<body name="r1"' in line))
    <body name="r1" pos="1 0 0.051" euler="0 0 1.57079632679">
    >>> mecanum_mjcf(DEFAULT_GEOMETRY, 2, [[0.0, 0.0, 0.0], [0.2, 0.0, 0.0]])
    Traceback (most recent call last):
        ...
    formation.errors.StateError: robots 0 and 1 are 0.200 m apart and their chassis
    (0.520 m x 0.386 m) overlap; move them apart
    """
    params = params or PhysicsParams()
    n_robots = check_number("n_robots", n_robots, "", minimum=1, strict=False, integer=True)
    R, n_r = geometry.wheel_radius, params.rollers_per_wheel
    b, half_length, _ = _roller_shape(R, params)
    hx = geometry.l2 + R + 0.01
    hy = geometry.l1 + half_length * math.sin(math.pi / 4) + 0.015
    hz = 0.6 * R
    poses = _poses(initial_poses, n_robots, (hx, hy))
    roller_mass = params.wheel_mass * params.roller_mass_fraction / n_r
    hub_mass = params.wheel_mass - n_r * roller_mass
    tau = params.torque_limit(geometry)
    lines = [
        '<mujoco model="mecanum_fleet">',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{params.timestep:g}" integrator="{params.integrator}" '
        f'cone="elliptic" impratio="{params.impratio:g}"/>',
        f'  <default><geom condim="3" friction="{params.friction:g} 0 0" '
        f'solref="{params.solref_timeconst:g} 1"/></default>',
        "  <worldbody>",
        # contype/conaffinity: ground 1/6, rollers 2/0, chassis 4/4.
        '    <geom name="ground" type="plane" size="0 0 1" contype="1" conaffinity="6"/>',
    ]
    for n, (x, y, theta) in enumerate(poses):
        lines += [
            f'    <body name="r{n}" pos="{_vec((x, y, R + 0.001))}" euler="0 0 {theta:.12g}">',
            f'      <freejoint name="r{n}_free"/>',
            f'      <geom name="r{n}_chassis" type="box" size="{_vec((hx, hy, hz))}" '
            f'pos="0 0 {hz:.12g}" mass="{params.chassis_mass:g}" contype="4" conaffinity="4"/>',
        ]
        for i, (sx, sy) in enumerate(_WHEEL_SIGNS, start=1):
            w, sign = f"r{n}_w{i}", -sx * sy  # roller axis (1, sign)/sqrt(2) at the contact
            lines += [
                f'      <body name="{w}" pos="{_vec((sx * geometry.l2, sy * geometry.l1, 0))}">',
                f'        <joint name="{w}" type="hinge" axis="0 1 0"/>',
                f'        <geom type="cylinder" size="{_vec((R / 2, half_length / 2))}" '
                f'zaxis="0 1 0" mass="{hub_mass:.12g}" contype="0" conaffinity="0"/>',
            ]
            for k, (centre, axis) in enumerate(zip(*_roller_frames(R, sign, params), strict=True)):
                lines += [
                    f'        <body name="{w}_roller{k}" pos="{_vec(centre)}" '
                    f'zaxis="{_vec(axis)}">',
                    f'          <joint name="{w}_roller{k}" type="hinge" axis="0 0 1" '
                    f'armature="{params.roller_armature:g}"/>',
                    f'          <geom type="ellipsoid" size="{_vec((b, b, half_length))}" '
                    f'mass="{roller_mass:.12g}" contype="2" conaffinity="0"/>',
                    "        </body>",
                ]
            lines.append("      </body>")
        lines.append("    </body>")
    lines += ["  </worldbody>", "  <actuator>"]
    lines += [
        f'    <velocity name="r{n}_w{i}" joint="r{n}_w{i}" kv="{params.motor_gain:g}" '
        f'forcerange="{-tau:.12g} {tau:.12g}"/>'
        for n in range(n_robots)
        for i in range(1, 5)
    ]
    return "\n".join([*lines, "  </actuator>", "</mujoco>", ""])

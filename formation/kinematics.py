"""Four-wheel mecanum kinematics (paper Eq. 4-7), thin wrappers over the generated maps.

Body frame: x forward, y left. Wheels: 1 front-left at (+l2, +l1), 2 front-right (+l2, -l1),
3 rear-left (-l2, +l1), 4 rear-right (-l2, -l1); positive wheel speed drives the robot forward.
All wheel speeds are angular, rad/s (the paper's Eq. 3-4 give rim speeds R*w in m/s).

Arrays: numpy inputs carry the components on the last axis, (..., 3) twists and (..., 4) wheel
speeds, so many robots are converted at once. CasADi inputs carry them on the rows: a (3, n)
SX/MX twist gives a (4, n) matrix of wheel speeds.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from formation._generated import kinematics as gen
from formation._generated import wheels as gen_wheels
from formation._mathns import CASADI, NUMPY, is_casadi
from formation.errors import OptionError, StateError, check_number

__all__ = [
    "DEFAULT_GEOMETRY",
    "DifferentialDriveGeometry",
    "MecanumGeometry",
    "OmniGeometry",
    "saturate",
]


def _components(x, n: int, what: str):
    """Split an (..., n) array or an (n, m) CasADi matrix into its n components."""
    if is_casadi(x):
        if x.shape[0] != n:
            raise StateError(f"{what} must have {n} rows for CasADi input, got shape {x.shape}")
        return CASADI, [x[i, :] for i in range(n)]
    arr = np.asarray(x, dtype=float)
    if arr.shape[-1:] != (n,):
        raise StateError(f"{what} must have shape (..., {n}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise StateError(f"{what} contains NaN or inf; pass finite values")
    return NUMPY, [arr[..., i] for i in range(n)]


def _stack(m, parts):
    if m is CASADI:
        return ca.vertcat(*parts)
    return np.stack(np.broadcast_arrays(*parts), axis=-1)


def _rotated(kernel, theta, rates, what: str, *geometry):
    """Eq. 6, its inverse or Eq. 7: a generated kernel of the heading theta and (..., 3) or
    (3, n) rates (and the geometry)."""
    m, parts = _components(rates, 3, what)
    if m is NUMPY:
        try:
            theta = np.asarray(theta, dtype=float)
        except (TypeError, ValueError):
            raise StateError(f"theta must be numbers (headings in rad), got {theta!r}") from None
        batch = np.shape(rates)[:-1]
        if theta.ndim and theta.shape != batch:
            raise StateError(
                f"theta has shape {theta.shape} but {what} of shape {np.shape(rates)} need one "
                f"heading per row: theta of shape {batch} (or one number for all)"
            )
        if not np.all(np.isfinite(theta)):
            raise StateError("theta contains NaN or inf; pass finite headings in rad")
    elif getattr(theta, "shape", ()) not in ((), (1, 1), (1, rates.shape[1])):
        raise StateError(
            f"theta has shape {theta.shape} but CasADi {what} of shape {rates.shape} need "
            f"theta of shape (1, {rates.shape[1]}), one heading per column"
        )
    return _stack(m, kernel(m, theta, *parts, *geometry))


class _Planar:
    """Eq. 6 and its inverse, shared by every robot family (the chassis is a rigid body)."""

    @staticmethod
    def body_to_world(theta, twist):
        """Eq. 6: world rates from body twists at heading theta.

        Parameters
        ----------
        theta : array_like, shape (...), or CasADi (1, n)
            Heading, rad.
        twist : array_like, shape (..., 3), or CasADi (3, n)
            vx, vy (m/s), wz (rad/s) in the body frame.

        Returns
        -------
        ndarray (..., 3) or CasADi (3, n)
            xdot, ydot (m/s), thetadot (rad/s) in the world frame.
        """
        return _rotated(gen.eq6_world_rates, theta, twist, "twist")

    @staticmethod
    def world_to_body(theta, world_rates):
        """Inverse of Eq. 6: body twists from world rates at heading theta.

        Parameters
        ----------
        theta, world_rates : array_like or CasADi
            Headings and world rates, shaped as for :meth:`inverse_world`.

        Returns
        -------
        ndarray (..., 3) or CasADi (3, n)
            vx, vy (m/s), wz (rad/s) in the body frame.
        """
        return _rotated(gen.eq6_body_twist, theta, world_rates, "world_rates")


@dataclass(frozen=True)
class MecanumGeometry(_Planar):
    """A four-wheel mecanum platform with 45-degree rollers.

    Parameters
    ----------
    wheel_radius : float
        Wheel radius R, m.
    l1 : float
        Lateral half-track: wheel centre offset along the body y axis, m.
    l2 : float
        Longitudinal half-wheelbase: wheel centre offset along the body x axis, m.

    Examples
    --------
    Driving forward at 0.5 m/s turns all four 5 cm wheels at 10 rad/s; sideways to the left,
    FL and RR turn backwards; turning on the spot, the left wheels turn backwards at
    (l1 + l2) wz / R:

    >>> import numpy as np
    >>> import formation as fm
    >>> robot = fm.MecanumGeometry(wheel_radius=0.05, l1=0.15, l2=0.2)
    >>> np.round(robot.inverse([[0.5, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 1.0]]), 6).tolist()
    [[10.0, 10.0, 10.0, 10.0], [-10.0, 10.0, 10.0, -10.0], [-7.0, 7.0, -7.0, 7.0]]
    >>> np.round(robot.forward(robot.inverse([0.2, -0.1, 0.5])), 12).tolist()  # Eq. 5 inverts 4
    [0.2, -0.1, 0.5]

    Facing +y (theta = pi/2), a world velocity along +y is forward driving (Eq. 7):

    >>> np.round(robot.inverse_world(np.pi / 2, [0.0, 0.5, 0.0]), 6).tolist()
    [10.0, 10.0, 10.0, 10.0]
    >>> fm.MecanumGeometry(wheel_radius=0.0, l1=0.15, l2=0.2)
    Traceback (most recent call last):
    ...
    formation.errors.OptionError: MecanumGeometry.wheel_radius must be > 0 in m, got 0.0
    """

    wheel_radius: float
    l1: float
    l2: float

    def __post_init__(self):
        for name in ("wheel_radius", "l1", "l2"):
            value = check_number(f"MecanumGeometry.{name}", getattr(self, name), "m")
            object.__setattr__(self, name, value)  # frozen: store the checked float

    @property
    def _geometry(self):
        return (self.wheel_radius, self.l1, self.l2)

    @property
    def n_wheels(self) -> int:
        """4: FL, FR, RL, RR."""
        return 4

    def inverse(self, twist):
        """Eq. 4 / R: wheel angular speeds (..., 4) in rad/s from body twists (..., 3).

        Parameters
        ----------
        twist : array_like, shape (..., 3), or CasADi (3, n)
            vx (m/s, forward), vy (m/s, left), wz (rad/s) in the body frame.

        Returns
        -------
        ndarray (..., 4) or CasADi (4, n)
            Wheel speeds, rad/s, in the order FL, FR, RL, RR.
        """
        m, (vx, vy, wz) = _components(twist, 3, "twist")
        return _stack(m, gen.eq4_wheel_speeds(m, vx, vy, wz, *self._geometry))

    def forward(self, wheel_speeds):
        """Eq. 5 (corrected): body twists from wheel angular speeds.

        Parameters
        ----------
        wheel_speeds : array_like, shape (..., 4), or CasADi (4, n)
            Wheel speeds FL, FR, RL, RR, rad/s.

        Returns
        -------
        ndarray (..., 3) or CasADi (3, n)
            vx, vy (m/s) and wz (rad/s) in the body frame.
        """
        m, w = _components(wheel_speeds, 4, "wheel_speeds")
        return _stack(m, gen.eq5_body_twist(m, *w, *self._geometry))

    def inverse_world(self, theta, world_rates):
        """Eq. 7 / R: wheel angular speeds (..., 4), rad/s, from world rates at heading theta.

        Parameters
        ----------
        theta : array_like, shape (...), or CasADi (1, n)
            Heading of the body x axis in the world frame, rad.
        world_rates : array_like, shape (..., 3), or CasADi (3, n)
            xdot, ydot (m/s) and thetadot (rad/s) in the world frame.

        Returns
        -------
        ndarray (..., 4) or CasADi (4, n)
            Wheel speeds, rad/s.
        """
        return _rotated(gen.eq7_wheel_speeds, theta, world_rates, "world_rates", *self._geometry)


@dataclass(frozen=True)
class OmniGeometry(_Planar):
    """n >= 3 omni wheels (rollers at 90 deg) evenly spaced around the centre.

    The convention of ros2_controllers' omni_wheel_drive_controller: wheel i (0-based) sits at
    the angle a_i = 2 pi i / n + wheel_offset, robot_radius from the centre, and turns at
    (sin a_i vx - cos a_i vy - robot_radius wz) / wheel_radius rad/s. Derived from the wheels
    in ``derivations/wheels.py``, which also checks that formula. n = 3 is the "kiwi" robot the
    paper names as its next step, n = 4 the X-drive.

    Parameters
    ----------
    n_wheels : int
        Number of wheels (>= 3).
    robot_radius : float
        Distance of the wheels' contact points from the centre, m.
    wheel_radius : float
        Wheel radius, m.
    wheel_offset : float
        Angle of wheel 0, rad.

    Examples
    --------
    A kiwi robot: a forward twist turns the two front wheels in opposite directions and leaves
    the one at 0 rad still; the forward map gives the twist back:

    >>> import numpy as np
    >>> from formation.kinematics import OmniGeometry
    >>> kiwi = OmniGeometry(3, robot_radius=0.2, wheel_radius=0.05)
    >>> np.round(kiwi.inverse([0.5, 0.0, 0.0]), 4).tolist()  # rad/s
    [0.0, 8.6603, -8.6603]
    >>> np.round(kiwi.forward(kiwi.inverse([0.3, -0.2, 1.0])), 12).tolist()
    [0.3, -0.2, 1.0]
    >>> OmniGeometry(2, robot_radius=0.2, wheel_radius=0.05)
    Traceback (most recent call last):
        ...
    formation.errors.OptionError: OmniGeometry.n_wheels must be >= 3 (two omni wheels cannot
    fix a planar twist), got 2
    """

    n_wheels: int
    robot_radius: float
    wheel_radius: float
    wheel_offset: float = 0.0

    def __post_init__(self):
        n = check_number("OmniGeometry.n_wheels", self.n_wheels, "", integer=True)
        if n < 3:
            raise OptionError(
                "OmniGeometry.n_wheels must be >= 3 (two omni wheels cannot fix a planar "
                f"twist), got {n}"
            )
        object.__setattr__(self, "n_wheels", n)
        for name in ("robot_radius", "wheel_radius"):
            value = check_number(f"OmniGeometry.{name}", getattr(self, name), "m")
            object.__setattr__(self, name, value)
        offset = check_number("OmniGeometry.wheel_offset", self.wheel_offset, "rad", minimum=None)
        object.__setattr__(self, "wheel_offset", offset)

    @property
    def angles(self) -> np.ndarray:
        """(n,) position angles a_i of the wheels, rad."""
        return 2 * np.pi * np.arange(self.n_wheels) / self.n_wheels + self.wheel_offset

    def inverse(self, twist):
        """Wheel angular speeds (..., n), rad/s, from body twists (..., 3).

        Parameters
        ----------
        twist : array_like, shape (..., 3), or CasADi (3, m)
            vx, vy (m/s) and wz (rad/s) in the body frame.

        Returns
        -------
        ndarray (..., n) or CasADi (n, m)
        """
        m, (vx, vy, wz) = _components(twist, 3, "twist")
        geometry = (self.robot_radius, self.wheel_radius)
        if m is CASADI:
            rows = [gen_wheels.omni_wheel_speed(m, vx, vy, wz, a, *geometry) for a in self.angles]
            return ca.vertcat(*rows)
        return gen_wheels.omni_wheel_speed(
            m, vx[..., None], vy[..., None], wz[..., None], self.angles, *geometry
        )

    def forward(self, wheel_speeds):
        """Body twists (..., 3) from wheel angular speeds (..., n): the least-squares twist.

        Parameters
        ----------
        wheel_speeds : array_like, shape (..., n), or CasADi (n, m)
            rad/s.

        Returns
        -------
        ndarray (..., 3) or CasADi (3, m)
            vx, vy (m/s), wz (rad/s).
        """
        m, w = _components(wheel_speeds, self.n_wheels, "wheel_speeds")
        c = gen_wheels.omni_twist_weights(
            NUMPY, self.angles, self.n_wheels, self.robot_radius, self.wheel_radius
        )
        columns = np.stack(np.broadcast_arrays(*c), axis=-1)  # (n, 3)
        if m is CASADI:
            return ca.DM(columns.T) @ ca.vertcat(*w)
        return np.stack(w, axis=-1) @ columns

    def inverse_world(self, theta, world_rates):
        """Wheel angular speeds from world rates at heading theta (the inverse of Eq. 6 first).

        Parameters
        ----------
        theta : array_like, shape (...), or CasADi (1, m)
            Heading, rad.
        world_rates : array_like, shape (..., 3), or CasADi (3, m)
            xdot, ydot (m/s), thetadot (rad/s).

        Returns
        -------
        ndarray (..., n) or CasADi (n, m)
        """
        return self.inverse(self.world_to_body(theta, world_rates))


#: |vy| (m/s) above which a body twist is refused by a differential drive (rounding below).
SIDE_SLIP_TOL = 1e-9


@dataclass(frozen=True)
class DifferentialDriveGeometry(_Planar):
    """Two standard wheels on one axle: the wheels (left, right) of ros2_controllers'
    diff_drive_controller, left = (vx - wz s / 2) / r, right = (vx + wz s / 2) / r.

    The wheels cannot slip sideways, so the body cannot move along its y axis: a twist with
    vy != 0 has no wheel speeds (``derivations/wheels.py`` derives the constraint vy = 0).

    Parameters
    ----------
    wheel_separation : float
        Distance s between the wheels' contact points, m.
    wheel_radius : float
        Wheel radius r, m.

    Examples
    --------
    >>> import numpy as np
    >>> from formation.kinematics import DifferentialDriveGeometry
    >>> robot = DifferentialDriveGeometry(wheel_separation=0.16, wheel_radius=0.033)
    >>> np.round(robot.inverse([0.2, 0.0, 1.0]), 4).tolist()  # left, right, rad/s
    [3.6364, 8.4848]
    >>> np.round(robot.forward([3.6364, 8.4848]), 3).tolist()
    [0.2, 0.0, 1.0]
    >>> robot.inverse([0.2, 0.1, 0.0])
    Traceback (most recent call last):
        ...
    formation.errors.StateError: a differential drive cannot move sideways: the twist asks
    for vy = 0.1 m/s, which no wheel speeds give; command a point ahead of the axle instead,
    or use an omnidirectional geometry
    """

    wheel_separation: float
    wheel_radius: float

    def __post_init__(self):
        for name in ("wheel_separation", "wheel_radius"):
            value = check_number(f"DifferentialDriveGeometry.{name}", getattr(self, name), "m")
            object.__setattr__(self, name, value)

    @property
    def n_wheels(self) -> int:
        """2: left, right."""
        return 2

    def inverse(self, twist):
        """Wheel angular speeds (..., 2) (left, right), rad/s, from body twists with vy = 0.

        Parameters
        ----------
        twist : array_like, shape (..., 3), or CasADi (3, m)
            vx (m/s), vy (m/s, must be 0) and wz (rad/s). CasADi input is not checked: its vy
            is ignored.

        Returns
        -------
        ndarray (..., 2) or CasADi (2, m)

        Raises
        ------
        StateError
            A twist with |vy| > :data:`SIDE_SLIP_TOL`.
        """
        m, (vx, vy, wz) = _components(twist, 3, "twist")
        if m is NUMPY and np.any(np.abs(vy) > SIDE_SLIP_TOL):
            worst = float(np.asarray(vy).flat[np.argmax(np.abs(vy))])
            raise StateError(
                f"a differential drive cannot move sideways: the twist asks for vy = {worst:g} "
                "m/s, which no wheel speeds give; command a point ahead of the axle instead, "
                "or use an omnidirectional geometry"
            )
        geometry = (self.wheel_separation, self.wheel_radius)
        return _stack(m, gen_wheels.diff_drive_wheel_speeds(m, vx, wz, *geometry))

    def forward(self, wheel_speeds):
        """Body twists (..., 3) from wheel angular speeds (..., 2) (left, right); vy = 0.

        Parameters
        ----------
        wheel_speeds : array_like, shape (..., 2), or CasADi (2, m)
            rad/s.

        Returns
        -------
        ndarray (..., 3) or CasADi (3, m)
        """
        m, (left, right) = _components(wheel_speeds, 2, "wheel_speeds")
        vx, wz = gen_wheels.diff_drive_twist(
            m, left, right, self.wheel_separation, self.wheel_radius
        )
        return _stack(m, (vx, 0.0 * vx, wz))

    def look_ahead_wheel_speeds(self, theta, velocity, look_ahead: float):
        """Wheel speeds (..., 2) that move the point ``look_ahead`` m ahead of the axle with the
        world ``velocity`` (..., 2): exactly, for any velocity (``derivations/wheels.py``).

        How a formation law drives a nonholonomic robot: the law's positions are the look-ahead
        points, which move like single integrators; the axle follows, turning as it must.

        Parameters
        ----------
        theta : array_like, shape (...)
            Heading, rad.
        velocity : array_like, shape (..., 2)
            World velocity asked of the look-ahead point, m/s.
        look_ahead : float
            Distance b > 0 ahead of the axle, m.

        Returns
        -------
        ndarray (..., 2)
            left, right, rad/s.

        Examples
        --------
        Facing +x, a point 0.1 m ahead asked to move along +y makes the robot turn on the spot
        (v = 0, wz = 0.2 / 0.1 = 2 rad/s), left wheel back, right wheel forward:

        >>> from formation.kinematics import DifferentialDriveGeometry
        >>> robot = DifferentialDriveGeometry(wheel_separation=0.16, wheel_radius=0.033)
        >>> robot.look_ahead_wheel_speeds(0.0, [0.0, 0.2], 0.1).round(4).tolist()
        [-4.8485, 4.8485]
        """
        b = check_number("look_ahead", look_ahead, "m")
        u = np.asarray(velocity, dtype=float)
        if u.shape[-1:] != (2,) or not np.all(np.isfinite(u)):
            raise StateError(f"velocity must be finite with shape (..., 2), got {u.shape}")
        vx, wz = gen_wheels.look_ahead_twist(
            NUMPY, np.asarray(theta, float), u[..., 0], u[..., 1], b
        )
        return self.inverse(np.stack(np.broadcast_arrays(vx, 0.0 * vx, wz), axis=-1))

    def inverse_world(self, theta, world_rates):
        """Wheel angular speeds from world rates at heading theta; the world velocity must be
        along the heading.

        Parameters
        ----------
        theta : array_like, shape (...), or CasADi (1, m)
            Heading, rad.
        world_rates : array_like, shape (..., 3), or CasADi (3, m)
            xdot, ydot (m/s), thetadot (rad/s).

        Returns
        -------
        ndarray (..., 2) or CasADi (2, m)
        """
        return self.inverse(self.world_to_body(theta, world_rates))


def saturate(wheel_speeds, limit: float):
    """Scale each robot's wheel speeds by one factor so that the largest is at most ``limit``.

    The direction of motion is kept (all wheels of a robot are scaled alike).

    Parameters
    ----------
    wheel_speeds : array_like (..., W), or CasADi (W, n)
        Wheel angular speeds of robots with W wheels each, rad/s.
    limit : float
        Largest wheel speed, rad/s (> 0).

    Returns
    -------
    ndarray (..., W) or CasADi (W, n)
        Saturated wheel speeds, rad/s.

    Examples
    --------
    The first robot asks for 20 rad/s and is scaled by 1/2, all four wheels alike; the second
    is within the limit and unchanged:

    >>> from formation.kinematics import saturate
    >>> saturate([[20.0, 10.0, -5.0, 0.0], [1.0, 2.0, -3.0, 4.0]], 10.0).tolist()
    [[10.0, 5.0, -2.5, 0.0], [1.0, 2.0, -3.0, 4.0]]
    """
    if is_casadi(wheel_speeds):
        size = ca.fabs(wheel_speeds)
        peak = size[0, :]
        for row in range(1, size.shape[0]):
            peak = ca.fmax(peak, size[row, :])
        factor = ca.fmin(1.0, limit / ca.fmax(peak, 1e-300))
        return wheel_speeds * ca.repmat(factor, size.shape[0], 1)
    w = np.asarray(wheel_speeds, dtype=float)
    peak = np.abs(w).max(axis=-1, keepdims=True)
    return w * np.minimum(1.0, limit / np.maximum(peak, 1e-300))


#: The platform of the paper's scenarios (the paper does not state one): wheel radius 0.05 m,
#: l1 = 0.15 m, l2 = 0.20 m, the size of CoppeliaSim's default omnidirectional platform.
DEFAULT_GEOMETRY = MecanumGeometry(wheel_radius=0.05, l1=0.15, l2=0.20)

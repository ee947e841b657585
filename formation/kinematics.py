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
from formation._mathns import CASADI, NUMPY, is_casadi
from formation.errors import StateError, check_number

__all__ = ["DEFAULT_GEOMETRY", "MecanumGeometry", "saturate"]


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


@dataclass(frozen=True)
class MecanumGeometry:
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


def saturate(wheel_speeds, limit: float):
    """Scale each robot's wheel speeds by one factor so that the largest is at most ``limit``.

    The direction of motion is kept (all four wheels of a robot are scaled alike).

    Parameters
    ----------
    wheel_speeds : array_like (..., 4), or CasADi (4, n)
        Wheel angular speeds, rad/s.
    limit : float
        Largest wheel speed, rad/s (> 0).

    Returns
    -------
    ndarray (..., 4) or CasADi (4, n)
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
        peak = ca.fmax(ca.fmax(size[0, :], size[1, :]), ca.fmax(size[2, :], size[3, :]))
        return wheel_speeds * ca.repmat(ca.fmin(1.0, limit / ca.fmax(peak, 1e-300)), 4, 1)
    w = np.asarray(wheel_speeds, dtype=float)
    peak = np.abs(w).max(axis=-1, keepdims=True)
    return w * np.minimum(1.0, limit / np.maximum(peak, 1e-300))


#: The platform of the paper's scenarios (the paper does not state one): wheel radius 0.05 m,
#: l1 = 0.15 m, l2 = 0.20 m, the size of CoppeliaSim's default omnidirectional platform.
DEFAULT_GEOMETRY = MecanumGeometry(wheel_radius=0.05, l1=0.15, l2=0.20)

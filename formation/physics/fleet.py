"""A running MuJoCo model of N mecanum robots, and open-loop twist tracking of one robot."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from formation.errors import OptionError, PhysicsUnavailableError, check_number
from formation.kinematics import MecanumGeometry
from formation.physics.model import PhysicsParams, mecanum_mjcf

__all__ = ["MujocoFleet", "TwistTracking", "track_twist"]


class MujocoFleet:
    """N simulated mecanum robots (:func:`formation.physics.mecanum_mjcf`) in MuJoCo.

    Attributes ``model`` and ``data`` are MuJoCo's.

    Parameters
    ----------
    geometry : MecanumGeometry
        Mecanum dimensions, m.
    n_robots : int
        Number of robots.
    initial_poses : array_like, shape (n_robots, 3), optional
        World ``x, y`` (m), ``theta`` (rad) of each robot.
    params : PhysicsParams, optional
        Physical parameters.
    settle : float
        Simulated time, s, to let the robots settle on their wheels before time is reset to 0.

    Raises
    ------
    PhysicsUnavailableError
        MuJoCo is not installed (``pip install 'formation[physics]'``).
    OptionError, StateError
        As :func:`formation.physics.mecanum_mjcf`, or ``settle`` is negative.

    Examples
    --------
    Two robots, the second turned by 90 degrees, both given the wheel speeds of 0.2 m/s
    forward for one second:

    >>> import numpy as np
    >>> from formation.kinematics import DEFAULT_GEOMETRY as robot
    >>> from formation.physics import MujocoFleet
    >>> fleet = MujocoFleet(robot, 2, [[0.0, 0.0, 0.0], [1.0, 0.0, np.pi / 2]])
    >>> fleet.time, fleet.timestep
    (0.0, 0.002)
    >>> wheels = robot.inverse([0.2, 0.0, 0.0])  # Eq. 4 / R: rad/s
    >>> wheels.tolist()
    [4.0, 4.0, 4.0, 4.0]
    >>> start = fleet.poses()
    >>> print(f"{fleet.step(1.0, [wheels, wheels]):.3f} s")
    1.000 s
    >>> moved = fleet.poses() - start
    >>> np.round(np.abs(moved[:, :2]), 3).tolist()  # each robot along its own heading
    [[0.196, 0.0], [0.0, 0.196]]
    >>> np.round(fleet.body_twists()[:, 0], 3).tolist()  # forward speed, m/s
    [0.2, 0.2]
    >>> np.round(fleet.wheel_speeds(), 2).tolist()  # measured, rad/s
    [[4.0, 4.0, 4.0, 4.0], [4.0, 4.0, 4.0, 4.0]]
    """

    def __init__(
        self, geometry: MecanumGeometry, n_robots=1, initial_poses=None, *, params=None, settle=0.2
    ) -> None:
        try:
            import mujoco
        except ImportError as exc:
            raise PhysicsUnavailableError(
                "formation.physics needs MuJoCo; install it with: pip install 'formation[physics]'"
            ) from exc
        settle = check_number("settle", settle, "s", strict=False)
        self._mj, self.n_robots = mujoco, n_robots
        self.params = params or PhysicsParams()
        self.model = mujoco.MjModel.from_xml_string(
            mecanum_mjcf(geometry, n_robots, initial_poses, params=self.params)
        )
        self.data = mujoco.MjData(self.model)

        def ids(kind, suffixes):
            names = [[f"r{n}{s}" for s in suffixes] for n in range(n_robots)]
            return np.vectorize(lambda name: mujoco.mj_name2id(self.model, kind, name))(names)

        wheels = [f"_w{i}" for i in range(1, 5)]
        self._body = ids(mujoco.mjtObj.mjOBJ_BODY, [""])[:, 0]
        self._wheel_dof = self.model.jnt_dofadr[ids(mujoco.mjtObj.mjOBJ_JOINT, wheels)]
        self._actuator = ids(mujoco.mjtObj.mjOBJ_ACTUATOR, wheels)
        self._vel = np.zeros(6)
        mujoco.mj_step(self.model, self.data, nstep=round(settle / self.timestep))
        mujoco.mj_forward(self.model, self.data)
        self.data.time = 0.0

    @property
    def time(self) -> float:
        """Simulated time since the end of settling, s."""
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        """Physics step, s."""
        return float(self.model.opt.timestep)

    def poses(self) -> np.ndarray:
        """World poses of the robots.

        Returns
        -------
        numpy.ndarray, shape (N, 3)
            ``x, y`` of each chassis origin (m) and its heading (rad).
        """
        w, x, y, z = self.data.xquat[self._body].T  # unit quaternions: the yaw angle
        theta = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y**2 + z**2))
        return np.column_stack([self.data.xpos[self._body, :2], theta])

    def body_twists(self) -> np.ndarray:
        """Body-frame twists of the chassis.

        ``mj_objectVelocity`` of the body frame (``mjOBJ_XBODY``; the inertial frame's axes may
        be permuted) in local orientation; a free joint's ``qvel`` mixes world and body frames.

        Returns
        -------
        numpy.ndarray, shape (N, 3)
            ``vx, vy`` (m/s) and ``wz`` (rad/s) of each chassis, in its body frame.
        """
        out = np.empty((self.n_robots, 3))
        for n, body in enumerate(self._body):
            self._mj.mj_objectVelocity(
                self.model, self.data, self._mj.mjtObj.mjOBJ_XBODY, int(body), self._vel, 1
            )
            out[n] = self._vel[[3, 4, 2]]
        return out

    def wheel_speeds(self) -> np.ndarray:
        """Measured wheel angular speeds.

        Returns
        -------
        numpy.ndarray, shape (N, 4)
            Wheel speeds, rad/s, wheels ordered 1..4 as in Eq. 4.
        """
        return self.data.qvel[self._wheel_dof].copy()

    def step(self, duration: float, wheel_speeds: np.ndarray | None = None) -> float:
        """Advance the simulation by whole physics steps, holding the wheel speed set-points.

        Parameters
        ----------
        duration : float
            Simulated time, s, rounded to whole physics steps.
        wheel_speeds : array_like, shape (N, 4), optional
            New set-points, rad/s (wheels 1..4 as in Eq. 4); None keeps the last ones.

        Returns
        -------
        float
            The simulated time after the step, s.

        Raises
        ------
        OptionError
            ``duration`` is negative, or the set-points have the wrong shape or are not finite.
        """
        duration = check_number("duration", duration, "s", strict=False)
        if wheel_speeds is not None:
            omega = np.asarray(wheel_speeds, dtype=float)
            if omega.shape != (self.n_robots, 4) or not np.all(np.isfinite(omega)):
                raise OptionError(
                    f"wheel speeds must be finite, in rad/s, with shape ({self.n_robots}, 4) "
                    f"(one row per robot, wheels 1..4), got shape {omega.shape}"
                )
            self.data.ctrl[self._actuator] = omega
        self._mj.mj_step(self.model, self.data, nstep=round(duration / self.timestep))
        return self.time


@dataclass(frozen=True)
class TwistTracking:
    """Commanded versus achieved body twist of one robot (``vx, vy`` m/s, ``wz`` rad/s).

    Parameters
    ----------
    commanded, achieved : numpy.ndarray, shape (3,)
        Body twist asked for, and averaged over the measurement window.
    wheels_commanded, wheels_measured : numpy.ndarray, shape (4,)
        Wheel speed set-points, and wheel speeds averaged over the window, rad/s.
    lever : float
        ``l1 + l2``, m: turns ``wz`` into a rim speed (Eq. 4) in :attr:`relative_error`.

    Examples
    --------
    >>> import numpy as np
    >>> from formation.physics.fleet import TwistTracking
    >>> tracking = TwistTracking(
    ...     commanded=np.array([0.2, 0.0, 0.5]),
    ...     achieved=np.array([0.198, 0.001, 0.49]),
    ...     wheels_commanded=np.zeros(4),
    ...     wheels_measured=np.zeros(4),
    ...     lever=0.35,
    ... )
    >>> print(f"{tracking.relative_error:.4f}")  # |(-0.002, 0.001, -0.0035)| / |(0.2, 0, 0.175)|
    0.0156
    """

    commanded: np.ndarray
    achieved: np.ndarray
    wheels_commanded: np.ndarray
    wheels_measured: np.ndarray
    lever: float

    @property
    def relative_error(self) -> float:
        """``|achieved - commanded| / |commanded|``, ``wz`` weighted by ``lever`` (rim speeds)."""
        w = np.array([1.0, 1.0, self.lever])
        error = np.linalg.norm((self.achieved - self.commanded) * w)
        return float(error / np.linalg.norm(self.commanded * w))


def track_twist(
    geometry: MecanumGeometry, twist, duration=1.5, *, measure_from=0.5, params=None
) -> TwistTracking:
    """Drive one robot with the Eq. 4 wheel speeds of a constant body twist and measure it.

    Parameters
    ----------
    geometry : MecanumGeometry
        Mecanum dimensions, m; its ``inverse`` (Eq. 4 / R) gives the wheel speeds.
    twist : array_like, shape (3,)
        Commanded body twist ``vx, vy`` (m/s), ``wz`` (rad/s).
    duration : float
        Simulated time, s, more than ``measure_from``.
    measure_from : float
        Start of the averaging window, s (skips the start-up transient).
    params : PhysicsParams, optional
        Physical parameters.

    Returns
    -------
    TwistTracking
        Commanded and achieved twists and wheel speeds.

    Examples
    --------
    A twist with all three components is tracked to within 0.5 % (rim speeds):

    >>> import numpy as np
    >>> from formation.kinematics import DEFAULT_GEOMETRY as robot
    >>> from formation.physics import PhysicsParams, track_twist
    >>> tracking = track_twist(robot, [0.2, 0.1, 0.3])  # vx, vy m/s, wz rad/s
    >>> np.round(tracking.wheels_commanded, 2).tolist()  # Eq. 4 / R, rad/s
    [-0.1, 8.1, 3.9, 4.1]
    >>> np.round(tracking.achieved, 3).tolist()
    [0.199, 0.1, 0.301]
    >>> tracking.relative_error < 0.005
    True

    Sideways, plain 45 degree rollers fall 1.8 % short (1.7 % from the roller geometry alone);
    the default roller tilt (:func:`formation.physics.geometric_roller_tilt`) restores the speed:

    >>> sideways = [0.0, 0.2, 0.0]
    >>> print(f"{track_twist(robot, sideways, 1.0).relative_error:.1%}")
    0.1%
    >>> raw = PhysicsParams(roller_tilt=0.0)
    >>> print(f"{track_twist(robot, sideways, 1.0, params=raw).relative_error:.1%}")
    1.8%
    """
    measure_from = check_number("measure_from", measure_from, "s", strict=False)
    duration = check_number("duration", duration, "s", minimum=measure_from)
    twist = np.asarray(twist, dtype=float)
    omega = geometry.inverse(twist)
    fleet = MujocoFleet(geometry, 1, params=params)
    fleet.step(measure_from, omega[None, :])
    samples = []
    for _ in range(max(1, round((duration - measure_from) / fleet.timestep))):
        fleet.step(fleet.timestep)
        samples.append(np.concatenate([fleet.body_twists()[0], fleet.wheel_speeds()[0]]))
    mean = np.mean(samples, axis=0)
    return TwistTracking(twist, mean[:3], omega, mean[3:], geometry.l1 + geometry.l2)

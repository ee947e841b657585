"""A running MuJoCo model of N mecanum robots, and open-loop twist tracking of one robot.

:class:`MujocoFleet` loads the model of :func:`formation.physics.mecanum_mjcf` and gives
robot-level access to it (poses, body twists, wheel speeds, wheel commands, stepping);
:func:`track_twist` drives one robot with the Eq. 4 wheel speeds of a constant twist and
measures the twist that emerges from the rollers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from formation.errors import OptionError, check_number
from formation.physics.model import Geometry, PhysicsParams, mecanum_mjcf, require_mujoco

__all__ = ["MujocoFleet", "TwistTracking", "track_twist"]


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

    Raises
    ------
    PhysicsUnavailableError
        If MuJoCo is not installed.
    OptionError, StateError
        As :func:`formation.physics.mecanum_mjcf`, or if ``settle`` is negative.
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
        settle = check_number("settle", settle, "s", minimum=0.0, strict=False)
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
        """Simulated time.

        Returns
        -------
        float
            Time since the end of settling, s.
        """
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        """Physics step.

        Returns
        -------
        float
            The MuJoCo time step, s.
        """
        return float(self.model.opt.timestep)

    def poses(self) -> np.ndarray:
        """World poses of the robots.

        Returns
        -------
        numpy.ndarray, shape (N, 3)
            ``x, y`` of each chassis origin (m) and its heading (rad).
        """
        xy = self.data.xpos[self._body, :2]
        q = self.data.xquat[self._body]  # w, x, y, z
        theta = np.arctan2(
            2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), 1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2)
        )
        return np.column_stack([xy, theta])

    def body_twists(self) -> np.ndarray:
        """Body-frame twists of the chassis.

        Uses ``mj_objectVelocity`` on the body's own frame (``mjOBJ_XBODY``, not the inertial
        frame ``mjOBJ_BODY``, whose axes MuJoCo may permute) with local orientation; a free
        joint's ``qvel`` would mix a world-frame linear part with a body-frame angular part.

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
            out[n] = self._vel[3], self._vel[4], self._vel[2]
        return out

    def wheel_speeds(self) -> np.ndarray:
        """Measured wheel angular speeds.

        Returns
        -------
        numpy.ndarray, shape (N, 4)
            Wheel speeds, rad/s, wheels ordered 1..4 as in Eq. 4.
        """
        return self.data.qvel[self._wheel_dof].copy()

    def command_wheels(self, omega: np.ndarray) -> None:
        """Set the wheel speed set-points, held until the next command.

        Parameters
        ----------
        omega : array_like, shape (N, 4)
            Wheel speeds, rad/s, wheels ordered 1..4 as in Eq. 4.

        Returns
        -------
        None

        Raises
        ------
        OptionError
            If the shape is wrong or a value is not finite.
        """
        omega = np.asarray(omega, dtype=float)
        if omega.shape != (self.n_robots, 4) or not np.all(np.isfinite(omega)):
            raise OptionError(
                f"wheel speeds must be finite, in rad/s, with shape ({self.n_robots}, 4) (one row "
                f"per robot, wheels 1..4), got shape {omega.shape}"
            )
        self.data.ctrl[self._actuator] = omega

    def step(self, duration: float) -> None:
        """Advance the simulation, holding the wheel commands.

        Parameters
        ----------
        duration : float
            Simulated time, s, rounded to whole physics steps (at least one).

        Returns
        -------
        None

        Raises
        ------
        OptionError
            If ``duration`` is negative or not a number.
        """
        duration = check_number("duration", duration, "s", minimum=0.0, strict=False)
        n_steps = max(1, round(duration / self.timestep))
        self._mj.mj_step(self.model, self.data, nstep=n_steps)


@dataclass(frozen=True)
class TwistTracking:
    """Commanded versus achieved body twist of one robot (``vx, vy`` m/s, ``wz`` rad/s).

    Parameters
    ----------
    commanded : numpy.ndarray, shape (3,)
        Body twist asked for.
    achieved : numpy.ndarray, shape (3,)
        Body twist averaged over the measurement window.
    wheels_commanded : numpy.ndarray, shape (4,)
        Wheel speed set-points, rad/s.
    wheels_measured : numpy.ndarray, shape (4,)
        Wheel speeds averaged over the window, rad/s.
    lever : float
        ``l1 + l2``, m: converts ``wz`` to a rim speed for the error norm.
    """

    commanded: np.ndarray  # (3,) body twist asked for
    achieved: np.ndarray  # (3,) body twist averaged over the measurement window
    wheels_commanded: np.ndarray  # (4,) rad/s
    wheels_measured: np.ndarray  # (4,) rad/s, averaged over the window
    lever: float  # l1 + l2, m: converts wz to a rim speed for the error norm

    @property
    def relative_error(self) -> float:
        """``|achieved - commanded| / |commanded|`` with ``wz`` weighted by ``l1 + l2``.

        The weighting puts every component in m/s of wheel rim speed (Eq. 4).

        Returns
        -------
        float
            The relative error, unitless.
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
    geometry : formation.MecanumGeometry
        Mecanum dimensions (m); its ``inverse`` (Eq. 4 / R) gives the wheel speeds.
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

    Raises
    ------
    OptionError
        If the twist is not three finite numbers, or not ``0 <= measure_from < duration``.
    """
    duration = check_number("duration", duration, "s")
    measure_from = check_number("measure_from", measure_from, "s", strict=False)
    if measure_from >= duration:
        raise OptionError(
            f"measure_from ({measure_from:g} s) must be less than duration ({duration:g} s); "
            "shorten measure_from or lengthen duration"
        )
    twist = np.asarray(twist, dtype=float)
    if twist.shape != (3,) or not np.all(np.isfinite(twist)):
        raise OptionError(
            f"twist must be three finite numbers vx, vy (m/s), wz (rad/s), got {twist!r}"
        )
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

"""MuJoCo stand-in for the paper's CoppeliaSim experiment: mecanum robots with passive rollers.

The paper (Sec. 4) runs its control law on CoppeliaSim's omnidirectional platform. This package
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

The package has three modules, each re-exported here:

- :mod:`formation.physics.model`: :class:`PhysicsParams`, the roller geometry
  (:func:`geometric_roller_tilt`, :func:`roller_profile`, :func:`roller_frames`,
  :func:`wheel_envelope`) and the MJCF text (:func:`mecanum_mjcf`); no MuJoCo needed;
- :mod:`formation.physics.fleet`: :class:`MujocoFleet`, a running model of N robots, and
  open-loop twist tracking (:func:`track_twist`, :class:`TwistTracking`);
- :mod:`formation.physics.experiments`: sampled closed loops (:func:`run_closed_loop`,
  :class:`ClosedLoopLog`) and scenario runs (``formation.simulate(..., engine="mujoco")``).

MuJoCo is an optional dependency (``pip install 'formation[physics]'``); it is imported lazily
so ``import formation.physics`` works without it and :func:`require_mujoco` says what to install
(:class:`formation.errors.PhysicsUnavailableError` otherwise).
"""

from formation.errors import PhysicsUnavailableError
from formation.physics.experiments import ClosedLoopLog, run_closed_loop
from formation.physics.fleet import MujocoFleet, TwistTracking, track_twist
from formation.physics.model import (
    INSTALL_HINT,
    MIN_ROLLERS_PER_WHEEL,
    ROLLER_AXIS_SIGN,
    WHEEL_SIGNS,
    Geometry,
    PhysicsParams,
    default_geometry,
    geometric_roller_tilt,
    mecanum_mjcf,
    require_mujoco,
    roller_frames,
    roller_profile,
    wheel_envelope,
)

__all__ = [
    "INSTALL_HINT",
    "MIN_ROLLERS_PER_WHEEL",
    "ROLLER_AXIS_SIGN",
    "WHEEL_SIGNS",
    "ClosedLoopLog",
    "Geometry",
    "MujocoFleet",
    "PhysicsParams",
    "PhysicsUnavailableError",
    "TwistTracking",
    "default_geometry",
    "geometric_roller_tilt",
    "mecanum_mjcf",
    "require_mujoco",
    "roller_frames",
    "roller_profile",
    "run_closed_loop",
    "track_twist",
    "wheel_envelope",
]

"""MuJoCo stand-in for the paper's CoppeliaSim experiment (Sec. 4): mecanum robots whose wheels
carry free rollers, so the holonomic motion of Eq. 1-5 emerges from contact physics; the same
for omni-wheel robots (rollers at 90 degrees), differential drives (two wheels and a ball
caster) and mixed teams of them (the paper's next step).

- :mod:`formation.physics.model`: :class:`PhysicsParams`, roller geometry and the MJCF text
  of each family and of a mixed team (no MuJoCo needed);
- :mod:`formation.physics.fleet`: :class:`MujocoFleet`, a running model, and twist tracking;
- :mod:`formation.physics.experiments`: sampled closed loops (:func:`run_closed_loop`), which the
  mujoco engine (``formation.simulate(..., engine="mujoco")``) uses.

MuJoCo is optional (``pip install 'formation[physics]'``) and imported only by
:class:`MujocoFleet`, which raises :class:`formation.errors.PhysicsUnavailableError` without it.
"""

from formation.physics.experiments import ClosedLoopLog, run_closed_loop
from formation.physics.fleet import MujocoFleet, TwistTracking, track_twist, twist_lever
from formation.physics.model import (
    DiffDriveLayout,
    PhysicsParams,
    diff_drive_layout,
    diff_drive_mjcf,
    fleet_mjcf,
    geometric_roller_tilt,
    mecanum_mjcf,
    omni_mjcf,
    wheel_envelope,
)

__all__ = [
    "ClosedLoopLog",
    "DiffDriveLayout",
    "MujocoFleet",
    "PhysicsParams",
    "TwistTracking",
    "diff_drive_layout",
    "diff_drive_mjcf",
    "fleet_mjcf",
    "geometric_roller_tilt",
    "mecanum_mjcf",
    "omni_mjcf",
    "run_closed_loop",
    "track_twist",
    "twist_lever",
    "wheel_envelope",
]

"""MuJoCo stand-in for the paper's CoppeliaSim experiment (Sec. 4): mecanum robots whose wheels
carry free rollers, so the holonomic motion of Eq. 1-5 emerges from contact physics.

- :mod:`formation.physics.model`: :class:`PhysicsParams`, roller geometry and the MJCF text
  (no MuJoCo needed);
- :mod:`formation.physics.fleet`: :class:`MujocoFleet`, a running model, and twist tracking;
- :mod:`formation.physics.experiments`: sampled closed loops (:func:`run_closed_loop`), which the
  mujoco engine (``formation.simulate(..., engine="mujoco")``) uses.

MuJoCo is optional (``pip install 'formation[physics]'``) and imported only by
:class:`MujocoFleet`, which raises :class:`formation.errors.PhysicsUnavailableError` without it.
"""

from formation.physics.experiments import run_closed_loop
from formation.physics.fleet import MujocoFleet, track_twist
from formation.physics.model import (
    PhysicsParams,
    geometric_roller_tilt,
    mecanum_mjcf,
    wheel_envelope,
)

__all__ = [
    "MujocoFleet",
    "PhysicsParams",
    "geometric_roller_tilt",
    "mecanum_mjcf",
    "run_closed_loop",
    "track_twist",
    "wheel_envelope",
]

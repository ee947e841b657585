"""formation: verified formation control with area constraints for four-wheel mecanum robots.

Reproduces and corrects "Formation Control with Area Constraints for Omnidirectional Mobile
Robots". Every formula comes from the sympy derivations in ``derivations/`` through the
generated code in ``formation._generated``; nothing here imports sympy.

The public layer, from the bottom up: :class:`Formation` (the graph), :class:`MecanumGeometry`
(the robots), :class:`Law` (which control law), :class:`LoopSpec` (plant, timing, actuators,
faults), :func:`simulate` (an engine runs them) returning a :class:`Trajectory`, whose
metrics live in :mod:`formation.metrics`; studies of many runs in :mod:`formation.studies`.
"""

from formation import design, metrics
from formation.analysis import Equilibrium, equilibrium, stability
from formation.engines import simulate
from formation.errors import (
    EquilibriumError,
    FormationError,
    GraphError,
    OptionError,
    SafetyDistanceError,
    SimulationError,
    StateError,
    UnknownNameError,
    UnsupportedError,
)
from formation.geometry import edge_lengths, min_pair_distance, signed_areas
from formation.graph import Formation
from formation.kinematics import DEFAULT_GEOMETRY, MecanumGeometry
from formation.law import ATTRACTIONS, LAWS, Law, control, potential
from formation.loop import LoopSpec
from formation.trajectory import Trajectory

__all__ = [
    "ATTRACTIONS",
    "DEFAULT_GEOMETRY",
    "LAWS",
    "Equilibrium",
    "EquilibriumError",
    "Formation",
    "FormationError",
    "GraphError",
    "Law",
    "LoopSpec",
    "MecanumGeometry",
    "OptionError",
    "SafetyDistanceError",
    "SimulationError",
    "StateError",
    "Trajectory",
    "UnknownNameError",
    "UnsupportedError",
    "control",
    "design",
    "edge_lengths",
    "equilibrium",
    "metrics",
    "min_pair_distance",
    "potential",
    "signed_areas",
    "simulate",
    "stability",
]
__version__ = "0.1.0"

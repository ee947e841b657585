"""formation: verified formation control with area constraints for four-wheel mecanum robots.

Reproduces and corrects "Formation Control with Area Constraints for Omnidirectional Mobile
Robots". Every formula comes from the sympy derivations in ``derivations/`` through the
generated code in ``formation._generated``; nothing here imports sympy.
"""

from formation import design, plots
from formation.errors import (
    FormationError,
    SafetyDistanceError,
    StateError,
    UnknownNameError,
)
from formation.graph import Formation
from formation.kinematics import MecanumGeometry
from formation.law import LAWS, control, edge_lengths, potential, signed_areas

__all__ = [
    "LAWS",
    "Formation",
    "FormationError",
    "MecanumGeometry",
    "SafetyDistanceError",
    "StateError",
    "UnknownNameError",
    "control",
    "design",
    "plots",
    "edge_lengths",
    "potential",
    "signed_areas",
]
__version__ = "0.1.0"

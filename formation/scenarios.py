"""Named experiments as data: the paper's two rhombus experiments and their designed variants.

The paper gives no initial positions; the ones below are fixed and documented. Robots are
labelled 1-4 as in the paper's figures. The desired rhombus is two equilateral triangles sharing
the 1-3 diagonal, with robot 2 above and robot 4 below it, so both triplets (1, 2, 3) and
(1, 3, 4) are clockwise: S* < 0, as the paper's S* = -0.43301.

Mecanum geometry (the paper does not state it): wheel radius 0.05 m, lateral half-track
l1 = 0.15 m, longitudinal half-wheelbase l2 = 0.20 m, the size of CoppeliaSim's default
omnidirectional platform (a KUKA youBot-like base).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from formation import design, geometry
from formation.errors import check_choice
from formation.graph import Formation
from formation.kinematics import DEFAULT_GEOMETRY, MecanumGeometry
from formation.loop import LoopSpec

__all__ = [
    "RHOMBUS_EDGES",
    "RHOMBUS_TRIPLETS",
    "SCENARIOS",
    "Scenario",
    "get_scenario",
    "rhombus_shape",
]
RHOMBUS_EDGES = ((0, 1), (1, 2), (2, 3), (3, 0), (0, 2))
RHOMBUS_TRIPLETS = ((0, 1, 2), (0, 2, 3))


def rhombus_shape(side: float) -> np.ndarray:
    """The desired rhombus: robot 1 at the origin, 3 at (side, 0), 2 above, 4 below.

    Parameters
    ----------
    side : float
        Side (and 1-3 diagonal) length, m.

    Returns
    -------
    ndarray (4, 2)
        Positions, m.
    """
    h = np.sqrt(3.0) / 2.0 * side
    return np.array([[0.0, 0.0], [side / 2, h], [side, 0.0], [side / 2, -h]])


@dataclass(frozen=True)
class Scenario:
    """One experiment: a formation, where the robots start, and how long to run.

    Attributes
    ----------
    name, description : str
    formation : Formation
    initial_poses : ndarray (N, 3)
        x (m), y (m), theta (rad) at t = 0.
    desired_shape : ndarray (N, 2)
        The shape the experiment aims at (m), any placement.
    geometry : MecanumGeometry
    t_final : float
        Default horizon, s.
    """

    name: str
    description: str
    formation: Formation
    initial_poses: np.ndarray
    desired_shape: np.ndarray
    geometry: MecanumGeometry = DEFAULT_GEOMETRY
    t_final: float = 30.0

    def spec(self, **changes) -> LoopSpec:
        """The loop spec of this scenario's robots (its geometry), with ``changes``.

        Parameters
        ----------
        **changes
            Fields of :class:`formation.LoopSpec`, e.g. ``control_period=0.05``.

        Returns
        -------
        LoopSpec
        """
        return LoopSpec(geometry=self.geometry, **changes)

    @property
    def desired_lengths(self) -> np.ndarray:
        """(E,) edge lengths of the desired shape, m."""
        return geometry.edge_lengths(self.formation, self.desired_shape)

    @property
    def desired_areas(self) -> np.ndarray:
        """(Tr,) signed areas of the desired shape, m^2."""
        return geometry.signed_areas(self.formation, self.desired_shape)


# Starts: a skewed quadrilateral with robot 2 above and 4 below the 1-3 line, every pair well
# outside delta. Experiment 2 uses the same start scaled by sqrt(10), like its target.
_START = np.array([[-0.2, 0.1], [0.9, 1.3], [1.6, -0.1], [0.4, -1.2]])


def _rhombus(name, text, k, s_star, delta, k_t, side) -> Scenario:
    f = Formation(4, RHOMBUS_EDGES, RHOMBUS_TRIPLETS, k=k, s_star=s_star, delta=delta, k_t=k_t)
    poses = np.column_stack([side * _START, np.zeros(4)])
    return Scenario(name, text, f, poses, rhombus_shape(side))


def _paper(number, k, s_star, delta, k_t, side, size, note) -> tuple[Scenario, Scenario]:
    """Experiment ``number`` as printed, and with k and S* designed for its ``size`` m rhombus."""
    name = f"paper-{number}"
    printed = (
        f"paper experiment {number} as printed: k={k}, S*={s_star}, delta={delta}, alpha=1, "
        f"K_T={k_t:g} ({size} m rhombus {note})"
    )
    designed = f"{name} with k and S* designed so the {size} m rhombus is an exact equilibrium"
    exact = design.design_from_shape(rhombus_shape(side), RHOMBUS_EDGES, RHOMBUS_TRIPLETS, delta)
    return (
        _rhombus(name, printed, k, s_star, delta, k_t, side),
        _rhombus(f"{name}-designed", designed, *exact, delta, k_t, side),
    )


_EXPERIMENTS = (  # the printed paper-1, paper-2, then their designed variants
    _paper(1, 0.85175781, -0.43301, 0.5, 5.0, 1.0, "1", "intended"),
    _paper(2, 8.5175781, -4.3301, 1.0, 1.5, np.sqrt(10.0), "sqrt(10)", "implied by S*"),
)
SCENARIOS: dict[str, Scenario] = {s.name: s for pair in zip(*_EXPERIMENTS) for s in pair}


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name``.

    Parameters
    ----------
    name : str
        One of :data:`SCENARIOS`.

    Returns
    -------
    Scenario

    Raises
    ------
    UnknownNameError
        Listing the known names.
    """
    check_choice("scenario", name, tuple(SCENARIOS))
    return SCENARIOS[name]

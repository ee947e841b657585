"""Equilibria of the control law without simulating, and the metrics read off them.

:func:`equilibrium` solves U(P) = 0 (Eq. 14) with a CasADi Newton rootfinder. U is invariant
under translation and rotation of the whole formation, so its zeros come in 3-parameter
families and the Jacobian is singular. The solver fixes that gauge with a bordered system:

    U(P) + G^T lam = 0,   g(P) = 0,

where g fixes the centroid and the rotation relative to the initial guess (sum of cross
products of the guess with P, both centred), G = dg/dP and lam (3 multipliers) is zero at the
solution because U is orthogonal to the rigid motions (centroid and angular momentum are
conserved by a gradient of an invariant potential).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from formation import law as law_mod
from formation.errors import StateError
from formation.graph import Formation

ROOT_TOL = 1e-13  # |U| at the returned equilibrium, m/s


class EquilibriumError(RuntimeError):
    """The rootfinder did not converge from the given guess."""


@dataclass(frozen=True)
class Equilibrium:
    """A zero of the control law.

    Attributes
    ----------
    positions : (N, 2) m, with the centroid and rotation of the guess
    edge_lengths : (E,) m
    signed_areas : (Tr,) m^2
    residual : float, max |U| at ``positions``, m/s
    """

    formation: Formation
    law: str
    potential: str
    positions: np.ndarray
    edge_lengths: np.ndarray
    signed_areas: np.ndarray
    residual: float


def equilibrium(
    formation: Formation, guess, law: str = "printed", potential: str = "quadratic"
) -> Equilibrium:
    """Solve U(P) = 0 from ``guess`` (N, 2), fixing translation and rotation to the guess's.

    Parameters
    ----------
    formation : Formation
    guess : array_like (N, 2)
        Initial positions, m; the end of a short simulation or the desired shape.
    law, potential : str
        As in :func:`formation.law.control`.

    Raises
    ------
    EquilibriumError
        Newton's method did not converge, or converged to a point with |U| > 1e-9 m/s.
    """
    guess = law_mod.check_positions(formation, guess)
    n = formation.n_robots
    centre = guess.mean(axis=0)
    ref = guess - centre
    p = ca.SX.sym("p", n, 2)
    lam = ca.SX.sym("lam", 3)
    u = law_mod.control(formation, p, law, potential)
    rel = p - ca.repmat(ca.DM(centre).T, n, 1)
    gauge = ca.vertcat(
        ca.sum1(rel).T / n,  # centroid stays at the guess's
        ca.sum1(ca.DM(ref[:, 0]) * rel[:, 1] - ca.DM(ref[:, 1]) * rel[:, 0]),  # no net rotation
    )
    flat_p = ca.vec(p)
    border = ca.jtimes(gauge, flat_p, lam, True)  # G^T lam
    residual = ca.vertcat(ca.vec(u) + border, gauge)
    unknowns = ca.vertcat(flat_p, lam)
    g = ca.Function("g", [unknowns], [residual])
    solver = ca.rootfinder(
        "equilibrium", "newton", g, {"abstol": ROOT_TOL, "max_iter": 200, "error_on_fail": True}
    )
    try:
        sol = np.array(solver(np.concatenate([guess.T.ravel(), np.zeros(3)]))).ravel()
    except RuntimeError as err:
        raise EquilibriumError(
            f"no equilibrium found from this guess ({law} law): Newton did "
            "not converge; start from the end of a short simulation "
            f"[{str(err).splitlines()[0][:100]}]"
        ) from None
    positions = sol[: 2 * n].reshape(2, n).T
    try:
        speed = float(np.abs(law_mod.control(formation, positions, law, potential)).max())
    except StateError as err:
        raise EquilibriumError(f"Newton left the admissible region: {err}") from None
    if speed > 1e-9:
        raise EquilibriumError(f"Newton stopped at |U| = {speed:.3g} m/s; not an equilibrium")
    return Equilibrium(
        formation,
        law,
        potential,
        positions,
        law_mod.edge_lengths(formation, positions),
        law_mod.signed_areas(formation, positions),
        speed,
    )

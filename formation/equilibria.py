"""Equilibria of many runs: invariants, symmetries, clusters, and a stability verdict for each.

A run of the law ends (if it converges) at a zero of U, up to the rigid motions that U ignores.
This module turns a batch of final positions into the list of *distinct* equilibria they reach:

1. :func:`invariants`: every final state as its edge lengths (m) and signed areas (m^2,
   :mod:`formation.geometry`), which do not change under translation and rotation;
2. :func:`cluster_invariants`: states whose invariants agree to :data:`CLUSTER_TOL` are one
   cluster;
3. each cluster's representative final position is re-solved with
   :func:`formation.analysis.equilibrium` (Newton, |U| < 1e-9 m/s), and clusters that land on the
   same equilibrium (:data:`MATCH_TOL`) are merged;
4. :func:`jacobian_eigenvalues` of dU/dP there (CasADi automatic differentiation of
   :meth:`formation.Law.control`) give the :func:`verdict`: "stable", "saddle", ...;
5. :func:`symmetry_group`: robot relabellings (optionally with the reflection y -> -y) that map
   the formation, and its parameters, to itself map equilibria to equilibria; equilibria related
   by one are one *symmetry class*.

:func:`census` does all of it and returns one :class:`CensusEntry` per equilibrium;
:func:`study_census` takes one grid setting of a :class:`formation.studies.StudyTable`, whose
final states are stored as invariants and rebuilt with :func:`positions_from_invariants`.
:func:`find_equilibria` runs Newton from many guesses instead of simulating: it also finds the
saddles that simulations never settle in.

Conventions: a :class:`Symmetry` with permutation ``pi`` and reflection ``R`` maps positions
``P`` to ``P'_i = R P_pi(i)``; invariant vectors are ``(..., E + Tr)``, edge lengths first, in
the order of ``formation.edges`` and ``formation.triplets``; Jacobians are ordered
x_1..x_N, y_1..y_N (the state order of :func:`formation.analysis.state_names`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from formation import geometry
from formation.analysis import ZERO_TOL, Equilibrium, equilibrium
from formation.errors import EquilibriumError, OptionError, StateError
from formation.graph import Formation
from formation.law import Law
from formation.metrics import SHAPE_TOL, classify_shapes

__all__ = [
    "CLUSTER_TOL",
    "COLLINEAR_TOL",
    "MATCH_TOL",
    "MAX_SYMMETRY_ROBOTS",
    "RIGID_MODES",
    "VERDICTS",
    "CensusEntry",
    "EquilibriumSearch",
    "Symmetry",
    "canonical_invariants",
    "census",
    "census_markdown",
    "cluster_invariants",
    "ends_in_image",
    "find_equilibria",
    "invariants",
    "jacobian_eigenvalues",
    "position_jacobian",
    "positions_from_invariants",
    "reflection",
    "split_invariants",
    "study_census",
    "symmetry_group",
    "table_invariants",
    "verdict",
]

#: Final states whose edge lengths (m) and signed areas (m^2) all agree to 1e-3 are one
#: cluster: converged runs sit well within this of their equilibrium, and distinct equilibria
#: of the paper's formations differ by centimetres. Clusters are re-solved and merged
#: afterwards, so a run still a few mm off only costs one more Newton solve.
CLUSTER_TOL = 1e-3
#: Re-solved equilibria (|U| < 1e-9 m/s) whose invariants agree to this are the same one, m.
MATCH_TOL = 1e-6
#: Signed areas below this (m^2) are rounding of a collinear triplet: they count as zero, of
#: neither sign, when an equilibrium's outcome is classified (Newton leaves ~1e-13 m^2).
COLLINEAR_TOL = 1e-9
#: Symmetry groups are enumerated over all N! relabellings: 8! = 40320 is the largest we try.
MAX_SYMMETRY_ROBOTS = 8
#: Zero eigenvalues of dU/dP at every equilibrium of a planar formation: two translations and
#: one rotation (U is invariant under rigid motions).
RIGID_MODES = 3
#: The possible results of :func:`verdict`, and "unresolved" for a cluster Newton could not
#: re-solve.
VERDICTS = ("stable", "saddle", "unstable", "degenerate", "unresolved")


# --- invariants ------------------------------------------------------------------------------


def invariants(formation: Formation, positions) -> np.ndarray:
    """Edge lengths and signed areas of positions: the coordinates of a shape.

    Parameters
    ----------
    formation : Formation
    positions : array_like (..., N, 2)
        Robot positions, m.

    Returns
    -------
    ndarray (..., E + Tr)
        Edge lengths (m) in the order of ``formation.edges``, then Eq. 17 signed areas (m^2)
        in the order of ``formation.triplets``.
    """
    return np.concatenate(
        [geometry.edge_lengths(formation, positions), geometry.signed_areas(formation, positions)],
        axis=-1,
    )


def split_invariants(formation: Formation, values) -> tuple[np.ndarray, np.ndarray]:
    """Split invariant vectors into edge lengths and signed areas.

    Parameters
    ----------
    formation : Formation
    values : array_like (..., E + Tr)
        From :func:`invariants`.

    Returns
    -------
    lengths : ndarray (..., E)
        m.
    areas : ndarray (..., Tr)
        m^2.

    Raises
    ------
    StateError
        The last dimension is not E + Tr.
    """
    v = np.asarray(values, dtype=float)
    e, t = len(formation.edges), len(formation.triplets)
    if v.shape[-1:] != (e + t,):
        raise StateError(
            f"invariants of this formation have {e} edge lengths and {t} signed areas "
            f"(last dimension {e + t}); got shape {v.shape}"
        )
    return v[..., :e], v[..., e:]


def table_invariants(table, mask=None) -> np.ndarray:
    """The final invariants of a study's rows (its ``edge_<i-j>`` and ``area_<i-j-k>`` columns).

    Parameters
    ----------
    table : formation.studies.StudyTable
    mask : ndarray of bool, optional
        Rows to take (default all), e.g. ``table.where(k_t=5.0)``.

    Returns
    -------
    ndarray (rows, E + Tr)
        As :func:`invariants`: edge lengths (m), then signed areas (m^2).
    """
    f = table.study.formation
    names = [f"edge_{e}" for e in f.edge_names()] + [f"area_{t}" for t in f.triplet_names()]
    rows = slice(None) if mask is None else np.asarray(mask, dtype=bool)
    return np.column_stack([np.asarray(table.columns[c], dtype=float)[rows] for c in names])


def positions_from_invariants(formation: Formation, values) -> np.ndarray:
    """Positions with the given edge lengths and signed areas (one placement of the shape).

    The first triplet's first robot is put at the origin and its second on the +x axis; every
    further robot is placed from a triplet that shares an edge with robots already placed: its
    distance along that edge from the two edge lengths, its distance off the edge from the
    signed area (which also fixes the side). Consistent invariants give the shape exactly.

    Parameters
    ----------
    formation : Formation
    values : array_like (..., E + Tr)
        Edge lengths (m) and signed areas (m^2), as :func:`invariants` returns them.

    Returns
    -------
    ndarray (..., N, 2)
        m.

    Raises
    ------
    OptionError
        The triplets do not chain through shared edges, so some robots' places are not fixed
        by the invariants.
    """
    lengths, areas = split_invariants(formation, values)
    lead = lengths.shape[:-1]
    p = np.full((*lead, formation.n_robots, 2), np.nan)
    edge = {frozenset(e): n for n, e in enumerate(formation.edges)}
    first = formation.triplets[0]
    p[..., first[0], :] = 0.0
    p[..., first[1], 0] = lengths[..., edge[frozenset(first[:2])]]
    p[..., first[1], 1] = 0.0
    placed = {first[0], first[1]}
    progress = True
    while progress and len(placed) < formation.n_robots:
        progress = False
        for t, tri in enumerate(formation.triplets):
            missing = [x for x in tri if x not in placed]
            if len(missing) != 1:
                continue
            shift = tri.index(missing[0]) - 2  # rotate the triplet so the new robot comes last
            u, v, w = tri[shift % 3], tri[(shift + 1) % 3], missing[0]
            side = p[..., v, :] - p[..., u, :]
            base = np.linalg.norm(side, axis=-1)
            along = side / base[..., None]
            normal = np.stack([-along[..., 1], along[..., 0]], axis=-1)
            l_uw = lengths[..., edge[frozenset((u, w))]]
            l_vw = lengths[..., edge[frozenset((v, w))]]
            x = (l_uw**2 - l_vw**2 + base**2) / (2 * base)
            y = 2 * areas[..., t] / base  # S(u, v, w) = base * y / 2, > 0 counter-clockwise
            p[..., w, :] = p[..., u, :] + x[..., None] * along + y[..., None] * normal
            placed.add(w)
            progress = True
    if len(placed) < formation.n_robots:
        lost = [formation.labels[i] for i in range(formation.n_robots) if i not in placed]
        raise OptionError(
            f"robots {', '.join(lost)} cannot be placed from edge lengths and signed areas: "
            "their triplets share no edge with the others; keep the final positions instead"
        )
    return p


# --- symmetries ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Symmetry:
    """A relabelling of the robots, optionally followed by the reflection y -> -y.

    It maps positions P to P'_i = R P_pi(i) (``pi`` = :attr:`permutation`, R = diag(1, -1) if
    :attr:`reflect`), and acts on invariants by :meth:`apply`. It is a symmetry of a formation
    when it is in :func:`symmetry_group`: then it maps equilibria to equilibria.

    Attributes
    ----------
    permutation : tuple of int
        pi: robot i of the image is robot ``permutation[i]`` of the original (0-based).
    reflect : bool
        Whether y -> -y follows (it flips the sign of every area).
    edge_map : tuple of int
        Edge n of the image is edge ``edge_map[n]`` of the original.
    triplet_map : tuple of int
        Triplet t of the image is triplet ``triplet_map[t]`` of the original ...
    triplet_sign : tuple of int
        ... with its signed area times this (+1 or -1: orientation kept or reversed by the
        relabelling, times -1 for the reflection).
    """

    permutation: tuple[int, ...]
    reflect: bool
    edge_map: tuple[int, ...]
    triplet_map: tuple[int, ...]
    triplet_sign: tuple[int, ...]

    @classmethod
    def build(cls, formation: Formation, permutation, reflect: bool = False) -> Symmetry:
        """The relabelling ``permutation`` (with the reflection if ``reflect``) of a formation.

        Parameters
        ----------
        formation : Formation
        permutation : sequence of int
            A permutation of 0..N-1 (see :attr:`permutation`).
        reflect : bool
            Follow the relabelling by y -> -y.

        Returns
        -------
        Symmetry

        Raises
        ------
        OptionError
            Not a permutation of the robots, or it maps an edge or triplet to a pair or
            triangle that is not one.
        """
        found = _relabelling(formation, permutation)
        if isinstance(found, str):
            raise OptionError(found)
        edge_map, triplet_map, sign = found
        flip = -1 if reflect else 1
        return cls(
            tuple(int(i) for i in permutation),
            bool(reflect),
            edge_map,
            triplet_map,
            tuple(flip * s for s in sign),
        )

    def apply(self, values) -> np.ndarray:
        """Invariants of the image: lengths and signed areas of P'_i = R P_pi(i).

        Parameters
        ----------
        values : array_like (..., E + Tr)
            Invariants of P (:func:`invariants`).

        Returns
        -------
        ndarray (..., E + Tr)
        """
        v = np.asarray(values, dtype=float)
        e = len(self.edge_map)
        lengths = v[..., :e][..., list(self.edge_map)]
        areas = v[..., e:][..., list(self.triplet_map)] * np.asarray(self.triplet_sign, float)
        return np.concatenate([lengths, areas], axis=-1)

    def apply_positions(self, positions) -> np.ndarray:
        """The image positions P'_i = R P_pi(i) (headings, if given, are kept).

        Parameters
        ----------
        positions : array_like (..., N, 2) or (..., N, 3)
            m (and rad).

        Returns
        -------
        ndarray, same shape
        """
        p = np.array(positions, dtype=float)[..., list(self.permutation), :]
        if self.reflect:
            p[..., 1] *= -1.0
        return p

    def label(self, formation: Formation) -> str:
        """The relabelling in cycle notation with robot labels, e.g. "(1 3), reflected".

        Parameters
        ----------
        formation : Formation

        Returns
        -------
        str
        """
        seen, cycles = set(), []
        for start in range(len(self.permutation)):
            if start in seen or self.permutation[start] == start:
                continue
            cycle, i = [], start
            while i not in seen:
                seen.add(i)
                cycle.append(formation.labels[i])
                i = self.permutation[i]
            cycles.append("(" + " ".join(cycle) + ")")
        text = "".join(cycles) or "identity"
        return f"{text}, reflected" if self.reflect else text


def _relabelling(formation: Formation, permutation):
    """(edge_map, triplet_map, orientation signs) of a relabelling, or a message why not."""
    n = formation.n_robots
    perm = tuple(int(i) for i in permutation)
    if sorted(perm) != list(range(n)):
        return f"permutation must reorder the robot indices 0..{n - 1}, got {tuple(permutation)}"
    edges = {frozenset(e): k for k, e in enumerate(formation.edges)}
    edge_map = []
    for i, j in formation.edges:
        k = edges.get(frozenset((perm[i], perm[j])))
        if k is None:
            return (
                f"relabelling {perm} maps edge {formation.labels[i]}-{formation.labels[j]} to "
                f"robots {formation.labels[perm[i]]} and {formation.labels[perm[j]]}, no edge"
            )
        edge_map.append(k)
    triplets = {frozenset(t): k for k, t in enumerate(formation.triplets)}
    triplet_map, sign = [], []
    for tri in formation.triplets:
        image = tuple(perm[x] for x in tri)
        k = triplets.get(frozenset(image))
        if k is None:
            names = "-".join(formation.labels[x] for x in tri)
            return f"relabelling {perm} maps triplet {names} to a triangle that is no triplet"
        other = formation.triplets[k]
        cyclic = image in (other, other[1:] + other[:1], other[2:] + other[:2])
        triplet_map.append(k)
        sign.append(1 if cyclic else -1)
    return tuple(edge_map), tuple(triplet_map), tuple(sign)


def _keeps_parameters(formation: Formation, s: Symmetry) -> bool:
    """Whether the potential is unchanged: k, alpha per edge; K_T and signed S* per triplet."""
    same = np.allclose
    if not (same(formation.k[list(s.edge_map)], formation.k, rtol=1e-12, atol=0)):
        return False
    if not same(formation.alpha[list(s.edge_map)], formation.alpha, rtol=1e-12, atol=0):
        return False
    k_t = formation.k_t
    if not same(k_t[list(s.triplet_map)], k_t, rtol=1e-12, atol=0):
        return False
    image = formation.s_star[list(s.triplet_map)] * np.asarray(s.triplet_sign, float)
    active = k_t > 0  # a triplet with K_T = 0 exerts no force: its S* does not matter
    return same(image[active], formation.s_star[active], rtol=1e-12, atol=1e-15)


def symmetry_group(
    formation: Formation, reflections: bool = True, parameters: bool = True
) -> tuple[Symmetry, ...]:
    """Every relabelling (and reflection) that maps the formation to itself.

    A permutation of the robots belongs if it maps every edge to an edge and every triplet to
    a triplet; with ``reflections`` each is also tried followed by y -> -y, which flips the
    sign of every area. With ``parameters`` it must also keep the potential: the same k and
    alpha on each edge and its image, the same K_T on each triplet and its image, and the image
    of S* (with the orientation and reflection signs) equal to S* wherever K_T > 0. Then it maps
    equilibria of either law (and of the proximity barrier) to equilibria.

    Parameters
    ----------
    formation : Formation
    reflections : bool
        Include the relabellings followed by the reflection.
    parameters : bool
        Require the parameters to be kept (otherwise: symmetries of the graph only).

    Returns
    -------
    tuple of Symmetry
        The identity first.

    Raises
    ------
    OptionError
        More than :data:`MAX_SYMMETRY_ROBOTS` robots (all N! permutations are tried).

    Examples
    --------
    >>> from formation.scenarios import get_scenario
    >>> f = get_scenario("paper-1").formation
    >>> len(symmetry_group(f)), len(symmetry_group(f.with_params(k_t=0.0)))
    (4, 8)
    """
    n = formation.n_robots
    if n > MAX_SYMMETRY_ROBOTS:
        raise OptionError(
            f"symmetry_group tries all {n}! relabellings of {n} robots; it is limited to "
            f"{MAX_SYMMETRY_ROBOTS} robots. Pass group=None (no symmetry classes) or an "
            "explicit list of Symmetry.build(...) instead"
        )
    out = []
    for perm in itertools.permutations(range(n)):
        if isinstance(_relabelling(formation, perm), str):
            continue
        for reflect in (False, True) if reflections else (False,):
            s = Symmetry.build(formation, perm, reflect)
            if not parameters or _keeps_parameters(formation, s):
                out.append(s)
    return tuple(out)


def reflection(formation: Formation) -> Symmetry:
    """The reflection y -> -y without relabelling (a symmetry only where K_T S* = 0).

    Parameters
    ----------
    formation : Formation

    Returns
    -------
    Symmetry
    """
    return Symmetry.build(formation, range(formation.n_robots), reflect=True)


def _images(values: np.ndarray, group) -> np.ndarray:
    """(G, ..., D) images of ``values`` under each symmetry (just ``values`` for no group)."""
    if not group:
        return np.asarray(values, dtype=float)[None]
    return np.stack([s.apply(values) for s in group])


def canonical_invariants(values, group, tol: float = CLUSTER_TOL) -> np.ndarray:
    """One representative of each state's symmetry orbit: the lexicographically smallest image.

    Components that differ by less than ``tol`` count as equal in the comparison, so copies
    of one shape that differ by noise below ``tol`` get the same representative (up to that
    noise).

    Parameters
    ----------
    values : array_like (..., E + Tr)
        Invariants (:func:`invariants`).
    group : sequence of Symmetry
        E.g. :func:`symmetry_group`.
    tol : float
        Tie tolerance, m (and m^2).

    Returns
    -------
    ndarray (..., E + Tr)
        Images of ``values``: equal for states related by a symmetry in ``group``.
    """
    v = np.asarray(values, dtype=float)
    images = _images(v, group)  # (G, ..., D)
    flat = images.reshape(len(images), -1, v.shape[-1])
    out = np.empty(flat.shape[1:])
    for row in range(flat.shape[1]):
        candidates = np.arange(len(flat))
        for d in range(flat.shape[2]):
            column = flat[candidates, row, d]
            candidates = candidates[column <= column.min() + tol]
            if len(candidates) == 1:
                break
        out[row] = flat[candidates[0], row]
    return out.reshape(v.shape)


def cluster_invariants(values, tol: float = CLUSTER_TOL, group=None) -> list[np.ndarray]:
    """Group states whose invariants agree (or agree after a symmetry of ``group``) to ``tol``.

    Greedy: the first unassigned state opens a cluster that takes every unassigned state
    within ``tol`` (max-abs over all invariants) of it or of one of its images.

    Parameters
    ----------
    values : array_like (B, E + Tr)
        Invariants (:func:`invariants`), all finite.
    tol : float
        m (and m^2).
    group : sequence of Symmetry, optional
        Treat images under these as the same state (e.g. :func:`symmetry_group`).

    Returns
    -------
    list of ndarray of int
        Row indices of each cluster, in order of first occurrence; each ascending.

    Raises
    ------
    StateError
        Non-finite invariants (a diverged run): leave those runs out.
    """
    v = np.asarray(values, dtype=float)
    if v.ndim != 2:
        raise StateError(f"cluster_invariants takes (B, E + Tr) invariants, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise StateError(
            "invariants are NaN or inf in rows "
            f"{np.nonzero(~np.all(np.isfinite(v), axis=1))[0][:10].tolist()}: leave diverged "
            "runs out (e.g. select converged ones)"
        )
    left = np.arange(len(v))
    groups = []
    while left.size:
        images = _images(v[left[0]], group)  # (G, D)
        near = np.any(np.abs(v[left][None] - images[:, None]).max(axis=2) < tol, axis=0)
        near[0] = True
        groups.append(left[near])
        left = left[~near]
    return groups


def ends_in_image(values, image_values, symmetry: Symmetry, tol: float = CLUSTER_TOL):
    """Whether each run from a transformed start ends in the transformed final state.

    For a symmetry of the law the flow commutes with it, so the run from the image of a start
    must end at the image of that run's end. With the reflection and K_T S* != 0, it need not.

    Parameters
    ----------
    values : array_like (B, E + Tr)
        Final invariants of the runs from the original starts.
    image_values : array_like (B, E + Tr)
        Final invariants of the runs from ``symmetry.apply_positions(starts)``, same order.
    symmetry : Symmetry
    tol : float
        m (and m^2).

    Returns
    -------
    ndarray (B,) of bool
        False also where either run is not finite.

    Raises
    ------
    StateError
        The two arrays differ in shape.
    """
    expected = symmetry.apply(values)
    got = np.asarray(image_values, dtype=float)
    if got.shape != expected.shape:
        raise StateError(
            f"image_values has shape {got.shape}; it must match values {expected.shape}"
        )
    with np.errstate(invalid="ignore"):
        return np.abs(got - expected).max(axis=-1) < tol


# --- linearisation ---------------------------------------------------------------------------


@lru_cache(maxsize=64)
def _jacobian_function(formation: Formation, law: Law) -> ca.Function:
    p = ca.SX.sym("P", formation.n_robots, 2)
    u = law.control(formation, p)
    return ca.Function("dU_dP", [p], [ca.jacobian(ca.vec(u), ca.vec(p))])


def position_jacobian(formation: Formation, positions, law: Law | str | None = None):
    """dU/dP of the law at ``positions``, by CasADi automatic differentiation.

    Parameters
    ----------
    formation : Formation
    positions : array_like (N, 2)
        m.
    law : Law, str or None
        The control law (default :class:`formation.Law`), barrier included if it has one.

    Returns
    -------
    ndarray (2N, 2N)
        1/s; rows and columns ordered x_1..x_N, y_1..y_N.
    """
    law = Law.coerce(law)
    p = np.asarray(positions, dtype=float)
    if p.shape != (formation.n_robots, 2):
        raise StateError(f"positions must have shape ({formation.n_robots}, 2), got {p.shape}")
    return np.array(_jacobian_function(formation, law)(p))


def jacobian_eigenvalues(formation: Formation, positions, law: Law | str | None = None):
    """Real parts of the eigenvalues of dU/dP, ascending.

    Both laws are gradient flows (dU/dP = -Hessian of their potential), so the eigenvalues are
    real up to rounding: negative = a decaying mode, positive = an unstable one, zero = a rigid
    motion (or a degenerate direction).

    Parameters
    ----------
    formation : Formation
    positions : array_like (N, 2)
        An equilibrium, m.
    law : Law, str or None

    Returns
    -------
    ndarray (2N,)
        1/s.
    """
    return np.sort(np.linalg.eigvals(position_jacobian(formation, positions, law)).real)


def verdict(eigenvalues, rigid_modes: int = RIGID_MODES, zero_tol: float = ZERO_TOL) -> str:
    """Local stability of an equilibrium from the eigenvalues of its linearisation.

    Parameters
    ----------
    eigenvalues : array_like
        Real parts of the eigenvalues of dU/dP (:func:`jacobian_eigenvalues`), 1/s.
    rigid_modes : int
        Zero eigenvalues every equilibrium has (:data:`RIGID_MODES`: two translations and a
        rotation in the plane).
    zero_tol : float
        |lambda| below this is zero, 1/s (:data:`formation.analysis.ZERO_TOL`).

    Returns
    -------
    str
        "saddle": some eigenvalues positive, some negative (unstable; it separates basins);
        "unstable": every non-zero eigenvalue positive; "stable": none positive and only the
        rigid zero modes (a strict local minimum of the potential, asymptotically stable up to
        rigid motions); "degenerate": none positive but more zero modes than the rigid ones
        (the linearisation cannot decide).
    """
    lam = np.asarray(eigenvalues, dtype=float)
    positive = int(np.sum(lam > zero_tol))
    negative = int(np.sum(lam < -zero_tol))
    zero = lam.size - positive - negative
    if positive:
        return "saddle" if negative else "unstable"
    return "stable" if zero <= rigid_modes else "degenerate"


# --- census ----------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CensusEntry:
    """One distinct equilibrium and the states that reach it.

    Attributes
    ----------
    formation : Formation
        The formation (with the parameters) the equilibrium belongs to.
    positions : ndarray (N, 2)
        The equilibrium (m): Newton's solution, or the representative final state where Newton
        failed (``equilibrium`` None).
    equilibrium : Equilibrium or None
        :func:`formation.analysis.equilibrium` from the representative final state.
    count : int
        States (runs or guesses) in it.
    share : float
        ``count`` over all states given, 0..1.
    outcome : str
        :func:`formation.metrics.classify_shapes` against the reference: "desired",
        "mirrored" or "other" (areas below :data:`COLLINEAR_TOL` count as zero).
    symmetry_class : int
        Equilibria related by a symmetry of the formation share this number (0 = the class of
        the most frequent equilibrium).
    verdict : str
        :func:`verdict` of ``eigenvalues``, or "unresolved".
    eigenvalues : ndarray (2N,)
        Real parts of the eigenvalues of dU/dP, ascending, 1/s (empty if unresolved).
    members : ndarray of int
        Indices of the states in it.
    """

    formation: Formation
    positions: np.ndarray
    equilibrium: Equilibrium | None
    count: int
    share: float
    outcome: str
    symmetry_class: int
    verdict: str
    eigenvalues: np.ndarray
    members: np.ndarray

    @property
    def invariants(self) -> np.ndarray:
        """(E + Tr,) edge lengths (m) and signed areas (m^2) of :attr:`positions`."""
        return invariants(self.formation, self.positions)

    @property
    def class_label(self) -> str:
        """The symmetry class as a letter: "A" for class 0, ... (a number beyond "Z")."""
        k = self.symmetry_class
        return chr(ord("A") + k) if k < 26 else str(k + 1)

    @property
    def residual(self) -> float:
        """max |U| at :attr:`positions`, m/s (NaN if unresolved)."""
        return np.nan if self.equilibrium is None else self.equilibrium.residual

    @property
    def unstable_modes(self) -> int:
        """Number of eigenvalues > ZERO_TOL (directions in which it is left)."""
        return int(np.sum(self.eigenvalues > ZERO_TOL))

    @property
    def zero_modes(self) -> int:
        """Number of eigenvalues with |lambda| < ZERO_TOL (the rigid motions, if non-degenerate)."""
        return int(np.sum(np.abs(self.eigenvalues) < ZERO_TOL))

    @property
    def largest_rate(self) -> float:
        """The largest non-zero eigenvalue, 1/s: > 0 for a saddle (NaN if none)."""
        moving = self.eigenvalues[np.abs(self.eigenvalues) > ZERO_TOL]
        return float(moving.max()) if moving.size else np.nan


@dataclass(frozen=True)
class EquilibriumSearch:
    """Newton from many guesses (:func:`find_equilibria`).

    Attributes
    ----------
    entries : tuple of CensusEntry
        Distinct equilibria found, most often found first; ``share`` is over all guesses.
    guesses : int
        Guesses tried.
    failed : int
        Guesses from which Newton did not converge.
    """

    entries: tuple[CensusEntry, ...]
    guesses: int
    failed: int

    @property
    def classes(self) -> int:
        """Number of symmetry classes among the entries."""
        return len({e.symmetry_class for e in self.entries})


def _group(formation: Formation, group):
    if isinstance(group, str):
        if group != "auto":
            raise OptionError(
                f"group must be 'auto', None or a sequence of Symmetry, got {group!r}"
            )
        return symmetry_group(formation) if formation.n_robots <= MAX_SYMMETRY_ROBOTS else ()
    return tuple(group or ())


def _entries(formation, law, found, total, reference, group, shape_tol) -> list[CensusEntry]:
    """CensusEntry per (positions, Equilibrium | None, members), sorted, with classes."""
    found = sorted(found, key=lambda item: (-len(item[2]), item[2][0]))
    values = np.array([invariants(formation, item[0]) for item in found])
    classes = np.empty(len(found), dtype=int)
    for k, members in enumerate(cluster_invariants(values, CLUSTER_TOL, group)):
        classes[members] = k
    lengths, areas = split_invariants(formation, values)
    areas = np.where(np.abs(areas) < COLLINEAR_TOL, 0.0, areas)  # collinear: neither sign
    outcomes = classify_shapes(lengths, areas, reference, shape_tol)
    out = []
    for k, (p, eq, members) in enumerate(found):
        if eq is None:
            eigs, word = np.empty(0), "unresolved"
        else:
            eigs = jacobian_eigenvalues(formation, p, law)
            word = verdict(eigs)
        out.append(
            CensusEntry(
                formation=formation,
                positions=p,
                equilibrium=eq,
                count=len(members),
                share=len(members) / total,
                outcome=str(outcomes[k]),
                symmetry_class=int(classes[k]),
                verdict=word,
                eigenvalues=eigs,
                members=np.sort(members),
            )
        )
    return out


def _merge_solved(formation, solved) -> list:
    """Merge (positions, Equilibrium, members) items whose equilibria coincide (MATCH_TOL)."""
    if not solved:
        return []
    values = np.array([invariants(formation, item[0]) for item in solved])
    merged = []
    for g in cluster_invariants(values, MATCH_TOL):
        p, eq, _ = solved[g[0]]
        merged.append((p, eq, np.concatenate([solved[i][2] for i in g])))
    return merged


def census(
    formation: Formation,
    law,
    positions,
    reference,
    *,
    tol: float = CLUSTER_TOL,
    shape_tol: float = SHAPE_TOL,
    group="auto",
) -> list[CensusEntry]:
    """The distinct equilibria a batch of final states reaches, verified and classified.

    Final states are clustered by their invariants (``tol``); each cluster's first state is
    re-solved with :func:`formation.analysis.equilibrium`; clusters that re-solve to the same
    equilibrium are merged; each equilibrium gets the eigenvalues of dU/dP, a :func:`verdict`,
    its outcome against ``reference`` and a symmetry class.

    Parameters
    ----------
    formation : Formation
    law : Law, str or None
        The law the runs used (its barrier included).
    positions : array_like (B, N, 2)
        Final positions, m, e.g. ``trajectory.final_positions[trajectory.converged]``; only
        converged runs are meaningful (a run still moving is no equilibrium).
    reference : Equilibrium or object with ``edge_lengths`` and ``signed_areas``
        The desired equilibrium, for the outcome of each entry.
    tol : float
        Clustering tolerance, m (:data:`CLUSTER_TOL`).
    shape_tol : float
        Edge tolerance of the outcome (:data:`formation.metrics.SHAPE_TOL`), m.
    group : "auto", None or sequence of Symmetry
        Symmetries for the classes: "auto" is :func:`symmetry_group` (no classes beyond
        :data:`MAX_SYMMETRY_ROBOTS` robots), None none.

    Returns
    -------
    list of CensusEntry
        Most frequent first; shares sum to 1.

    Raises
    ------
    StateError
        Positions of the wrong shape or not finite (a diverged run).

    Examples
    --------
    >>> from formation.scenarios import get_scenario
    >>> from formation.analysis import equilibrium
    >>> s = get_scenario("paper-1")
    >>> ref = equilibrium(s.formation, s.desired_shape)
    >>> [(e.outcome, e.count, e.verdict) for e in census(s.formation, None, [ref.positions], ref)]
    [('desired', 1, 'stable')]
    """
    law = Law.coerce(law)
    p = np.asarray(positions, dtype=float)
    if p.ndim != 3 or p.shape[1:] != (formation.n_robots, 2):
        raise StateError(
            f"census takes final positions (B, {formation.n_robots}, 2), got shape {p.shape}"
        )
    if len(p) == 0:
        return []
    solved, unresolved = [], []
    for members in cluster_invariants(invariants(formation, p), tol):
        guess = p[members[0]]
        try:
            eq = equilibrium(formation, guess, law)
        except EquilibriumError:
            unresolved.append((guess, None, members))
            continue
        solved.append((eq.positions, eq, members))
    found = _merge_solved(formation, solved) + unresolved
    return _entries(formation, law, found, len(p), reference, _group(formation, group), shape_tol)


def study_census(table, *, tol: float = CLUSTER_TOL, group="auto", **setting):
    """:func:`census` of the converged runs of one grid setting of a study.

    The table stores final invariants, not positions; they are rebuilt with
    :func:`positions_from_invariants`. The law, formation and reference equilibrium are the
    setting's (:meth:`formation.studies.Study.setup`).

    Parameters
    ----------
    table : formation.studies.StudyTable
    tol : float
        Clustering tolerance, m.
    group : "auto", None or sequence of Symmetry
        As in :func:`census`.
    **setting
        The grid setting, e.g. ``k_t=5.0`` (none for a study without a grid).

    Returns
    -------
    list of CensusEntry
        Shares are over the converged runs of the setting; ``members`` index those runs'
        ``run`` numbers (start indices).
    """
    study = table.study
    f, law, _ = study.setup(setting)
    mask = table.where(**setting) & np.asarray(table.columns["converged"], dtype=bool)
    reference = equilibrium(f, study.desired_shape, law)
    states = positions_from_invariants(f, table_invariants(table, mask))
    entries = census(f, law, states, reference, tol=tol, shape_tol=study.tol, group=group)
    runs = np.asarray(table.columns["run"])[mask]
    return [_with_members(e, runs[e.members]) for e in entries]


def _with_members(entry: CensusEntry, members) -> CensusEntry:
    fields = {k: getattr(entry, k) for k in entry.__dataclass_fields__}
    fields["members"] = np.sort(np.asarray(members))
    return CensusEntry(**fields)


def find_equilibria(
    formation: Formation,
    guesses,
    law=None,
    reference=None,
    *,
    shape_tol: float = SHAPE_TOL,
    group="auto",
) -> EquilibriumSearch:
    """Newton (:func:`formation.analysis.equilibrium`) from every guess; distinct zeros of U.

    Unlike a simulation, Newton converges to any zero of U, stable or not, so this lists the
    saddles between the basins too.

    Parameters
    ----------
    formation : Formation
    guesses : array_like (G, N, 2)
        Starting positions, m (e.g. :meth:`formation.studies.Study.start_states`).
    law : Law, str or None
    reference : Equilibrium, optional
        The desired equilibrium, for each entry's outcome (default: solved from the first
        entry found, so every entry's outcome is relative to the most common one).
    shape_tol : float
        Edge tolerance of the outcome, m.
    group : "auto", None or sequence of Symmetry
        As in :func:`census`.

    Returns
    -------
    EquilibriumSearch
    """
    law = Law.coerce(law)
    g = np.asarray(guesses, dtype=float)
    if g.ndim != 3 or g.shape[1:] != (formation.n_robots, 2):
        raise StateError(
            f"guesses must have shape (G, {formation.n_robots}, 2), got shape {g.shape}"
        )
    solved, failed = [], 0
    for k, guess in enumerate(g):
        try:
            eq = equilibrium(formation, guess, law)
        except EquilibriumError:
            failed += 1
            continue
        solved.append((eq.positions, eq, np.array([k])))
    found = _merge_solved(formation, solved)
    if not found:
        return EquilibriumSearch((), len(g), failed)
    if reference is None:
        reference = max(found, key=lambda item: len(item[2]))[1]
    entries = _entries(
        formation, law, found, len(g), reference, _group(formation, group), shape_tol
    )
    return EquilibriumSearch(tuple(entries), len(g), failed)


def census_markdown(entries, count_label: str = "runs", by_class: bool = False) -> str:
    """A Markdown table of census entries: class, outcome, count, invariants, residual, verdict.

    Parameters
    ----------
    entries : sequence of CensusEntry
        Of one formation (its edge and triplet names head the columns).
    count_label : str
        Header of the count column ("runs", "guesses").
    by_class : bool
        One row per symmetry class (its most frequent member's invariants and verdict, the
        number of equilibria in the class, their outcomes, total count and share) instead of
        one per entry.

    Returns
    -------
    str
    """
    entries = list(entries)
    if not entries:
        return "(no equilibria)"
    formation = entries[0].formation
    head = (
        ["class"]
        + (["equilibria"] if by_class else [])
        + ["outcome", count_label, "share"]
        + [f"{e} (m)" for e in formation.edge_names()]
        + [f"S {t} (m^2)" for t in formation.triplet_names()]
        + ["max abs U (m/s)", "largest non-zero eigenvalue (1/s)", "verdict"]
    )
    if by_class:
        classes = sorted({e.symmetry_class for e in entries})
        rows = [[e for e in entries if e.symmetry_class == c] for c in classes]
    else:
        rows = [[e] for e in entries]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for members in rows:
        e = members[0]
        count = sum(m.count for m in members)
        share = sum(m.share for m in members)
        residual = max(m.residual for m in members)
        cells = (
            [e.class_label]
            + ([str(len(members))] if by_class else [])
            + [", ".join(dict.fromkeys(m.outcome for m in members)), str(count)]
            + [f"{100 * share:.1f} %"]
            + [f"{x:.4f}" for x in e.invariants]
            + [f"{residual:.1e}", f"{e.largest_rate:.3f}", _verdict_text(e)]
        )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _verdict_text(e: CensusEntry) -> str:
    if e.verdict in ("saddle", "unstable"):
        return f"{e.verdict} ({e.unstable_modes} unstable)"
    if e.verdict == "degenerate":
        return f"degenerate ({e.zero_modes} zero modes)"
    return e.verdict

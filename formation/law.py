"""The control law (paper Eq. 14-16) and the potentials (Eq. 8-12) assembled over a formation.

One source serves numpy and CasADi: the generated kernels are evaluated on gathered edge and
triangle coordinates, and the per-robot sums are scattered back with ``bincount`` (numpy) or a
sparse selection product (CasADi). Laws, by name:

``"printed"``
    Eq. 14-16 exactly as printed: U_i = sum_j Eq. 15 + sum_(j,k) Eq. 16.
``"gradient"``
    U_i = -dV/dP_i of the total potential Eq. 12, which counts every edge twice and every
    triangle three times, with dS/dP_i = J (P_j - P_k) / 2: U = 2 U_N + 3/2 U_T.

Both are gradient flows: the printed law descends :func:`potential` with ``law="printed"``
(sum of edge tensions plus sum of K_T (S - S*)^2), the exact law descends Eq. 12.

Extension (not in the paper): ``avoid_radius=R_s`` adds the proximity barrier of
``derivations/proximity.py`` between every pair of robots that is *not* an edge and is closer
than R_s, to both :func:`control` and :func:`potential`. It is weighted like an edge term
(``EDGE_WEIGHT[law]``: once for the printed law, twice for Eq. 12, where it sits in V_i and
V_j), so each law stays the exact gradient flow of its potential.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np
from scipy.spatial import cKDTree

from formation import native
from formation._generated import potentials as gen
from formation._generated import proximity as prox
from formation._mathns import CASADI, NUMPY, is_casadi
from formation.errors import SafetyDistanceError, StateError, check_choice
from formation.graph import Formation

LAWS = ("printed", "gradient")
POTENTIALS = ("quadratic", "linear")
BACKENDS = ("auto", "native", "numpy")

_EDGE_FORCE = {"quadratic": gen.edge_force_quadratic, "linear": gen.edge_force_linear}
_EDGE_TENSION = {"quadratic": gen.edge_tension_quadratic, "linear": gen.edge_tension_linear}


def check_positions(formation: Formation, positions) -> np.ndarray:
    """Validate robot positions: shape (..., N, 2), finite, every edge longer than delta.

    Leading dimensions are a batch of independent formations (e.g. Monte Carlo runs).

    Raises
    ------
    StateError
        Wrong shape or non-finite values.
    SafetyDistanceError
        A pair of neighbours is at or inside the safety distance, where Eq. 8 is undefined.
    """
    p = np.asarray(positions, dtype=float)
    if p.shape[-2:] != (formation.n_robots, 2):
        raise StateError(
            f"positions must have shape ({formation.n_robots}, 2) (x, y in m per "
            f"robot), or (..., {formation.n_robots}, 2) for a batch; got {p.shape}"
        )
    where = ""
    if not np.all(np.isfinite(p)):
        bad_at = np.argwhere(~np.isfinite(p))[0]
        where = f" (batch item {tuple(int(v) for v in bad_at[:-2])})" if p.ndim > 2 else ""
        bad = sorted({formation.labels[k] for k in np.nonzero(~np.isfinite(p))[-2]})
        raise StateError(f"positions of robots {', '.join(bad)} are NaN or inf{where}")
    i, j = formation.edge_index
    d = p[..., i, :] - p[..., j, :]
    lengths = np.hypot(d[..., 0], d[..., 1])
    if np.any(lengths <= formation.delta):
        flat = np.argmin(np.where(lengths <= formation.delta, lengths, np.inf))
        at = np.unravel_index(flat, lengths.shape)
        e = int(at[-1])
        if p.ndim > 2:
            where = f" in batch item {tuple(int(v) for v in at[:-1])}"
        raise SafetyDistanceError(
            f"robots {formation.labels[i[e]]} and {formation.labels[j[e]]} are "
            f"{lengths[at]:.4g} m apart{where}, at or inside the safety distance delta = "
            f"{formation.delta:g} m where Eq. 8 is undefined; start them further apart"
        )
    return p


def non_neighbour_pairs(formation: Formation) -> tuple[np.ndarray, np.ndarray]:
    """Arrays (i, j), i < j, of every pair of robots that is not an edge (0-based)."""
    edges = {frozenset(e) for e in formation.edges}
    pairs = [
        (a, b)
        for a in range(formation.n_robots)
        for b in range(a + 1, formation.n_robots)
        if frozenset((a, b)) not in edges
    ]
    arr = np.asarray(pairs, dtype=int).reshape(-1, 2)
    return arr[:, 0], arr[:, 1]


def _avoid_settings(formation: Formation, radius, gain, width) -> tuple[float, float, float]:
    """Validated (R_s, alpha_p, k_p) of the proximity barrier; k_p defaults to the median k."""
    width = float(np.median(formation.k)) if width is None else width
    radius, gain, width = (float(v) for v in (radius, gain, width))
    if not (np.isfinite(radius) and radius > formation.delta):
        raise ValueError(
            f"avoid_radius must be a sensing radius > delta = {formation.delta:g} m, got {radius!r}"
        )
    for name, value in (("avoid_gain", gain), ("avoid_width", width)):
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive number, got {value!r}")
    return radius, gain, width


def check_pair_distances(formation: Formation, positions) -> None:
    """Raise SafetyDistanceError if a non-neighbour pair is at or inside delta.

    Only needed with the proximity barrier, which (like Eq. 8 on edges) is undefined there.
    """
    p = np.asarray(positions, dtype=float)
    a, b = non_neighbour_pairs(formation)
    if a.size == 0:
        return
    d = np.linalg.norm(p[..., a, :] - p[..., b, :], axis=-1)
    if np.any(d <= formation.delta):
        at = np.unravel_index(int(np.argmin(d)), d.shape)
        e = int(at[-1])
        where = f" in batch item {tuple(int(v) for v in at[:-1])}" if p.ndim > 2 else ""
        raise SafetyDistanceError(
            f"robots {formation.labels[a[e]]} and {formation.labels[b[e]]} (not neighbours) "
            f"are {d[at]:.4g} m apart{where}, at or inside delta = {formation.delta:g} m where "
            "the proximity barrier is undefined; start them further apart"
        )


def _proximity_terms(formation, m, x, y, gather, kernel, settings):
    """Kernel outputs on every non-neighbour pair, zeroed for pairs at or beyond R_s."""
    a, b = non_neighbour_pairs(formation)
    if a.size == 0:  # complete graph: every pair is an edge
        return a, b, None
    radius, gain, width = settings
    dx = gather(x, a) - gather(x, b)
    dy = gather(y, a) - gather(y, b)
    if m is CASADI:
        inside = ca.sqrt(dx**2 + dy**2) < radius
        out = kernel(m, dx, dy, width, formation.delta, gain, radius)
        outs = out if isinstance(out, tuple) else (out,)
        masked = tuple(ca.if_else(inside, v, 0.0) for v in outs)
    else:
        inside = np.hypot(dx, dy) < radius
        with np.errstate(all="ignore"):  # pairs beyond R_s or at r = 0 are masked out below
            out = kernel(m, dx, dy, width, formation.delta, gain, radius)
        outs = out if isinstance(out, tuple) else (out,)
        masked = tuple(np.where(inside, v, 0.0) for v in outs)
    return a, b, masked if isinstance(out, tuple) else masked[0]


_DENSE_SCATTER_UP_TO = 64  # robots; batched scatter by one-hot product up to this size


@lru_cache(maxsize=256)
def _one_hot(index_bytes: bytes, n: int) -> np.ndarray:
    index = np.frombuffer(index_bytes, dtype=np.intp)
    out = np.zeros((len(index), n))
    out[np.arange(len(index)), index] = 1.0
    out.setflags(write=False)
    return out


@lru_cache(maxsize=256)
def _selection(index_bytes: bytes, n: int) -> ca.DM:
    """Sparse (n, E) 0/1 matrix that sums E values into the n robots of ``index``."""
    index = np.frombuffer(index_bytes, dtype=np.intp).tolist()
    return ca.DM(ca.Sparsity.triplet(n, len(index), index, list(range(len(index)))), 1.0)


def _namespace(positions):
    """(m, x, y, as_param, scatter) for numpy (N, 2) arrays or CasADi (N, 2) matrices."""
    if is_casadi(positions):
        x, y = positions[:, 0], positions[:, 1]

        def scatter(index, values, n):
            return ca.mtimes(_selection(np.ascontiguousarray(index).tobytes(), n), values)

        def gather(v, index):
            return v[[int(t) for t in index]]

        return CASADI, x, y, ca.DM, gather, scatter

    def scatter(index, values, n):
        """Sum ``values`` (..., E) into robots (..., n).

        One bincount for a single formation; for a batch of small formations a product with
        the (E, n) one-hot matrix of ``index``; for a batch of large ones a flat bincount.
        """
        if values.ndim == 1:
            return np.bincount(index, weights=values, minlength=n)
        if n <= _DENSE_SCATTER_UP_TO:
            return values @ _one_hot(index.tobytes(), n)
        lead = values.shape[:-1]
        count = int(np.prod(lead))
        flat = (np.arange(count)[:, None] * n + index[None, :]).ravel()
        return np.bincount(flat, weights=values.ravel(), minlength=count * n).reshape(*lead, n)

    def gather(v, index):
        return v[..., index]

    return NUMPY, positions[..., 0], positions[..., 1], np.asarray, gather, scatter


def _use_native(backend: str, with_barrier: bool) -> bool:
    """Whether numpy input goes to the compiled kernels, which have no proximity barrier."""
    if backend == "native" and with_barrier:
        raise ValueError(
            "the compiled kernels have no proximity barrier; use backend='numpy' or 'auto' "
            "with avoid_radius"
        )
    return backend == "native" or (backend == "auto" and not with_barrier and native.available())


def control(
    formation: Formation,
    positions,
    law: str = "printed",
    potential: str = "quadratic",
    validate: bool = True,
    avoid_radius: float | None = None,
    avoid_gain: float = 1.0,
    avoid_width: float | None = None,
    backend: str = "auto",
):
    """Eq. 14: the commanded world velocity P_dot_i of every robot.

    Parameters
    ----------
    formation : Formation
    positions : array_like (N, 2) or (..., N, 2), or CasADi (N, 2)
        Robot positions x, y in m; numpy leading dimensions are a batch.
    law : {"printed", "gradient"}
        Eq. 14-16 as printed, or the exact -dV/dP_i of Eq. 12 (see module doc).
    potential : {"quadratic", "linear"}
        Attraction 1/2 |l|^2 (Eq. 8 as printed) or |l| (the form Eq. 13 solves).
    validate : bool
        Check numpy positions with :func:`check_positions` (default). Integrators that probe
        trial states pass False and get NaN or huge values there instead of an exception.
    avoid_radius : float or None
        Sensing radius R_s (> delta), m. If given, add the proximity barrier (extension, see
        ``derivations/proximity.py``) between every non-neighbour pair closer than R_s.
        None (default): the paper's law, barrier on edges only.
    avoid_gain : float
        Barrier gain alpha_p (> 0) of the proximity term.
    avoid_width : float or None
        Barrier width k_p (> 0), m; default the median edge parameter k of the formation.
    backend : {"auto", "native", "numpy"}
        For numpy input: the compiled kernels of :mod:`formation.native` ("native"), the
        generated numpy kernels ("numpy"), or native when it is available and the proximity
        barrier is off ("auto", default). Both give the same values to rounding (tested).
        Ignored for CasADi input.

    Returns
    -------
    ndarray (..., N, 2) or CasADi (N, 2)
        Velocities in m/s. Numpy inputs are validated with :func:`check_positions` (and, with
        the proximity barrier, :func:`check_pair_distances`).
    """
    check_choice("law", law, LAWS)
    check_choice("potential", potential, POTENTIALS)
    check_choice("backend", backend, BACKENDS)
    avoid = None
    if avoid_radius is not None:
        avoid = _avoid_settings(formation, avoid_radius, avoid_gain, avoid_width)
    if not is_casadi(positions):
        positions = check_positions(formation, positions) if validate else positions
        if validate and avoid is not None:
            check_pair_distances(formation, positions)
        if _use_native(backend, avoid is not None):
            return native.control(formation, positions, law, potential)
    m, x, y, param, gather, scatter = _namespace(positions)
    n = formation.n_robots
    i, j = formation.edge_index
    fx, fy = _EDGE_FORCE[potential](
        m,
        gather(x, i) - gather(x, j),
        gather(y, i) - gather(y, j),
        param(formation.k),
        formation.delta,
        param(formation.alpha),
    )
    w_edge, w_tri = gen.EDGE_WEIGHT[law], gen.TRIPLET_WEIGHT[law]
    ux = w_edge * (scatter(i, fx, n) - scatter(j, fx, n))
    uy = w_edge * (scatter(i, fy, n) - scatter(j, fy, n))
    a, b, c = formation.triplet_index
    forces = gen.eq16_triplet_forces(
        m,
        gather(x, a),
        gather(y, a),
        gather(x, b),
        gather(y, b),
        gather(x, c),
        gather(y, c),
        param(formation.k_t),
        param(formation.s_star),
    )
    for vertex, fxv, fyv in zip((a, b, c), forces[0::2], forces[1::2]):
        ux = ux + w_tri * scatter(vertex, fxv, n)
        uy = uy + w_tri * scatter(vertex, fyv, n)
    if avoid is not None:
        pa, pb, (px, py) = _proximity_terms(formation, m, x, y, gather, prox.proximity_force, avoid)
        if pa.size:
            ux = ux + w_edge * (scatter(pa, px, n) - scatter(pb, px, n))
            uy = uy + w_edge * (scatter(pa, py, n) - scatter(pb, py, n))
    if m is CASADI:
        return ca.horzcat(ux, uy)
    return np.stack([ux, uy], axis=-1)


def control_function(
    formation: Formation,
    law: str = "printed",
    potential: str = "quadratic",
    backend: str = "auto",
    **avoid,
):
    """``positions -> velocities`` of :func:`control` for integrators: options checked once.

    The callable skips the position checks (like ``validate=False``; states outside the domain
    give NaN or huge values, without warnings) and, with the compiled kernels, the per-call
    argument conversion. ``avoid`` takes ``avoid_radius``, ``avoid_gain`` and ``avoid_width``
    as in :func:`control`.
    """
    check_choice("law", law, LAWS)
    check_choice("potential", potential, POTENTIALS)
    check_choice("backend", backend, BACKENDS)
    unknown = set(avoid) - {"avoid_radius", "avoid_gain", "avoid_width"}
    if unknown:
        raise TypeError(f"unknown options {sorted(unknown)} of formation.law.control")
    if _use_native(backend, avoid.get("avoid_radius") is not None):
        return native.bind(formation, law, potential)

    def evaluate(positions):
        with np.errstate(all="ignore"):  # trial states of an integrator may leave the domain
            return control(formation, positions, law, potential, False, backend="numpy", **avoid)

    return evaluate


@lru_cache(maxsize=256)
def _vmin(k: tuple, delta: float, potential: str) -> np.ndarray:
    from formation.design import vmin  # design imports law's siblings only; no cycle at import

    return np.atleast_1d(vmin(np.array(k), delta, potential))


def potential(
    formation: Formation,
    positions,
    law: str = "gradient",
    potential: str = "quadratic",
    avoid_radius: float | None = None,
    avoid_gain: float = 1.0,
    avoid_width: float | None = None,
):
    """The scalar that ``control(..., law)`` descends: Eq. 12 for ``law="gradient"``.

    For ``law="printed"`` it is sum_edges alpha (phi - V_min) + sum_triangles K_T (S - S*)^2,
    the function whose negative gradient is Eq. 14-16 as printed. Numpy (N, 2) gives a float,
    a batch (..., N, 2) an array (...); CasADi input gives a CasADi scalar. ``avoid_radius``,
    ``avoid_gain`` and ``avoid_width`` add the proximity barrier exactly as in :func:`control`
    (EDGE_WEIGHT[law] x the sum of psi over non-neighbour pairs closer than R_s).
    """
    check_choice("law", law, LAWS)
    check_choice("potential", potential, POTENTIALS)
    avoid = None
    if avoid_radius is not None:
        avoid = _avoid_settings(formation, avoid_radius, avoid_gain, avoid_width)
    if not is_casadi(positions):
        positions = check_positions(formation, positions)
        if avoid is not None:
            check_pair_distances(formation, positions)
    m, x, y, param, gather, _ = _namespace(positions)
    i, j = formation.edge_index
    edge = _EDGE_TENSION[potential](
        m,
        gather(x, i) - gather(x, j),
        gather(y, i) - gather(y, j),
        param(formation.k),
        formation.delta,
        param(formation.alpha),
        param(_vmin(tuple(formation.k), formation.delta, potential)),
    )
    a, b, c = formation.triplet_index
    tri = gen.triplet_tension(
        m,
        gather(x, a),
        gather(y, a),
        gather(x, b),
        gather(y, b),
        gather(x, c),
        gather(y, c),
        param(formation.k_t),
        param(formation.s_star),
    )
    w_edge = gen.EDGE_WEIGHT[law]
    w_tri = gen.EQ16_OVER_TENSION_GRADIENT * gen.TRIPLET_WEIGHT[law]
    pairs = None
    if avoid is not None:
        _, _, pairs = _proximity_terms(formation, m, x, y, gather, prox.proximity_tension, avoid)
    if m is CASADI:
        total = w_edge * ca.sum1(edge) + w_tri * ca.sum1(tri)
        return total if pairs is None else total + w_edge * ca.sum1(pairs)
    total = w_edge * np.sum(edge, axis=-1) + w_tri * np.sum(tri, axis=-1)
    if pairs is not None:
        total = total + w_edge * np.sum(pairs, axis=-1)
    return float(total) if np.ndim(total) == 0 else total


def signed_areas(formation: Formation, positions):
    """Eq. 17 signed area of every triplet, m^2 (> 0 counter-clockwise). Numpy (..., N, 2)."""
    p = np.asarray(positions, dtype=float)
    a, b, c = formation.triplet_index
    return gen.eq17_signed_area(
        NUMPY, p[..., a, 0], p[..., a, 1], p[..., b, 0], p[..., b, 1], p[..., c, 0], p[..., c, 1]
    )


def edge_lengths(formation: Formation, positions) -> np.ndarray:
    """|P_i - P_j| of every edge, m. Accepts (..., N, 2)."""
    p = np.asarray(positions, dtype=float)
    i, j = formation.edge_index
    return np.linalg.norm(p[..., i, :] - p[..., j, :], axis=-1)


DENSE_PAIRS_UP_TO = 64  # robots; beyond this the all-pairs minimum uses a k-d tree


def min_pair_distance(positions):
    """Smallest distance over *all* pairs of robots (neighbours or not), and that pair.

    Parameters
    ----------
    positions : array_like (N, 2) or (..., N, 2)

    Returns
    -------
    distance : float, or ndarray (...) for a batch, m
    pair : (i, j) 0-based with i < j, or ndarray (..., 2) for a batch
    """
    p = np.asarray(positions, dtype=float)
    n = p.shape[-2]
    if n > DENSE_PAIRS_UP_TO:  # N^2/2 pairs would not fit: nearest neighbours by k-d tree
        flat = p.reshape(-1, n, 2)
        best, pair = np.empty(len(flat)), np.empty((len(flat), 2), dtype=int)
        for b, q in enumerate(flat):
            dist, nearest = cKDTree(q).query(q, k=2)
            i = int(np.argmin(dist[:, 1]))
            best[b], pair[b] = dist[i, 1], sorted((i, int(nearest[i, 1])))
        best, pair = best.reshape(p.shape[:-2]), pair.reshape(*p.shape[:-2], 2)
    else:
        ia, ib = np.triu_indices(n, 1)
        d = p[..., ia, :] - p[..., ib, :]
        dist = np.hypot(d[..., 0], d[..., 1])
        k = np.argmin(dist, axis=-1)
        best = np.take_along_axis(dist, k[..., None], axis=-1)[..., 0]
        pair = np.stack([ia[k], ib[k]], axis=-1)
    if p.ndim == 2:
        return float(best), (int(pair[0]), int(pair[1]))
    return best, pair

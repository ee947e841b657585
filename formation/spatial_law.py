"""The control law and its potential on a :class:`~formation.spatial.Formation3D`.

:func:`formation.control` and :func:`formation.potential` (:class:`formation.Law`) send a
Formation3D here. Per robot i, with the generated kernels of ``formation/_generated/volumes.py``:

    U_i = EDGE_WEIGHT_3D[law] sum_j f_ij + VOLUME_WEIGHT[law] sum_(tetrahedra of i) g_i,

f_ij = -alpha phi'(|l_ij|) l_ij / |l_ij| the 3D edge force, g_i = -K_V (V - V*) d(det)/dP_i the
Eq. 16 pattern on a tetrahedron (derivations/volumes.py). ``"gradient"`` is the exact -dV/dP_i of
Eq. 12 in 3D (edges counted twice, tetrahedra four times: weights 2 and 2/3); ``"printed"``
applies the pattern once per edge and tetrahedron (weights 1 and 1), the gradient flow of
sum_edges alpha (phi - V_min) + sum_tetrahedra 3 K_V (V - V*)^2. Both laws are gradient flows;
:func:`potential` returns the function each descends.

One source serves numpy ((N, 3) or a batch (..., N, 3)) and CasADi ((N, 3) SX/MX/DM).
:func:`function` binds the law for integrators: the compiled 3D kernels of
:mod:`formation.native` (the same sympy expressions in C) when they are available, else these
numpy kernels.
"""

from __future__ import annotations

import weakref

import casadi as ca
import numpy as np

from formation import native, spatial
from formation._generated import volumes as gen
from formation._mathns import CASADI, NUMPY, is_casadi
from formation.design import vmin_of
from formation.errors import SafetyDistanceError, StateError, check_choice
from formation.geometry import non_neighbour_pairs
from formation.spatial import Formation3D, check_positions

__all__ = ["BACKENDS", "check_pair_distances", "control", "function", "potential"]

#: Kernels of :func:`function`: "auto" takes the compiled ones when they are available.
BACKENDS = ("auto", "native", "numpy")

_EDGE_FORCE = {"quadratic": gen.edge_force_3d_quadratic, "linear": gen.edge_force_3d_linear}
_EDGE_TENSION = {"quadratic": gen.edge_tension_3d_quadratic, "linear": gen.edge_tension_3d_linear}


#: Robots up to which a numpy batch is scattered by a dense product (a sparse one above).
_DENSE_SCATTER_UP_TO = 64


def _incidence(formation: Formation3D, name: str, barrier: bool = False):
    """The (N, T) matrix that sums the T terms of :func:`_stacked` into the robots, as
    (scipy CSR, dense ndarray for small N or None, CasADi DM).

    Columns: the E edges (+w_edge on i, -w_edge on j), the tetrahedra's four corners
    (w_vol, corner-major: column E + c T_4 + t is corner c of tetrahedron t), then with
    ``barrier`` the non-neighbour pairs (a, b) (+w_edge on a, -w_edge on b). Cached on the
    formation.
    """
    cache = _CACHE.setdefault(formation, {})
    key = (name, barrier)
    if key not in cache:
        w_edge, w_vol = gen.EDGE_WEIGHT_3D[name], gen.VOLUME_WEIGHT[name]
        i, j = formation.edge_index
        corners = np.concatenate(formation.tetrahedron_index)
        blocks = [(i, j, w_edge), (corners, None, w_vol)]
        if barrier:
            blocks.append((*_pairs(formation), w_edge))
        rows, cols, vals, width = [], [], [], 0
        for plus, minus, weight in blocks:
            at = width + np.arange(len(plus))
            rows.append(plus), cols.append(at), vals.append(np.full(len(plus), weight))
            if minus is not None:
                rows.append(minus), cols.append(at), vals.append(np.full(len(plus), -weight))
            width += len(plus)
        rows, cols, vals = (np.concatenate(v) for v in (rows, cols, vals))
        shape = (formation.n_robots, width)
        from scipy.sparse import csr_matrix  # here: scipy costs the command line's start

        matrix = csr_matrix((vals, (rows, cols)), shape=shape)
        dense = matrix.toarray() if formation.n_robots <= _DENSE_SCATTER_UP_TO else None
        casadi = ca.DM.triplet(rows.tolist(), cols.tolist(), vals.tolist(), *shape)
        cache[key] = (matrix, dense, casadi)
    return cache[key]


def _pairs(formation: Formation3D) -> tuple[np.ndarray, np.ndarray]:
    """The non-neighbour pairs (a, b) of the proximity barrier, cached on the formation."""
    cache = _CACHE.setdefault(formation, {})
    if "pairs" not in cache:
        cache["pairs"] = non_neighbour_pairs(formation)
    return cache["pairs"]


def _gather_index(formation: Formation3D, barrier: bool) -> np.ndarray:
    """Robots i, j of the edges, the tetrahedra's corners, and the pairs' a, b: one gather."""
    cache = _CACHE.setdefault(formation, {})
    key = ("gather", barrier)
    if key not in cache:
        parts = [*formation.edge_index, *formation.tetrahedron_index]
        cache[key] = np.concatenate(parts + (list(_pairs(formation)) if barrier else []))
    return cache[key]


_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _stacked(m, blocks):
    """The per-axis term blocks side by side in the column order of :func:`_incidence`.

    ``blocks``: sequences of 3 per-axis arrays (..., T_b) (the edge kernel's outputs, the
    tetrahedron kernel's corners (fx_i, fy_i, fz_i), (fx_j, ...), ..., the barrier's). Returns
    numpy (T, M, 3) with M the batch size (one copy, the layout the product wants), or
    CasADi (T, 3).
    """
    if m is CASADI:
        return ca.horzcat(*(ca.vertcat(*(b[a] for b in blocks)) for a in range(3)))
    sizes = [np.shape(b[0])[-1] for b in blocks]
    lead = np.shape(blocks[0][0])[:-1]
    count = int(np.prod(lead))
    out = np.empty((sum(sizes), count, 3))
    start = 0
    for block, size in zip(blocks, sizes):
        for axis in range(3):
            out[start : start + size, :, axis] = np.reshape(block[axis], (count, size)).T
        start += size
    return out


def _scatter(incidence, terms, m, lead):
    """Velocities (*lead, N, 3) numpy or (N, 3) CasADi: ``terms`` of :func:`_stacked` summed
    into the robots by the :func:`_incidence` matrix, one product."""
    matrix, dense, casadi = incidence
    if m is CASADI:
        return ca.mtimes(casadi, terms)
    flat = terms.reshape(terms.shape[0], -1)  # (T, 3 M)
    out = (matrix if dense is None else dense) @ flat  # (N, 3 M)
    out = out.reshape(out.shape[0], -1, 3)
    return np.ascontiguousarray(np.swapaxes(out, 0, 1)).reshape(*lead, out.shape[0], 3)


def _terms(formation: Formation3D, positions, kernels, edge_extra, barrier=None):
    """The generated kernels on gathered coordinates: (m, edge, volume, barrier outputs).

    ``kernels``: (edge, volume, proximity) kernels; ``barrier``: (R_s, alpha_p, k_p) or None
    (then the barrier outputs are None). Barrier outputs are zeroed for pairs at or beyond R_s.
    """
    edge_kernel, volume_kernel, proximity_kernel = kernels
    i, j = formation.edge_index
    n_edges, n_tets = len(i), len(formation.tetrahedron_index[0])
    on = barrier is not None
    if is_casadi(positions):
        m, param = CASADI, ca.DM
        axes = [positions[:, a] for a in range(3)]
        diffs = [v[i.tolist()] - v[j.tolist()] for v in axes]
        corners = [v[t.tolist()] for t in formation.tetrahedron_index for v in axes]
        if on:
            a, b = (v.tolist() for v in _pairs(formation))
            pair_diffs = [v[a] - v[b] for v in axes]
    else:
        m, param = NUMPY, np.asarray
        axes_first = np.ascontiguousarray(np.swapaxes(positions, -1, -2))  # (..., 3, N)
        gathered = np.take(axes_first, _gather_index(formation, on), axis=-1)
        both = gathered[..., : 2 * n_edges]
        diffs = list(np.moveaxis(both[..., :n_edges] - both[..., n_edges:], -2, 0))
        start = 2 * n_edges
        corners = [
            gathered[..., a, start + c * n_tets : start + (c + 1) * n_tets]
            for c in range(4)
            for a in range(3)
        ]
        if on:
            ends = gathered[..., start + 4 * n_tets :]
            half = ends.shape[-1] // 2
            pair_diffs = list(np.moveaxis(ends[..., :half] - ends[..., half:], -2, 0))
    edge_params = (param(formation.k), formation.delta, param(formation.alpha))
    edge = edge_kernel(m, *diffs, *edge_params, *(param(v) for v in edge_extra))
    volume = volume_kernel(m, *corners, param(formation.k_v), param(formation.v_star))
    pairs = _proximity(m, proximity_kernel, pair_diffs, formation.delta, barrier) if on else None
    return m, edge, volume, pairs


def _proximity(m, kernel, diffs, delta: float, barrier) -> list:
    """The barrier kernel on the pair vectors ``diffs`` (3 components), 0 at or beyond R_s."""
    radius, gain, width = barrier
    with np.errstate(all="ignore"):  # pairs beyond R_s or at r = 0 are masked out below
        out = kernel(m, *diffs, width, delta, gain, radius)
    distance = (ca.sqrt if m is CASADI else np.sqrt)(sum(d**2 for d in diffs))
    where = ca.if_else if m is CASADI else np.where
    inside = distance < radius
    return [where(inside, v, 0.0) for v in (out if isinstance(out, tuple) else (out,))]


def _positions(formation: Formation3D, positions, validate: bool, barrier=None):
    if is_casadi(positions):
        if positions.shape != (formation.n_robots, 3):
            raise StateError(
                f"CasADi positions must be ({formation.n_robots}, 3), got {positions.shape}"
            )
        return positions
    if not validate:
        return np.asarray(positions, dtype=float)
    positions = check_positions(formation, positions)
    if barrier is not None:
        check_pair_distances(formation, positions)
    return positions


def check_pair_distances(formation: Formation3D, positions) -> None:
    """Raise SafetyDistanceError if a non-neighbour pair is at or inside delta (3D).

    Only needed with the proximity barrier, which (like Eq. 8 on edges) is undefined there.

    Parameters
    ----------
    formation : Formation3D
    positions : array_like (N, 3) or (..., N, 3)
        Robot positions, m (already checked by :func:`formation.spatial.check_positions`).

    Returns
    -------
    None

    Raises
    ------
    SafetyDistanceError
        A non-neighbour pair is at or inside delta.

    Examples
    --------
    Robots 3 and 5 of the octahedron are opposite corners of its equator (no edge):

    >>> from formation.solids import octahedron
    >>> f, p = octahedron()
    >>> check_pair_distances(f, p) is None
    True
    >>> q = p.copy()
    >>> q[2], q[4] = [0.15, 0.0, 0.1], [-0.15, 0.0, 0.1]
    >>> check_pair_distances(f, q)
    Traceback (most recent call last):
    ...
    formation.errors.SafetyDistanceError: robots 3 and 5 (not neighbours) are 0.3 m apart, ...
    """
    a, b = _pairs(formation)
    p = np.asarray(positions, dtype=float)
    distance = spatial._lengths(p, a, b)
    if np.any(distance <= formation.delta):
        at = np.unravel_index(int(np.argmin(distance)), distance.shape)
        where = f" in batch item {tuple(int(v) for v in at[:-1])}" if p.ndim > 2 else ""
        raise SafetyDistanceError(
            f"robots {formation.labels[a[at[-1]]]} and {formation.labels[b[at[-1]]]} (not "
            f"neighbours) are {distance[at]:.4g} m apart{where}, at or inside the safety "
            f"distance delta = {formation.delta:g} m where the proximity barrier is undefined; "
            "start them further apart"
        )


def control(
    formation: Formation3D,
    positions,
    name: str = "printed",
    attraction: str = "quadratic",
    validate: bool = True,
    barrier: tuple[float, float, float] | None = None,
):
    """The commanded velocity of every robot of a 3D formation (see the module docstring).

    Parameters
    ----------
    formation : Formation3D
    positions : array_like (N, 3) or (..., N, 3), or CasADi (N, 3)
        Robot positions, m.
    name : {"printed", "gradient"}
        The law (the weights of the module docstring).
    attraction : {"quadratic", "linear"}
        Attraction term of Eq. 8.
    validate : bool
        Check numpy positions (shape, finite, edges longer than delta; with the barrier also
        the non-neighbour pairs, :func:`check_pair_distances`).
    barrier : tuple (R_s, alpha_p, k_p) or None
        The proximity barrier between non-neighbours closer than R_s
        (:meth:`formation.Law.barrier`; psi of ``derivations/proximity.py`` on |l_ij|, weighted
        like an edge, EDGE_WEIGHT_3D[name]); None: off.

    Returns
    -------
    ndarray (..., N, 3) or CasADi (N, 3)
        Velocities, m/s.

    Examples
    --------
    Forces are internal: they sum to zero, and at the designed shape every robot rests.

    >>> import numpy as np
    >>> from formation.spatial_law import control
    >>> from formation.solids import octahedron
    >>> f, p = octahedron()
    >>> float(np.abs(control(f, p, "gradient")).max()) < 1e-12
    True
    >>> u = control(f, p + [[0.1, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]])
    >>> u.shape, float(np.abs(u.sum(axis=0)).max()) < 1e-12
    ((6, 3), True)

    The proximity barrier (R_s, alpha_p, k_p) acts only on non-neighbours closer than R_s: the
    octahedron's opposite corners are sqrt(2) m apart, so with R_s = 1 m the design rests.

    >>> barrier = (1.0, 1.0, float(np.median(f.k)))
    >>> float(np.abs(control(f, p, "gradient", barrier=barrier)).max()) < 1e-12
    True
    """
    positions = _positions(formation, positions, validate, barrier)
    kernels = (_EDGE_FORCE[attraction], gen.eq16_volume_forces, gen.proximity_force_3d)
    m, edge, forces, pushes = _terms(formation, positions, kernels, (), barrier)
    blocks = [edge, *(forces[c : c + 3] for c in range(0, 12, 3))]
    if pushes is not None:
        blocks.append(pushes)
    lead = () if m is CASADI else positions.shape[:-2]
    incidence = _incidence(formation, name, pushes is not None)
    return _scatter(incidence, _stacked(m, blocks), m, lead)


def potential(
    formation: Formation3D,
    positions,
    name: str = "printed",
    attraction: str = "quadratic",
    validate: bool = True,
    barrier: tuple[float, float, float] | None = None,
):
    """The scalar that :func:`control` with the same law descends.

    ``"gradient"``: Eq. 12 in 3D, 2 sum_edges alpha (phi - V_min) + 2 sum_tetrahedra
    K_V (V - V*)^2. ``"printed"``: sum_edges alpha (phi - V_min) + 3 sum_tetrahedra
    K_V (V - V*)^2. The barrier, when on, adds EDGE_WEIGHT_3D[name] x the sum of psi over the
    non-neighbour pairs closer than R_s.

    Parameters
    ----------
    formation, positions, name, attraction, validate, barrier
        As in :func:`control`.

    Returns
    -------
    float, ndarray (...) for a batch, or a CasADi scalar

    Examples
    --------
    Zero at the designed shape; the mirror image keeps every edge length but not the volume
    term, 3 K_V (2 V*)^2 per tetrahedron for the printed law:

    >>> import numpy as np
    >>> from formation.spatial_law import potential
    >>> from formation.solids import tetrahedron
    >>> f, p = tetrahedron()
    >>> abs(potential(f, p)) < 1e-12
    True
    >>> mirror = p * [1, 1, -1]
    >>> bool(np.isclose(potential(f, mirror), 3 * (2 * f.v_star[0]) ** 2))
    True
    """
    positions = _positions(formation, positions, validate, barrier)
    extra = (vmin_of(formation, attraction),)
    kernels = (_EDGE_TENSION[attraction], gen.volume_tension, gen.proximity_tension_3d)
    m, edge, vol, pairs = _terms(formation, positions, kernels, extra, barrier)
    add = ca.sum1 if m is CASADI else (lambda v: np.sum(v, axis=-1))
    w_edge = gen.EDGE_WEIGHT_3D[name]
    w_vol = gen.EQ16_VOLUME_OVER_TENSION_GRADIENT * gen.VOLUME_WEIGHT[name]
    total = w_edge * add(edge) + w_vol * add(vol)
    if pairs is not None:
        total = total + w_edge * add(pairs[0])
    return float(total) if m is NUMPY and np.ndim(total) == 0 else total


def function(
    formation: Formation3D,
    name: str = "printed",
    attraction: str = "quadratic",
    barrier: tuple[float, float, float] | None = None,
    backend: str = "auto",
):
    """``positions -> velocities`` of :func:`control` for integrators, options bound once.

    The callable skips the position checks (states outside the domain give NaN or huge values,
    without warnings), as :meth:`formation.Law.function` does in 2D.

    Parameters
    ----------
    formation : Formation3D
    name, attraction, barrier
        As in :func:`control`.
    backend : {"auto", "native", "numpy"}
        "native": the compiled kernels (:func:`formation.native.bind`, which also integrates,
        :meth:`~formation.native.CompiledLaw.integrate`); "numpy": :func:`control` on the
        generated numpy kernels; "auto" (default): native when
        :func:`formation.native.available`, else numpy. Both give the same values to rounding
        (tests/test_native_3d.py).

    Returns
    -------
    callable
        ``f(positions (..., N, 3)) -> velocities (..., N, 3)``, m to m/s; a
        :class:`formation.native.CompiledLaw` on the compiled path.

    Raises
    ------
    UnknownNameError
        Unknown law, attraction or backend.
    NativeUnavailableError
        ``backend="native"`` without the compiled kernels.

    Examples
    --------
    >>> import numpy as np
    >>> from formation.solids import tetrahedron
    >>> f, p = tetrahedron()
    >>> u = function(f, "gradient", backend="numpy")
    >>> float(np.abs(u(p + [[0.1, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]])).sum()) > 0
    True
    """
    check_choice("law", name, tuple(gen.EDGE_WEIGHT_3D))
    check_choice("attraction", attraction, tuple(_EDGE_FORCE))
    check_choice("backend", backend, BACKENDS)
    if backend == "native" or (backend == "auto" and native.available()):
        return native.bind(formation, name, attraction, barrier)

    def evaluate(positions):
        with np.errstate(all="ignore"):  # trial states of an integrator may leave the domain
            return control(formation, positions, name, attraction, False, barrier)

    return evaluate

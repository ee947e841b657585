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
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from formation._generated import volumes as gen
from formation._mathns import CASADI, NUMPY, is_casadi
from formation.design import vmin
from formation.errors import StateError
from formation.spatial import Formation3D, check_positions

__all__ = ["control", "potential"]

_EDGE_FORCE = {"quadratic": gen.edge_force_3d_quadratic, "linear": gen.edge_force_3d_linear}
_EDGE_TENSION = {"quadratic": gen.edge_tension_3d_quadratic, "linear": gen.edge_tension_3d_linear}


@lru_cache(maxsize=256)
def _selection(index_bytes: bytes, n: int) -> ca.DM:
    """Sparse (n, E) 0/1 matrix that sums E values into the robots of ``index``."""
    index = np.frombuffer(index_bytes, dtype=np.intp).tolist()
    return ca.DM(ca.Sparsity.triplet(n, len(index), index, list(range(len(index)))), 1.0)


def _scatter(index: np.ndarray, values, n: int):
    """Sum ``values`` (..., E) numpy or (E, 1) CasADi into the n robots of ``index``."""
    if is_casadi(values):
        return ca.mtimes(_selection(np.ascontiguousarray(index).tobytes(), n), values)
    if values.ndim == 1:
        return np.bincount(index, weights=values, minlength=n)
    lead = values.shape[:-1]
    count = int(np.prod(lead))
    flat = (np.arange(count)[:, None] * n + index[None, :]).ravel()
    return np.bincount(flat, weights=values.ravel(), minlength=count * n).reshape(*lead, n)


def _terms(formation: Formation3D, positions, edge_kernel, edge_extra, volume_kernel):
    """The edge and volume kernels on gathered coordinates: (m, edge outputs, volume outputs)."""
    if is_casadi(positions):
        m, param = CASADI, ca.DM
        axes = [positions[:, a] for a in range(3)]

        def at(values, index):
            return values[index.tolist()]
    else:
        m, param = NUMPY, np.asarray
        axes = [positions[..., a] for a in range(3)]

        def at(values, index):
            return values[..., index]

    i, j = formation.edge_index
    diffs = [at(v, i) - at(v, j) for v in axes]
    edge_params = (param(formation.k), formation.delta, param(formation.alpha))
    edge = edge_kernel(m, *diffs, *edge_params, *(param(v) for v in edge_extra))
    corners = [at(v, t) for t in formation.tetrahedron_index for v in axes]
    volume = volume_kernel(m, *corners, param(formation.k_v), param(formation.v_star))
    return m, edge, volume


def _positions(formation: Formation3D, positions, validate: bool):
    if is_casadi(positions):
        if positions.shape != (formation.n_robots, 3):
            raise StateError(
                f"CasADi positions must be ({formation.n_robots}, 3), got {positions.shape}"
            )
        return positions
    if validate:
        return check_positions(formation, positions)
    return np.asarray(positions, dtype=float)


def control(
    formation: Formation3D,
    positions,
    name: str = "printed",
    attraction: str = "quadratic",
    validate: bool = True,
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
        Check numpy positions (shape, finite, edges longer than delta).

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
    """
    positions = _positions(formation, positions, validate)
    m, edge, forces = _terms(
        formation, positions, _EDGE_FORCE[attraction], (), gen.eq16_volume_forces
    )
    n = formation.n_robots
    i, j = formation.edge_index
    w_edge, w_vol = gen.EDGE_WEIGHT_3D[name], gen.VOLUME_WEIGHT[name]
    u = []
    for axis in range(3):
        total = w_edge * (_scatter(i, edge[axis], n) - _scatter(j, edge[axis], n))
        for vertex, value in zip(formation.tetrahedron_index, forces[axis::3]):
            total = total + w_vol * _scatter(vertex, value, n)
        u.append(total)
    return ca.horzcat(*u) if m is CASADI else np.stack(u, axis=-1)


@lru_cache(maxsize=256)
def _vmin(k: tuple, delta: float, attraction: str) -> np.ndarray:
    return np.atleast_1d(vmin(np.array(k), delta, attraction))


def potential(
    formation: Formation3D,
    positions,
    name: str = "printed",
    attraction: str = "quadratic",
    validate: bool = True,
):
    """The scalar that :func:`control` with the same law descends.

    ``"gradient"``: Eq. 12 in 3D, 2 sum_edges alpha (phi - V_min) + 2 sum_tetrahedra
    K_V (V - V*)^2. ``"printed"``: sum_edges alpha (phi - V_min) + 3 sum_tetrahedra
    K_V (V - V*)^2.

    Parameters
    ----------
    formation, positions, name, attraction, validate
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
    positions = _positions(formation, positions, validate)
    extra = (_vmin(tuple(formation.k), formation.delta, attraction),)
    m, edge, vol = _terms(
        formation, positions, _EDGE_TENSION[attraction], extra, gen.volume_tension
    )
    add = ca.sum1 if m is CASADI else (lambda v: np.sum(v, axis=-1))
    w_edge = gen.EDGE_WEIGHT_3D[name]
    w_vol = gen.EQ16_VOLUME_OVER_TENSION_GRADIENT * gen.VOLUME_WEIGHT[name]
    total = w_edge * add(edge) + w_vol * add(vol)
    return float(total) if m is NUMPY and np.ndim(total) == 0 else total

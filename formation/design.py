"""Choosing parameters: the equilibrium edge length of Eq. 8/13, k for a wanted length, S*.

The tension of one edge, phi(r) = coth((r - delta)/k) + A(r), has a unique minimiser r* > delta
because d phi/dr rises from -inf (at r -> delta) to +inf. With the quadratic attraction of Eq. 8
(A = r^2/2) r* solves r = csch^2((r - delta)/k) / k and has no closed form; with the linear one
(A = r) it is Eq. 13, r* = delta + k acsch(sqrt(k)). The length grows monotonically with k, so
the inverse maps are unique too. Root finding uses SciPy's bracketed Brent method.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from formation._generated import potentials as gen
from formation._mathns import NUMPY
from formation.errors import check_choice

POTENTIALS = ("quadratic", "linear")
_STATIONARITY = {"quadratic": gen.stationarity_quadratic, "linear": gen.stationarity_linear}
_XTOL = 1e-15  # root tolerance in m: lengths are reported to ~1e-12 relative
_RTOL = 4 * np.finfo(float).eps


def _check_positive(name: str, value, allow_zero=False):
    arr = np.asarray(value, dtype=float)
    ok = np.isfinite(arr) & ((arr >= 0) if allow_zero else (arr > 0))
    if not np.all(ok):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {value!r}")
    return arr


def _dphi(r, k, delta, potential):
    return _STATIONARITY[potential](NUMPY, r, k, delta)[0]


def _expand_bracket(f, lo: float, hi: float) -> float:
    """Grow ``hi`` geometrically until f(hi) > 0 (f(lo) < 0 assumed)."""
    for _ in range(200):
        if f(hi) > 0:
            return hi
        hi = lo + 2.0 * (hi - lo)
    raise RuntimeError("no bracket found for the root")  # unreachable for valid inputs


def _scalar_length(k: float, delta: float, potential: str) -> float:
    if potential == "linear":
        return float(gen.eq13_equilibrium_length(NUMPY, k, delta))

    def f(gap):
        return _dphi(delta + gap, k, delta, potential)

    lo = 1e-9 * k  # csch^2 is ~1e18 / k^2 here, so f(lo) < 0
    hi = _expand_bracket(f, lo, max(k, 1.0))
    return delta + brentq(f, lo, hi, xtol=_XTOL, rtol=_RTOL)


def equilibrium_length(k, delta, potential: str = "quadratic"):
    """Eq. 13 (linear) or the Eq. 8 stationarity root (quadratic): the length one edge rests at.

    Parameters
    ----------
    k : float or array_like
        Edge parameter k (> 0), m.
    delta : float
        Safety distance (>= 0), m.
    potential : {"quadratic", "linear"}
        Eq. 8 as printed, or the linear attraction that Eq. 13 belongs to.

    Returns
    -------
    float or ndarray
        Equilibrium edge length r* > delta, m.
    """
    check_choice("potential", potential, POTENTIALS)
    k = _check_positive("k", k)
    delta = float(_check_positive("delta", delta, allow_zero=True))
    out = np.vectorize(lambda kk: _scalar_length(float(kk), delta, potential))(k)
    return float(out) if out.ndim == 0 else out


def _scalar_k(length: float, delta: float, potential: str) -> float:
    def g(log_k):
        return -_dphi(length, np.exp(log_k), delta, potential)  # increasing in k

    lo, hi = np.log(1e-6 * (length - delta)), np.log(max(length, 1.0))
    for _ in range(200):
        if g(lo) < 0:
            break
        lo -= 2.0
    hi = _expand_bracket(g, lo, hi)
    return float(np.exp(brentq(g, lo, hi, xtol=1e-15, rtol=_RTOL)))


def k_for_length(length, delta, potential: str = "quadratic"):
    """Inverse of :func:`equilibrium_length`: the k_ij that makes one edge rest at ``length``.

    Parameters
    ----------
    length : float or array_like
        Wanted edge length (> delta), m.
    delta : float
        Safety distance (>= 0), m.
    potential : {"quadratic", "linear"}

    Returns
    -------
    float or ndarray
        k (> 0), m.
    """
    check_choice("potential", potential, POTENTIALS)
    length = _check_positive("length", length)
    delta = float(_check_positive("delta", delta, allow_zero=True))
    if np.any(length <= delta):
        raise ValueError(
            f"length must exceed the safety distance delta = {delta:g} m, got "
            f"{length!r}; no k puts an edge inside the barrier"
        )
    out = np.vectorize(lambda L: _scalar_k(float(L), delta, potential))(length)
    return float(out) if out.ndim == 0 else out


def vmin(k, delta, potential: str = "quadratic"):
    """Eq. 9: V_min = min over r > delta of coth((r - delta)/k) + A(r), per edge."""
    r = equilibrium_length(k, delta, potential)
    length = np.asarray(r, dtype=float)
    phi = gen.edge_tension_quadratic if potential == "quadratic" else gen.edge_tension_linear
    return phi(NUMPY, length, 0.0 * length, np.asarray(k, dtype=float), delta, 1.0, 0.0)


def equilateral_area(side: float, clockwise: bool = True) -> float:
    """Signed area of an equilateral triangle of the given side (m), m^2; < 0 if clockwise."""
    side = float(_check_positive("side", side))
    area = np.sqrt(3.0) / 4.0 * side**2
    return -area if clockwise else area


def equilateral_side(area: float) -> float:
    """Inverse of :func:`equilateral_area`: side (m) of the equilateral triangle of |area| m^2."""
    area = abs(float(area))
    if not (np.isfinite(area) and area > 0):
        raise ValueError(f"area must be finite and non-zero, got {area!r}")
    return float(np.sqrt(4.0 * area / np.sqrt(3.0)))


def signed_area(pi, pj, pk) -> float:
    """Eq. 17 signed area of the triangle (P_i, P_j, P_k), m^2 (> 0 counter-clockwise)."""
    (xi, yi), (xj, yj), (xk, yk) = (np.asarray(p, dtype=float) for p in (pi, pj, pk))
    return float(gen.eq17_signed_area(NUMPY, xi, yi, xj, yj, xk, yk))


def design_from_shape(shape, edges, triplets, delta: float, potential: str = "quadratic"):
    """k per edge and S* per triplet that make ``shape`` an exact equilibrium.

    At the desired shape every edge then rests at its own minimiser and every area term is
    zero, so the shape has zero gradient under both laws (printed and exact).

    Returns
    -------
    k : ndarray, per edge, m
    s_star : ndarray, per triplet, m^2
    """
    p = np.asarray(shape, dtype=float)
    lengths = np.array([np.hypot(*(p[i] - p[j])) for i, j in edges])
    k = np.atleast_1d(k_for_length(lengths, delta, potential))
    s_star = np.array([signed_area(p[a], p[b], p[c]) for a, b, c in triplets])
    return k, s_star

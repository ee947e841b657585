"""The math namespaces the generated kernels are evaluated with.

Generated code calls ``m.sqrt``, ``m.coth``, ``m.csch`` ... on a namespace passed as its first
argument. :data:`NUMPY` works elementwise on arrays, :data:`CASADI` on SX/MX/DM matrices, so one
generated source serves both. coth and csch are written so that they never overflow: csch of a
long edge underflows to 0 instead of computing 1/sinh(800) = 1/inf (whose CasADi derivative is
inf/inf = NaN).
"""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np


def _np_csch(x):
    ax = np.abs(x)
    return np.sign(x) * 2.0 * np.exp(-ax) / -np.expm1(-2.0 * ax)


def _ca_csch(x):
    ax = ca.fabs(x)
    return ca.sign(x) * 2.0 * ca.exp(-ax) / -ca.expm1(-2.0 * ax)


NUMPY = SimpleNamespace(
    pi=np.pi,
    sqrt=np.sqrt,
    sin=np.sin,
    cos=np.cos,
    exp=np.exp,
    asinh=np.arcsinh,
    coth=lambda x: 1.0 / np.tanh(x),
    csch=_np_csch,
    acsch=lambda x: np.arcsinh(1.0 / x),
)

CASADI = SimpleNamespace(
    pi=np.pi,
    sqrt=ca.sqrt,
    sin=ca.sin,
    cos=ca.cos,
    exp=ca.exp,
    asinh=ca.asinh,
    coth=lambda x: 1.0 / ca.tanh(x),
    csch=_ca_csch,
    acsch=lambda x: ca.asinh(1.0 / x),
)

CASADI_TYPES = (ca.SX, ca.MX, ca.DM)


def is_casadi(x) -> bool:
    """True for CasADi SX, MX or DM values."""
    return isinstance(x, CASADI_TYPES)

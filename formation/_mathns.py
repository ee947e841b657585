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


def _namespace(lib, asinh) -> SimpleNamespace:
    """The functions the generated code calls, from numpy or casadi (same names there)."""

    def csch(x):  # 2 e^-|x| / (1 - e^-2|x|): no overflow for long edges
        ax = lib.fabs(x)
        return lib.sign(x) * 2.0 * lib.exp(-ax) / -lib.expm1(-2.0 * ax)

    return SimpleNamespace(
        pi=np.pi,
        sqrt=lib.sqrt,
        sin=lib.sin,
        cos=lib.cos,
        atan2=lib.arctan2 if lib is np else lib.atan2,
        exp=lib.exp,
        asinh=asinh,
        coth=lambda x: 1.0 / lib.tanh(x),
        csch=csch,
        acsch=lambda x: asinh(1.0 / x),
    )


NUMPY = _namespace(np, np.arcsinh)
CASADI = _namespace(ca, ca.asinh)

CASADI_TYPES = (ca.SX, ca.MX, ca.DM)


def is_casadi(x) -> bool:
    """True for CasADi SX, MX or DM values."""
    return isinstance(x, CASADI_TYPES)

"""Compiled control law: ``formation/_generated/native.c`` built once per machine, used by ctypes.

The C file is generated from the same sympy expressions as the Python kernels (``make derive``),
the proximity barrier between non-neighbours included; only the loops that gather edge, triangle
and pair coordinates and add the forces to the robots are hand-written. It is compiled with the
system C compiler (``$CC``, else ``cc``) on first use (about a second) into a cache folder,
under a name hashed from the source, the compiler, the flags and the machine type, so every
later process loads it in milliseconds:

* ``$FORMATION_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/formation``, else ``~/.cache/formation``.
* ``FORMATION_NATIVE=0`` switches it off; without a working compiler it is off too (one warning),
  and :func:`formation.law.control` falls back to the numpy kernels, which give the same values
  to rounding.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import warnings
import weakref
from functools import lru_cache
from pathlib import Path

import numpy as np

from formation._generated import potentials as gen
from formation.errors import NativeUnavailableError, StateError
from formation.geometry import non_neighbour_pairs

__all__ = ["available", "bind", "build", "cache_dir"]

SOURCE = Path(__file__).resolve().parent / "_generated" / "native.c"
# Plain IEEE arithmetic (no -ffast-math); -fno-math-errno lets the compiler treat exp and sqrt
# as pure functions, and -fopenmp-simd honours the `omp simd` loops (no OpenMP runtime).
FLAGS = ("-O3", "-std=gnu99", "-fPIC", "-shared", "-fno-math-errno", "-fopenmp-simd")


def cache_dir() -> Path:
    """Folder holding the compiled library (created on first build).

    Returns
    -------
    pathlib.Path
        ``$FORMATION_CACHE_DIR``, else ``$XDG_CACHE_HOME/formation`` or ``~/.cache/formation``.

    Examples
    --------
    >>> import os
    >>> "FORMATION_CACHE_DIR" in os.environ or cache_dir().name == "formation"
    True
    """
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "formation"
    return Path(os.environ.get("FORMATION_CACHE_DIR") or base)


def build() -> Path:
    """Compile native.c into the cache folder unless it is there; return the library path.

    The library is written to a temporary folder and renamed, so concurrent processes (a pool
    of sweep workers) never load a half-written file.

    Returns
    -------
    pathlib.Path
        The shared library.

    Raises
    ------
    NativeUnavailableError
        No compiler, or the compiler failed (its message is included).

    Examples
    --------
    >>> library = build()  # compiles on the first call only
    >>> library.parent == cache_dir(), library.name.startswith("formation-native-")
    (True, True)
    """
    source = SOURCE.read_bytes()
    cc = os.environ.get("CC") or "cc"
    if shutil.which(cc) is None:
        raise NativeUnavailableError(
            f"no C compiler {cc!r} on PATH (set CC, or FORMATION_NATIVE=0)"
        )
    # the machine type is in the key: a shared home folder may serve x86-64 and arm64 hosts
    key = " ".join((cc, *FLAGS, platform.machine(), platform.system())).encode()
    target = cache_dir() / f"formation-native-{hashlib.sha256(source + key).hexdigest()[:16]}.so"
    if target.exists():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        library = Path(tmp) / target.name
        command = [cc, *FLAGS, str(SOURCE), "-o", str(library), "-lm"]
        run = subprocess.run(command, capture_output=True, text=True)
        if run.returncode != 0:
            raise NativeUnavailableError(f"{cc} failed to compile {SOURCE.name}:\n{run.stderr}")
        os.replace(library, target)
    return target


_I64, _F64, _PTR = ctypes.c_int64, ctypes.c_double, ctypes.c_void_p


@lru_cache(maxsize=1)
def _library():
    """The loaded library, or None (with one warning) if it cannot be built."""
    if os.environ.get("FORMATION_NATIVE", "1") == "0":
        return None
    try:
        lib = ctypes.CDLL(str(build()))
    except (NativeUnavailableError, OSError) as err:
        warnings.warn(
            f"compiled kernels unavailable, using numpy ({err})", RuntimeWarning, stacklevel=3
        )
        return None
    law = [_I64, _I64, _PTR, _I64, _PTR, _PTR, _PTR, _F64, ctypes.c_int32, _F64]
    law += [_PTR, _PTR, _I64, _PTR, _PTR, _PTR, _F64, _PTR, _PTR]
    lib.formation_control.argtypes = [*law, _PTR]
    # the non-neighbour pairs, k_p, alpha_p, R_s and the pairs' weight, then the output
    lib.formation_control_proximity.argtypes = [*law, _I64, _PTR, _F64, _F64, _F64, _F64, _PTR]
    for fn in (lib.formation_control, lib.formation_control_proximity):
        fn.restype = ctypes.c_int
    return lib


def available() -> bool:
    """Whether the compiled kernels are built and loaded (building them if needed).

    Returns
    -------
    bool

    Examples
    --------
    >>> import os
    >>> available() == (os.environ.get("FORMATION_NATIVE", "1") != "0")  # with a C compiler
    True
    """
    return _library() is not None


#: Per formation, the bound evaluators by (law, potential).
_BOUND: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _pointer(values) -> ctypes.c_void_p:
    """A C pointer to contiguous ``values``, which it keeps alive."""
    return np.ascontiguousarray(values).ctypes.data_as(ctypes.c_void_p)


def _incidence(items: np.ndarray, n_robots: int) -> list[ctypes.c_void_p]:
    """CSR rows: for every robot, the flat slots ``width * item + vertex`` it appears in."""
    robot = items.ravel()
    start = np.zeros(n_robots + 1, dtype=np.int64)
    np.cumsum(np.bincount(robot, minlength=n_robots), out=start[1:])
    return [_pointer(start), _pointer(np.argsort(robot, kind="stable").astype(np.int64))]


def bind(formation, law: str, potential: str, barrier: tuple[float, float, float] | None = None):
    """A callable ``positions (..., N, 2) -> velocities`` for one formation and law, no checks.

    The fastest way to evaluate Eq. 14 repeatedly (integrators): every argument but the
    positions is converted once. ``law`` and ``potential`` must be valid names.

    Parameters
    ----------
    formation : Formation
    law : {"printed", "gradient"}
    potential : {"quadratic", "linear"}
        The attraction.
    barrier : tuple of float, optional
        (R_s, alpha_p, k_p) of the proximity barrier between non-neighbours
        (:meth:`formation.Law.barrier`); None (default): no barrier. Like the numpy kernels, it
        acts on the pairs closer than R_s, weighted like an edge term (``EDGE_WEIGHT[law]``).

    Returns
    -------
    callable
        ``f(positions (..., N, 2)) -> velocities (..., N, 2)``, m to m/s.

    Raises
    ------
    NativeUnavailableError
        If the library is not available (check :func:`available` first).

    Examples
    --------
    >>> import numpy as np
    >>> from formation.scenarios import get_scenario
    >>> s = get_scenario("paper-1")
    >>> u = bind(s.formation, "printed", "quadratic", barrier=(1.0, 1.0, 0.85))
    >>> u(np.stack([s.initial_poses[:, :2]] * 3)).shape
    (3, 4, 2)
    """
    lib = _library()
    if lib is None:
        raise NativeUnavailableError('compiled kernels are not available; use Law(backend="numpy")')
    bound = _BOUND.setdefault(formation, {})
    key = (law, potential, None if barrier is None else tuple(float(v) for v in barrier))
    if key in bound:
        return bound[key]
    n = formation.n_robots
    edges, triplets = (np.array(v, dtype=np.int64) for v in (formation.edges, formation.triplets))
    fixed = (  # the arguments of formation_control between the positions and the output
        ctypes.c_int64(len(edges)),
        _pointer(edges),
        _pointer(formation.k),
        _pointer(formation.alpha),
        ctypes.c_double(formation.delta),
        ctypes.c_int32(potential == "linear"),
        ctypes.c_double(gen.EDGE_WEIGHT[law]),
        *_incidence(edges, n),
        ctypes.c_int64(len(triplets)),
        _pointer(triplets),
        _pointer(formation.k_t),
        _pointer(formation.s_star),
        ctypes.c_double(gen.TRIPLET_WEIGHT[law]),
        *_incidence(triplets, n),
    )
    function = lib.formation_control
    if barrier is not None:
        radius, gain, width = key[2]
        pairs = np.stack(non_neighbour_pairs(formation), axis=-1).astype(np.int64)
        fixed += (  # formation_control_proximity's extra arguments
            ctypes.c_int64(len(pairs)),
            _pointer(pairs),
            ctypes.c_double(width),
            ctypes.c_double(gain),
            ctypes.c_double(radius),
            ctypes.c_double(gen.EDGE_WEIGHT[law]),
        )
        function = lib.formation_control_proximity

    def evaluate(positions):
        p = np.ascontiguousarray(positions, dtype=np.float64)
        if p.shape[-2:] != (n, 2):  # the C loops would read past the array
            raise StateError(f"positions must have shape (..., {n}, 2), got {p.shape}")
        out = np.empty_like(p)
        if function(p.size // (2 * n), n, p.ctypes.data, *fixed, out.ctypes.data) != 0:
            raise MemoryError(f"formation_control could not allocate scratch for {p.shape}")
        return out

    bound[key] = evaluate
    return evaluate

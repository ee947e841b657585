"""Compiled control law: ``formation/_generated/native.c`` built once per machine, used by ctypes.

The C file is generated from the same sympy expressions as the Python kernels (``make derive``);
only the loops that gather edge and triangle coordinates and add the forces to the robots are
hand-written. It is compiled with the system C compiler (``$CC``, else ``cc``) on first use
(about a second) into a cache folder, under a name hashed from the source, the compiler,
the flags and the machine type, so every later process loads it in milliseconds:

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

__all__ = ["available", "bind", "build", "cache_dir", "control"]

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
    """
    if os.environ.get("FORMATION_CACHE_DIR"):
        return Path(os.environ["FORMATION_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "formation"


def _compiler() -> str:
    cc = os.environ.get("CC") or "cc"
    if shutil.which(cc) is None:
        raise NativeUnavailableError(
            f"no C compiler {cc!r} on PATH (set CC, or FORMATION_NATIVE=0)"
        )
    return cc


def build() -> Path:
    """Compile native.c into the cache folder unless it is there; return the library path.

    The library is written to a temporary name and renamed, so concurrent processes (a pool of
    sweep workers) never load a half-written file.

    Returns
    -------
    pathlib.Path
        The shared library.

    Raises
    ------
    NativeUnavailableError
        No compiler, or the compiler failed (its message is included).
    """
    source = SOURCE.read_bytes()
    cc = _compiler()
    # the machine type is in the key: a shared home folder may serve x86-64 and arm64 hosts
    key = " ".join((cc, *FLAGS, platform.machine(), platform.system())).encode()
    digest = hashlib.sha256(source + key).hexdigest()[:16]
    target = cache_dir() / f"formation-native-{digest}.so"
    if target.exists():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=target.parent)
    os.close(fd)
    try:
        run = subprocess.run(
            [cc, *FLAGS, str(SOURCE), "-o", tmp, "-lm"], capture_output=True, text=True
        )
        if run.returncode != 0:
            raise NativeUnavailableError(f"{cc} failed to compile {SOURCE.name}:\n{run.stderr}")
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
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
    fn = lib.formation_control
    fn.restype = ctypes.c_int
    fn.argtypes = [_I64, _I64, _PTR, _I64, _PTR, _PTR, _PTR, _F64, ctypes.c_int32, _F64]
    fn.argtypes += [_PTR, _PTR, _I64, _PTR, _PTR, _PTR, _F64, _PTR, _PTR, _PTR]
    return lib


def available() -> bool:
    """Whether the compiled kernels are built and loaded (building them if needed).

    Returns
    -------
    bool
    """
    return _library() is not None


# Per formation: its arrays in the dtypes the C code reads (kept alive here), and the bound
# evaluators per (law, potential).
_ARGS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _incidence(items: np.ndarray, n_robots: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR rows: for every robot, the flat slots ``width * item + vertex`` it appears in."""
    slots = np.arange(items.size, dtype=np.int64)
    robot = items.ravel()
    order = np.argsort(robot, kind="stable")
    start = np.zeros(n_robots + 1, dtype=np.int64)
    np.cumsum(np.bincount(robot, minlength=n_robots), out=start[1:])
    return start, slots[order]


def _formation_arrays(formation) -> dict:
    cached = _ARGS.get(formation)
    if cached is None:
        n = formation.n_robots
        edge_start, edge_terms = _incidence(formation.edge_array, n)
        tri_start, tri_terms = _incidence(formation.triplet_array, n)
        as_int, as_float = (lambda a: np.ascontiguousarray(a, dtype=np.int64)), np.ascontiguousarray
        arrays = {
            "edges": as_int(formation.edge_array),
            "k": as_float(formation.k, dtype=np.float64),
            "alpha": as_float(formation.alpha, dtype=np.float64),
            "edge_start": edge_start,
            "edge_terms": edge_terms,
            "triplets": as_int(formation.triplet_array),
            "k_t": as_float(formation.k_t, dtype=np.float64),
            "s_star": as_float(formation.s_star, dtype=np.float64),
            "tri_start": tri_start,
            "tri_terms": tri_terms,
        }
        cached = {"arrays": arrays, "bound": {}}
        _ARGS[formation] = cached
    return cached


def bind(formation, law: str, potential: str):
    """A callable ``positions (..., N, 2) -> velocities`` for one formation and law, no checks.

    The fastest way to evaluate Eq. 14 repeatedly (integrators): every argument but the
    positions is converted once. ``law`` and ``potential`` must be valid names.

    Parameters
    ----------
    formation : Formation
    law : {"printed", "gradient"}
    potential : {"quadratic", "linear"}
        The attraction.

    Returns
    -------
    callable
        ``f(positions (..., N, 2)) -> velocities (..., N, 2)``, m to m/s.

    Raises
    ------
    NativeUnavailableError
        If the library is not available (check :func:`available` first).
    """
    lib = _library()
    if lib is None:
        raise NativeUnavailableError('compiled kernels are not available; use Law(backend="numpy")')
    cached = _formation_arrays(formation)
    evaluate = cached["bound"].get((law, potential))
    if evaluate is not None:
        return evaluate
    ptr = {name: ctypes.c_void_p(a.ctypes.data) for name, a in cached["arrays"].items()}
    n = formation.n_robots
    fixed = (  # the arguments of formation_control between the positions and the output
        ctypes.c_int64(len(formation.edges)),
        ptr["edges"],
        ptr["k"],
        ptr["alpha"],
        ctypes.c_double(formation.delta),
        ctypes.c_int32(potential == "linear"),
        ctypes.c_double(gen.EDGE_WEIGHT[law]),
        ptr["edge_start"],
        ptr["edge_terms"],
        ctypes.c_int64(len(formation.triplets)),
        ptr["triplets"],
        ptr["k_t"],
        ptr["s_star"],
        ctypes.c_double(gen.TRIPLET_WEIGHT[law]),
        ptr["tri_start"],
        ptr["tri_terms"],
    )
    function = lib.formation_control

    def evaluate(positions):
        p = np.ascontiguousarray(positions, dtype=np.float64)
        if p.shape[-2:] != (n, 2):  # the C loops would read past the array
            raise StateError(f"positions must have shape (..., {n}, 2), got {p.shape}")
        out = np.empty_like(p)
        if function(p.size // (2 * n), n, p.ctypes.data, *fixed, out.ctypes.data) != 0:
            raise MemoryError(f"formation_control could not allocate scratch for {p.shape}")
        return out

    cached["bound"][(law, potential)] = evaluate
    return evaluate


def control(formation, positions: np.ndarray, law: str, potential: str) -> np.ndarray:
    """Eq. 14 for numpy positions (..., N, 2), like :func:`formation.law.control` (no checks).

    ``law`` and ``potential`` must already be valid names; the caller validates them.

    Parameters
    ----------
    formation : Formation
    positions : ndarray (..., N, 2)
        m.
    law : {"printed", "gradient"}
    potential : {"quadratic", "linear"}
        The attraction.

    Returns
    -------
    ndarray (..., N, 2)
        Velocities, m/s.

    Raises
    ------
    NativeUnavailableError
        If the library is not available (check :func:`available` first).
    """
    return bind(formation, law, potential)(positions)

"""Control-law evaluation: compiled and numpy kernels vs a plain per-edge Python loop (baseline)."""

from __future__ import annotations

import timeit

import numpy as np

import formation as fm
from formation import native


def python_loop_control(f: fm.Formation, p: np.ndarray) -> np.ndarray:
    """The printed Eq. 14-16 written as a researcher would, one edge and triangle at a time."""
    u = np.zeros_like(p)
    for e, (i, j) in enumerate(f.edges):
        d = p[i] - p[j]
        r = np.hypot(*d)
        x = (r - f.delta) / f.k[e]
        pull = -f.alpha[e] * (-1.0 / (f.k[e] * r) / np.sinh(x) ** 2 + 1.0) * d
        u[i] += pull
        u[j] -= pull
    rot = np.array([[0.0, 1.0], [-1.0, 0.0]])
    for t, (a, b, c) in enumerate(f.triplets):
        pa, pb, pc = p[a], p[b], p[c]
        s = 0.5 * ((pb - pa)[0] * (pc - pa)[1] - (pb - pa)[1] * (pc - pa)[0])
        g = f.k_t[t] * (s - f.s_star[t])
        u[a] -= g * rot @ (pb - pc)
        u[b] -= g * rot @ (pc - pa)
        u[c] -= g * rot @ (pa - pb)
    return u


def main() -> None:
    f = fm.Formation(
        4,
        [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)],
        [(0, 1, 2), (0, 2, 3)],
        k=0.85175781,
        s_star=-0.43301,
        delta=0.5,
        k_t=5.0,
    )
    p = np.array([[0.0, 0.0], [1.0, 0.2], [1.5, 1.5], [-0.3, 1.2]])
    np.testing.assert_allclose(fm.control(f, p), python_loop_control(f, p), rtol=1e-10)
    n = 2000
    base = min(timeit.repeat(lambda: python_loop_control(f, p), number=n, repeat=3)) / n
    print("control law, rhombus, one evaluation (validated input)")
    print(f"  python loop baseline         : {base * 1e6:8.1f} us")
    backends = ("native", "numpy") if native.available() else ("numpy",)
    for backend in backends:
        law = fm.Law(backend=backend)
        ours = min(timeit.repeat(lambda law=law: fm.control(f, p, law), number=n, repeat=3))
        ours /= n
        print(
            f"  formation.control, {backend:6s}    : {ours * 1e6:8.1f} us   "
            f"ratio baseline/ours = {base / ours:.2f}"
        )
    batch = p + np.random.default_rng(0).uniform(-0.05, 0.05, (1000, 4, 2))
    print("control law, a batch of 1000 rhombi (as in sweeps), one evaluation, no checks")
    for backend in backends:
        fn = fm.Law(backend=backend).function(f)
        np.testing.assert_allclose(fn(batch)[7], python_loop_control(f, batch[7]), rtol=1e-10)
        t = min(timeit.repeat(lambda fn=fn: fn(batch), number=200, repeat=3)) / 200
        print(f"  Law.function, {backend:6s}         : {t * 1e6:8.1f} us")

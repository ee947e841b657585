"""Large formations: triangulated lattice patches, 10 s horizon, cost against N."""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

from benchmarks.reference import numpy_control
from formation import native, simulate
from formation.builders import triangular_lattice
from formation.law import Law


def _start(blueprint, seed=0):
    rng = np.random.default_rng(seed)
    return blueprint.positions + rng.uniform(-0.1, 0.1, blueprint.positions.shape)


def run(n: int, t_final: float = 10.0):
    t0 = time.perf_counter()
    bp = triangular_lattice(n)
    f = bp.formation
    start = _start(bp)
    t_build = time.perf_counter() - t0
    traj = simulate(
        f,
        start,
        t_final,
        engine="batch",
        dt=t_final,
        rtol=1e-6,
        atol=1e-9,
        window=t_final,
        method="RK23",
    )
    final = traj.final_positions
    t_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    sol = solve_ivp(
        lambda t, y: numpy_control(f, y.reshape(-1, 2)).ravel(),
        (0.0, t_final),
        start.ravel(),
        method="RK45",
        rtol=1e-6,
        atol=1e-9,
    )
    t_ref = time.perf_counter() - t0
    diff = np.abs(sol.y[:, -1].reshape(-1, 2) - final[0]).max()
    residual = np.abs(Law().control(f, final[0])).max()
    return t_ours, t_ref, diff, residual, len(f.edges), t_build


def main(quick: bool = False) -> None:
    kernels = "compiled kernels" if native.available() else "numpy kernels (no C compiler)"
    print(
        "triangulated lattice, 10 s horizon, from a perturbed lattice (rtol 1e-6; formation: "
        f"builder + {kernels} + SciPy RK23, reference: hand-written numpy + SciPy RK45)"
    )
    print(
        "       N   edges   formation (s)  of which build   per robot (ms)"
        "   SciPy RK45 + numpy (s)   ratio   |diff| (m)"
    )
    for n in (100, 1000) if quick else (100, 1000, 10000):
        t_ours, t_ref, diff, residual, edges, t_build = run(n)
        print(
            f"  {n:6d}  {edges:6d}   {t_ours:12.3f}   {t_build:14.3f}   {1e3 * t_ours / n:14.3f}"
            f"   {t_ref:22.3f}   {t_ref / t_ours:5.2f}   {diff:.1e}"
        )

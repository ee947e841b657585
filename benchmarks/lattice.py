"""Large formations: triangulated lattice patches, 10 s from a perturbed lattice, cost against N.

formation's time includes building and validating the lattice; the alternative is handed the
built formation. Peak memory is that of a fresh process doing formation's whole run.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np

import formation as fm
from benchmarks.timing import row, with_ratios
from formation.builders import triangular_lattice

RTOL, ATOL, T_FINAL = 1e-6, 1e-9, 10.0
THREADS = min(2, os.cpu_count() or 1)


def _start(blueprint, seed=0):
    rng = np.random.default_rng(seed)
    return blueprint.positions + rng.uniform(-0.1, 0.1, blueprint.positions.shape)


def formation_run(n: int) -> tuple[float, float, np.ndarray]:
    """Build + simulate: (total s, build s, final positions)."""
    t0 = time.perf_counter()
    bp = triangular_lattice(n)
    start = _start(bp)
    t_build = time.perf_counter() - t0
    traj = fm.simulate(
        bp.formation,
        start,
        T_FINAL,
        engine="batch",
        dt=T_FINAL,
        rtol=RTOL,
        atol=ATOL,
        threads=THREADS,
    )
    return time.perf_counter() - t0, t_build, traj.final_positions[0]


def peak_memory(n: int) -> float:
    """Peak resident memory (MB) of a fresh process running :func:`formation_run` (it imports
    formation and this module only)."""
    code = (  # VmHWM: the process's own peak (ru_maxrss would keep the parent's over exec)
        "from pathlib import Path; from benchmarks.lattice import formation_run; "
        f"formation_run({n}); "
        "s = Path('/proc/self/status').read_text(); "
        "print(int(s.split('VmHWM:')[1].split()[0]) / 1024)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.split()[-1])


def problem(sizes=(1_000, 10_000, 100_000), repeat: int = 2, tight_up_to: int = 10_000) -> dict:
    """One group of rows per lattice size."""
    from benchmarks import baselines  # here: peak_memory's process imports no numba

    groups = []
    for n in sizes:
        runs = [formation_run(n) for _ in range(repeat)]
        total, build, final = min(runs, key=lambda r: r[0])
        bp = triangular_lattice(n)
        start = _start(bp)
        alt_times = {False: [], True: []}  # the numba RHS serial, and on THREADS threads
        for _ in range(repeat):
            for parallel, times in alt_times.items():
                t0 = time.perf_counter()
                alt = baselines.lattice_numba_rk23(
                    bp.formation, start, T_FINAL, RTOL, ATOL, parallel
                )
                times.append(time.perf_counter() - t0)
        fastest = min(alt_times, key=lambda k: min(alt_times[k]))
        if n <= tight_up_to:  # DOP853 at rtol 1e-10 on the numba RHS
            tight = baselines.lattice_tight_reference(bp.formation, start, T_FINAL)
            error = {"final positions": float(np.abs(final - tight).max())}
            alt_error = {"final positions": float(np.abs(alt - tight).max())}
        else:
            error = {"final positions vs the alternative": float(np.abs(final - alt).max())}
            alt_error = {}
        memory = peak_memory(n)
        rows = [
            row(
                f"formation: triangular_lattice + simulate (compiled DOPRI5, {THREADS} threads)",
                "formation",
                total,
                error,
                f"build {build:.2f} s, {1e6 * total / n:.1f} us per robot, peak {memory:.0f} MB",
            ),
            *(
                row(
                    f"numba RHS ({f'prange, {THREADS} threads' if k else 'serial'}) + SciPy RK23",
                    "strongest" if k == fastest else "alternative",
                    min(alt_times[k]),
                    alt_error,
                    "lattice given",
                )
                for k in (False, True)
            ),
        ]
        groups.append(
            dict(
                n=n,
                edges=len(bp.formation.edges),
                build_seconds=build,
                peak_mb=memory,
                rows=with_ratios(rows),
            )
        )
    return dict(
        problem="lattice",
        title="triangulated lattice, 10 s from a perturbed lattice, rtol 1e-6, atol 1e-9",
        outputs="final positions",
        accuracy_unit="m (against DOP853 at rtol 1e-10 where given)",
        groups=groups,
        note="formation's time includes building and validating the lattice.",
    )


if __name__ == "__main__":
    print(json.dumps(problem(sizes=(1000,), repeat=1), indent=1))

"""Closed-loop benchmarks: one rhombus run and a Monte Carlo of rhombus runs."""

from __future__ import annotations

import time

import numpy as np

from benchmarks.reference import simulate_reference, wheel_level_rhs
from formation.scenarios import get_scenario
from formation.simulate import simulate
from formation.sweep import SweepSpec, random_starts, run_sweep


def _best(fn, repeat=3):
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def rhombus() -> None:
    s = get_scenario("paper-1")
    n = 601  # 30 s at 20 Hz
    poses = s.initial_poses
    t_ref, ref = _best(lambda: simulate_reference(s.formation, poses, 30.0, s.geometry, n), 1)
    t_cold, _ = _best(lambda: simulate(s.formation, poses, 30.0, n_samples=n), 1)  # builds
    t_ours, ours = _best(lambda: simulate(s.formation, poses, 30.0, n_samples=n))
    err = np.abs(ours.poses - ref).max()
    z0 = np.concatenate([poses[:, 0], poses[:, 1], poses[:, 2]])
    np.testing.assert_allclose(
        wheel_level_rhs(0, z0, s.formation, s.geometry)[:8],
        np.concatenate(ours.world_velocities[0].T),
        rtol=1e-9,
    )
    print("rhombus, 30 s, wheel-level loop (paper-1, printed law)")
    print(f"  SciPy RK45 + Python loops (reference): {t_ref:8.3f} s")
    print(
        f"  formation.simulate, first call       : {t_cold:8.3f} s   "
        f"speed-up {t_ref / t_cold:6.1f}x   (builds the CasADi functions)"
    )
    print(
        f"  formation.simulate, functions reused : {t_ours:8.3f} s   "
        f"speed-up {t_ref / t_ours:6.1f}x   max pose difference {err:.1e}"
    )


def _reference_metrics(f, trajectory, dt):
    """Final edges, all-pair minimum and 2 % settling time of one (T, N, 3) reference run."""
    p = trajectory[:, :, :2]
    i, j = f.edge_index
    lengths = np.linalg.norm(p[:, i] - p[:, j], axis=-1)  # (T, E)
    a, b = np.triu_indices(f.n_robots, 1)
    closest = np.linalg.norm(p[:, a] - p[:, b], axis=-1).min()
    outside = np.nonzero(np.any(np.abs(lengths - lengths[-1]) > 0.02 * lengths[-1], axis=1))[0]
    settle = 0.0 if outside.size == 0 else dt * (outside[-1] + 1)
    return lengths[-1], closest, settle


def monte_carlo(runs: int = 10000, reference_runs: int = 10) -> None:
    s = get_scenario("paper-1")
    spec = SweepSpec("paper-1", runs=runs, seed=11)
    t_ours, table = _best(lambda: run_sweep(spec), 2)
    starts = random_starts(s, runs, 11)
    t0 = time.perf_counter()
    worst = np.zeros(3)
    for r in range(reference_runs):
        poses = np.column_stack([starts[r], np.zeros(4)])
        ref = simulate_reference(s.formation, poses, spec.t_final, s.geometry, 3001)
        lengths, closest, settle = _reference_metrics(s.formation, ref, spec.dt)
        ours = np.array([table.columns[f"edge_{e}"][r] for e in s.formation.edge_names()])
        worst = np.maximum(
            worst,
            [
                np.abs(lengths - ours).max(),
                abs(closest - table.columns["min_pair_distance"][r]),
                abs(settle - table.columns["settling_time"][r]),
            ],
        )
    per_ref = (time.perf_counter() - t0) / reference_runs
    print(
        f"Monte Carlo, {runs} rhombus runs over 30 s, 0.01 s grid, 2 processes "
        "(formation: best of 2 sweeps)"
    )
    print(
        f"  SciPy RK45 per run (reference, {reference_runs} runs): {per_ref * 1e3:8.1f} ms/run "
        f"= {1 / per_ref:8.1f} runs/s"
    )
    print(
        f"  formation.sweep (batched DOP853)         : {t_ours / runs * 1e3:8.2f} ms/run "
        f"= {runs / t_ours:8.1f} runs/s   speed-up {per_ref * runs / t_ours:6.1f}x"
    )
    print(
        f"  vs reference (RK45, rtol 1e-10): final edges {worst[0]:.1e} m, all-pair minimum "
        f"{worst[1]:.1e} m, settling time {worst[2]:.2f} s"
    )

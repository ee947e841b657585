"""Closed-loop benchmarks: one rhombus run and a Monte Carlo of rhombus runs."""

from __future__ import annotations

import os
import time

import numpy as np

from benchmarks.reference import simulate_reference, wheel_level_rhs
from formation import simulate
from formation.engines import SAMPLE_PERIOD
from formation.metrics import CONVERGED_TAIL, SETTLING_BAND
from formation.scenarios import get_scenario
from formation.studies import Study, run_study

AGREEMENT = 1e-6  # m: final edges and all-pair minimum of the study vs the reference


def _best(fn, repeat=3):
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def rhombus() -> None:
    s = get_scenario("paper-1")
    dt = 0.05  # 30 s at 20 Hz: 601 samples
    n = 601
    poses = s.initial_poses
    spec = s.spec()

    def ours_run():
        return simulate(s.formation, poses, 30.0, spec=spec, engine="cvodes", dt=dt)

    t_ref, ref = _best(lambda: simulate_reference(s.formation, poses, 30.0, s.geometry, n), 1)
    t_cold, _ = _best(ours_run, 1)  # builds
    t_ours, ours = _best(ours_run)
    assert ours.time.shape == (n,)
    err = np.abs(ours.poses[0] - ref).max()
    z0 = np.concatenate([poses[:, 0], poses[:, 1], poses[:, 2]])
    np.testing.assert_allclose(
        wheel_level_rhs(0, z0, s.formation, s.geometry)[:8],
        np.concatenate(ours.world_velocities[0, 0].T),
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
    """Final edges, all-pair minimum and 2 % settling time of one (T, N, 3) reference run.

    Written out here (not taken from formation.metrics): the settling time is the first grid
    time after the last sample with an edge outside 2 % of its final length, NaN if that is in
    the last tenth of the horizon (the run has not converged).
    """
    p = trajectory[:, :, :2]
    i, j = f.edge_index
    lengths = np.linalg.norm(p[:, i] - p[:, j], axis=-1)  # (T, E)
    a, b = np.triu_indices(f.n_robots, 1)
    closest = np.linalg.norm(p[:, a] - p[:, b], axis=-1).min()
    band = SETTLING_BAND * lengths[-1]
    outside = np.nonzero(np.any(np.abs(lengths - lengths[-1]) > band, axis=1))[0]
    settle = 0.0 if outside.size == 0 else dt * (outside[-1] + 1)
    horizon = dt * (len(lengths) - 1)
    if settle > (1.0 - CONVERGED_TAIL) * horizon + 1e-12:
        settle = np.nan
    return lengths[-1], closest, settle


def _difference(a, b):
    """|a - b|, 0 where both are NaN (a run neither has settled), inf where one is."""
    if np.isnan(a) and np.isnan(b):
        return 0.0
    return abs(a - b) if np.isfinite(a) and np.isfinite(b) else np.inf


def monte_carlo(runs: int = 10000, reference_runs: int = 10) -> None:
    s = get_scenario("paper-1")
    study = Study("paper-1", runs=runs, seed=11, engine="batch")
    workers = os.cpu_count() or 1
    t_ours, table = _best(lambda: run_study(study, workers=workers), 2)
    starts = study.start_states()
    dt = SAMPLE_PERIOD if study.dt is None else study.dt
    t0 = time.perf_counter()
    worst = np.zeros(3)
    for r in range(reference_runs):
        poses = np.column_stack([starts[r], np.zeros(4)])
        samples = int(round(study.t_final / dt)) + 1
        ref = simulate_reference(s.formation, poses, study.t_final, s.geometry, samples)
        lengths, closest, settle = _reference_metrics(s.formation, ref, dt)
        ours = np.array([table.columns[f"edge_{e}"][r] for e in s.formation.edge_names()])
        worst = np.maximum(
            worst,
            [
                np.abs(lengths - ours).max(),
                abs(closest - table.columns["min_pair_distance"][r]),
                _difference(settle, table.columns["settling_time"][r]),
            ],
        )
    per_ref = (time.perf_counter() - t0) / reference_runs
    # both integrate to rtol 1e-10: anything above 1e-6 m or one grid step is a wrong result
    assert worst[0] < AGREEMENT and worst[1] < AGREEMENT and worst[2] <= dt + 1e-9, worst
    print(
        f"Monte Carlo, {runs} rhombus runs over 30 s, 0.01 s grid, {workers} processes "
        "(formation: best of 2 studies)"
    )
    print(
        f"  SciPy RK45 per run (reference, {reference_runs} runs): {per_ref * 1e3:8.1f} ms/run "
        f"= {1 / per_ref:8.1f} runs/s"
    )
    print(
        f"  formation.studies (batch engine, DOP853) : {t_ours / runs * 1e3:8.2f} ms/run "
        f"= {runs / t_ours:8.1f} runs/s   speed-up {per_ref * runs / t_ours:6.1f}x"
    )
    print(
        f"  vs reference (RK45, rtol 1e-10): final edges {worst[0]:.1e} m, all-pair minimum "
        f"{worst[1]:.1e} m, settling time {worst[2]:.2f} s"
    )

"""Many-start studies: random initial positions (and parameter grids) -> one row per run.

The runs of a chunk are integrated together: their positions form one (B, N, 2) batch, the
control law is evaluated for the whole batch at once (:func:`formation.law.control_function`:
the compiled kernels, or numpy without a C compiler), and SciPy's DOP853
(an explicit 8th-order adaptive Runge-Kutta method) advances them in windows of one second.
After each window the runs whose robots all move slower than ``speed_tol`` are frozen (their
state is an equilibrium to that tolerance, so it stays put within speed_tol * t_final) and
leave the batch, so a few slow runs do not make the whole chunk take small steps.

Reproducibility: starts come from one ``numpy.random.default_rng(seed)`` stream and runs are cut
into chunks of a fixed size, whatever executes them (this process, a local process pool, or a
``dask.distributed`` cluster), so the same seed gives the same table bit for bit on every path.
"""

from __future__ import annotations

import csv
import itertools
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from formation import law as law_mod
from formation.analysis import equilibrium
from formation.errors import check_choice
from formation.graph import Formation
from formation.scenarios import Scenario, get_scenario
from formation.simulate import SETTLING_BAND

OUTCOMES = ("desired", "mirrored", "other", "not converged")
METHODS = ("DOP853", "RK45", "RK23")  # scipy's explicit adaptive Runge-Kutta methods
SHAPE_TOL = 1e-3  # m and m^2: a final state this close to an equilibrium counts as reaching it


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep.

    Attributes
    ----------
    scenario : str
        Scenario name; its formation, desired shape and parameters are the base.
    runs : int
        Random starts per parameter setting.
    seed : int
    law, potential : str
    t_final : float
        Horizon, s.
    dt : float
        Recording grid for settling times and the all-pair minimum distance, s.
    spread : float or None
        Starts are uniform in a square of half-width ``spread`` (m) around the origin; default
        1.2 x the largest desired edge.
    min_gap : float or None
        Every pair of robots starts at least this far apart (m); default 1.2 delta.
    params : dict
        Parameter grid, e.g. ``{"k_t": [0.0, 5.0]}``: every combination is swept with the same
        starts. Keys are :class:`formation.graph.Formation` fields.
    rtol, atol : float
        DOP853 tolerances.
    speed_tol : float
        A run is frozen once every robot moves slower than this, m/s.
    chunk_size : int
        Runs integrated together (and the unit of parallel work).
    law_options : dict
        Extra keyword arguments of :func:`formation.law.control`.
    """

    scenario: str
    runs: int
    seed: int = 0
    law: str = "printed"
    potential: str = "quadratic"
    t_final: float = 30.0
    dt: float = 0.01
    spread: float | None = None
    min_gap: float | None = None
    params: dict = field(default_factory=dict)
    rtol: float = 1e-10
    atol: float = 1e-12
    speed_tol: float = 1e-10
    chunk_size: int = 1000
    law_options: dict = field(default_factory=dict)

    def __post_init__(self):
        get_scenario(self.scenario)
        check_choice("law", self.law, law_mod.LAWS)
        check_choice("potential", self.potential, law_mod.POTENTIALS)
        if not (isinstance(self.runs, int) and self.runs > 0):
            raise ValueError(f"runs must be a positive integer, got {self.runs!r}")
        for name in ("t_final", "dt", "rtol", "atol", "speed_tol"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if self.chunk_size < 1:
            raise ValueError(f"chunk_size must be >= 1, got {self.chunk_size!r}")

    def settings(self) -> list[dict]:
        """Every parameter combination of the grid (one empty dict without a grid)."""
        keys = sorted(self.params)
        values = [list(np.atleast_1d(self.params[k])) for k in keys]
        return [dict(zip(keys, combo)) for combo in itertools.product(*values)]


def random_starts(
    scenario: Scenario,
    runs: int,
    seed: int,
    spread: float | None = None,
    min_gap: float | None = None,
) -> np.ndarray:
    """(runs, N, 2) uniform random starts with every pair at least ``min_gap`` apart."""
    n = scenario.formation.n_robots
    spread = spread or 1.2 * float(scenario.desired_lengths.max())
    min_gap = min_gap or 1.2 * scenario.formation.delta
    rng = np.random.default_rng(seed)
    accepted: list[np.ndarray] = []
    count = 0
    for _ in range(1000):
        trial = rng.uniform(-spread, spread, size=(2 * runs, n, 2))
        d = np.linalg.norm(trial[:, :, None] - trial[:, None], axis=-1)
        d[:, np.arange(n), np.arange(n)] = np.inf
        ok = trial[d.min(axis=(1, 2)) > min_gap]
        accepted.append(ok)
        count += len(ok)
        if count >= runs:
            return np.concatenate(accepted)[:runs]
    raise ValueError(
        f"could not place {n} robots {min_gap:g} m apart in a square of half-width "
        f"{spread:g} m; increase spread"
    )


def integrate_batch(
    formation: Formation,
    starts: np.ndarray,
    t_final: float,
    dt: float,
    law: str = "printed",
    potential: str = "quadratic",
    rtol: float = 1e-10,
    atol: float = 1e-12,
    speed_tol: float = 1e-10,
    window: float = 1.0,
    law_options: dict | None = None,
    method: str = "DOP853",
):
    """Integrate B independent runs of the single-integrator loop P_dot = U(P).

    ``window`` (s) is how often converged runs are frozen and dropped from the batch; ``method``
    is one of scipy's explicit solvers in :data:`METHODS` ("DOP853" default, "RK23" for loose
    tolerances on large formations), run by ``scipy.integrate.solve_ivp``.

    Returns
    -------
    final : (B, N, 2) positions at t_final, m
    edge_lengths : (B, T, E) float32 on the grid 0, dt, ..., m (single precision halves the
        memory traffic, 25 % of a sweep's time; for the 2 % settling band it is ample, and
        exact final lengths come from ``final``). A transposed view of a (B, E, T) array.
    min_pair : (B,) smallest distance over all pairs and grid times, m
    converged : (B,) every robot slower than speed_tol at the end
    """
    opts = law_options or {}
    p0 = law_mod.check_positions(formation, starts)
    b, n = p0.shape[:2]
    grid = dt * np.arange(int(np.floor(t_final / dt + 1e-9)) + 1)
    ei, ej = formation.edge_index
    lengths = np.empty((b, len(ei), len(grid)), dtype=np.float32)  # time last: written by rows
    min_pair = np.full(b, np.inf)
    state = p0.copy()
    active = np.arange(b)
    start_k = 0
    check_choice("method", method, METHODS)
    velocity = law_mod.control_function(formation, law, potential, **opts)

    small = n <= law_mod.DENSE_PAIRS_UP_TO  # all pairs at once; edges are some of them
    if small:
        pa, pb = np.triu_indices(n, 1)
        edge_pair = np.ravel_multi_index((np.minimum(ei, ej), np.maximum(ei, ej)), (n, n))
        edge_pair = np.searchsorted(np.ravel_multi_index((pa, pb), (n, n)), edge_pair)

    def record(run_ids, traj, k0):  # traj (B, N, 2, K): the samples grid[k0 : k0 + K]
        x, y = traj[:, :, 0], traj[:, :, 1]
        one, other = (pa, pb) if small else (ei, ej)
        dx, dy = x[:, one] - x[:, other], y[:, one] - y[:, other]
        dist = np.sqrt(dx * dx + dy * dy)  # (B, pairs or edges, K); 3x faster than np.hypot
        if small:
            lengths[run_ids, :, k0 : k0 + traj.shape[-1]] = dist[:, edge_pair]
            closest = dist.min(axis=(1, 2))
        else:
            lengths[run_ids, :, k0 : k0 + traj.shape[-1]] = dist
            closest = law_mod.min_pair_distance(np.moveaxis(traj, -1, 1))[0].min(axis=1)
        min_pair[run_ids] = np.minimum(min_pair[run_ids], closest)

    record(active, state[..., None], 0)
    while start_k < len(grid) - 1 and active.size:
        stop_k = min(len(grid) - 1, start_k + max(1, int(round(window / dt))))
        t_eval = grid[start_k : stop_k + 1]
        shape = (active.size, n, 2)

        def rhs(_, y, shape=shape):
            return velocity(y.reshape(shape)).ravel()

        with np.errstate(all="ignore"):  # rejected trial steps may leave the domain
            sol = solve_ivp(
                rhs,
                (t_eval[0], t_eval[-1]),
                state[active].ravel(),
                method=method,
                t_eval=t_eval,
                rtol=rtol,
                atol=atol,
            )
        if sol.status != 0 or not np.all(np.isfinite(sol.y)):
            raise RuntimeError(
                f"{method} failed between t = {t_eval[0]:g} and {t_eval[-1]:g} s: {sol.message}"
            )
        traj = sol.y.reshape(*shape, len(t_eval))  # a view: (B, N, 2, K)
        record(active, traj[..., 1:], start_k + 1)
        state[active] = traj[..., -1]
        speed = np.abs(velocity(state[active])).max(axis=(1, 2))
        settled = speed < speed_tol
        if settled.any() and stop_k < len(grid) - 1:  # frozen: the rest of the grid is constant
            done = active[settled]
            lengths[done, :, stop_k + 1 :] = lengths[done, :, stop_k][..., None]
        active = active[~settled]
        start_k = stop_k
    lengths = lengths.transpose(0, 2, 1)
    speed = np.abs(law_mod.control(formation, state, law, potential, **opts)).max(axis=(1, 2))
    return state, lengths, min_pair, speed < 1e3 * speed_tol


def settling_times(grid: np.ndarray, lengths: np.ndarray, rows: int = 32) -> np.ndarray:
    """(B,) first time after which every edge stays within 2 % of its final length, s.

    NaN for a run still outside the band at the last sample. ``rows`` runs are checked at a
    time, which keeps the temporaries in cache (6x faster than all runs at once, measured).
    """
    b, t_count, _ = lengths.shape
    last = np.full(b, -1)  # last sample outside the band, -1: never
    for lo in range(0, b, rows):
        block = lengths[lo : lo + rows]
        final = block[:, -1:, :]
        outside = np.any(np.abs(block - final) > SETTLING_BAND * final, axis=2)  # (rows, T)
        hit = outside.any(axis=1)
        last[lo : lo + rows] = np.where(hit, t_count - 1 - np.argmax(outside[:, ::-1], axis=1), -1)
    t = grid[np.minimum(last + 1, t_count - 1)]
    t[last == t_count - 1] = np.nan
    return t


def _run_chunk(spec: SweepSpec, setting: dict, starts: np.ndarray, reference) -> dict:
    """Integrate one chunk and reduce it to table columns (picklable for pools and Dask)."""
    scenario = get_scenario(spec.scenario)
    f = scenario.formation.with_params(**setting) if setting else scenario.formation
    final, lengths, min_pair, converged = integrate_batch(
        f,
        starts,
        spec.t_final,
        spec.dt,
        spec.law,
        spec.potential,
        spec.rtol,
        spec.atol,
        spec.speed_tol,
        law_options=spec.law_options,
    )
    grid = spec.dt * np.arange(lengths.shape[1])
    areas = law_mod.signed_areas(f, final)
    final_lengths = law_mod.edge_lengths(f, final)
    ref_lengths, ref_areas = reference
    same = np.abs(final_lengths - ref_lengths).max(axis=1) < SHAPE_TOL
    desired = same & (np.abs(areas - ref_areas).max(axis=1) < SHAPE_TOL)
    mirrored = same & (np.abs(areas + ref_areas).max(axis=1) < SHAPE_TOL)
    outcome = np.where(desired, "desired", np.where(mirrored, "mirrored", "other"))
    outcome = np.where(converged, outcome, "not converged")
    return {
        "converged": converged,
        "outcome": outcome,
        "max_edge_error": np.abs(final_lengths - scenario.desired_lengths).max(axis=1),
        "settling_time": settling_times(grid, lengths),
        "min_pair_distance": min_pair,
        "final_lengths": final_lengths,
        "final_areas": areas,
    }


@dataclass
class SweepTable:
    """One row per run. ``columns`` maps a column name to a numpy array of length ``rows``."""

    spec: SweepSpec
    columns: dict

    @property
    def rows(self) -> int:
        return len(self.columns["run"])

    def summary(self) -> str:
        """Counts of outcomes and the spread of settling times and minimum distances."""
        lines = [
            f"{self.spec.scenario}, {self.spec.law} law: {self.rows} runs "
            f"(seed {self.spec.seed}, {self.spec.t_final:g} s)"
        ]
        keys = [k for k in self.columns if k.startswith("param_")]
        settings = sorted({tuple(self.columns[k][r] for k in keys) for r in range(self.rows)})
        for setting in settings:
            mask = np.ones(self.rows, bool)
            for k, v in zip(keys, setting):
                mask &= self.columns[k] == v
            label = ", ".join(f"{k[6:]}={v:g}" for k, v in zip(keys, setting)) or "base"
            counts = ", ".join(
                f"{o} {int(np.sum(self.columns['outcome'][mask] == o))}" for o in OUTCOMES
            )
            st = self.columns["settling_time"][mask]
            dmin = self.columns["min_pair_distance"][mask]
            lines.append(
                f"  {label}: {counts}; settling median {np.nanmedian(st):.3f} s; "
                f"min pair distance {dmin.min():.4f} m "
                f"(delta {get_scenario(self.spec.scenario).formation.delta:g} m, "
                f"{int(np.sum(dmin < get_scenario(self.spec.scenario).formation.delta))}"
                " runs closer)"
            )
        return "\n".join(lines)

    def write(self, path) -> Path:
        """Write the table: CSV for ``.csv``, Parquet for ``.parquet`` (needs pyarrow)."""
        path = Path(path)
        if path.suffix == ".csv":
            with path.open("w", newline="") as fh:
                writer = csv.writer(fh)
                writer.writerow(list(self.columns))
                for r in range(self.rows):
                    writer.writerow([_cell(self.columns[k][r]) for k in self.columns])
        elif path.suffix == ".parquet":
            try:
                import pyarrow as pa
                import pyarrow.parquet as pq
            except ImportError:
                raise ImportError(
                    "writing Parquet needs pyarrow: pip install "
                    "'formation[cluster]', or write a .csv file"
                ) from None
            pq.write_table(pa.table({k: np.asarray(v) for k, v in self.columns.items()}), path)
        else:
            raise ValueError(f"unknown table format {path.suffix!r}; use .csv or .parquet")
        return path


def _cell(value):
    if isinstance(value, float | np.floating):
        return repr(float(value))
    if isinstance(value, np.bool_ | bool):
        return str(bool(value))
    return str(value)


def run_sweep(
    spec: SweepSpec, client=None, workers: int | None = None, progress: bool = False
) -> SweepTable:
    """Run every chunk of the sweep and assemble the table.

    Parameters
    ----------
    spec : SweepSpec
    client : dask.distributed.Client, optional
        Run the chunks on this Dask cluster instead of locally.
    workers : int, optional
        Local processes (default: the machine's cores; 1 runs in this process).
    progress : bool
        Show a progress bar (tqdm) on the terminal.
    """
    scenario = get_scenario(spec.scenario)
    starts = random_starts(scenario, spec.runs, spec.seed, spec.spread, spec.min_gap)
    jobs = []
    for setting in spec.settings():
        f = scenario.formation.with_params(**setting) if setting else scenario.formation
        eq = equilibrium(f, scenario.desired_shape, spec.law, spec.potential)
        reference = (eq.edge_lengths, eq.signed_areas)
        for lo in range(0, spec.runs, spec.chunk_size):
            jobs.append((setting, lo, starts[lo : lo + spec.chunk_size], reference))
    results = _execute(spec, jobs, client, workers, progress)
    return _assemble(spec, scenario, jobs, results)


def _execute(spec, jobs, client, workers, progress):
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), desc=f"sweep {spec.scenario}", unit="chunk")
    if client is not None:
        futures = client.map(
            _run_chunk,
            [spec] * len(jobs),
            [j[0] for j in jobs],
            [j[2] for j in jobs],
            [j[3] for j in jobs],
            pure=False,
        )
        from dask.distributed import as_completed

        for _ in as_completed(futures):
            bar and bar.update()
        results = client.gather(futures)
    else:
        workers = workers or os.cpu_count() or 1
        if workers == 1 or len(jobs) == 1:
            results = []
            for job in jobs:
                results.append(_run_chunk(spec, job[0], job[2], job[3]))
                bar and bar.update()
        else:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                futures = [pool.submit(_run_chunk, spec, j[0], j[2], j[3]) for j in jobs]
                results = []
                for fut in futures:
                    results.append(fut.result())
                    bar and bar.update()
    if bar is not None:
        bar.close()
    return results


def _assemble(spec, scenario, jobs, results) -> SweepTable:
    f = scenario.formation
    columns: dict[str, list] = {"run": []}
    keys = sorted(spec.params)
    for k in keys:
        columns[f"param_{k}"] = []
    for (setting, lo, starts, _), res in zip(jobs, results):
        count = len(starts)
        columns["run"].append(np.arange(lo, lo + count))
        for k in keys:
            columns[f"param_{k}"].append(np.full(count, float(setting[k])))
        for name in (
            "converged",
            "outcome",
            "max_edge_error",
            "settling_time",
            "min_pair_distance",
        ):
            columns.setdefault(name, []).append(res[name])
        for e, name in enumerate(f.edge_names()):
            columns.setdefault(f"edge_{name}", []).append(res["final_lengths"][:, e])
        for t, name in enumerate(f.triplet_names()):
            columns.setdefault(f"area_{name}", []).append(res["final_areas"][:, t])
    return SweepTable(spec, {k: np.concatenate(v) for k, v in columns.items()})


__all__ = [
    "OUTCOMES",
    "SweepSpec",
    "SweepTable",
    "integrate_batch",
    "random_starts",
    "run_sweep",
    "settling_times",
]

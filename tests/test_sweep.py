"""Sweeps: identical tables on every execution path, accuracy against single CVODES runs."""

import csv
import json

import numpy as np
import pytest

from formation.cli import main
from formation.scenarios import get_scenario
from formation.simulate import simulate
from formation.sweep import SweepSpec, random_starts, run_sweep

# DOP853 at rtol 1e-10 vs CVODES at rtol 1e-10: final states agree far below 1e-6 m.
AGREEMENT = 1e-6
SPEC = SweepSpec("paper-1", runs=12, seed=7, t_final=8.0, chunk_size=5)


@pytest.fixture(scope="module")
def local_table():
    return run_sweep(SPEC, workers=1)


def _assert_identical(a, b):
    assert list(a.columns) == list(b.columns)
    for k in a.columns:
        np.testing.assert_array_equal(a.columns[k], b.columns[k], err_msg=k)


def test_process_pool_gives_the_identical_table(local_table):
    _assert_identical(local_table, run_sweep(SPEC, workers=2))


def test_dask_local_cluster_gives_the_identical_table(local_table):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        with distributed.Client(cluster) as client:
            _assert_identical(local_table, run_sweep(SPEC, client=client))


def test_rows_match_single_cvodes_runs(local_table):
    s = get_scenario("paper-1")
    starts = random_starts(s, SPEC.runs, SPEC.seed)
    grid_points = int(round(SPEC.t_final / SPEC.dt)) + 1
    for run in (0, 5, 11):
        poses = np.column_stack([starts[run], np.zeros(4)])
        r = simulate(s.formation, poses, SPEC.t_final, n_samples=grid_points)
        for e, name in enumerate(s.formation.edge_names()):
            assert local_table.columns[f"edge_{name}"][run] == pytest.approx(
                r.edge_lengths[-1, e], abs=AGREEMENT
            )
        assert local_table.columns["min_pair_distance"][run] == pytest.approx(
            r.min_pair_distance.min(), abs=AGREEMENT
        )
        assert abs(local_table.columns["settling_time"][run] - r.settling_time) <= SPEC.dt + 1e-9


def test_outcomes_are_consistent_with_the_equilibrium(local_table):
    from formation.analysis import equilibrium

    s = get_scenario("paper-1")
    eq = equilibrium(s.formation, s.desired_shape)
    desired = local_table.columns["outcome"] == "desired"
    assert desired.any()
    np.testing.assert_allclose(
        local_table.columns["edge_1-3"][desired], eq.edge_lengths[4], atol=1e-3
    )
    assert set(local_table.columns["outcome"]) <= {"desired", "mirrored", "other", "not converged"}


def test_parameter_grid_reuses_the_starts():
    spec = SweepSpec("paper-1", runs=4, seed=2, t_final=4.0, params={"k_t": [0.0, 5.0]})
    table = run_sweep(spec, workers=1)
    assert table.rows == 8
    assert sorted(set(table.columns["param_k_t"])) == [0.0, 5.0]
    assert "k_t=0" in table.summary() and "k_t=5" in table.summary()


def test_tables_written_as_csv_and_parquet(local_table, tmp_path):
    path = local_table.write(tmp_path / "t.csv")
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == SPEC.runs
    assert float(rows[3]["min_pair_distance"]) == local_table.columns["min_pair_distance"][3]
    pq = pytest.importorskip("pyarrow.parquet")
    back = pq.read_table(local_table.write(tmp_path / "t.parquet")).to_pydict()
    np.testing.assert_array_equal(back["settling_time"], local_table.columns["settling_time"])


def test_sweep_cli_json(capsys, tmp_path):
    out_file = tmp_path / "s.csv"
    argv = [
        "sweep",
        "paper-1",
        "--runs",
        "6",
        "--seed",
        "7",
        "--t-final",
        "4",
        "--workers",
        "1",
        "--out",
        str(out_file),
        "--json",
    ]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert sum(out["outcomes"].values()) == 6 and out_file.exists()


def test_bad_sweep_input():
    with pytest.raises(ValueError, match="runs must be a positive integer"):
        SweepSpec("paper-1", runs=0)
    with pytest.raises(KeyError, match="unknown scenario"):
        SweepSpec("nope", runs=3)
    assert main(["sweep", "paper-1", "--runs", "2", "--out", "x.txt"]) == 2


def test_settling_times_equal_a_sample_by_sample_scan(rng):
    from formation.sweep import SETTLING_BAND, settling_times

    grid = 0.1 * np.arange(50)
    lengths = 1.0 + np.exp(-grid / rng.uniform(0.2, 2.0, (70, 1)))[:, :, None] * rng.normal(
        size=(70, 1, 3)
    )
    lengths[0] = 1.0  # never outside the band: settled at t = 0
    lengths[1, -1] = 2.0  # outside until the last sample: compared with itself, settles there
    lengths[2, -1] += 1.0  # a jump at the end: outside up to the sample before

    def by_hand(run):
        final = run[-1]
        outside = [
            k for k in range(len(grid)) if np.any(np.abs(run[k] - final) > SETTLING_BAND * final)
        ]
        if not outside:
            return grid[0]
        return np.nan if outside[-1] == len(grid) - 1 else grid[outside[-1] + 1]

    expected = [by_hand(run) for run in lengths]
    np.testing.assert_array_equal(settling_times(grid, lengths, rows=8), expected)
    assert settling_times(grid, lengths)[0] == 0.0


def test_control_function_matches_control_on_every_backend(rng):
    from formation import law

    f = get_scenario("paper-2-designed").formation
    p = get_scenario("paper-2-designed").desired_shape + rng.normal(0, 0.05, (4, 2))
    for backend in ("auto", "numpy"):
        fn = law.control_function(f, "gradient", "linear", backend=backend)
        np.testing.assert_allclose(
            fn(p), law.control(f, p, "gradient", "linear", backend="numpy"), rtol=1e-12
        )
    avoid = law.control_function(f, avoid_radius=3.5)
    np.testing.assert_array_equal(avoid(p), law.control(f, p, avoid_radius=3.5))
    with pytest.raises(TypeError, match="avoid_raduis"):
        law.control_function(f, avoid_raduis=1.0)

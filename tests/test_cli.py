"""The `formation` command line: JSON round trip against the Python API, clear errors."""

import json
import subprocess
import sys

import numpy as np
import pytest

import formation as fm
from formation.analysis import equilibrium
from formation.cli import main
from formation.design import k_for_length
from formation.scenarios import get_scenario


def run_json(capsys, *argv):
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_simulate_json_matches_the_api(capsys):
    out = run_json(capsys, "simulate", "paper-1", "--law", "gradient", "--t-final", "5")
    s = get_scenario("paper-1")
    r = fm.simulate(s.formation, s.initial_poses, 5.0, law="gradient")
    assert list(out["final_edge_lengths"]) == ["1-2", "2-3", "3-4", "4-1", "1-3"]
    np.testing.assert_allclose(list(out["final_edge_lengths"].values()), r.edge_lengths[0, -1])
    np.testing.assert_allclose(list(out["final_signed_areas"].values()), r.signed_areas[0, -1])
    assert out["min_pair_distance"] == pytest.approx(r.min_pair_distance.min())
    assert out["settling_time"] == pytest.approx(r.settling_time[0])
    assert out["converged"] is True


KEYS = {
    "scenario",
    "law",
    "engine",
    "t_final",
    "final_edge_lengths",
    "final_signed_areas",
    "min_pair_distance",
    "settling_time",
    "converged",
}


@pytest.mark.parametrize(
    "engine, extra",
    [
        ("cvodes", []),
        ("batch", []),
        ("zoh", ["--control-period", "0.05", "--max-wheel-speed", "10"]),
        ("mujoco", []),
        ("kinematic", []),  # the old name of cvodes
    ],
)
def test_every_engine_gives_the_same_json_keys(capsys, engine, extra):
    argv = ["simulate", "paper-1-designed", "--engine", engine, "--t-final", "20", *extra]
    out = run_json(capsys, *argv)
    assert set(out) == KEYS
    assert out["engine"] == ("cvodes" if engine == "kinematic" else engine)
    tol = 2e-3 if engine == "mujoco" else 1e-6  # physics: rollers slip and the servos lag
    np.testing.assert_allclose(list(out["final_edge_lengths"].values()), 1.0, atol=tol)


def test_law_options_reach_every_command(capsys):
    s = get_scenario("paper-1")
    law = fm.Law("gradient", avoid_radius=1.0)
    out = run_json(capsys, "equilibrium", "paper-1", "--law", "gradient", "--avoid-radius", "1")
    e = equilibrium(s.formation, s.desired_shape, law)
    np.testing.assert_allclose(list(out["edge_lengths"].values()), e.edge_lengths, rtol=1e-12)
    out = run_json(capsys, "stability", "paper-1", "--potential", "linear")
    assert out["max_control_period"] == pytest.approx(
        fm.stability(s.formation, s.desired_shape, fm.Law(attraction="linear")).max_control_period
    )


def test_equilibrium_and_design_json(capsys):
    out = run_json(capsys, "equilibrium", "paper-2")
    e = equilibrium(get_scenario("paper-2").formation, get_scenario("paper-2").desired_shape)
    np.testing.assert_allclose(list(out["edge_lengths"].values()), e.edge_lengths, rtol=1e-12)
    assert list(out["signed_areas"]) == ["1-2-3", "1-3-4"]
    out = run_json(capsys, "design", "--distance", "1", "--delta", "0.2", "--potential", "linear")
    assert out["k"] == pytest.approx(k_for_length(1.0, 0.2, "linear"))
    # the paper's k = 0.85175781 is Eq. 13's k for 1 m at delta = 0.2 m, to 2e-5 (see errata)
    assert out["k"] == pytest.approx(0.85175781, abs=2e-5)


def test_scenarios_lists_the_paper_experiments(capsys):
    out = run_json(capsys, "scenarios")
    assert {"paper-1", "paper-2", "paper-1-designed", "paper-2-designed"} <= set(out)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["simulate", "nope"], "unknown scenario 'nope'"),
        (["design", "--distance", "0.3", "--delta", "0.5"], "must exceed the safety distance"),
        (["simulate", "paper-1", "--control-period", "0.05", "--engine", "cvodes"], "diverged"),
        (["simulate", "paper-1", "--engine", "batch", "--max-wheel-speed", "5"], "use engine"),
    ],
)
def test_user_errors_exit_nonzero_with_one_line(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_console_script_rejects_bad_values():
    proc = subprocess.run(
        [sys.executable, "-m", "formation.cli", "simulate", "paper-1", "--t-final", "-3"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert "must be a positive number" in proc.stderr and "Traceback" not in proc.stderr


def test_sweep_json_counts_outcomes(capsys, tmp_path):
    out = run_json(
        capsys,
        "sweep",
        "paper-1",
        "--runs",
        "6",
        "--t-final",
        "5",
        "--workers",
        "1",
        "--out",
        str(tmp_path / "t.csv"),
    )
    assert out["runs"] == 6 and sum(out["outcomes"].values()) == 6
    assert set(out["outcomes"]) == {"desired", "mirrored", "other", "not converged", "diverged"}
    assert (tmp_path / "t.csv").read_text().startswith("run,")


def test_a_closed_pipe_exits_quietly():
    proc = subprocess.run(
        f"{sys.executable} -m formation.cli simulate paper-1 --t-final 1 --json | head -1",
        shell=True,
        capture_output=True,
        text=True,
    )
    assert proc.stdout.strip() == "{" and proc.stderr == ""

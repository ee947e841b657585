"""The `formation` command line: JSON round trip against the Python API, clear errors."""

import json
import subprocess
import sys

import numpy as np
import pytest

from formation.analysis import equilibrium
from formation.cli import main
from formation.design import k_for_length
from formation.scenarios import get_scenario
from formation.simulate import LoopOptions, simulate


def run_json(capsys, *argv):
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_simulate_json_matches_the_api(capsys):
    out = run_json(capsys, "simulate", "paper-1", "--law", "gradient", "--t-final", "5")
    s = get_scenario("paper-1")
    r = simulate(s.formation, s.initial_poses, 5.0, options=LoopOptions(law="gradient"))
    assert list(out["final_edge_lengths"]) == ["1-2", "2-3", "3-4", "4-1", "1-3"]
    np.testing.assert_allclose(list(out["final_edge_lengths"].values()), r.edge_lengths[-1])
    np.testing.assert_allclose(list(out["final_signed_areas"].values()), r.signed_areas[-1])
    assert out["min_pair_distance"] == pytest.approx(r.min_pair_distance.min())
    assert out["settling_time"] == pytest.approx(r.settling_time)
    assert out["converged"] is True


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
        (["simulate", "paper-1", "--control-period", "0.05", "--t-final", "3"], "diverged"),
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

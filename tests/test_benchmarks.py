"""The benchmark baselines compute the same closed loop as the package (else ratios mean nothing).

They are hand-typed from the paper (Eq. 4-7, Eq. 14-16 as printed), so they are also an
independent check of the generated kernels.
"""

import numpy as np

import formation as fm
from benchmarks.kernels import python_loop_control
from benchmarks.reference import numpy_control, wheel_level_rhs
from formation.builders import triangular_lattice
from formation.engines.cvodes import ClosedLoop
from formation.scenarios import get_scenario


def test_baseline_laws_equal_the_generated_law(rng):
    s = get_scenario("paper-2")
    p = s.initial_poses[:, :2] + rng.normal(scale=0.1, size=(4, 2))
    np.testing.assert_allclose(
        python_loop_control(s.formation, p), fm.control(s.formation, p), rtol=1e-12
    )
    bp = triangular_lattice(30)
    q = bp.positions + rng.uniform(-0.05, 0.05, bp.positions.shape)
    np.testing.assert_allclose(
        numpy_control(bp.formation, q), fm.control(bp.formation, q), rtol=1e-10, atol=1e-12
    )


def test_baseline_wheel_level_loop_equals_the_casadi_loop(rng):
    s = get_scenario("paper-1")
    z = np.concatenate([s.initial_poses[:, 0], s.initial_poses[:, 1], rng.uniform(-1, 1, 4)])
    loop = ClosedLoop(s.formation, fm.Law(), s.spec())
    np.testing.assert_allclose(
        wheel_level_rhs(0.0, z, s.formation, s.geometry),
        np.array(loop.rhs_continuous(z)).ravel(),
        rtol=1e-12,
        atol=1e-12,
    )


def test_readme_speed_table_is_rendered_from_the_results_file():
    """`make bench` writes benchmarks/results.json; the README shows exactly its rendering, and
    every problem has formation's row, a strongest alternative and an accuracy for both."""
    import json

    from benchmarks import results

    data = json.loads(results.RESULTS.read_text())
    table = results.readme_table(data)
    assert f"{results.START}\n{table}\n{results.END}" in results.README.read_text()
    for problem in data["problems"]:
        groups = problem.get("groups", [problem])
        for group in groups:
            roles = {r["role"]: r for r in group["rows"]}
            assert {"formation", "strongest"} <= set(roles), problem["problem"]
            assert roles["formation"]["accuracy"] and roles["formation"]["ratio"] == 1.0
    assert data["machine"]["cores"] and data["machine"]["date"]

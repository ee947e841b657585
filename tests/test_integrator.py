"""The compiled Dormand-Prince integrator of the batch engine, against SciPy and sympy.

Its tableau is proved in derivations/tableau.py (order conditions from rooted trees); here the
proof is checked to fail on a wrong coefficient, the constants are compared with SciPy's RK45,
and the integrator with SciPy's RK45 on the same law.
"""

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import RK45, solve_ivp

import formation as fm
from derivations import tableau
from formation import native
from formation.scenarios import get_scenario
from formation.studies import random_starts

pytestmark = pytest.mark.skipif(not native.available(), reason="no C compiler on this machine")

SCEN = get_scenario("paper-1")
TIMES = np.linspace(0.0, 8.0, 801)


def _scipy_rk45(law, start, times, rtol=1e-10, atol=1e-12):
    n = start.shape[0]
    sol = solve_ivp(
        lambda _, y: law(y.reshape(n, 2)).ravel(),
        (times[0], times[-1]),
        start.ravel(),
        method="RK45",
        t_eval=times,
        rtol=rtol,
        atol=atol,
    )
    return sol.y.T.reshape(len(times), n, 2), sol.nfev


def test_tableau_is_scipys_rk45():
    a = np.array([[float(v) for v in row + [0] * (7 - len(row))] for row in tableau.A])
    assert np.array_equal(a[1:6, :5], RK45.A[1:, :])
    assert np.array_equal(a[6, :6], RK45.B)
    assert np.array_equal([float(v) for v in tableau.E], RK45.E)
    assert np.array_equal([[float(v) for v in row] for row in tableau.P], RK45.P)
    assert np.array_equal([float(v) for v in tableau.C[:6]], RK45.C)


def test_order_proof_rejects_a_wrong_coefficient(monkeypatch):
    tableau.check()  # the real tableau passes
    wrong = [list(row) for row in tableau.A]
    wrong[3][2] += sp.Rational(1, 10**6)
    monkeypatch.setattr(tableau, "A", wrong)
    with pytest.raises(AssertionError):
        tableau.check()
    monkeypatch.undo()
    dense = [list(row) for row in tableau.P]
    dense[2][3] += sp.Rational(1, 10**6)
    monkeypatch.setattr(tableau, "P", dense)
    with pytest.raises(AssertionError, match="dense output"):
        tableau.check()


def test_generated_c_carries_the_tableau():
    text = native.SOURCE.read_text()
    assert "9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0" in text  # row 6 of A
    assert "-71.0 / 57600.0, 0.0, 71.0 / 16695.0" in text  # E


@pytest.mark.parametrize(
    "law",
    [fm.Law(), fm.Law("gradient"), fm.Law(avoid_radius=1.0), fm.Law(attraction="linear")],
    ids=["printed", "gradient", "barrier", "linear"],
)
def test_each_run_is_scipys_rk45(law):
    """Without freezing a run is solve_ivp(RK45) on the same law to 1e-10 m, alone or in a batch.

    Alone, the law is evaluated for one formation as SciPy's calls do; in a batch it is
    vectorised across runs, which rounds differently and can flip a step decision, so the
    batch agrees to the integration error instead.
    """
    starts = random_starts(SCEN.formation, 24, seed=3, spread=1.4, min_gap=0.7)
    compiled = law.function(SCEN.formation)
    batch, _, status = compiled.integrate(starts, TIMES, speed_tol=0.0)
    assert not status.any()
    for r in (0, 7, 23):
        alone, evaluations, _ = compiled.integrate(starts[r : r + 1], TIMES, speed_tol=0.0)
        reference, nfev = _scipy_rk45(compiled, starts[r], TIMES)
        assert np.abs(alone[0] - reference).max() < 1e-10
        assert abs(evaluations[0] - nfev) <= 0.01 * nfev  # the same steps
        assert np.abs(batch[r] - reference).max() < 1e-8


def test_batch_engine_agrees_with_cvodes():
    """DOPRI5 at rtol 1e-10 vs CVODES at rtol 1e-10, on the recording grid, to 1e-7 m."""
    s = get_scenario("paper-2")
    batch = fm.simulate(s.formation, s.initial_poses, 10.0, engine="batch", method="DOPRI5")
    cvodes = fm.simulate(s.formation, s.initial_poses, 10.0, engine="cvodes")
    assert np.abs(batch.positions - cvodes.positions).max() < 1e-7


def test_frozen_runs_are_at_rest_and_hold_their_state():
    starts = random_starts(SCEN.formation, 6, seed=5, spread=1.4, min_gap=0.7)
    compiled = fm.Law().function(SCEN.formation)
    times = np.linspace(0.0, 30.0, 301)
    free, evals_free, _ = compiled.integrate(starts, times, speed_tol=0.0)
    frozen, evals_frozen, _ = compiled.integrate(starts, times, speed_tol=1e-6)
    assert (evals_frozen < evals_free).all()  # every run stopped early
    speeds = np.abs(compiled(frozen[:, -1])).max(axis=(1, 2))
    assert (speeds < 1e-6).all()
    last = frozen[:, -1:]
    held = (frozen == last).all(axis=(2, 3))  # (B, T): samples equal to the final state
    assert held[:, -20:].all()
    # frozen at speed v of a run converging at rate >= 1/s: within ~v of the free solution
    assert np.abs(frozen[:, -1] - free[:, -1]).max() < 1e-5


def test_threads_share_the_runs():
    starts = random_starts(SCEN.formation, 40, seed=8, spread=1.4, min_gap=0.7)
    compiled = fm.Law().function(SCEN.formation)
    one, e1, _ = compiled.integrate(starts, TIMES, speed_tol=1e-10, threads=1)
    two, e2, _ = compiled.integrate(starts, TIMES, speed_tol=1e-10, threads=2)
    assert np.abs(one - two).max() < 1e-9


def test_a_run_out_of_steps_is_reported():
    compiled = fm.Law().function(SCEN.formation)
    start = SCEN.initial_poses[None, :, :2]
    _, _, status = compiled.integrate(start, TIMES, max_steps=3)
    assert status.tolist() == [2] and native.RUN_FAILURES[2] == "Too many steps."


def test_a_large_single_run_shares_its_law_among_threads():
    """A formation with >= 8192 edges run alone evaluates its law on the threads (native.c
    law_in_threads): the same run to rounding."""
    from formation.builders import triangular_lattice

    bp = triangular_lattice(3200)
    assert len(bp.formation.edges) >= 8192
    start = bp.positions + np.random.default_rng(1).uniform(-0.1, 0.1, bp.positions.shape)
    compiled = fm.Law().function(bp.formation)
    times = np.array([0.0, 0.5])
    one, e1, _ = compiled.integrate(start[None], times, 1e-6, 1e-9, threads=1)
    two, e2, _ = compiled.integrate(start[None], times, 1e-6, 1e-9, threads=2)
    assert np.abs(one - two).max() < 1e-9 and abs(int(e1[0]) - int(e2[0])) <= 12
    assert np.abs(one[0, -1] - start).max() > 1e-3  # it moved

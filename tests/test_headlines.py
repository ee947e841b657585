"""The README's headline numbers, computed here: if a change moves one, this fails and the
README must be updated with it. Each test names the README line it pins."""

import numpy as np
import pytest

import formation as fm
from formation.scenarios import get_scenario
from formation.studies import Study, run_study

RUNS, SEED = 1000, 1  # README: "1000 starts each", seed 1


@pytest.fixture(scope="module")
def area_term_study():
    return run_study(Study("paper-1", runs=RUNS, seed=SEED, params={"k_t": [0.0, 5.0]}), workers=2)


def test_area_term_outcome_shares(area_term_study):
    """README: K_T = 5: 77.5 % desired, 2.8 % mirrored, 19.7 % other; K_T = 0: 17.3 % desired,
    18.4 % mirrored, 64.3 % other (folded)."""
    t = area_term_study
    assert t.counts(t.where(k_t=5.0)) == {
        "desired": 775,
        "mirrored": 28,
        "other": 197,
        "not converged": 0,
        "diverged": 0,
    }
    assert t.counts(t.where(k_t=0.0)) == {
        "desired": 173,
        "mirrored": 184,
        "other": 643,
        "not converged": 0,
        "diverged": 0,
    }


def test_collisions_between_non_neighbours(area_term_study):
    """README: 30.7 % of runs bring robots closer than delta (K_T = 5)."""
    t = area_term_study
    close = (
        t.columns["min_pair_distance"][t.where(k_t=5.0)] < get_scenario("paper-1").formation.delta
    )
    assert int(close.sum()) == 307


def test_printed_parameters_settle_at_the_compromise_rhombus():
    """README: paper-1 (printed law) settles at sides 1.1664 m and diagonal 1.0939 m."""
    s = get_scenario("paper-1")
    e = fm.equilibrium(s.formation, s.desired_shape)
    np.testing.assert_allclose(e.edge_lengths, [1.1664] * 4 + [1.0939], atol=5e-5)


@pytest.mark.parametrize(
    "name, law, period",
    [
        ("paper-1", "printed", 0.0531),
        ("paper-1", "gradient", 0.0305),
        ("paper-2-designed", "printed", 0.0478),
    ],
)
def test_safe_control_periods(name, law, period):
    """README: 53.1 ms (paper-1, printed), 30.5 ms (gradient law), 47.8 ms (paper-2-designed)."""
    s = get_scenario(name)
    st = fm.stability(s.formation, s.desired_shape, law, s.spec())
    assert st.max_control_period == pytest.approx(period, abs=5e-5)


def test_proximity_barrier_removes_collisions():
    """README: a barrier between non-neighbours (R_s = 1 m) brings runs closer than delta to
    0 % and the desired share to 93.4 %."""
    t = run_study(Study("paper-1", runs=RUNS, seed=SEED, law=fm.Law(avoid_radius=1.0)), workers=2)
    assert int(np.sum(t.columns["min_pair_distance"] < 0.5)) == 0
    assert t.counts()["desired"] == 934

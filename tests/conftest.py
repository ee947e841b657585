"""Shared fixtures and tolerances."""

import numpy as np
import pytest

import formation as fm

#: symbolic vs generated vs CasADi: same formula, different evaluation order -> rounding only.
REL_TOL_SAME_FORMULA = 1e-12
#: central differences with step h ~ 1e-6 have truncation + rounding error ~1e-8 relative.
REL_TOL_FINITE_DIFF = 1e-6


def rhombus(k=0.85175781, s_star=-0.43301, delta=0.5, k_t=5.0, alpha=1.0) -> fm.Formation:
    """The paper's graph: 4 robots, 4 sides and the 1-3 diagonal, triplets (1,2,3), (1,3,4)."""
    return fm.Formation(
        4,
        [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)],
        [(0, 1, 2), (0, 2, 3)],
        k=k,
        s_star=s_star,
        delta=delta,
        k_t=k_t,
        alpha=alpha,
    )


@pytest.fixture
def paper1() -> fm.Formation:
    return rhombus()


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def spread_positions(rng, n=4, scale=1.5, min_gap=0.75):
    """Random positions whose every pair is at least ``min_gap`` apart."""
    while True:
        p = rng.uniform(-scale, scale, size=(n, 2))
        d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(n) * 1e9
        if d.min() > min_gap:
            return p


def pytest_collection_modifyitems(config, items):
    """The site build (tests/test_reports.py, about two minutes) first: under ``make test``
    pytest-xdist hands out one file per worker at a time, and the longest file started last
    would finish alone."""
    items.sort(key=lambda item: item.nodeid.split("::")[0] != "tests/test_reports.py")

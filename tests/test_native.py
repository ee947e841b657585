"""formation.native: the same values as the numpy and CasADi kernels, and a clean fallback."""

import os
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

import formation as fm
from formation import law, native
from formation.builders import regular_polygon, triangular_lattice
from formation.errors import NativeUnavailableError, StateError, UnknownNameError
from tests.conftest import REL_TOL_SAME_FORMULA, rhombus

pytestmark = pytest.mark.skipif(not native.available(), reason="no C compiler on this machine")


def _safe_batch(f, rng, count, spread):
    p = rng.uniform(-spread, spread, (count, f.n_robots, 2))
    i, j = f.edge_index
    ok = np.linalg.norm(p[:, i] - p[:, j], axis=-1).min(axis=1) > f.delta + 0.05
    return p[ok]


def _formations():
    lattice = triangular_lattice(30)
    return {
        "rhombus": rhombus(),
        "per-edge parameters": rhombus(
            k=[0.5, 0.9, 1.3, 0.7, 2.0], alpha=[1, 2, 0.5, 1, 3], k_t=[0.0, 4.0], s_star=[1, -2]
        ),
        "lattice": lattice.formation,
    }


@pytest.mark.parametrize("name", list(_formations()))
@pytest.mark.parametrize("law_name", fm.LAWS)
@pytest.mark.parametrize("attraction", fm.ATTRACTIONS)
def test_native_equals_numpy_kernels_on_batches(rng, name, law_name, attraction):
    f = _formations()[name]
    p = _safe_batch(f, rng, 64, 1.5 * np.sqrt(f.n_robots))
    assert len(p) > 5
    native_law = fm.Law(law_name, attraction, backend="native")
    got = native_law.control(f, p)
    expected = fm.Law(law_name, attraction, backend="numpy").control(f, p)
    scale = np.abs(expected).max()
    np.testing.assert_allclose(got, expected, rtol=0, atol=REL_TOL_SAME_FORMULA * scale)
    one = native_law.control(f, p[3])
    np.testing.assert_allclose(one, got[3], rtol=0, atol=REL_TOL_SAME_FORMULA * scale)


def test_native_equals_casadi(rng):
    f = rhombus(k=[0.5, 0.9, 1.3, 0.7, 2.0])
    p = _safe_batch(f, rng, 10, 2.0)[0]
    sym = ca.SX.sym("p", 4, 2)
    fun = ca.Function("u", [sym], [fm.Law("gradient", "linear").control(f, sym)])
    np.testing.assert_allclose(
        fm.Law("gradient", "linear", backend="native").control(f, p),
        np.array(fun(p)),
        rtol=REL_TOL_SAME_FORMULA,
        atol=1e-14,
    )


def test_native_long_edges_do_not_overflow():
    """A 1 km edge: csch^2 underflows to 0, the pull is exactly the attraction -alpha l."""
    f = fm.Formation(3, [(0, 1), (1, 2), (2, 0)], [(0, 1, 2)], k=0.85, s_star=0.0, delta=0.5)
    p = np.array([[0.0, 0.0], [1000.0, 0.0], [500.0, 800.0]])
    u = law.control(f, p, fm.Law(backend="native"))
    assert np.all(np.isfinite(u))
    np.testing.assert_allclose(u, law.control(f, p, fm.Law(backend="numpy")), rtol=1e-13)


def _barrier_formations():
    """(formation, a shape of it) with non-neighbour pairs: the rhombus (one pair, 2-4), per-edge
    k (k_p is their median), a hexagon (6 pairs) and a lattice (44 pairs)."""
    shape = np.array([[0.0, 0.0], [0.5, 0.87], [1.0, 0.0], [0.5, -0.87]])  # the 1 m rhombus
    hexagon, lattice = regular_polygon(6), triangular_lattice(12)
    return {
        "rhombus": (rhombus(), shape),
        "per-edge parameters": (_formations()["per-edge parameters"], shape),
        "hexagon": (hexagon.formation, hexagon.positions),
        "lattice": (lattice.formation, lattice.positions),
    }


def _barrier_states(f, shape, rng, count):
    """Jittered copies of ``shape`` with one random non-neighbour pair moved to 0.51-1.8 m
    apart; those in which every pair is farther apart than delta."""
    p = shape + rng.uniform(-0.3, 0.3, (count, f.n_robots, 2))
    a, b = fm.geometry.non_neighbour_pairs(f)
    pick = rng.integers(len(a), size=count)
    angle = rng.uniform(0, 2 * np.pi, count)
    r = rng.uniform(f.delta + 0.01, 1.8, count)
    p[np.arange(count), b[pick]] = (
        p[np.arange(count), a[pick]] + (r * [np.cos(angle), np.sin(angle)]).T
    )
    gap = np.linalg.norm(p[:, :, None] - p[:, None], axis=-1) + np.eye(f.n_robots) * 1e9
    return p[gap.min(axis=(1, 2)) > f.delta + 0.01]


@pytest.mark.parametrize("name", list(_barrier_formations()))
@pytest.mark.parametrize("law_name", fm.LAWS)
@pytest.mark.parametrize("attraction", fm.ATTRACTIONS)
def test_native_barrier_equals_numpy(rng, name, law_name, attraction):
    """The compiled proximity barrier: the numpy values to 1e-12 of each state's largest
    command, with pairs inside and outside R_s (the cutoff), for both laws and attractions."""
    f, shape = _barrier_formations()[name]
    p = _barrier_states(f, shape, rng, 400)[:80]
    assert len(p) > 20
    a, b = fm.geometry.non_neighbour_pairs(f)
    pair = np.linalg.norm(p[:, a] - p[:, b], axis=-1)
    for radius, width in ((0.6, None), (1.0, None), (1.5, 0.4)):
        inside = pair < radius
        assert inside.any() and (~inside).any()  # both sides of the cutoff are exercised
        options = dict(avoid_radius=radius, avoid_gain=1.7, avoid_width=width)
        native_law = fm.Law(law_name, attraction, backend="native", **options)
        expected = fm.Law(law_name, attraction, backend="numpy", **options).control(f, p)
        assert np.abs(expected - fm.Law(law_name, attraction).control(f, p)).max() > 1e-6
        scale = np.abs(expected).max(axis=(1, 2), keepdims=True)  # per state
        tol = REL_TOL_SAME_FORMULA * scale
        assert np.all(np.abs(native_law.control(f, p) - expected) <= tol)
        assert np.all(np.abs(native_law.function(f)(p) - expected) <= tol)
        assert np.all(np.abs(native_law.control(f, p[:5]) - expected[:5]) <= tol[:5])  # flat


def test_auto_backend_uses_the_compiled_barrier():
    f = rhombus()
    p = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    auto = fm.Law(avoid_radius=2.0).control(f, p)
    np.testing.assert_array_equal(auto, fm.Law(avoid_radius=2.0, backend="native").control(f, p))
    # the barrier changes the command (else the comparison above would prove nothing)
    assert np.abs(auto - fm.Law(backend="native").control(f, p)).max() > 1e-6
    with pytest.raises(UnknownNameError, match="backend"):
        fm.Law(backend="fortran")


def test_native_barrier_without_non_neighbours_is_the_plain_law(rng):
    """A complete graph has no pair to repel: the barrier adds nothing."""
    f = fm.Formation(3, [(0, 1), (1, 2), (2, 0)], [(0, 1, 2)], k=0.85, s_star=0.4, delta=0.5)
    p = _safe_batch(f, rng, 50, 1.5)
    np.testing.assert_array_equal(
        fm.Law(avoid_radius=1.0, backend="native").control(f, p),
        fm.Law(backend="native").control(f, p),
    )


def test_empty_batch_and_non_contiguous_input(rng):
    f = rhombus()
    native_law = fm.Law(backend="native")
    assert native_law.control(f, np.zeros((0, 4, 2))).shape == (0, 4, 2)
    p = _safe_batch(f, rng, 40, 2.0)
    strided = np.asfortranarray(p)[::2]
    np.testing.assert_array_equal(
        native_law.control(f, strided), native_law.control(f, np.ascontiguousarray(strided))
    )


def _run(code: str, **env) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-W", "always", "-c", code],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        check=True,
    )


CHECK = (
    "import numpy as np; from formation import law, native; from tests.conftest import rhombus; "
    "p = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]); "
    "print(native.available(), law.control(rhombus(), p).sum())"
)


def test_switched_off_or_without_compiler_falls_back_to_numpy(tmp_path):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = {"PYTHONPATH": root, "FORMATION_CACHE_DIR": str(tmp_path)}
    off = _run(CHECK, FORMATION_NATIVE="0", **env)
    assert off.stdout.startswith("False") and "Warning" not in off.stderr
    broken = _run(CHECK, CC="no-such-compiler", **env)
    assert broken.stdout.startswith("False")
    assert "compiled kernels unavailable" in broken.stderr and "no-such-compiler" in broken.stderr
    assert not list(tmp_path.iterdir())


def test_library_is_built_once_into_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("FORMATION_CACHE_DIR", str(tmp_path))
    first = native.build()
    stamp = first.stat().st_mtime_ns
    assert native.build() == first and first.stat().st_mtime_ns == stamp
    assert [p.name for p in tmp_path.iterdir()] == [first.name]  # no temporary files left


def test_compiler_errors_are_reported(tmp_path, monkeypatch):
    bad = tmp_path / "native.c"
    bad.write_text("this is not C\n")
    monkeypatch.setattr(native, "SOURCE", bad)
    monkeypatch.setenv("FORMATION_CACHE_DIR", str(tmp_path / "cache"))
    with pytest.raises(NativeUnavailableError, match="failed to compile"):
        native.build()
    assert not list((tmp_path / "cache").iterdir())


@pytest.mark.parametrize("gap", [1e-7, 1e-3, 0.1, 1.0, 10.0, 30.0, 400.0])
def test_native_barrier_near_delta_and_far(gap):
    """csch^2 in C (one expm1) against the numpy csch: relative 1e-12 near delta, where the
    barrier dominates, and absolute 1e-15 of the force far away, where it underflows."""
    f = fm.Formation(3, [(0, 1), (1, 2), (2, 0)], [(0, 1, 2)], k=0.85, s_star=0.0, delta=0.5)
    r = f.delta + gap * 0.85
    p = np.array([[0.0, 0.0], [r, 0.0], [r / 2, r * np.sqrt(3) / 2]])  # equilateral: all edges r
    got = fm.Law(backend="native").control(f, p)
    expected = fm.Law(backend="numpy").control(f, p)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-15 * np.abs(expected).max())


def test_batch_paths_agree(rng):
    """Batches of >= 16 are vectorised across formations, smaller ones flattened: same values."""
    f = _formations()["per-edge parameters"]
    p = _safe_batch(f, rng, 200, 2.0)[:40]
    native_law = fm.Law("gradient", "linear", backend="native")
    across = native_law.control(f, p)
    flat = np.concatenate([native_law.control(f, p[i : i + 5]) for i in range(0, 40, 5)])
    np.testing.assert_allclose(across, flat, rtol=0, atol=1e-13 * np.abs(flat).max())


def test_wrong_shape_is_refused_even_without_validation():
    native_law = fm.Law(backend="native")
    fn = native_law.function(rhombus())
    with pytest.raises(StateError, match=r"\(\.\.\., 4, 2\)"):
        fn(np.zeros((3, 2)))
    with pytest.raises(StateError):
        native_law.control(rhombus(), np.zeros((2, 4, 3)), validate=False)


def test_bound_function_equals_control(rng):
    """Law.function (the batch evaluator of the engines) binds the compiled kernels once."""
    f = _formations()["per-edge parameters"]
    p = _safe_batch(f, rng, 200, 2.0)[:30]
    for name in fm.LAWS:
        for attraction in fm.ATTRACTIONS:
            native_law = fm.Law(name, attraction, backend="native")
            expected = fm.Law(name, attraction, backend="numpy").control(f, p)
            np.testing.assert_allclose(
                native_law.function(f)(p),
                expected,
                rtol=0,
                atol=REL_TOL_SAME_FORMULA * np.abs(expected).max(),
            )


def test_identical_planar_runs_of_a_batch_take_identical_steps():
    """The batch integrator's slot hand-over (see tests/test_native_3d.py) in 2D: copies of one
    start take the steps of the run alone, flat (3 runs) and across the batch (20)."""
    from formation.scenarios import get_scenario

    s = get_scenario("paper-1")
    start = s.initial_poses[None, :, :2]
    compiled = fm.Law("gradient").function(s.formation)
    times = np.linspace(0.0, 10.0, 3)
    alone, evaluations, _ = compiled.integrate(start, times, 1e-10, 1e-12, 0.0)
    for batch in (3, 20):
        runs, counts, _ = compiled.integrate(np.repeat(start, batch, 0), times, 1e-10, 1e-12, 0.0)
        assert counts.tolist() == [evaluations[0]] * batch
        # flat: the same arithmetic; across the batch the sums round otherwise
        assert np.abs(runs - alone).max() <= (0.0 if batch < 16 else 1e-10)

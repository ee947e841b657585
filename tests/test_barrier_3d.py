"""The proximity barrier between non-neighbours in 3D (issue 15): formation.spatial_law."""

import dataclasses

import casadi as ca
import numpy as np
import pytest

import formation as fm
from formation import metrics, spatial_law
from formation._generated import proximity as prox2d
from formation._generated import volumes as gen
from formation._mathns import NUMPY
from formation.geometry import non_neighbour_pairs
from formation.law import check_pair_distances
from formation.solids import cube_lattice, octahedron
from formation.studies import Study

RADIUS = 1.0  # below the octahedron's non-neighbour distance sqrt(2): the design stays at rest


@pytest.fixture(scope="module")
def octa():
    return octahedron()


def _close(f, p):
    """The octahedron with robots 3 and 5 (a non-edge) moved towards each other, off the
    z = 0 plane, so their pair is inside R_s (and the other non-edge, 4-6, is not)."""
    q = np.array(p, dtype=float)
    q[2], q[4] = [0.35, -0.2, 0.1], [-0.35, -0.25, -0.1]
    a, b = non_neighbour_pairs(f)
    assert (np.linalg.norm(q[a] - q[b], axis=1) < RADIUS).tolist() == [True, False]
    return q


@pytest.mark.parametrize("name", ["gradient", "printed"])
@pytest.mark.parametrize("attraction", ["quadratic", "linear"])
def test_the_law_with_the_barrier_is_minus_the_gradient_of_its_potential(octa, name, attraction):
    f, p = octa
    law = fm.Law(name, attraction=attraction, avoid_radius=RADIUS, avoid_gain=0.7)
    x = ca.SX.sym("x", f.n_robots, 3)
    minus_grad = ca.Function("g", [x], [-ca.gradient(law.potential(f, x), x)])
    symbolic = ca.Function("u", [x], [law.control(f, x)])
    q = _close(f, p)
    u = law.control(f, q)
    scale = np.abs(u).max()
    assert np.abs(u - minus_grad(q).full()).max() <= 1e-10 * scale
    assert np.abs(u - symbolic(q).full()).max() <= 1e-12 * scale
    barrier_only = u - fm.Law(name, attraction=attraction).control(f, q)
    assert np.abs(barrier_only).max() > 1e-2  # the barrier acts here


def test_the_barrier_is_zero_beyond_the_radius_and_the_design_stays_at_rest(octa):
    f, p = octa
    with_, without = fm.Law("gradient", avoid_radius=RADIUS), fm.Law("gradient")
    rng = np.random.default_rng(3)
    q = p + 0.05 * rng.standard_normal((8, *p.shape))  # non-neighbours stay near sqrt(2) m
    a, b = non_neighbour_pairs(f)
    assert np.linalg.norm(q[:, a] - q[:, b], axis=-1).min() > RADIUS
    assert np.array_equal(with_.control(f, q), without.control(f, q))
    assert np.array_equal(with_.potential(f, q), without.potential(f, q))
    assert float(np.abs(with_.control(f, p)).max()) < 1e-12
    # a large lattice: most of its ~5e5 non-neighbour pairs are far beyond R_s
    lattice, shape = cube_lattice((4, 4, 3))
    law = fm.Law("printed", avoid_radius=1.05)  # the closest non-neighbours: sqrt(2) m
    assert float(np.abs(law.control(lattice, shape)).max()) < 1e-12


def _psi(r, delta, width, gain, radius):
    """psi(r) of derivations/proximity.py typed out independently (g = coth((r - delta)/k_p))."""

    def g(v):
        return 1 / np.tanh((v - delta) / width)

    s = radius
    g1 = -(1 / np.sinh((s - delta) / width) ** 2) / width
    g2 = 2 * g(s) / np.sinh((s - delta) / width) ** 2 / width**2
    return gain * (g(r) - g(s) - (r - s) * g1 - (r - s) ** 2 / 2 * g2)


@pytest.mark.parametrize("name", ["gradient", "printed"])
def test_at_dz_zero_the_3d_barrier_is_the_2d_barrier_of_the_pair(octa, name):
    f, p = octa
    q = np.array(p, dtype=float)
    q[2], q[4] = [0.35, -0.1, 0.2], [-0.35, -0.2, 0.2]  # robots 3 and 5 (no edge), dz = 0
    law = fm.Law(name, avoid_radius=RADIUS, avoid_gain=1.3, avoid_width=0.3)
    radius, gain, width = law.barrier(f)
    assert width == 0.3 and gain == 1.3
    plain = fm.Law(name)
    push = law.control(f, q) - plain.control(f, q)
    dx, dy = q[2, :2] - q[4, :2]
    fx, fy = prox2d.proximity_force(NUMPY, dx, dy, width, f.delta, gain, radius)
    w = gen.EDGE_WEIGHT_3D[name]
    assert np.allclose(push[2], w * np.array([fx, fy, 0.0]), rtol=1e-12, atol=0)
    assert np.allclose(push[4], -push[2], rtol=1e-12, atol=0)
    assert np.abs(push[[0, 1, 3, 5]]).max() == 0.0  # the other pair is beyond R_s
    extra = law.potential(f, q) - plain.potential(f, q)
    assert extra == pytest.approx(w * _psi(np.hypot(dx, dy), f.delta, width, gain, radius), 1e-12)
    assert extra > 0


def test_the_barrier_options_and_checks_follow_the_planar_ones(octa):
    f, p = octa
    assert fm.Law(avoid_radius=RADIUS).barrier(f) == (RADIUS, 1.0, float(np.median(f.k)))
    with pytest.raises(fm.OptionError, match="avoid_radius must be a sensing radius > delta"):
        fm.Law(avoid_radius=f.delta).barrier(f)
    q = np.array(p, dtype=float)
    q[2], q[4] = [0.15, 0.0, 0.1], [-0.15, 0.0, 0.1]
    with pytest.raises(
        fm.SafetyDistanceError, match=r"robots 3 and 5 \(not neighbours\) are 0.3 m apart"
    ):
        fm.control(f, q, fm.Law(avoid_radius=RADIUS))
    assert fm.control(f, q).shape == (6, 3)  # without the barrier the pair is not checked
    with pytest.raises(fm.SafetyDistanceError, match=r"robots 3 and 5 \(not neighbours\)"):
        check_pair_distances(f, q)  # the planar function dispatches a Formation3D
    batch = np.stack([p, _close(f, p)])
    u = fm.control(f, batch, fm.Law(avoid_radius=RADIUS))
    assert u.shape == (2, 6, 3)
    assert np.allclose(u[1], fm.control(f, batch[1], fm.Law(avoid_radius=RADIUS)), rtol=1e-13)
    assert spatial_law.check_pair_distances(f, batch) is None


@pytest.mark.parametrize("engine", ["cvodes"])  # batch (LSODA with the barrier): 9 s
def test_the_barrier_keeps_the_octahedrons_non_neighbours_apart(octa, engine):
    """Start 0 of the ambiguity study's seed 1: without the volume term (K_V = 0) robots 3 and
    5 end on top of each other; with the barrier every pair stays beyond delta."""
    f, p = octa
    f0 = dataclasses.replace(f, k_v=0.0)
    start = Study(octa, runs=100, seed=1).start_states()[:1]
    closest = {}
    for radius in (None, RADIUS):
        law = fm.Law("gradient", avoid_radius=radius)
        traj = fm.simulate(f0, start, 20.0, law=law, engine=engine)
        closest[radius] = float(metrics.closest_approach(traj)[0])
        assert bool(traj.converged[0])
    assert closest[None] < 1e-6
    assert closest[RADIUS] > f.delta + 0.1

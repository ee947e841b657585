"""MuJoCo mecanum model: the achieved motion matches the paper's kinematics (Eq. 4-5).

The physics tests need the optional extra (``pip install 'formation[physics]'``) and are
skipped without it; the test of the missing-extra message runs everywhere.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from scipy.integrate import quad

from formation import MecanumGeometry, physics
from formation.errors import OptionError, PhysicsUnavailableError

# A single robot follows a constant commanded twist to within this relative error (rim-speed
# norm, see TwistTracking.relative_error). Measured: 0.15-0.3 % (contact creep and the ripple
# of discrete rollers). 1 % still catches mirrored rollers (sideways error ~200 %), a missing
# roller-tilt calibration (~1.9 % sideways) and a servo that does not reach its set-point.
TWIST_TOL = 0.01
# Wheel speed servo error at steady state, rad/s: load torque / kv is ~0.02 rad/s in rotation.
WHEEL_TOL = 0.05
# A well-sized ellipsoid roller set keeps the axle height within 0.2 mm of R (measured
# 0.08 mm for 10 rollers); capsule or cylinder rollers dip by millimetres.
ROUNDNESS_TOL = 2e-4  # m


GEOM = MecanumGeometry(wheel_radius=0.05, l1=0.15, l2=0.2)
Geometry = MecanumGeometry


@pytest.fixture
def mujoco():
    return pytest.importorskip("mujoco")


def eq4_by_hand(vx: float, vy: float, wz: float, g: Geometry = GEOM) -> np.ndarray:
    """Eq. 4 written out term by term, divided by R (rad/s)."""
    lw = (g.l1 + g.l2) * wz
    return np.array([vx - vy - lw, vx + vy + lw, vx + vy - lw, vx - vy + lw]) / g.wheel_radius


def eq5_by_hand(w: np.ndarray, g: Geometry = GEOM) -> np.ndarray:
    """Forward kinematics (Eq. 5, consistent version) written out (m/s, m/s, rad/s)."""
    w1, w2, w3, w4 = w
    r = g.wheel_radius
    return np.array(
        [
            r / 4 * (w1 + w2 + w3 + w4),
            r / 4 * (-w1 + w2 + w3 - w4),
            r / (4 * (g.l1 + g.l2)) * (-w1 + w2 - w3 + w4),
        ]
    )


# ---------------------------------------------------------------- without MuJoCo


def test_missing_mujoco_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # makes `import mujoco` raise ImportError
    with pytest.raises(PhysicsUnavailableError, match=r"pip install 'formation\[physics\]'"):
        physics.MujocoFleet(GEOM)
    assert issubclass(PhysicsUnavailableError, ImportError)  # `except ImportError` still works


def test_too_few_rollers_are_rejected():
    with pytest.raises(OptionError, match="rollers_per_wheel must be >= 6"):
        physics.PhysicsParams(rollers_per_wheel=5)
    with pytest.raises(OptionError, match="integer"):
        physics.PhysicsParams(rollers_per_wheel=10.0)
    with pytest.raises(OptionError, match="duration must be > 0.5"):  # before loading MuJoCo
        physics.track_twist(GEOM, (0.3, 0.0, 0.0), 0.4, measure_from=0.5)


def test_geometric_roller_tilt_from_numerical_average():
    # The tilt makes tan(45 deg - tilt) equal 1 / mean(1 / cos(psi)) over one roller pitch.
    for n in (8, 10, 12):
        a = math.pi / n
        mean_factor = quad(lambda psi: 1 / math.cos(psi), -a, a)[0] / (2 * a)
        want = math.pi / 4 - math.atan(1 / mean_factor)
        assert physics.geometric_roller_tilt(n) == pytest.approx(want, rel=1e-9)


def test_roller_profile_keeps_wheel_round():
    for n in (10, 12):
        params = physics.PhysicsParams(rollers_per_wheel=n)
        _, heights = physics.wheel_envelope(GEOM, params)
        assert heights.max() <= GEOM.wheel_radius + 1e-12
        assert GEOM.wheel_radius - heights.min() < ROUNDNESS_TOL


def test_overlapping_chassis_are_rejected():
    # The chassis box (bumper over the wheels) is 0.52 m long (x) and 0.386 m wide (y).
    for pose in ([0.5, 0, 0], [0.55, 0, math.pi / 4]):
        with pytest.raises(ValueError, match="overlap"):
            physics.mecanum_mjcf(GEOM, 2, [[0, 0, 0], pose])
    for pose in ([0, 0.5, 0], [0.5, 0, math.pi / 2], [0.6, 0.5, 0.3]):
        physics.mecanum_mjcf(GEOM, 2, [[0, 0, 0], pose])
    with pytest.raises(ValueError, match="shape"):
        physics.mecanum_mjcf(GEOM, 2, [[0, 0, 0]])


# ---------------------------------------------------------------- with MuJoCo


def test_model_structure_and_roller_directions(mujoco):
    n_rollers = 10
    params = physics.PhysicsParams(rollers_per_wheel=n_rollers, roller_tilt=0.0)
    fleet = physics.MujocoFleet(GEOM, 2, params=params, settle=0.0)
    m, d = fleet.model, fleet.data
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, k) for k in range(m.nu)]
    assert names == [f"r{n}_w{i}" for n in range(2) for i in range(1, 5)]
    assert m.njnt == 2 * (1 + 4 + 4 * n_rollers)
    # Roller joints are undamped; contacts have three dimensions (no rolling friction).
    roller = [
        k for k in range(m.njnt) if "roller" in mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, k)
    ]
    assert np.all(m.dof_damping[m.jnt_dofadr[roller]] == 0)
    assert np.all(m.geom_condim == 3)
    # Wheel positions and the roller axis of the lowest roller, in the chassis frame.
    chassis = d.xmat[fleet._body[0]].reshape(3, 3)
    origin = d.xpos[fleet._body[0]]
    for i, ((sx, sy), roller_axis) in enumerate(
        [((1, 1), (1, -1)), ((1, -1), (1, 1)), ((-1, 1), (1, 1)), ((-1, -1), (1, -1))], start=1
    ):
        wheel = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"r0_w{i}")
        pos = chassis.T @ (d.xpos[wheel] - origin)
        np.testing.assert_allclose(pos, [sx * GEOM.l2, sy * GEOM.l1, 0], atol=1e-12)
        low = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"r0_w{i}_roller0")
        axis = chassis.T @ d.xmat[low].reshape(3, 3)[:, 2]
        np.testing.assert_allclose(abs(axis @ np.array([*roller_axis, 0]) / math.sqrt(2)), 1)


def test_initial_poses_are_kept(mujoco):
    poses = np.array([[1.0, 2.0, 0.5], [-1.0, 0.0, -2.0]])
    fleet = physics.MujocoFleet(GEOM, 2, poses)
    np.testing.assert_allclose(fleet.poses(), poses, atol=1e-3)
    assert fleet.time == 0.0


@pytest.mark.parametrize(
    "twist",
    [(0.3, 0.0, 0.0), (0.0, 0.3, 0.0), (0.0, 0.0, 1.0), (0.2, -0.15, 0.5)],
    ids=["forward", "sideways", "rotation", "combined"],
)
def test_single_robot_tracks_eq4_wheel_speeds(mujoco, twist):
    result = physics.track_twist(GEOM, twist, duration=1.2, measure_from=0.4)
    np.testing.assert_allclose(result.wheels_commanded, eq4_by_hand(*twist), atol=1e-12)
    # Physics against kinematics: the motion that emerges from the rollers is the commanded one.
    assert result.relative_error < TWIST_TOL, (result.achieved, twist)
    np.testing.assert_allclose(result.wheels_measured, result.wheels_commanded, atol=WHEEL_TOL)
    # Forward kinematics of the measured wheels gives the achieved twist.
    lever = np.array([1.0, 1.0, GEOM.l1 + GEOM.l2])
    fk = eq5_by_hand(result.wheels_measured)
    assert np.linalg.norm((fk - result.achieved) * lever) < TWIST_TOL * np.linalg.norm(
        np.asarray(twist) * lever
    )


def test_sideways_without_tilt_shows_the_discrete_roller_loss(mujoco):
    # With plain 45 degree rollers the lateral gain is lower than Eq. 5 by about the geometric
    # factor of geometric_roller_tilt (1.7 % for 10 rollers) plus contact creep.
    params = physics.PhysicsParams(roller_tilt=0.0)
    result = physics.track_twist(GEOM, (0.0, 0.3, 0.0), 1.2, measure_from=0.4, params=params)
    a = math.pi / 10
    geometric_gain = a / math.log(1 / math.cos(a) + math.tan(a))
    assert result.achieved[1] / 0.3 == pytest.approx(geometric_gain, abs=0.005)


def test_closed_loop_reaches_goal(mujoco):
    poses0 = np.array([[0.0, 0.0, 0.0], [1.2, 0.0, 0.3]])
    goal = poses0[:, :2] + [0.4, -0.3]
    fleet = physics.MujocoFleet(GEOM, 2, poses0)

    def control(t, poses):
        rates = np.clip(-2.0 * (poses[:, :2] - goal), -0.5, 0.5)
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        body = np.column_stack(
            [c * rates[:, 0] + s * rates[:, 1], -s * rates[:, 0] + c * rates[:, 1], -poses[:, 2]]
        )
        return GEOM.inverse(body)

    log = physics.run_closed_loop(fleet, control, t_final=2.5, control_period=0.05)
    assert log.t.shape == (51,) and log.poses.shape == (51, 2, 3)
    assert log.wheels_commanded.shape == log.wheels_measured.shape == (51, 2, 4)
    np.testing.assert_allclose(np.diff(log.t), 0.05, atol=1e-9)
    np.testing.assert_allclose(log.poses[0], poses0, atol=1e-3)
    # exp(-2 * 2.5) of 0.5 m is 3 mm; allow for the speed clip at the start.
    assert np.linalg.norm(log.poses[-1, :, :2] - goal, axis=1).max() < 0.01
    assert np.abs(log.poses[-1, :, 2]).max() < 0.1


def test_colliding_robots_stay_finite_and_on_the_ground(mujoco):
    fleet = physics.MujocoFleet(GEOM, 2, [[0, 0, 0], [0.8, 0.05, math.pi]])
    # Chassis boxes meet head-on after about 0.3 s and push.
    fleet.step(1.0, np.vstack([eq4_by_hand(0.5, 0, 0), eq4_by_hand(0.5, 0, 0)]))
    assert np.all(np.isfinite(fleet.data.qpos))
    assert np.abs(fleet.data.xpos[fleet._body, 2] - GEOM.wheel_radius).max() < 0.01


# A 4-robot formation run in MuJoCo ends within this distance of the kinematic equilibrium.
# Measured 1.1-1.5 mm after 10 s (roller ripple and servo error keep the robots jittering).
FORMATION_TOL = 5e-3  # m


def test_four_robot_physics_run_ends_near_the_kinematic_equilibrium(mujoco):
    import formation as fm
    from formation.analysis import equilibrium
    from formation.scenarios import get_scenario

    s = get_scenario("paper-1-designed")
    spec = s.spec(control_period=0.05, max_wheel_speed=10.0)
    r = fm.simulate(s.formation, s.initial_poses, 6.0, spec=spec, engine="mujoco")
    e = equilibrium(s.formation, s.desired_shape)
    assert r.engine == "mujoco" and r.measured_twists.shape == (1, 121, 4, 3)
    assert np.abs(r.edge_lengths[0, -1] - e.edge_lengths).max() < FORMATION_TOL
    assert r.min_pair_distance.min() > s.formation.delta

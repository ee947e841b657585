"""MuJoCo models of the other robot families: omni wheels (rollers at 90 deg), the differential
drive (two wheels and a ball caster) and mixed teams; the motion that emerges from contacts
matches the kinematics (issue 14), and the mujoco engine runs every family against the
kinematic cvodes loop.

The physics tests need the optional extra (``pip install 'formation[physics]'``) and are
skipped without it; the model-text and refusal tests run everywhere.
"""

from __future__ import annotations

import math
import re
import sys

import numpy as np
import pytest

import formation as fm
from formation import physics
from formation.errors import OptionError, PhysicsUnavailableError, StateError, UnsupportedError

KIWI = fm.OmniGeometry(3, robot_radius=0.2, wheel_radius=0.05)
XDRIVE = fm.OmniGeometry(4, robot_radius=0.2, wheel_radius=0.05, wheel_offset=math.pi / 4)
DIFF = fm.DifferentialDriveGeometry(wheel_separation=0.3, wheel_radius=0.05, look_ahead=0.1)
MIXED = [fm.DEFAULT_GEOMETRY, fm.DEFAULT_GEOMETRY, KIWI, DIFF]
G = 9.81  # m/s^2

# A single robot follows a constant commanded twist to within this relative error (rim-speed
# norm, TwistTracking.relative_error). Measured 0.16-0.45 % for the kiwi and the X-drive and
# 0.02-0.34 % for the differential drive (contact creep, roller ripple). 1 % still catches
# mirrored omni wheels (error 200 %), omni rollers left at 45 degrees (66-71 %) and flat
# cylinder tyres on the differential drive (17.5 % short of the turn rate on the spot).
TWIST_TOL = 0.01
# Wheel speed servo error at steady state, rad/s (load torque / kv); measured <= 0.02 rad/s.
WHEEL_TOL = 0.05
# The engine runs (paper-1-designed, 50 ms hold, 10 rad/s, 6 s): final edge error, and the
# largest gap of any robot to the cvodes kinematic loop over the run. Measured: edges 0.9-1.4
# mm, gaps 2.2 cm (mecanum), 4.0 (kiwi), 3.5 (differential drive), 3.8 (mixed team): the
# start transient (wheel servos and contact creep while the robots accelerate) is most of it.
EDGE_TOL = 5e-3  # m
GAP_TOL = 0.06  # m
# Angles and positions in the MJCF text carry 12 significant digits.
TEXT_TOL = 1e-10


@pytest.fixture
def mujoco():
    return pytest.importorskip("mujoco")


def ros2_omni(twist, g: fm.OmniGeometry) -> np.ndarray:
    """omni_wheel_drive_controller's wheel speeds, written out (rad/s)."""
    vx, vy, wz = twist
    a = 2 * np.pi * np.arange(g.n_wheels) / g.n_wheels + g.wheel_offset
    return (np.sin(a) * vx - np.cos(a) * vy - g.robot_radius * wz) / g.wheel_radius


def ros2_diff(twist, g: fm.DifferentialDriveGeometry) -> np.ndarray:
    """diff_drive_controller's (left, right) wheel speeds, written out (rad/s)."""
    vx, _, wz = twist
    s, r = g.wheel_separation, g.wheel_radius
    return np.array([vx - wz * s / 2, vx + wz * s / 2]) / r


# ---------------------------------------------------------------- without MuJoCo


def test_differential_drive_refuses_a_sideways_twist_before_loading_mujoco(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # `import mujoco` would raise
    with pytest.raises(StateError, match="cannot move sideways"):
        physics.track_twist(DIFF, (0.2, 0.05, 0.0))
    with pytest.raises(PhysicsUnavailableError):  # a twist it can follow gets to MuJoCo
        physics.track_twist(DIFF, (0.2, 0.0, 0.5))
    with pytest.raises(PhysicsUnavailableError):
        physics.MujocoFleet(MIXED, 4)


def test_omni_rollers_keep_the_wheel_as_round_as_mecanum_rollers():
    # The barrel profile L^2 = b^2 + b d / sin(gamma)^2 makes the support height
    # d cos(psi) + sqrt(b^2 + b d sin(psi)^2) whatever the roller angle gamma.
    _, omni = physics.wheel_envelope(KIWI)
    _, mecanum = physics.wheel_envelope(fm.DEFAULT_GEOMETRY)
    np.testing.assert_allclose(omni, mecanum, rtol=0, atol=1e-15)
    b = 0.4 * 0.05
    d = 0.05 - b
    psi = math.pi / 10  # half a roller pitch: the lowest point of the envelope
    by_hand = d * math.cos(psi) + math.sqrt(b * b + b * d * math.sin(psi) ** 2)
    assert omni.min() == pytest.approx(by_hand, abs=1e-9)
    with pytest.raises(OptionError, match="no rollers"):
        physics.wheel_envelope(DIFF)


def test_torque_limits_from_the_wheel_loads():
    p = physics.PhysicsParams()
    kiwi_weight = (p.chassis_mass + 3 * p.wheel_mass) * G
    assert p.torque_limit(KIWI) == pytest.approx(0.8 * kiwi_weight / 3 * 0.05, rel=1e-12)
    # Differential drive: moments about the caster contact (caster 0.296 m ahead of the axle,
    # chassis weight 0.1 m ahead of the axle) give the wheels 66 % of the chassis weight.
    layout = physics.diff_drive_layout(DIFF)
    assert layout.chassis_centre == pytest.approx(0.1)
    wheels = p.chassis_mass * G * (1 - 0.1 / layout.caster_x) + 2 * p.wheel_mass * G
    assert p.torque_limit(DIFF) == pytest.approx(0.8 * wheels / 2 * 0.05, rel=1e-12)


def test_differential_drive_chassis_fits_inside_the_safety_radius():
    # The round chassis is centred on the scenarios' formation point (b = s / 3 = 0.1 m) and
    # covers both wheels: robots kept delta = 0.5 m apart cannot touch.
    layout = physics.diff_drive_layout(DIFF)
    assert layout.chassis_centre == pytest.approx(DIFF.look_ahead)
    corner = (-DIFF.wheel_radius - layout.chassis_centre, 0.15 + layout.wheel_half_width)
    assert math.hypot(*corner) < layout.chassis_radius < 0.25
    assert layout.caster_x + layout.caster_radius < layout.chassis_centre + layout.chassis_radius


@pytest.mark.parametrize(
    "team, second, overlaps",
    [
        # diff drives: chassis discs (radius 0.231 m) 0.1 m ahead of the axle
        ([DIFF, DIFF], [0.55, 0.0, 0.0], False),  # disc centres 0.55 m apart
        ([DIFF, DIFF], [0.55, 0.0, math.pi], True),  # facing each other: 0.35 m apart
        # mecanum box (0.26 x 0.193 m half sizes) and a kiwi disc (radius 0.23 m)
        ([fm.DEFAULT_GEOMETRY, KIWI], [0.45, 0.0, 0.0], True),  # 0.19 m from the box side
        ([fm.DEFAULT_GEOMETRY, KIWI], [0.50, 0.0, 0.0], False),  # 0.24 m from it
        ([fm.DEFAULT_GEOMETRY, KIWI], [0.41, 0.343, 0.0], True),  # 0.212 m from the corner
        ([fm.DEFAULT_GEOMETRY, KIWI], [0.43, 0.363, 0.0], False),  # 0.240 m from it
        ([KIWI, KIWI], [0.45, 0.0, 1.0], True),
        ([KIWI, KIWI], [0.47, 0.0, 1.0], False),
    ],
)
def test_overlapping_chassis_of_every_shape_are_rejected(team, second, overlaps):
    poses = [[0.0, 0.0, 0.0], second]
    if overlaps:
        with pytest.raises(StateError, match="overlap"):
            physics.fleet_mjcf(fm.Team(team), 2, poses)
    else:
        physics.fleet_mjcf(fm.Team(team), 2, poses)


def test_family_builders_check_the_family():
    with pytest.raises(OptionError, match="geometry must be an OmniGeometry"):
        physics.omni_mjcf(DIFF)
    with pytest.raises(OptionError, match="team has 4 robot geometries"):
        physics.fleet_mjcf(fm.Team(MIXED), 3)
    xml = physics.fleet_mjcf(fm.Team(MIXED), 4)
    assert xml.count("<velocity ") == 4 + 4 + 3 + 2
    # Each robot's servos are capped at its own traction limit.
    caps = [float(v) for v in re.findall(r'forcerange="-[0-9.e-]+ ([0-9.e-]+)"', xml)]
    p = physics.PhysicsParams()
    want = [p.torque_limit(g) for g in MIXED for _ in range(g.n_wheels)]
    np.testing.assert_allclose(caps, want, rtol=1e-11)


def test_engine_refusals_that_remain():
    from formation.engines import check_support

    held = fm.LoopSpec(control_period=0.05, max_wheel_speed=10.0, geometry=MIXED)
    check_support("mujoco", held)  # the team itself is supported
    for change, part in (
        ({"motor_time_constant": 0.02}, "motor lag"),
        ({"delay_steps": 1}, "delay"),
        ({"sensor_noise": 0.005}, "sensor noise"),
        ({"stopped_robot": 2}, "stopped robot"),
        ({"control_period": None}, "continuous control"),
    ):
        with pytest.raises(UnsupportedError, match=f"'mujoco' cannot simulate the {part}"):
            check_support("mujoco", held.replace(**change))


# ---------------------------------------------------------------- with MuJoCo


def _frame(fleet, mujoco, name):
    """Position and rotation of body ``name`` in robot 0's chassis frame."""
    m, d = fleet.model, fleet.data
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
    chassis = d.xmat[fleet._body[0]].reshape(3, 3)
    return chassis.T @ (d.xpos[body] - d.xpos[fleet._body[0]]), chassis.T @ d.xmat[body].reshape(
        3, 3
    )


@pytest.mark.parametrize("geometry", [KIWI, XDRIVE], ids=["kiwi", "x-drive"])
def test_omni_wheels_sit_where_the_ros2_convention_puts_them(mujoco, geometry):
    fleet = physics.MujocoFleet(geometry, 1, settle=0.0)
    m = fleet.model
    assert m.nu == geometry.n_wheels and m.njnt == 1 + geometry.n_wheels * (1 + 10)
    for i in range(geometry.n_wheels):
        a = 2 * math.pi * i / geometry.n_wheels + geometry.wheel_offset
        pos, rot = _frame(fleet, mujoco, f"r0_w{i + 1}")
        np.testing.assert_allclose(pos, [0.2 * math.cos(a), 0.2 * math.sin(a), 0], atol=TEXT_TOL)
        # The hinge axis (wheel +y) is radial, so a positive speed drives along (sin a, -cos a).
        np.testing.assert_allclose(rot[:, 1], [math.cos(a), math.sin(a), 0], atol=TEXT_TOL)
        np.testing.assert_allclose(
            np.cross(rot[:, 1], [0, 0, 1]), [math.sin(a), -math.cos(a), 0], atol=TEXT_TOL
        )
        # The lowest roller's axis is along the drive direction: 90 degrees to the wheel axis.
        _, roller = _frame(fleet, mujoco, f"r0_w{i + 1}_roller0")
        np.testing.assert_allclose(roller[:, 2], [math.sin(a), -math.cos(a), 0], atol=TEXT_TOL)


def test_differential_drive_model_structure(mujoco):
    fleet = physics.MujocoFleet(DIFF, 1)
    m = fleet.model
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, k) for k in range(m.nu)]
    assert names == ["r0_w1", "r0_w2"]
    for i, side in ((1, 1), (2, -1)):
        pos, rot = _frame(fleet, mujoco, f"r0_w{i}")
        np.testing.assert_allclose(pos, [0, side * 0.15, 0], atol=1e-9)
    caster = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "r0_caster")
    assert m.jnt_type[caster] == mujoco.mjtJoint.mjJNT_BALL
    # Settled: the chassis is level at axle height, resting on the wheels and the caster.
    assert fleet.data.xpos[fleet._body[0], 2] == pytest.approx(DIFF.wheel_radius, abs=2e-4)
    assert abs(fleet.poses()[0, 2]) < 1e-6
    assert fleet.data.ncon == 3


TWISTS = {
    "kiwi": (KIWI, [(0.3, 0.0, 0.0), (0.0, 0.3, 0.0), (0.0, 0.0, 1.0), (0.2, -0.15, 0.5)]),
    "x-drive": (XDRIVE, [(0.0, 0.3, 0.0), (0.2, -0.15, 0.5)]),
    "diff": (DIFF, [(0.3, 0.0, 0.0), (0.0, 0.0, 1.0), (0.2, 0.0, 0.5), (-0.2, 0.0, -1.0)]),
}
CASES = [(family, twist) for family, (_, twists) in TWISTS.items() for twist in twists]


@pytest.mark.parametrize("family, twist", CASES, ids=[f"{f}-{t}" for f, t in CASES])
def test_single_robot_tracks_its_wheel_speeds(mujoco, family, twist):
    geometry = TWISTS[family][0]
    result = physics.track_twist(geometry, twist, duration=1.2, measure_from=0.4)
    by_hand = ros2_diff(twist, geometry) if family == "diff" else ros2_omni(twist, geometry)
    np.testing.assert_allclose(result.wheels_commanded, by_hand, atol=1e-12)
    assert result.relative_error < TWIST_TOL, (result.achieved, twist)
    np.testing.assert_allclose(result.wheels_measured, result.wheels_commanded, atol=WHEEL_TOL)
    # The forward map of the measured wheels gives the achieved twist.
    lever = np.array([1.0, 1.0, physics.twist_lever(geometry)])
    fk = geometry.forward(result.wheels_measured)
    scale = np.linalg.norm(np.asarray(twist) * lever)
    assert np.linalg.norm((fk - result.achieved) * lever) < TWIST_TOL * scale


def test_omni_wheels_need_no_roller_tilt(mujoco):
    # The mecanum roller tilt (geometric_roller_tilt) does not apply: an omni roller's axis
    # stays along the rim at every wheel angle, so the sideways gain is 1 with the default
    # parameters and does not change with the mecanum tilt setting.
    kiwi_sideways = [
        physics.track_twist(KIWI, (0.0, 0.3, 0.0), 1.0, measure_from=0.4, params=p).achieved[1]
        for p in (physics.PhysicsParams(), physics.PhysicsParams(roller_tilt=0.0))
    ]
    assert kiwi_sideways[0] == kiwi_sideways[1]
    assert kiwi_sideways[0] / 0.3 == pytest.approx(1.0, abs=0.005)


def test_mixed_fleet_pads_wheel_arrays(mujoco):
    fleet = physics.MujocoFleet([KIWI, DIFF], 2, [[0.0, 0.0, 0.0], [1.0, 0.0, math.pi / 2]])
    assert fleet.team == fm.Team([KIWI, DIFF])
    # World velocity (0, 0.2) m/s: the kiwi sideways, the differential drive forward.
    rows = [ros2_omni((0.0, 0.2, 0.0), KIWI), ros2_diff((0.2, 0.0, 0.0), DIFF)]
    fleet.step(1.0, rows)  # one row per robot, each of its own length
    speeds = fleet.wheel_speeds()
    assert speeds.shape == (2, 3) and np.isnan(speeds[1, 2]) and not np.isnan(speeds[0]).any()
    np.testing.assert_allclose(speeds[0], rows[0], atol=WHEEL_TOL)
    np.testing.assert_allclose(speeds[1, :2], rows[1], atol=WHEEL_TOL)
    twists = fleet.body_twists()
    np.testing.assert_allclose(twists[0], [0.0, 0.2, 0.0], atol=2e-3)
    np.testing.assert_allclose(twists[1], [0.2, 0.0, 0.0], atol=2e-3)
    fleet.step(0.1, speeds)  # the padded (N, W) array is accepted back
    with pytest.raises(OptionError, match=r"shape \(2, 3\)"):
        fleet.step(0.1, np.zeros((2, 2)))
    with pytest.raises(OptionError, match="non-finite"):
        fleet.step(0.1, [[np.nan, 0.0, 0.0], [0.0, 0.0]])


def _engine_runs(geometry, t_final=6.0):
    from formation.scenarios import get_scenario

    s = get_scenario("paper-1-designed")
    spec = s.spec(control_period=0.05, max_wheel_speed=10.0).replace(geometry=geometry)
    physical = fm.simulate(s.formation, s.initial_poses, t_final, spec=spec, engine="mujoco")
    kinematic = fm.simulate(s.formation, s.initial_poses, t_final, spec=spec, engine="cvodes")
    return s, physical, kinematic


@pytest.mark.parametrize("team", [KIWI, DIFF, MIXED], ids=["kiwi", "diff", "mixed"])
def test_engine_runs_each_family_against_the_kinematic_loop(mujoco, team):
    s, physical, kinematic = _engine_runs(team)
    n_wheels = fm.LoopSpec(geometry=team).team(4).n_wheels  # 3 (kiwi), 2 (diff), 4 (mixed)
    assert physical.positions.shape == kinematic.positions.shape == (1, 121, 4, 2)
    assert physical.wheel_speeds.shape == kinematic.wheel_speeds.shape == (1, 121, 4, n_wheels)
    # Missing wheels are NaN in both engines alike.
    np.testing.assert_array_equal(
        np.isnan(physical.wheel_speeds), np.isnan(kinematic.wheel_commands)
    )
    assert np.nanmax(np.abs(physical.wheel_commands)) <= 10.0 + 1e-9
    # The formation reaches the designed 1 m edges, and follows the kinematic loop.
    np.testing.assert_allclose(physical.edge_lengths[0, -1], 1.0, atol=EDGE_TOL)
    gap = np.linalg.norm(physical.positions - kinematic.positions, axis=-1)
    assert gap.max() < GAP_TOL
    assert np.min(physical.min_pair_distance) > s.formation.delta
    # Robots are placed by their formation points (a differential drive's axle b behind): the
    # first command, from the measured poses, is the kinematic loop's from the same start.
    np.testing.assert_allclose(
        physical.wheel_commands[0, 0], kinematic.wheel_commands[0, 0], atol=0.05
    )

"""Omni-wheel and differential-drive robots: the maps derived from the wheels
(derivations/wheels.py) against ros2_controllers' formulas, typed here, and the mecanum case."""

import casadi as ca
import numpy as np
import pytest
import sympy as sp

import formation as fm
from derivations import kinematics as kin
from derivations import wheels


def ros2_omni(twist, n, robot_radius, wheel_radius, offset):
    """omni_wheel_drive_controller: w_i = (sin a_i vx - cos a_i vy - R_robot wz) / r."""
    a = 2 * np.pi * np.arange(n) / n + offset
    vx, vy, wz = twist
    return (np.sin(a) * vx - np.cos(a) * vy - robot_radius * wz) / wheel_radius


def ros2_diff(v, wz, separation, radius):
    """diff_drive_controller: left = (v - wz s / 2) / r, right = (v + wz s / 2) / r."""
    return np.array([(v - wz * separation / 2) / radius, (v + wz * separation / 2) / radius])


def test_omni_maps_are_ros2_controllers_and_invert(rng):
    for _ in range(40):
        n = int(rng.integers(3, 8))
        geometry = dict(robot_radius=rng.uniform(0.05, 0.5), wheel_radius=rng.uniform(0.02, 0.1))
        offset = rng.uniform(-np.pi, np.pi)
        robot = fm.OmniGeometry(n, wheel_offset=offset, **geometry)
        twist = rng.normal(size=3)
        wheels_ = robot.inverse(twist)
        np.testing.assert_allclose(wheels_, ros2_omni(twist, n, *geometry.values(), offset))
        np.testing.assert_allclose(robot.forward(wheels_), twist, atol=1e-12)
        z = ca.DM(twist)  # the CasADi path gives the same numbers
        np.testing.assert_allclose(np.array(robot.inverse(z)).ravel(), wheels_, rtol=1e-14)
        np.testing.assert_allclose(
            np.array(robot.forward(robot.inverse(z))).ravel(), twist, atol=1e-12
        )


def test_omni_forward_is_the_least_squares_twist(rng):
    """With wheels that disagree (slip) the forward map is the least-squares twist."""
    robot = fm.OmniGeometry(4, robot_radius=0.2, wheel_radius=0.05)
    j = np.stack([robot.inverse(e) for e in np.eye(3)], axis=-1)  # (4, 3)
    measured = rng.normal(size=4)
    np.testing.assert_allclose(
        robot.forward(measured), np.linalg.lstsq(j, measured, rcond=None)[0], atol=1e-12
    )


def test_differential_drive_is_ros2_controllers_and_refuses_sideways_twists(rng):
    for _ in range(40):
        separation, radius = rng.uniform(0.1, 0.6), rng.uniform(0.02, 0.1)
        robot = fm.DifferentialDriveGeometry(wheel_separation=separation, wheel_radius=radius)
        v, wz = rng.normal(size=2)
        wheels_ = robot.inverse([v, 0.0, wz])
        np.testing.assert_allclose(wheels_, ros2_diff(v, wz, separation, radius))
        np.testing.assert_allclose(robot.forward(wheels_), [v, 0.0, wz], atol=1e-12)
    with pytest.raises(fm.StateError, match="cannot move sideways"):
        robot.inverse([[0.1, 0.0, 0.0], [0.1, 1e-3, 0.0]])
    # facing +y, a world velocity along +y is forward driving; along +x it is sideways
    np.testing.assert_allclose(
        robot.inverse_world(np.pi / 2, [0.0, 0.3, 0.0]), robot.inverse([0.3, 0.0, 0.0])
    )
    with pytest.raises(fm.StateError, match="cannot move sideways"):
        robot.inverse_world(np.pi / 2, [0.3, 0.0, 0.0])


def test_mecanum_from_its_wheels_is_eq4_and_eq5():
    """The general derivation (rollers at -+45 deg, drive along x) gives the paper's robot."""
    j = wheels.mecanum_inverse()
    assert kin.is_zero(j - kin.eq4_wheel_speed_matrix())
    assert kin.is_zero(wheels.left_pseudo_inverse(j) - kin.eq5_derived())
    # and numerically the package's MecanumGeometry (generated from Eq. 4-5)
    numeric = sp.lambdify([kin.R, kin.L1, kin.L2], j)(0.05, 0.15, 0.2)
    robot = fm.MecanumGeometry(wheel_radius=0.05, l1=0.15, l2=0.2)
    twist = np.array([0.3, -0.2, 0.7])
    np.testing.assert_allclose(robot.inverse(twist), numeric @ twist, rtol=1e-14)


def test_a_wrong_roller_angle_is_caught():
    """The derivation can fail: rollers of the wrong hand do not give Eq. 4."""
    flipped = {**wheels.MECANUM_ROLLERS, 1: sp.pi / 4}
    rows = [
        wheels.roller_wheel_speed(*kin.WHEEL_POSITIONS[i], sp.Matrix([1, 0]), flipped[i], kin.R)
        for i in range(1, 5)
    ]
    assert not kin.is_zero(wheels.inverse_matrix(rows) - kin.eq4_wheel_speed_matrix())


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: fm.OmniGeometry(2, 0.2, 0.05), "n_wheels must be >= 3"),
        (lambda: fm.OmniGeometry(3, 0.0, 0.05), "robot_radius must be > 0"),
        (lambda: fm.DifferentialDriveGeometry(0.16, -0.03), "wheel_radius must be > 0"),
    ],
)
def test_bad_geometry_is_refused(make, message):
    with pytest.raises(fm.OptionError, match=message):
        make()


def _look_ahead_point(pose, v, wz, b, t):
    """The point b ahead of a unicycle at pose (x, y, theta) after t s at constant (v, wz)."""
    x, y, theta = pose
    th = theta + wz * t
    x += (v / wz) * (np.sin(th) - np.sin(theta))
    y -= (v / wz) * (np.cos(th) - np.cos(theta))
    return np.array([x + b * np.cos(th), y + b * np.sin(th)])


def test_the_look_ahead_point_moves_with_the_commanded_velocity(rng):
    """Drive a differential-drive robot by its look-ahead point: moving the unicycle exactly
    with the wheel speeds it is given, the point's velocity (central differences) is the
    command."""
    b, dt = 0.1, 1e-6
    robot = fm.DifferentialDriveGeometry(wheel_separation=0.16, wheel_radius=0.033, look_ahead=b)
    for _ in range(20):
        pose = rng.normal(size=3)
        u = rng.normal(size=2) * 0.3
        v, _, wz = robot.forward(robot.command(pose[2], u, 0.0, 0.0))
        moved = _look_ahead_point(pose, v, wz, b, dt) - _look_ahead_point(pose, v, wz, b, -dt)
        np.testing.assert_allclose(moved / (2 * dt), u, atol=1e-8)


KIWI = fm.OmniGeometry(3, robot_radius=0.2, wheel_radius=0.05)


def test_an_omni_team_runs_the_paper_loop():
    """Three-wheel omni robots under the paper's law: without actuators the wheel plant is the
    single integrator (the same run as the batch engine's), and the wheel commands are the
    ros2_controllers omni map of the law's velocity in each robot's body frame."""
    from formation.scenarios import get_scenario

    s = get_scenario("paper-1-designed")
    spec = s.spec().replace(geometry=KIWI)
    assert spec.parts() == ("wheel plant", "omni wheels", "continuous control")
    poses = s.initial_poses + np.array([0.0, 0.0, 0.3])
    cvodes = fm.simulate(s.formation, poses, 8.0, spec=spec, engine="cvodes", dt=0.05)
    batch = fm.simulate(s.formation, poses, 8.0, spec=spec, engine="batch", dt=0.05)
    np.testing.assert_allclose(cvodes.positions, batch.positions, atol=1e-7)
    assert cvodes.wheel_commands.shape == (1, 161, 4, 3)
    np.testing.assert_allclose(batch.wheel_commands, cvodes.wheel_commands, atol=1e-6)
    k = 40
    u = fm.Law().control(s.formation, cvodes.positions[0, k])
    theta = cvodes.headings[0, k]
    body = np.stack(
        [
            np.cos(theta) * u[:, 0] + np.sin(theta) * u[:, 1],
            -np.sin(theta) * u[:, 0] + np.cos(theta) * u[:, 1],
        ],
        axis=-1,
    )
    for r in range(4):
        expected = ros2_omni([*body[r], 0.0], 3, 0.2, 0.05, 0.0)
        np.testing.assert_allclose(cvodes.wheel_commands[0, k, r], expected, atol=1e-8)
    np.testing.assert_allclose(cvodes.edge_lengths[0, -1], 1.0, atol=1e-4)


def test_omni_wheel_limit_and_engines_that_lack_omni_wheels():
    from formation.scenarios import get_scenario

    s = get_scenario("paper-1")
    held = s.spec(control_period=0.05, max_wheel_speed=10.0).replace(geometry=KIWI)
    zoh = fm.simulate(s.formation, s.initial_poses, 3.0, spec=held, engine="zoh")
    cvodes = fm.simulate(s.formation, s.initial_poses, 3.0, spec=held, engine="cvodes")
    assert np.abs(zoh.wheel_commands).max() <= 10.0 + 1e-9
    np.testing.assert_allclose(zoh.positions, cvodes.positions, atol=1e-6)


# --- differential drives and mixed teams in the loop --------------------------------------------
TURTLEBOT3 = fm.DifferentialDriveGeometry(wheel_separation=0.16, wheel_radius=0.033, look_ahead=0.1)
#: The look-ahead points move exactly with the law: the wheel-level loop equals the integrator
#: to the integrators' tolerance (rtol 1e-10 over ~1 m).
SAME_MOTION = 1e-7


def test_a_differential_drive_team_moves_its_look_ahead_points_with_the_law():
    """Independent checks of the look-ahead plant: the points' motion is the single
    integrator's; the wheel commands are ros2's diff drive of v = h . u, wz = (h x u) / b; the
    axle centre never slips sideways (finite differences of the recorded poses)."""
    from formation.scenarios import get_scenario

    s = get_scenario("paper-1-designed")
    spec = s.spec().replace(geometry=TURTLEBOT3)
    assert spec.parts() == ("wheel plant", "differential drive", "continuous control")
    drive = fm.simulate(s.formation, s.initial_poses, 6.0, spec=spec, dt=0.002)
    assert drive.engine == "cvodes"  # auto: the batch engine cannot turn a heading
    plain = fm.simulate(
        s.formation, s.initial_poses, 6.0, spec=s.spec(plant="integrator"), dt=0.002
    )
    np.testing.assert_allclose(drive.positions, plain.positions, atol=SAME_MOTION)
    np.testing.assert_allclose(drive.edge_lengths[0, -1], 1.0, atol=1e-4)
    k, b = 50, TURTLEBOT3.look_ahead
    theta, u = drive.headings[0, k], fm.control(s.formation, drive.positions[0, k])
    v = np.cos(theta) * u[:, 0] + np.sin(theta) * u[:, 1]
    wz = (np.cos(theta) * u[:, 1] - np.sin(theta) * u[:, 0]) / b
    for r in range(4):
        np.testing.assert_allclose(
            drive.wheel_commands[0, k, r], ros2_diff(v[r], wz[r], 0.16, 0.033), rtol=1e-9
        )
    dt = drive.time[1] - drive.time[0]
    np.testing.assert_allclose(  # the heading turns at wz (central difference, O(dt^2))
        (drive.headings[0, k + 1] - drive.headings[0, k - 1]) / (2 * dt), wz, rtol=1e-3, atol=1e-3
    )
    axle = TURTLEBOT3.body_pose(drive.poses[0])  # (T, N, 3)
    rate = (axle[k + 1, :, :2] - axle[k - 1, :, :2]) / (2 * dt)
    sideways = -np.sin(theta) * rate[:, 0] + np.cos(theta) * rate[:, 1]
    assert np.abs(sideways).max() < 1e-3 * np.abs(rate).max()


def test_heading_alignment_needs_a_hold_and_swings_the_heading():
    """look_ahead = 0: the axle centre is the formation point and the robot turns towards the
    law's velocity; under the paper's 50 ms hold it reaches the shape, later and with far more
    turning than the look-ahead robot."""
    from formation.scenarios import get_scenario

    s = get_scenario("paper-1-designed")
    aligning = fm.DifferentialDriveGeometry(0.16, 0.033, look_ahead=0.0)
    with pytest.raises(fm.OptionError, match="set control_period"):
        s.spec().replace(geometry=aligning)
    with pytest.raises(fm.OptionError, match="heading_gain > 0"):
        s.spec(control_period=0.05, heading_gain=0.0).replace(geometry=aligning)
    held = s.spec(control_period=0.05, max_wheel_speed=10.0)
    runs = {
        b: fm.simulate(
            s.formation, s.initial_poses, 30.0, spec=held.replace(geometry=robot), engine="cvodes"
        )
        for b, robot in ((0.0, aligning), (0.1, TURTLEBOT3))
    }
    for run in runs.values():
        np.testing.assert_allclose(run.edge_lengths[0, -1], 1.0, atol=1e-4)
    turned = {b: np.abs(np.diff(r.headings[0], axis=0)).sum() for b, r in runs.items()}
    assert turned[0.0] > 10 * turned[0.1]
    assert runs[0.0].settling_time[0] > runs[0.1].settling_time[0]
    assert np.nanmax(np.abs(runs[0.0].wheel_commands)) <= 10.0 + 1e-9


MIXED = fm.Team([fm.DEFAULT_GEOMETRY, fm.DEFAULT_GEOMETRY, KIWI, TURTLEBOT3])


def test_a_mixed_team_runs_in_one_loop_with_nan_for_missing_wheels():
    from formation.scenarios import get_scenario

    s = get_scenario("paper-1-mixed-designed")
    assert s.geometry == MIXED
    spec = s.spec()
    assert spec.parts() == (
        "wheel plant",
        "omni wheels",
        "differential drive",
        "mixed team",
        "continuous control",
    )
    run = fm.simulate(s.formation, s.initial_poses, 6.0, spec=spec)
    plain = fm.simulate(s.formation, s.initial_poses, 6.0, spec=s.spec(plant="integrator"))
    np.testing.assert_allclose(run.positions, plain.positions, atol=SAME_MOTION)
    w = run.wheel_commands
    assert w.shape == (1, 601, 4, 4)
    assert np.isfinite(w[..., :2, :]).all() and np.isfinite(w[..., 2, :3]).all()
    assert np.isnan(w[..., 2, 3]).all() and np.isnan(w[..., 3, 2:]).all()
    k = 30
    u = fm.control(s.formation, run.positions[0, k])
    theta = run.headings[0, k]
    body = [np.cos(theta[2]) * u[2, 0] + np.sin(theta[2]) * u[2, 1]]
    body.append(-np.sin(theta[2]) * u[2, 0] + np.cos(theta[2]) * u[2, 1])
    hold = -2.0 * (theta[2] - s.initial_poses[2, 2])  # heading_gain 2 1/s
    np.testing.assert_allclose(w[0, k, 2, :3], ros2_omni([*body, hold], 3, 0.2, 0.05, 0.0))
    # the twists and world velocities come from each robot's own forward map
    np.testing.assert_allclose(run.world_velocities[0, k], u, atol=1e-9)


def test_mixed_holonomic_teams_in_the_exact_hold_and_what_it_refuses():
    from formation.scenarios import get_scenario

    s = get_scenario("paper-1")
    holonomic = [fm.DEFAULT_GEOMETRY, KIWI, fm.DEFAULT_GEOMETRY, KIWI]
    held = s.spec(control_period=0.05, max_wheel_speed=10.0, motor_time_constant=0.05)
    held = held.replace(geometry=holonomic)
    zoh = fm.simulate(s.formation, s.initial_poses, 3.0, spec=held, engine="zoh")
    cvodes = fm.simulate(s.formation, s.initial_poses, 3.0, spec=held, engine="cvodes")
    np.testing.assert_allclose(zoh.positions, cvodes.positions, atol=1e-8)
    np.testing.assert_allclose(zoh.wheel_speeds, cvodes.wheel_speeds, atol=1e-6, equal_nan=True)
    assert np.nanmax(np.abs(zoh.wheel_commands)) <= 10.0 + 1e-9
    assert np.isnan(zoh.wheel_commands[0, :, 1, 3]).all()
    with pytest.raises(fm.UnsupportedError, match="differential drive"):
        fm.simulate(
            s.formation, s.initial_poses, 1.0, spec=held.replace(geometry=MIXED), engine="zoh"
        )
    continuous = s.spec().replace(geometry=MIXED)
    with pytest.raises(fm.UnsupportedError, match="differential drive"):
        fm.simulate(s.formation, s.initial_poses, 1.0, spec=continuous, engine="batch")


def test_a_team_must_fit_the_formation():
    from formation.scenarios import get_scenario

    s = get_scenario("paper-1")
    with pytest.raises(fm.OptionError, match="3 robot geometries but the formation has 4"):
        fm.simulate(
            s.formation, s.initial_poses, 1.0, spec=fm.LoopSpec(geometry=[KIWI, KIWI, TURTLEBOT3])
        )
    with pytest.raises(fm.OptionError, match="robot index 1 is 0.5, not a geometry"):
        fm.Team([KIWI, 0.5])
    assert fm.LoopSpec(geometry=[KIWI] * 4).geometry == KIWI  # one platform: no team
    np.testing.assert_array_equal(  # NaN columns are no wheels: the limit scales the others
        fm.kinematics.saturate([[20.0, -5.0, np.nan]], 10.0), [[10.0, -2.5, np.nan]]
    )


def test_the_cli_runs_the_mixed_team_to_the_designed_rhombus(capsys):
    import json

    from formation.cli import main

    assert main(["simulate", "paper-1-mixed-designed", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["engine"] == "cvodes" and out["converged"]
    assert max(abs(v - 1.0) for v in out["final_edge_lengths"].values()) < 1e-4


@pytest.mark.parametrize(
    "name, free", [("paper-1-mixed-designed", 1), ("paper-1-diffdrive-designed", 4)]
)
def test_stability_counts_the_headings_a_differential_drive_leaves_free(name, free, capsys):
    """At rest a differential drive keeps any heading (no heading hold): one zero mode each,
    beside the rhombus' three rigid motions, and the command line says which are which."""
    from formation.cli import main
    from formation.scenarios import get_scenario

    s = get_scenario(name)
    drives = [
        isinstance(g, fm.DifferentialDriveGeometry) for g in fm.Team.of(s.geometry, 4).geometries
    ]
    assert sum(drives) == free
    st = fm.stability(s.formation, s.desired_shape, spec=s.spec())
    assert (st.zero_modes, st.free_headings) == (3 + free, free)
    # the free modes are heading motions: null vectors of A with no position component
    null = np.linalg.svd(st.system.A)[2][-st.zero_modes :]
    heading_part = np.linalg.norm(null[:, 8:], axis=1) ** 2
    assert np.isclose(heading_part.sum(), free, atol=1e-8)
    assert main(["stability", name]) == 0
    plural = {0: "3 (rigid motions)", 1: "4 (3 rigid motions, 1 free heading)"}
    assert (
        plural.get(free, f"{3 + free} (3 rigid motions, {free} free headings)")
        in capsys.readouterr().out
    )

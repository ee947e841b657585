"""Kinematics of any wheeled robot, derived from its wheels (the paper's next step, Sec. 5).

Body frame: x forward, y left, z up, twist (vx, vy, wz). A wheel is

* its contact point p = (x, y) on the chassis, whose velocity in a twist is the rigid-body
  velocity v_c = (vx - wz y, vy + wz x);
* its drive direction d (unit): turning the hub forwards at w rad/s moves the contact point
  by R w d;
* its rollers, whose axis makes the angle gamma with the wheel's axle n (n = d turned by +90
  deg): a = cos(gamma) n + sin(gamma) d. A roller turns freely about its axis, so the contact
  point may slip freely across a, never along it: (v_c - R w d) . a = 0, hence

      w = (v_c . a) / (R sin(gamma))          (rollers: mecanum gamma = +-45 deg, omni 90 deg)

* or none (a standard wheel): w = (v_c . d) / R, plus the no-side-slip constraint
  v_c . n = 0, a nonholonomic constraint on the twist.

The inverse map of a robot stacks its wheels' rows; the forward map is its left pseudo-inverse
where the rows have rank 3 (holonomic robots), and the standard wheels' own solution otherwise.
:func:`checks` derives the paper's mecanum robot this way and compares it with Eq. 4 and 5.

Families (kernels in ``formation/_generated/wheels.py``):

* omni, following ros2_controllers' omni_wheel_drive_controller: n >= 3 wheels at angles
  a_i = 2 pi i / n + offset, at robot_radius from the centre, drive direction
  (sin a_i, -cos a_i), rollers at 90 deg;
* differential drive, following its diff_drive_controller: left wheel at (0, +s/2), right at
  (0, -s/2), both driving along +x, standard wheels.
"""

from __future__ import annotations

import sympy as sp

from derivations import kinematics as kin

vx, vy, wz = kin.vx, kin.vy, kin.wz
TWIST = kin.TWIST
angle = sp.Symbol("angle", real=True)  # an omni wheel's position angle a_i, rad
n_wheels = sp.Symbol("n_wheels", positive=True)
robot_radius, wheel_radius = sp.symbols("robot_radius wheel_radius", positive=True)
separation = sp.Symbol("wheel_separation", positive=True)
w_left, w_right = sp.symbols("w_left w_right", real=True)


def contact_velocity(x, y) -> sp.Matrix:
    """Rigid-body velocity of the chassis point (x, y) in the twist (vx, vy, wz)."""
    return sp.Matrix([vx - wz * y, vy + wz * x])


def axle(d: sp.Matrix) -> sp.Matrix:
    """The wheel's axle direction n: the drive direction turned by +90 degrees."""
    return sp.Matrix([-d[1], d[0]])


def roller_wheel_speed(x, y, d, gamma, radius) -> sp.Expr:
    """w of a wheel with rollers at gamma to its axle: (v_c . a) / (R sin gamma)."""
    a = sp.cos(gamma) * axle(d) + sp.sin(gamma) * d
    return sp.simplify((contact_velocity(x, y).T * a)[0] / (radius * sp.sin(gamma)))


def standard_wheel(x, y, d, radius) -> tuple[sp.Expr, sp.Expr]:
    """(w, side slip) of a standard wheel: its rolling speed and the velocity across it (= 0)."""
    v = contact_velocity(x, y)
    return sp.expand((v.T * d)[0] / radius), sp.expand((v.T * axle(d))[0])


def inverse_matrix(speeds: list[sp.Expr]) -> sp.Matrix:
    """Rows d w_i / d (vx, vy, wz): the linear inverse map of a robot."""
    return sp.Matrix([[sp.diff(w, t) for t in TWIST] for w in speeds])


def left_pseudo_inverse(j: sp.Matrix) -> sp.Matrix:
    """(J^T J)^-1 J^T: the forward map of a holonomic robot (its rows of rank 3)."""
    return sp.simplify((j.T * j).inv() * j.T)


# --- the paper's mecanum robot as a special case -----------------------------------------------
#: Signed roller angles that reproduce Eq. 1: FL and RR at -45 deg, FR and RL at +45 deg.
MECANUM_ROLLERS = {1: -sp.pi / 4, 2: sp.pi / 4, 3: sp.pi / 4, 4: -sp.pi / 4}


def mecanum_inverse() -> sp.Matrix:
    """The paper's robot from its wheels: positions of Eq. 2, drive along +x, rollers at 45 deg."""
    forward = sp.Matrix([1, 0])
    speeds = [
        roller_wheel_speed(*kin.WHEEL_POSITIONS[i], forward, MECANUM_ROLLERS[i], kin.R)
        for i in range(1, 5)
    ]
    return inverse_matrix(speeds)


# --- omni-wheel robots (ros2_controllers omni_wheel_drive_controller) ------------------------
def omni_drive_direction(a) -> sp.Matrix:
    return sp.Matrix([sp.sin(a), -sp.cos(a)])


def omni_wheel_speed(a=angle) -> sp.Expr:
    """w of the omni wheel at position angle a (rollers at 90 deg)."""
    x, y = robot_radius * sp.cos(a), robot_radius * sp.sin(a)
    return roller_wheel_speed(x, y, omni_drive_direction(a), sp.pi / 2, wheel_radius)


def omni_twist_weights(a=angle) -> sp.Matrix:
    """Column of the forward map for the wheel at angle a, for n evenly spaced wheels.

    For n >= 3 evenly spaced angles sum sin a_i = sum cos a_i = sum sin 2a_i = 0 and
    sum sin^2 a_i = sum cos^2 a_i = n / 2, so J^T J = diag(n/2, n/2, n r^2) / R^2 and the
    pseudo-inverse's column i is (2 R sin a_i / n, -2 R cos a_i / n, -R / (n r)).
    :func:`checks` compares it with the pseudo-inverse for n = 3 .. 6 and any offset.
    """
    row = inverse_matrix([omni_wheel_speed(a)])  # (1, 3)
    scale = sp.diag(2 / n_wheels, 2 / n_wheels, 1 / (n_wheels * robot_radius**2))
    return sp.simplify(scale * row.T * wheel_radius**2)


def omni_inverse(n: int, offset=0) -> sp.Matrix:
    """Rows of n evenly spaced omni wheels, the first at ``offset`` rad."""
    speed = omni_wheel_speed()
    return inverse_matrix([speed.subs(angle, 2 * sp.pi * i / n + offset) for i in range(n)])


# --- differential drive (ros2_controllers diff_drive_controller) -----------------------------
def diff_drive() -> dict:
    """Left and right wheel speeds, the side-slip constraints, and the forward map."""
    forward = sp.Matrix([1, 0])
    left, slip_left = standard_wheel(0, separation / 2, forward, wheel_radius)
    right, slip_right = standard_wheel(0, -separation / 2, forward, wheel_radius)
    solved = sp.solve(
        [sp.Eq(left, w_left), sp.Eq(right, w_right), sp.Eq(slip_left, 0)], [vx, vy, wz], dict=True
    )
    assert len(solved) == 1, "two standard wheels on one axle fix the twist"
    return dict(
        left=left,
        right=right,
        constraints=(slip_left, slip_right),
        twist=sp.Matrix([solved[0][t] for t in TWIST]),
    )


def checks() -> None:
    """Raise AssertionError unless the general derivation reproduces what it must."""
    # the paper's Eq. 4 / R and the derived Eq. 5, from the wheels alone
    j = mecanum_inverse()
    assert kin.is_zero(j - kin.eq4_wheel_speed_matrix()), "mecanum rows are not Eq. 4 / R"
    assert kin.is_zero(left_pseudo_inverse(j) - kin.eq5_derived()), "forward is not Eq. 5"
    # omni: ros2_controllers' formula, and the closed-form pseudo-inverse
    ros2 = (sp.sin(angle) * vx - sp.cos(angle) * vy - robot_radius * wz) / wheel_radius
    assert sp.simplify(omni_wheel_speed() - ros2) == 0, "omni wheel is not ros2_controllers'"
    # J^T J = diag(n/2, n/2, n r^2) / R^2, so omni_twist_weights is pinv(J): exactly for
    # n = 3, 4, to 40 digits for n = 5, 6, 7 (sympy is slow on their roots of unity)
    values = {robot_radius: sp.Rational(3, 10), wheel_radius: sp.Rational(1, 20)}
    for n in range(3, 8):
        for offset in (0, sp.Rational(1, 3)):
            j = omni_inverse(n, offset)
            gram = sp.diag(n / sp.Integer(2), n / sp.Integer(2), n * robot_radius**2)
            defect = j.T * j - gram / wheel_radius**2
            if n <= 4:
                assert kin.is_zero(defect), f"omni J^T J, n = {n}"
            else:
                assert max(abs(e.subs(values).evalf(50)) for e in defect) < 1e-40, n
    # differential drive: ros2_controllers' formulas, vy = 0 forced by the axle
    dd = diff_drive()
    assert sp.simplify(dd["left"] - (vx - wz * separation / 2) / wheel_radius) == 0
    assert sp.simplify(dd["right"] - (vx + wz * separation / 2) / wheel_radius) == 0
    assert dd["constraints"] == (vy, vy), "the side-slip constraint of the axle is vy = 0"
    assert dd["twist"][1] == 0


# --- the look-ahead point of a nonholonomic robot ----------------------------------------------
heading = kin.theta
offset_b = sp.Symbol("look_ahead", positive=True)
ux, uy = sp.symbols("ux uy", real=True)


def look_ahead_point_velocity() -> sp.Matrix:
    """World velocity of the point b ahead of the axle, P + b (cos theta, sin theta), for a
    robot driving at v with yaw rate wz (vy = 0): v (cos, sin) + b wz (-sin, cos)."""
    position = sp.Matrix([sp.cos(heading), sp.sin(heading)]) * offset_b
    return sp.Matrix([sp.cos(heading), sp.sin(heading)]) * vx + sp.diff(position, heading) * wz


def look_ahead_twist() -> sp.Matrix:
    """(v, wz) that move the look-ahead point with the world velocity (ux, uy): the map is
    invertible for every b > 0, so the point follows any velocity exactly (a holonomic point)."""
    solved = sp.solve(list(look_ahead_point_velocity() - sp.Matrix([ux, uy])), [vx, wz], dict=True)
    assert len(solved) == 1, "b > 0: one twist per velocity of the point"
    twist = sp.Matrix([sp.simplify(solved[0][vx]), sp.simplify(solved[0][wz])])
    moved = look_ahead_point_velocity().subs({vx: twist[0], wz: twist[1]})
    assert sp.simplify(moved - sp.Matrix([ux, uy])) == sp.zeros(2, 1)
    return twist


def offset_point_twist() -> sp.Matrix:
    """Body-frame velocity of the chassis point (b, 0) and the yaw rate, for a twist
    (vx, vy, wz): the rigid-body velocity v + wz x r = (vx, vy + b wz), and wz.

    Rotated by Eq. 6 it is the world velocity of a differential drive's look-ahead point; with
    vy = 0 that is :func:`look_ahead_point_velocity` (checked)."""
    rotation = sp.Matrix([[sp.cos(heading), -sp.sin(heading)], [sp.sin(heading), sp.cos(heading)]])
    point = rotation * sp.Matrix([offset_b, 0])
    world = rotation * sp.Matrix([vx, vy]) + sp.diff(point, heading) * wz
    body = sp.simplify(rotation.T * world)
    assert sp.simplify(rotation * body.subs(vy, 0) - look_ahead_point_velocity()) == sp.zeros(2, 1)
    return sp.Matrix([body[0], body[1], wz])


alignment_gain = sp.Symbol("heading_gain", positive=True)


def heading_alignment_twist() -> sp.Matrix:
    """The plain unicycle mapping of a world velocity u asked of the axle centre: drive the
    component of u along the heading, turn towards u at a rate proportional to the angle
    between them, v = h . u, wz = k atan2(h x u, h . u) (h the heading's unit vector).

    Not exact: the axle moves along u only once the robot faces it (the look-ahead point of
    :func:`look_ahead_twist` is). Checks: facing u gives (|u|, 0); u at +90 deg gives
    (0, k pi / 2); the forward speed is |u| cos(e) for u at the angle e from the heading."""
    h = sp.Matrix([sp.cos(heading), sp.sin(heading)])
    along = sp.simplify(h[0] * ux + h[1] * uy)
    across = sp.simplify(h[0] * uy - h[1] * ux)
    twist = sp.Matrix([along, alignment_gain * sp.atan2(across, along)])
    speed, e = sp.symbols("speed e", positive=True)
    facing = {ux: speed * sp.cos(heading), uy: speed * sp.sin(heading)}
    assert sp.simplify(twist.subs(facing) - sp.Matrix([speed, 0])) == sp.zeros(2, 1)
    side = {ux: -speed * sp.sin(heading), uy: speed * sp.cos(heading)}
    assert sp.simplify(twist.subs(side) - sp.Matrix([0, alignment_gain * sp.pi / 2])) == sp.zeros(
        2, 1
    )
    at_e = {ux: speed * sp.cos(heading + e), uy: speed * sp.sin(heading + e)}
    assert sp.simplify(twist[0].subs(at_e) - speed * sp.cos(e)) == 0
    return twist

"""Paper section 2, Eq. 1-7: four-wheel mecanum kinematics derived from the roller constraints.

Body frame: x forward, y left, z up. Every matrix below is *derived*; the paper's printed
matrices are kept beside them (``*_PRINTED``) only to be compared, never used.

Wheel layout, read off Eq. 2. A rigid body with twist (vx, vy, wz) moves the point (a, b) of
the body with velocity (vx - wz b, vy + wz a). Matching this with Eq. 2 puts

    wheel 1 at (+L2, +L1) front-left      wheel 2 at (+L2, -L1) front-right
    wheel 3 at (-L2, +L1) rear-left       wheel 4 at (-L2, -L1) rear-right

so L1 is the *lateral* half-track (y offset) and L2 the *longitudinal* half-wheelbase (x offset).
"""

from __future__ import annotations

import sympy as sp

vx, vy, wz = sp.symbols("vx vy wz", real=True)
xdot, ydot, thetadot = sp.symbols("xdot ydot thetadot", real=True)
theta = sp.Symbol("theta", real=True)
L1, L2, R = sp.symbols("l1 l2 wheel_radius", positive=True)
W = sp.symbols("w1:5", real=True)  # wheel angular speeds, rad/s
V = sp.symbols("v1:5", real=True)  # wheel rim speeds v_i = R w_i, m/s
VR = sp.symbols("vr1:5", real=True)  # roller speeds, m/s
C45 = S45 = sp.sqrt(2) / 2
TWIST = sp.Matrix([vx, vy, wz])
WORLD_RATES = sp.Matrix([xdot, ydot, thetadot])

#: Eq. 1 as printed: wheel-centre velocity (v_xi, v_yi) = rim speed plus 45-degree roller speed.
EQ1 = {
    1: (V[0] + VR[0] * C45, VR[0] * S45),
    2: (V[1] + VR[1] * C45, -VR[1] * S45),
    3: (V[2] + VR[2] * C45, -VR[2] * S45),
    4: (V[3] + VR[3] * C45, VR[3] * S45),
}

#: Eq. 2 as printed: wheel-centre velocity from the body twist.
EQ2 = {
    1: (vx - L1 * wz, vy + L2 * wz),
    2: (vx + L1 * wz, vy + L2 * wz),
    3: (vx - L1 * wz, vy - L2 * wz),
    4: (vx + L1 * wz, vy - L2 * wz),
}

#: Wheel centres (x, y) in the body frame, the layout that reproduces Eq. 2 (see module doc).
WHEEL_POSITIONS = {1: (L2, L1), 2: (L2, -L1), 3: (-L2, L1), 4: (-L2, -L1)}


def rigid_body_wheel_velocity(wheel: int) -> tuple[sp.Expr, sp.Expr]:
    """Velocity of a wheel centre of a rigid body with twist (vx, vy, wz), from its position."""
    a, b = WHEEL_POSITIONS[wheel]
    return (vx - wz * b, vy + wz * a)


def eq3_derived() -> sp.Matrix:
    """Eq. 3: rim speeds v_1..v_4 (m/s) solved from Eq. 1 = Eq. 2 (roller speeds eliminated)."""
    equations = []
    for i in range(1, 5):
        equations += [sp.Eq(EQ1[i][0], EQ2[i][0]), sp.Eq(EQ1[i][1], EQ2[i][1])]
    solution = sp.solve(equations, [*V, *VR], dict=True)
    assert len(solution) == 1, "Eq. 1-2 must fix the wheel and roller speeds uniquely"
    return sp.Matrix([sp.expand(solution[0][v]) for v in V])


#: Eq. 3 as printed.
EQ3_PRINTED = sp.Matrix(
    [
        vx - vy - (L1 + L2) * wz,
        vx + vy + (L1 + L2) * wz,
        vx + vy - (L1 + L2) * wz,
        vx - vy + (L1 + L2) * wz,
    ]
)

#: Eq. 4 as printed (rim speeds, m/s, from the body twist).
EQ4_PRINTED = sp.Matrix(
    [
        [1, -1, -(L1 + L2)],
        [1, 1, (L1 + L2)],
        [1, 1, -(L1 + L2)],
        [1, -1, (L1 + L2)],
    ]
)

#: Eq. 5 as printed: a 4x4 matrix, although the twist (vx, vy, wz) has three entries.
EQ5_PRINTED = (R / 4) * sp.Matrix(
    [
        [1, 1, 1, 1],
        [-1, 1, 1, -1],
        [1, 1, 1, 1],
        [-1 / (L1 + L2), 1 / (L1 + L2), -1 / (L1 + L2), 1 / (L1 + L2)],
    ]
)


def eq4_derived() -> sp.Matrix:
    """Eq. 4: the 4x3 Jacobian of the derived Eq. 3 with respect to the body twist."""
    return eq3_derived().jacobian(TWIST)


def eq4_wheel_speed_matrix() -> sp.Matrix:
    """Wheel *angular* speeds (rad/s) from the body twist: Eq. 4 divided by the wheel radius."""
    return eq4_derived() / R


def eq5_derived() -> sp.Matrix:
    """Eq. 5: body twist from wheel angular speeds, the left pseudo-inverse of Eq. 4 / R (3x4)."""
    j = eq4_wheel_speed_matrix()
    return sp.simplify((j.T * j).inv() * j.T)


def eq5_printed_corrected() -> sp.Matrix:
    """Eq. 5 as printed with its duplicated third row (a copy of row 1) deleted."""
    return EQ5_PRINTED.extract([0, 1, 3], [0, 1, 2, 3])


def eq6_rotation(angle: sp.Expr = theta) -> sp.Matrix:
    """Eq. 6: body twist to world rates (xdot, ydot, thetadot)."""
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def eq7_derived() -> sp.Matrix:
    """Eq. 7 derived: rim speeds from world rates, Eq. 4 composed with the inverse of Eq. 6."""
    return sp.simplify(eq4_derived() * eq6_rotation().T)


ALPHA = theta + sp.pi / 4
#: Eq. 7 as printed, with alpha = theta + pi/4.
EQ7_PRINTED = sp.Matrix(
    [
        [sp.sqrt(2) * sp.sin(ALPHA), -sp.sqrt(2) * sp.cos(ALPHA), -(L1 + L2)],
        [sp.sqrt(2) * sp.cos(ALPHA), sp.sqrt(2) * sp.sin(ALPHA), (L1 + L2)],
        [sp.sqrt(2) * sp.cos(ALPHA), sp.sqrt(2) * sp.sin(ALPHA), -(L1 + L2)],
        [sp.sqrt(2) * sp.sin(ALPHA), -sp.sqrt(2) * sp.cos(ALPHA), (L1 + L2)],
    ]
)


def is_zero(matrix: sp.Matrix) -> bool:
    """True when every entry simplifies to exactly zero (trigonometric identities included)."""
    return all(sp.simplify(sp.expand_trig(e)) == 0 for e in matrix)


def findings() -> list[dict]:
    """Status of Eq. 1-7, each checked here with sympy. Used by the errata report and tests."""
    eq2_from_layout = all(
        sp.simplify(EQ2[i][c] - rigid_body_wheel_velocity(i)[c]) == 0
        for i in range(1, 5)
        for c in range(2)
    )
    eq5_shape = EQ5_PRINTED.shape
    eq5_fixed_equal = is_zero(eq5_printed_corrected() - eq5_derived())
    return [
        {
            "equation": "Eq. 1",
            "status": "used as given",
            "evidence": "roller constraints at 45 deg; with Eq. 2 they fix v_i and v_ri uniquely",
        },
        {
            "equation": "Eq. 2",
            "status": "used as given (layout read off it)" if eq2_from_layout else "inconsistent",
            "evidence": "it is the rigid-body velocity of wheels at (+L2,+L1), (+L2,-L1), "
            "(-L2,+L1), (-L2,-L1): L1 is the lateral, L2 the longitudinal offset",
        },
        {
            "equation": "Eq. 3",
            "status": "derived and equal"
            if is_zero(eq3_derived() - EQ3_PRINTED)
            else "inconsistent",
            "evidence": "sympy.solve(Eq. 1 = Eq. 2) for v_1..v_4, v_r1..v_r4; rim speeds in m/s",
        },
        {
            "equation": "Eq. 4",
            "status": "derived and equal"
            if is_zero(eq4_derived() - EQ4_PRINTED)
            else "inconsistent",
            "evidence": "Jacobian of derived Eq. 3; gives rim speeds (m/s), divide by R for rad/s",
        },
        {
            "equation": "Eq. 5",
            "status": "typo, corrected form"
            if eq5_shape == (4, 4) and eq5_fixed_equal
            else "inconsistent",
            "evidence": f"printed matrix is {eq5_shape[0]}x{eq5_shape[1]} for a 3-vector twist; "
            "row 3 duplicates row 1; deleting it gives exactly pinv(Eq. 4 / R), whose input "
            "is wheel angular speeds (rad/s); applied to the rim speeds v_i of Eq. 3-4 "
            "(m/s), as printed, the factor would be 1/4, not R/4",
        },
        {
            "equation": "Eq. 6",
            "status": "used as given",
            "evidence": "planar rotation by theta; orthogonal, inverse is its transpose",
        },
        {
            "equation": "Eq. 7",
            "status": "derived and equal"
            if is_zero(eq7_derived() - EQ7_PRINTED)
            else "inconsistent",
            "evidence": "Eq. 4 * Rot(theta)^T equals the printed matrix with alpha = theta + pi/4 "
            "(the text says 'replacing Eq. 5 in Eq. 6'; it is Eq. 4 with the inverse of Eq. 6)",
        },
    ]

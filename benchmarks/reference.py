"""Plain SciPy reference implementations: the closed loop as a researcher would write it by hand.

They are the baselines of ``make bench`` and are checked against the package before timing.
The formulas are typed here on purpose (a baseline must be independent of the generated code).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from benchmarks.kernels import python_loop_control


def wheel_level_rhs(t, z, f, geometry, heading_gain=2.0):
    """Pose rates of N mecanum robots: law -> Eq. 7 wheel speeds -> Eq. 5 -> Eq. 6, in loops."""
    n = f.n_robots
    x, y, th = z[:n], z[n : 2 * n], z[2 * n :]
    u = python_loop_control(f, np.column_stack([x, y]))
    r, lsum = geometry.wheel_radius, geometry.l1 + geometry.l2
    out = np.empty_like(z)
    for i in range(n):
        c, s = np.cos(th[i]), np.sin(th[i])
        xd, yd, td = u[i, 0], u[i, 1], -heading_gain * th[i]
        vx, vy = c * xd + s * yd, -s * xd + c * yd
        w = (
            np.array(
                [vx - vy - lsum * td, vx + vy + lsum * td, vx + vy - lsum * td, vx - vy + lsum * td]
            )
            / r
        )
        bx = r / 4 * w.sum()
        by = r / 4 * (-w[0] + w[1] + w[2] - w[3])
        bw = r / (4 * lsum) * (-w[0] + w[1] - w[2] + w[3])
        out[i], out[n + i], out[2 * n + i] = c * bx - s * by, s * bx + c * by, bw
    return out


def simulate_reference(f, poses, t_final, geometry, n_samples, rtol=1e-10, atol=1e-12):
    """solve_ivp(RK45) of :func:`wheel_level_rhs`; returns poses (T, N, 3)."""
    z0 = np.concatenate([poses[:, 0], poses[:, 1], poses[:, 2]])
    grid = np.linspace(0.0, t_final, n_samples)
    sol = solve_ivp(
        wheel_level_rhs, (0.0, t_final), z0, t_eval=grid, rtol=rtol, atol=atol, args=(f, geometry)
    )
    n = f.n_robots
    return np.stack([sol.y[:n].T, sol.y[n : 2 * n].T, sol.y[2 * n :].T], axis=-1)


def numpy_control(f, p):
    """Vectorised printed law, scattered with np.bincount (the fastest plain numpy form)."""
    n = len(p)
    i, j = f.edge_index
    d = p[i] - p[j]
    r = np.hypot(d[:, 0], d[:, 1])
    x = (r - f.delta) / f.k
    pull = (-f.alpha * (-1.0 / (f.k * r) / np.sinh(x) ** 2 + 1.0))[:, None] * d
    a, b, c = f.triplet_index
    pa, pb, pc = p[a], p[b], p[c]
    s = 0.5 * ((pb - pa)[:, 0] * (pc - pa)[:, 1] - (pb - pa)[:, 1] * (pc - pa)[:, 0])
    g = (f.k_t * (s - f.s_star))[:, None]

    def rot(v):  # [[0, 1], [-1, 0]] v
        return np.column_stack([v[:, 1], -v[:, 0]])

    rows = np.concatenate([i, j, a, b, c])
    terms = np.concatenate([pull, -pull, -g * rot(pb - pc), -g * rot(pc - pa), -g * rot(pa - pb)])
    return np.column_stack([np.bincount(rows, terms[:, 0], n), np.bincount(rows, terms[:, 1], n)])

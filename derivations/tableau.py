"""The Dormand-Prince 5(4) Runge-Kutta pair with its dense output, and a proof of its orders.

The batch engine integrates many small formations, each with its own step size, with the grid
recorded by the dense output and converged runs frozen. No kept library does that per run in
compiled code (SciPy's solvers step the whole batch with one step size; CVODES through CasADi
steps one run at a time with Python around it), so formation/_generated/native.c carries its
own explicit integrator. Its coefficients are not typed into C: they are the exact rationals
below, written out by ``make derive``, and sympy checks here that they have the orders claimed:

* the solution weights b satisfy the order conditions of every rooted tree up to order 5;
* the embedded weights b - e (the error estimator) those up to order 4;
* the dense output b(theta) = sum_k P[:, k] theta^(k+1) those up to order 4 for every theta,
  and b(1) = b (the interpolant ends at the step's solution).

Sources: J. R. Dormand, P. J. Prince, "A family of embedded Runge-Kutta formulae", J. Comput.
Appl. Math. 6 (1980) 19-26 (A, b, c, e); L. F. Shampine, "Some practical Runge-Kutta formulas",
Math. Comp. 46 (1986) 135-150 (the dense output P, optimum c_6). SciPy's RK45 uses the same
pair; tests/test_integrator.py checks the generated constants and the integrator against it.
"""

from __future__ import annotations

from functools import cache

import sympy as sp

R = sp.Rational

C = [R(0), R(1, 5), R(3, 10), R(4, 5), R(8, 9), R(1), R(1)]
A = [
    [],
    [R(1, 5)],
    [R(3, 40), R(9, 40)],
    [R(44, 45), R(-56, 15), R(32, 9)],
    [R(19372, 6561), R(-25360, 2187), R(64448, 6561), R(-212, 729)],
    [R(9017, 3168), R(-355, 33), R(46732, 5247), R(49, 176), R(-5103, 18656)],
    [R(35, 384), R(0), R(500, 1113), R(125, 192), R(-2187, 6784), R(11, 84)],  # FSAL: = b
]
B = [R(35, 384), R(0), R(500, 1113), R(125, 192), R(-2187, 6784), R(11, 84), R(0)]
#: b - b_hat: the error estimate of a step is h sum_i E_i k_i
E = [R(-71, 57600), R(0), R(71, 16695), R(-71, 1920), R(17253, 339200), R(-22, 525), R(1, 40)]
#: dense output: y(t + theta h) = y + h sum_i k_i sum_k P[i][k] theta^(k + 1)
P = [
    [R(1), R(-8048581381, 2820520608), R(8663915743, 2820520608), R(-12715105075, 11282082432)],
    [R(0), R(0), R(0), R(0)],
    [
        R(0),
        R(131558114200, 32700410799),
        R(-68118460800, 10900136933),
        R(87487479700, 32700410799),
    ],
    [R(0), R(-1754552775, 470086768), R(14199869525, 1410260304), R(-10690763975, 1880347072)],
    [
        R(0),
        R(127303824393, 49829197408),
        R(-318862633887, 49829197408),
        R(701980252875, 199316789632),
    ],
    [R(0), R(-282668133, 205662961), R(2019193451, 616988883), R(-1453857185, 822651844)],
    [R(0), R(40617522, 29380423), R(-110615467, 29380423), R(69997945, 29380423)],
]
STAGES = len(C)
ORDER, ERROR_ORDER, DENSE_ORDER = 5, 4, 4

theta = sp.Symbol("theta", positive=True)


@cache
def rooted_trees(order: int) -> tuple:
    """Every rooted tree with ``order`` vertices, as a sorted tuple of its subtrees."""
    if order == 1:
        return ((),)
    trees = set()
    for children in _forests(order - 1, order - 1):
        trees.add(tuple(sorted(children)))
    return tuple(sorted(trees))


def _forests(vertices: int, largest: int):
    """Multisets of trees with ``vertices`` vertices in all, each at most ``largest``."""
    if vertices == 0:
        yield ()
        return
    for size in range(min(vertices, largest), 0, -1):
        for tree in rooted_trees(size):
            for rest in _forests(vertices - size, size):
                if all(tree >= other for other in rest if _size(other) == size):
                    yield (tree, *rest)


def _size(tree: tuple) -> int:
    return 1 + sum(_size(child) for child in tree)


def _density(tree: tuple) -> int:
    """gamma(t): |t| times the densities of the subtrees."""
    out = _size(tree)
    for child in tree:
        out *= _density(child)
    return out


def _stage_weights(tree: tuple) -> list:
    """Phi_i(t) for every stage i: the product over subtrees of sum_j a_ij Phi_j(subtree)."""
    out = []
    for i in range(STAGES):
        value = sp.Integer(1)
        for child in tree:
            inner = _stage_weights(child)
            value *= sum(a * inner[j] for j, a in enumerate(A[i]))
        out.append(value)
    return out


def order_defects(weights, order: int, scale=1) -> list:
    """sum_i w_i Phi_i(t) - scale^|t| / gamma(t) for every tree with |t| <= order (all 0 iff
    the weights have that order; ``scale`` = theta for a dense output)."""
    out = []
    for size in range(1, order + 1):
        for tree in rooted_trees(size):
            phi = _stage_weights(tree)
            value = sum(w * f for w, f in zip(weights, phi)) - sp.sympify(scale) ** size / _density(
                tree
            )
            out.append(sp.simplify(value))
    return out


def dense_weights() -> list:
    """b_i(theta) = sum_k P[i][k] theta^(k + 1)."""
    return [sum(p * theta ** (k + 1) for k, p in enumerate(row)) for row in P]


def check() -> None:
    """Raise AssertionError unless the tableau has the orders the module docstring claims."""
    assert [len(rooted_trees(q)) for q in range(1, 6)] == [1, 1, 2, 4, 9]
    assert all(sum(row) == c for row, c in zip(A[1:], C[1:])), "row sums must equal c"
    assert all(d == 0 for d in order_defects(B, ORDER)), "b is not of order 5"
    embedded = [b - e for b, e in zip(B, E)]
    assert all(d == 0 for d in order_defects(embedded, ERROR_ORDER)), "b - e is not of order 4"
    assert any(d != 0 for d in order_defects(embedded, ORDER)), "b - e must not be of order 5"
    dense = dense_weights()
    assert all(d == 0 for d in order_defects(dense, DENSE_ORDER, theta)), "dense output order"
    assert [sp.simplify(w.subs(theta, 1) - b) for w, b in zip(dense, B)] == [0] * STAGES


def _c_array(name: str, rows, comment: str) -> str:
    def number(v):
        return f"{v.p}.0 / {v.q}.0" if v.q != 1 else f"{v.p}.0"

    body = ",\n    ".join(", ".join(number(v) for v in row) for row in rows)
    size = sum(len(row) for row in rows)
    return f"/* {comment} */\nstatic const double {name}[{size}] = {{\n    {body}}};"


def c_constants() -> str:
    """The tableau as C arrays of exact quotients (the compiler rounds each once, as Python's
    p / q does)."""
    check()
    assert A[-1] == B[:-1], "first same as last: the last stage is evaluated at the solution"
    a_full = [row + [R(0)] * (STAGES - len(row)) for row in A]
    return "\n".join(
        [
            "/* ---- Dormand-Prince 5(4), Shampine's dense output (derivations/tableau.py) ---- */",
            f"#define DP5_STAGES {STAGES}",
            "/* The loop is autonomous (no c_i); the last row of A is b, the weights of the",
            " * order-5 solution (first same as last: stage 7 is f at the step's end). */",
            _c_array("DP5_A", a_full, "a_ij, row-major (7 x 7)"),
            _c_array("DP5_E", [E], "b_i - b_hat_i: error estimate h sum E_i k_i (order 4)"),
            _c_array("DP5_P", P, "dense output P_ik (7 x 4)"),
            "",
        ]
    )

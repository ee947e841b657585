# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # Claims under test: ambiguity, local minima and collision avoidance
#
# The paper claims that the signed-area term "mitigates ambiguities and avoids local minimum
# stagnation" and that the vertex-tension barrier guarantees collision avoidance. This report
# tests the three claims on the paper's first experiment (`paper-1`, printed law) from many
# random starts, all run by `formation.sweep.run_sweep`:
#
# 1. **Area term.** How often does the formation reach the desired rhombus, its mirror image,
#    or something else, with K_T = 0 and with the paper's K_T = 5? Starts are also reflected
#    (y -> -y) to see the mirror symmetry the area term is meant to break.
# 2. **Local minima.** The "other" final states are clustered by their invariants (edge
#    lengths, signed areas); each distinct equilibrium is re-solved with
#    `analysis.equilibrium` (|U| < 1e-9 m/s) and classified with `analysis.stability`.
#    Newton from random guesses finds the saddles that simulations never settle in.
# 3. **Collision avoidance.** The minimum distance over *all* pairs, and a decentralised fix:
#    the proximity barrier of `derivations/proximity.py` between non-neighbours within a
#    sensing radius R_s (`law_options={"avoid_radius": R_s}`).
#
# Every number below is computed in the cell that prints it. `FORMATION_FAST=1` uses few runs.

# %%
import os
import warnings
from pathlib import Path

import casadi as ca
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from formation import law as law_mod
from formation._generated import proximity as prox
from formation._mathns import NUMPY
from formation.analysis import ZERO_TOL, EquilibriumError, equilibrium, stability
from formation.scenarios import get_scenario
from formation.sweep import SHAPE_TOL, SweepSpec, integrate_batch, random_starts, run_sweep

warnings.filterwarnings("ignore", category=RuntimeWarning)  # rejected DOP853 trial steps
FAST = os.environ.get("FORMATION_FAST", "0") == "1"
OUT = Path(os.environ.get("FORMATION_REPORT_DIR", "build/reports/claims"))
OUT.mkdir(parents=True, exist_ok=True)

SCENARIO = "paper-1"
SEED = 1
RUNS = 40 if FAST else 1000  # random starts per setting
PAIRED = 40 if FAST else 500  # of those, how many are also run reflected
GUESSES = 20 if FAST else 300  # Newton guesses for the rootfinding study
K_T = [0.0, 5.0]
AVOID_RADIUS = 1.0  # sensing radius R_s, m: 2 x delta, below the rhombus's 2-4 diagonal
RADII = [0.75, 1.0, 1.5] if FAST else [0.6, 0.75, 1.0, 1.25, 1.5]
scenario = get_scenario(SCENARIO)
base = scenario.formation
DELTA = base.delta
EDGES = base.edge_names()
TRIPLETS = base.triplet_names()
INVARIANTS = [f"edge_{e}" for e in EDGES] + [f"area_{t}" for t in TRIPLETS]
display(
    Markdown(
        f"Scenario `{SCENARIO}`: edges {', '.join(EDGES)}; triplets {', '.join(TRIPLETS)}; "
        f"delta = {DELTA:g} m. {RUNS} random starts per setting (seed {SEED}), "
        f"{PAIRED} of them also reflected, {GUESSES} Newton guesses."
    )
)

# %% [markdown]
# ## 1. The area term: desired, mirrored or other
#
# One sweep over K_T in {0, 5} with the same starts. "desired" and "mirrored" mean the final
# edge lengths equal those of the designed equilibrium and the signed areas equal (mirrored:
# minus) its areas, to 1e-3 (`sweep.SHAPE_TOL`).

# %%
OUTCOMES = ("desired", "mirrored", "other", "not converged")
plain = run_sweep(SweepSpec(SCENARIO, runs=RUNS, seed=SEED, params={"k_t": K_T}))
avoid = run_sweep(
    SweepSpec(
        SCENARIO,
        runs=RUNS,
        seed=SEED,
        params={"k_t": K_T},
        law_options={"avoid_radius": AVOID_RADIUS},
    )
)
TABLES = {"paper's law": plain, f"+ proximity barrier, R_s = {AVOID_RADIUS:g} m": avoid}


def rows_of(table, k_t):
    """Boolean mask of the rows of ``table`` with parameter K_T = k_t."""
    return table.columns["param_k_t"] == k_t


def counts(table, k_t) -> dict:
    out = table.columns["outcome"][rows_of(table, k_t)]
    return {o: int(np.sum(out == o)) for o in OUTCOMES}


lines = ["| law | K_T | " + " | ".join(OUTCOMES) + " | runs closer than delta |", "|---" * 7 + "|"]
for name, table in TABLES.items():
    for k_t in K_T:
        c = counts(table, k_t)
        close = int(np.sum(table.columns["min_pair_distance"][rows_of(table, k_t)] < DELTA))
        lines.append(
            f"| {name} | {k_t:g} | "
            + " | ".join(str(c[o]) for o in OUTCOMES)
            + f" | {close} ({100 * close / RUNS:.1f} %) |"
        )
display(Markdown("\n".join(lines)))
print(plain.summary())
print(avoid.summary())

# %%
fig, ax = plt.subplots(figsize=(9, 4))
width = 0.2
labels = [(name, k_t) for name in TABLES for k_t in K_T]
for b, (name, k_t) in enumerate(labels):
    c = counts(TABLES[name], k_t)
    share = [100 * c[o] / RUNS for o in OUTCOMES[:3]]
    pos = np.arange(3) + (b - 1.5) * width
    bars = ax.bar(pos, share, width, label=f"{name}, K_T = {k_t:g}", color=f"C{b}")
    ax.bar_label(bars, fmt="%.0f", fontsize=7)
ax.set_xticks(np.arange(3), OUTCOMES[:3])
ax.set_ylabel("share of runs [%]")
ax.set_title(f"{SCENARIO}: final shape from {RUNS} random starts")
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(OUT / "outcomes.png", dpi=120)
plt.show()

# %% [markdown]
# ### Mirror-image starts
#
# The first PAIRED starts of the sweep are run again reflected (y -> -y) with
# `integrate_batch`. With K_T = 0 the potential depends on edge lengths only, so the
# reflection of a trajectory is a trajectory: the reflected start must end in the reflected
# final state (same edge lengths, areas negated). With K_T > 0 the S* < 0 target breaks that
# symmetry. (`run_sweep` takes no explicit starts, so the reflected runs are one
# `integrate_batch` call per setting and are classified here with the sweep's tolerance.)

# %%
starts = random_starts(scenario, RUNS, SEED)  # the sweep's starts (same seed, same count)
reflected = starts[:PAIRED] * np.array([1.0, -1.0])


def classify(lengths, areas, reference) -> np.ndarray:
    """desired / mirrored / other, as in the sweep (edge lengths and areas within SHAPE_TOL)."""
    ref_lengths, ref_areas = reference
    same = np.abs(lengths - ref_lengths).max(axis=1) < SHAPE_TOL
    desired = same & (np.abs(areas - ref_areas).max(axis=1) < SHAPE_TOL)
    mirrored = same & (np.abs(areas + ref_areas).max(axis=1) < SHAPE_TOL)
    return np.where(desired, "desired", np.where(mirrored, "mirrored", "other"))


def invariants(table, mask) -> np.ndarray:
    """(runs, E + Tr) final edge lengths (m) and signed areas (m^2) of the rows in ``mask``."""
    return np.column_stack([table.columns[c][mask] for c in INVARIANTS])


n_edges = len(EDGES)
pair_rows = [
    "| K_T | pairs | reflected start ends in reflected final state | "
    + " | ".join(f"{o} -> {o2}" for o, o2 in (("desired", "mirrored"), ("desired", "desired")))
    + " |",
    "|---|---|---|---|---|",
]
crosstabs, symmetric_pairs = {}, {}
for k_t in K_T:
    f = base.with_params(k_t=k_t)
    eq = equilibrium(f, scenario.desired_shape)
    final, _, _, converged = integrate_batch(f, reflected, plain.spec.t_final, 0.05)
    mask = rows_of(plain, k_t) & (plain.columns["run"] < PAIRED)
    original = invariants(plain, mask)
    mirror = np.column_stack([law_mod.edge_lengths(f, final), law_mod.signed_areas(f, final)])
    expected = original * np.r_[np.ones(n_edges), -np.ones(len(TRIPLETS))]
    symmetric = np.abs(mirror - expected).max(axis=1) < SHAPE_TOL
    symmetric_pairs[k_t] = int(symmetric.sum())
    o1 = plain.columns["outcome"][mask]
    o2 = classify(mirror[:, :n_edges], mirror[:, n_edges:], (eq.edge_lengths, eq.signed_areas))
    crosstabs[k_t] = np.array(
        [[np.sum((o1 == a) & (o2 == b)) for b in OUTCOMES[:3]] for a in OUTCOMES[:3]]
    )
    pair_rows.append(
        f"| {k_t:g} | {PAIRED} | {int(symmetric.sum())} ({100 * symmetric.mean():.1f} %) | "
        f"{int(np.sum((o1 == 'desired') & (o2 == 'mirrored')))} | "
        f"{int(np.sum((o1 == 'desired') & (o2 == 'desired')))} |"
    )
display(Markdown("\n".join(pair_rows)))

fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
for ax, k_t in zip(axes, K_T):
    tab = crosstabs[k_t]
    ax.imshow(tab, cmap="Blues")
    for a in range(3):
        for b in range(3):
            ax.text(
                b,
                a,
                str(tab[a, b]),
                ha="center",
                va="center",
                color="white" if tab[a, b] > tab.max() / 2 else "black",
            )
    ax.set_xticks(range(3), OUTCOMES[:3])
    ax.set_yticks(range(3), OUTCOMES[:3])
    ax.set_xlabel("outcome from the reflected start (y -> -y)")
    ax.set_ylabel("outcome from the start")
    ax.set_title(f"K_T = {k_t:g}: {PAIRED} mirror-image start pairs")
fig.tight_layout()
fig.savefig(OUT / "mirror_pairs.png", dpi=120)
plt.show()

# %% [markdown]
# ## 2. Local minima: the distinct equilibria the runs settle in
#
# Final states are clustered by their invariants (5 edge lengths, 2 signed areas) to 1e-3.
# The rhombus graph with equal k and S* has symmetries that relabel robots: swapping 1 and 3,
# or 2 and 4, reverses the orientation of the triplets, so with K_T > 0 only "swap then
# reflect" (and swapping both pairs) maps equilibria to equilibria. Clusters related by such a
# symmetry are one *class*; the table lists every cluster with its class.
#
# Each cluster's representative final state is rebuilt from its invariants (robot 1 at the
# origin, 3 on the x axis; the rhombus is two triangles on the 1-3 diagonal) and re-solved
# with `analysis.equilibrium` as a guess; `analysis.stability` gives the eigenvalues of the
# linearised loop. A positive eigenvalue is a saddle; three zero eigenvalues are the rigid
# motions.

# %%
#: robot relabellings (0-based) that map the rhombus graph to itself; with the reflection
#: y -> -y they act on the invariants (edge permutation, sign of each area after relabelling).
EDGE_INDEX = {frozenset(e): n for n, e in enumerate(base.edges)}


def transformed_invariants(v: np.ndarray, perm, reflect: bool) -> np.ndarray:
    """Invariants of the configuration P'_i = R P_perm(i) (R: reflection if ``reflect``)."""
    e_new = np.empty(n_edges)
    for n, (i, j) in enumerate(base.edges):
        e_new[n] = v[EDGE_INDEX[frozenset((perm[i], perm[j]))]]
    a_new = np.empty(len(TRIPLETS))
    for t, tri in enumerate(base.triplets):
        image = tuple(perm[x] for x in tri)
        for s, other in enumerate(base.triplets):
            if set(image) == set(other):
                # cyclic shifts keep the sign; an odd permutation flips it
                shifts = {other, other[1:] + other[:1], other[2:] + other[:2]}
                a_new[t] = v[n_edges + s] * (1 if image in shifts else -1)
    return np.r_[e_new, -a_new if reflect else a_new]


PERMS = [(0, 1, 2, 3), (2, 1, 0, 3), (0, 3, 2, 1), (2, 3, 0, 1)]


def symmetries(f) -> list:
    """(perm, reflect) pairs that map equilibria of ``f`` to equilibria (test on S*, K_T)."""
    probe = np.r_[np.ones(n_edges), f.s_star]
    out = []
    for perm in PERMS:
        for reflect in (False, True):
            image = transformed_invariants(probe, perm, reflect)
            if np.all(f.k_t == 0) or np.allclose(image[n_edges:], f.s_star):
                out.append((perm, reflect))
    return out


def cluster(values: np.ndarray, tol: float = SHAPE_TOL) -> list[np.ndarray]:
    """Greedy clusters of rows whose max-abs difference to the cluster's first row < tol."""
    left = np.arange(len(values))
    groups = []
    while left.size:
        near = np.abs(values[left] - values[left[0]]).max(axis=1) < tol
        groups.append(left[near])
        left = left[~near]
    return groups


def rebuild(v: np.ndarray) -> np.ndarray:
    """Positions (4, 2) from rhombus invariants: 1 at origin, 3 on +x, 2 and 4 by areas."""
    e12, e23, e34, e41, e13, a123, a134 = v
    x2 = (e12**2 - e23**2 + e13**2) / (2 * e13)
    x4 = (e41**2 - e34**2 + e13**2) / (2 * e13)
    return np.array([[0, 0], [x2, -2 * a123 / e13], [e13, 0], [x4, 2 * a134 / e13]])


def position_jacobian_eigs(f, p, opts) -> np.ndarray:
    """Real parts of the eigenvalues of dU/dP at p (CasADi AD of law.control), 1/s."""
    sym = ca.SX.sym("P", 4, 2)
    jac = ca.Function(
        "J", [sym], [ca.jacobian(ca.vec(law_mod.control(f, sym, **opts)), ca.vec(sym))]
    )
    return np.sort(np.linalg.eigvals(np.array(jac(p))).real)


def verdict(eigs: np.ndarray) -> str:
    zero = int(np.sum(np.abs(eigs) < ZERO_TOL))
    positive = int(np.sum(eigs > ZERO_TOL))
    if positive:
        return f"saddle ({positive} unstable)"
    return "stable (local min)" if zero == 3 else f"degenerate ({zero} zero modes)"


def equilibria_table(table, k_t, opts: dict) -> list[dict]:
    """Distinct final equilibria of the ``k_t`` rows of a sweep, verified and classified."""
    f = base.with_params(k_t=k_t)
    mask = rows_of(table, k_t) & table.columns["converged"]
    values = invariants(table, mask)
    outcomes = table.columns["outcome"][mask]
    groups = cluster(values)
    reps = [values[g[0]] for g in groups]
    sym = symmetries(f)
    classes, out = [], []
    for n, (g, v) in enumerate(zip(groups, reps)):
        images = [transformed_invariants(v, perm, refl) for perm, refl in sym]
        cls = next(
            (c for c, m in classes if any(np.abs(reps[m] - im).max() < 1e-3 for im in images)), None
        )
        if cls is None:
            cls = chr(ord("A") + len(classes))
            classes.append((cls, n))
        guess = rebuild(v)
        if opts:  # analysis.equilibrium/stability take no law options: check |U| and dU/dP
            p = guess
            residual = float(np.abs(law_mod.control(f, p, **opts)).max())
        else:
            e = equilibrium(f, guess)
            p, residual = e.positions, e.residual
        eigs = position_jacobian_eigs(f, p, opts)
        if not opts:  # the analysis module's linearisation of the full closed loop
            st = stability(f, guess)
            eigs = np.sort(np.linalg.eigvals(st.system.A[:8, :8]).real)
        out.append(
            dict(
                cls=cls,
                outcome=outcomes[g[0]],
                runs=len(g),
                share=len(g) / mask.sum(),
                inv=v,
                positions=p,
                residual=residual,
                eigs=eigs,
                verdict=verdict(eigs),
            )
        )
    return out


def show_equilibria(rows, title):
    head = (
        "| class | outcome | runs | basin share | "
        + " | ".join(f"{e} (m)" for e in EDGES)
        + " | "
        + " | ".join(f"S {t} (m^2)" for t in TRIPLETS)
        + " | max abs U (m/s) | largest non-zero eigenvalue (1/s) | stability |"
    )
    lines = [f"**{title}**", "", head, "|---" * (7 + len(INVARIANTS)) + "|"]
    for r in sorted(rows, key=lambda r: -r["runs"]):
        moving = r["eigs"][np.abs(r["eigs"]) > ZERO_TOL]
        lines.append(
            f"| {r['cls']} | {r['outcome']} | {r['runs']} | {100 * r['share']:.1f} % | "
            + " | ".join(f"{x:.4f}" for x in r["inv"])
            + f" | {r['residual']:.1e} | {moving.max():.3f} | {r['verdict']} |"
        )
    display(Markdown("\n".join(lines)))


EQUILIBRIA = {}
for name, table in TABLES.items():
    opts = table.spec.law_options
    for k_t in K_T:
        EQUILIBRIA[name, k_t] = rows = equilibria_table(table, k_t, opts)
        show_equilibria(rows, f"{name}, K_T = {k_t:g}")
        assert all(r["residual"] < 1e-9 for r in rows), "a cluster is not an equilibrium"

# %%
panels = [
    (key, r)
    for key, rows in EQUILIBRIA.items()
    for r in rows
    if r["outcome"] != "desired" or key[1] == K_T[1]
]
seen, unique = set(), []
for key, r in panels:  # one panel per class and setting
    tag = (key, r["cls"], r["outcome"])
    if tag not in seen:
        seen.add(tag)
        unique.append((key, r))
cols = 4
rows_n = int(np.ceil(len(unique) / cols))
fig, axes = plt.subplots(rows_n, cols, figsize=(3.3 * cols, 3.3 * rows_n), squeeze=False)
for ax, ((name, k_t), r) in zip(axes.ravel(), unique):
    p = r["positions"] - r["positions"].mean(axis=0)
    for i, j in base.edges:
        ax.plot(p[[i, j], 0], p[[i, j], 1], "k-", lw=1.5)
    a, b = law_mod.non_neighbour_pairs(base)
    for i, j in zip(a, b):
        ax.plot(p[[i, j], 0], p[[i, j], 1], ":", color="C3", lw=1)
    for i, (x, y) in enumerate(p):
        ax.add_patch(plt.Circle((x, y), DELTA / 2, color="C0", alpha=0.15))
        ax.plot(x, y, "o", color="C0")
        ax.annotate(base.labels[i], (x, y), xytext=(4, 4), textcoords="offset points")
    short = "barrier" if "barrier" in name else "paper"
    ax.set_title(
        f"{short}, K_T={k_t:g}: class {r['cls']}\n{r['outcome']}, "
        f"{100 * r['share']:.1f} % of runs, {r['verdict']}",
        fontsize=8,
    )
    ax.set_aspect("equal")
    ax.set_xlim(-1.5, 1.5)
    ax.set_ylim(-1.5, 1.5)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
for ax in axes.ravel()[len(unique) :]:
    ax.axis("off")
fig.suptitle(
    "Equilibria reached; class letters are per setting (edges solid, non-neighbour 2-4 dotted, "
    "shaded discs of diameter delta: overlap = closer than delta)",
    fontsize=9,
)
fig.tight_layout()
fig.savefig(OUT / "equilibria.png", dpi=110)
plt.show()

# %% [markdown]
# ### Rootfinding from varied guesses
#
# Newton (`analysis.equilibrium`) from random positions converges to any zero of U, stable or
# not. Listing them shows which equilibria exist besides those the simulations reach: the
# saddles (one or two positive eigenvalues) separate the basins.

# %%
guesses = random_starts(scenario, GUESSES, SEED + 100)
for k_t in K_T:
    f = base.with_params(k_t=k_t)
    found, failed = [], 0
    for g in guesses:
        try:
            e = equilibrium(f, g)
        except EquilibriumError:
            failed += 1
            continue
        found.append((np.r_[e.edge_lengths, e.signed_areas], e))
    values = np.array([v for v, _ in found])
    groups = cluster(values)
    sym = symmetries(f)
    classes, rows = [], []
    for n, g in enumerate(groups):
        v = values[g[0]]
        images = [transformed_invariants(v, perm, refl) for perm, refl in sym]
        cls = next(
            (
                c
                for c, m in classes
                if any(np.abs(values[groups[m][0]] - im).max() < 1e-3 for im in images)
            ),
            None,
        )
        if cls is None:
            cls = len(classes)
            classes.append((cls, n))
        e = found[g[0]][1]
        st = stability(f, e.positions)
        eigs = np.sort(np.linalg.eigvals(st.system.A[:8, :8]).real)
        rows.append((cls, len(g), v, e.residual, eigs))
    lines = [
        f"**K_T = {k_t:g}**: {len(found)} of {GUESSES} guesses converged ({failed} failed), "
        f"{len(groups)} distinct equilibria in {len(classes)} symmetry classes.",
        "",
        "| class | clusters | guesses | "
        + " | ".join(f"{e} (m)" for e in EDGES)
        + " | "
        + " | ".join(f"S {t} (m^2)" for t in TRIPLETS)
        + " | max abs U (m/s) | eigenvalues of the position block (1/s) | stability |",
        "|---" * (6 + len(INVARIANTS)) + "|",
    ]
    for cls in range(len(classes)):
        members = [r for r in rows if r[0] == cls]
        _, count, v, res, eigs = members[0]
        lines.append(
            f"| {cls + 1} | {len(members)} | {sum(m[1] for m in members)} | "
            + " | ".join(f"{x:.4f}" for x in v)
            + f" | {max(m[3] for m in members):.1e} | "
            + ", ".join(f"{x:.2f}" for x in eigs)
            + f" | {verdict(eigs)} |"
        )
    display(Markdown("\n".join(lines)))

# %% [markdown]
# ## 3. Collision avoidance over all pairs
#
# The Eq. 8 barrier acts along edges only; the rhombus has no 2-4 edge, so robots 2 and 4 can
# come arbitrarily close. The sweep records the smallest distance over all pairs and all times
# (on its 0.01 s grid). The fix adds, between non-neighbours closer than R_s,
#
#     psi(r) = alpha_p [g(r) - g(R_s) - (r - R_s) g'(R_s) - (r - R_s)^2 / 2 g''(R_s)],
#     g(r) = coth((r - delta) / k_p),
#
# zero with zero slope and curvature at R_s, repulsive on (delta, R_s), infinite at delta
# (`derivations/proximity.py`; k_p defaults to the formation's k, alpha_p = 1). Each robot
# needs only the relative positions of the robots within R_s: it stays decentralised.

# %%
f = base
r = np.linspace(DELTA + 0.02, 1.6, 400)
kp = float(np.median(f.k))
psi = np.where(
    r < AVOID_RADIUS, prox.proximity_tension(NUMPY, r, 0 * r, kp, DELTA, 1.0, AVOID_RADIUS), 0
)
push, _ = prox.proximity_force(NUMPY, r, 0 * r, kp, DELTA, 1.0, AVOID_RADIUS)
push = np.where(r < AVOID_RADIUS, push, 0)
fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
axes[0].plot(r, psi, label=f"psi(r), R_s = {AVOID_RADIUS:g} m, k_p = {kp:.3f} m")
axes[1].plot(r, push, color="C1", label="-dpsi/dr (push apart)")
for ax, ylabel, top in zip(
    axes, ("pair potential psi [m^2/s]", "repulsive speed -dpsi/dr [m/s]"), (1.0, 10.0)
):
    ax.axvline(DELTA, color="k", ls="--", lw=1, label=f"delta = {DELTA:g} m (psi -> inf)")
    ax.axvline(AVOID_RADIUS, color="C2", ls=":", lw=1.5, label="sensing radius R_s")
    ax.set_xlabel("distance r between non-neighbours [m]")
    ax.set_ylabel(ylabel)
    ax.set_ylim(-0.02 * top, top)
    ax.legend(fontsize=8)
fig.suptitle("Proximity barrier between non-neighbours (zero, with zero slope, beyond R_s)")
fig.tight_layout()
fig.savefig(OUT / "proximity_barrier.png", dpi=120)
plt.show()

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
bins = np.geomspace(1e-4, 2.0, 50)
for ax, k_t in zip(axes, K_T):
    for c, (name, table) in enumerate(TABLES.items()):
        d = table.columns["min_pair_distance"][rows_of(table, k_t)]
        close = np.sum(d < DELTA)
        ax.hist(
            np.clip(d, bins[0], None),
            bins=bins,
            alpha=0.6,
            color=f"C{c}",
            label=f"{name}: {close} of {len(d)} runs < delta, min {d.min():.2g} m",
        )
    ax.axvline(DELTA, color="k", ls="--", label=f"delta = {DELTA:g} m")
    ax.set_xscale("log")
    ax.set_xlabel("minimum distance over all pairs and times [m] (clipped at 1e-4)")
    ax.set_title(f"K_T = {k_t:g}, {RUNS} random starts")
    ax.legend(fontsize=7, loc="upper left")
axes[0].set_ylabel("runs")
fig.tight_layout()
fig.savefig(OUT / "min_pair_distance.png", dpi=120)
plt.show()

# %% [markdown]
# ### Sensing radius
#
# The same starts for several R_s at the paper's K_T. R_s must stay below the desired
# non-neighbour distance (the 2-4 diagonal, sqrt(3) x side), or the barrier would move the
# desired equilibrium; below it the desired rhombus is unchanged.

# %%
k_t = K_T[-1]
eq = equilibrium(base, scenario.desired_shape)
a, b = law_mod.non_neighbour_pairs(base)
diag = float(np.linalg.norm(eq.positions[a[0]] - eq.positions[b[0]]))
scan = []
for radius in RADII:
    t = run_sweep(
        SweepSpec(
            SCENARIO,
            runs=RUNS,
            seed=SEED,
            params={"k_t": [k_t]},
            law_options={"avoid_radius": radius},
        )
    )
    scan.append((radius, counts(t, k_t), np.sum(t.columns["min_pair_distance"] < DELTA)))
c0 = counts(plain, k_t)
close0 = np.sum(plain.columns["min_pair_distance"][rows_of(plain, k_t)] < DELTA)
lines = [
    "| R_s (m) | desired | mirrored | other | runs closer than delta |",
    "|---|---|---|---|---|",
    f"| none (paper) | {c0['desired']} | {c0['mirrored']} | {c0['other']} | {close0} |",
]
lines += [
    f"| {rad:g} | {c['desired']} | {c['mirrored']} | {c['other']} | {cl} |" for rad, c, cl in scan
]
display(Markdown(f"K_T = {k_t:g}; desired 2-4 distance {diag:.4f} m.\n\n" + "\n".join(lines)))
fig, ax = plt.subplots(figsize=(6, 3.8))
ax.plot(
    [s[0] for s in scan],
    [100 * s[1]["desired"] / RUNS for s in scan],
    "o-",
    label="desired (with barrier)",
)
ax.plot(
    [s[0] for s in scan],
    [100 * s[2] / RUNS for s in scan],
    "s-",
    label="closer than delta (with barrier)",
)
ax.axhline(100 * c0["desired"] / RUNS, color="C0", ls=":", label="desired, paper's law")
ax.axhline(100 * close0 / RUNS, color="C1", ls=":", label="closer than delta, paper's law")
ax.axvline(diag, color="k", ls="--", lw=1, label="desired 2-4 distance")
ax.set_xlabel("sensing radius R_s [m]")
ax.set_ylabel("share of runs [%]")
ax.set_title(f"{SCENARIO}, K_T = {k_t:g}, {RUNS} starts")
ax.legend(fontsize=7)
fig.tight_layout()
fig.savefig(OUT / "sensing_radius.png", dpi=120)
plt.show()

# %% [markdown]
# ## Findings

# %%
lo, hi = K_T
c_lo, c_hi = counts(plain, lo), counts(plain, hi)
a_hi = counts(avoid, hi)
stuck = [r for r in EQUILIBRIA["paper's law", hi] if r["outcome"] == "other"]
stable_other = [r for r in stuck if r["verdict"].startswith("stable")]
close = {
    (name, k_t): int(np.sum(t.columns["min_pair_distance"][rows_of(t, k_t)] < DELTA))
    for name, t in TABLES.items()
    for k_t in K_T
}
barrier_name = list(TABLES)[1]
f_lo = base.with_params(k_t=lo)
folded = [r for r in EQUILIBRIA["paper's law", lo] if r["outcome"] == "other"]
gap_24 = [float(np.linalg.norm(r["positions"][1] - r["positions"][3])) for r in folded]
assert max(gap_24, default=0) < 1e-6, "K_T = 0 'other' states are not all folded"
assert all(law_mod.potential(f_lo, r["positions"], "printed") < 1e-9 for r in folded)
text = [
    f"* **K_T = {lo:g}**: desired {c_lo['desired']}, mirrored {c_lo['mirrored']}, other "
    f"{c_lo['other']} of {RUNS}. The other runs end *folded* (2 and 4 on the same side of the "
    "1-3 diagonal, on top of each other): every edge is at its minimiser, so the desired "
    "shape, its mirror and the folded states are all global minima (V = 0). In "
    f"{symmetric_pairs[lo]} of {PAIRED} mirror pairs the reflected start ends in the reflected "
    f"final state; at K_T = {hi:g}, {symmetric_pairs[hi]}.",
    f"* **K_T = {hi:g}**: desired {c_hi['desired']}, mirrored {c_hi['mirrored']}, other "
    f"{c_hi['other']}. The area term removes the exact mirror image, but "
    f"{sum(r['runs'] for r in stable_other)} runs "
    f"({100 * sum(r['share'] for r in stable_other):.1f} %) stop in {len(stable_other)} other "
    "*stable* equilibria (local minima, no positive "
    "eigenvalue): the claim that the area term avoids local-minimum stagnation does not hold "
    "for these parameters. Newton from random guesses also finds saddles between the basins.",
    f"* **Collisions**: with the paper's law {close[list(TABLES)[0], hi]} of {RUNS} runs "
    f"(K_T = {hi:g}) and {close[list(TABLES)[0], lo]} (K_T = {lo:g}) bring a pair closer than "
    "delta, necessarily the non-neighbours 2 and 4 (every edge keeps its Eq. 8 barrier). "
    f"With the proximity barrier (R_s = "
    f"{AVOID_RADIUS:g} m): {close[barrier_name, hi]} and {close[barrier_name, lo]}; the desired "
    f"share at K_T = {hi:g} goes from {c_hi['desired']} to {a_hi['desired']} of {RUNS}, and the "
    "desired equilibrium is unchanged (its 2-4 distance is beyond R_s).",
]
display(Markdown("\n".join(text)))

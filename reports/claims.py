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
# random starts, all run by `formation.studies.run_study`:
#
# 1. **Area term.** How often does the formation reach the desired rhombus, its mirror image,
#    or something else, with K_T = 0 and with the paper's K_T = 5? Starts are also reflected
#    (y -> -y) to see the mirror symmetry the area term is meant to break.
# 2. **Local minima.** `formation.equilibria.study_census` clusters the final states by their
#    invariants (edge lengths, signed areas), re-solves each distinct equilibrium with
#    `analysis.equilibrium` (|U| < 1e-9 m/s), groups them into symmetry classes and gives each
#    a stability verdict from the eigenvalues of dU/dP. Newton from random guesses
#    (`equilibria.find_equilibria`) finds the saddles that simulations never settle in.
# 3. **Collision avoidance.** The minimum distance over *all* pairs, and a decentralised fix:
#    the proximity barrier of `derivations/proximity.py` between non-neighbours within a
#    sensing radius R_s (`formation.Law(avoid_radius=R_s)`).
#
# Outcomes are those of `formation.metrics.classify_shapes`: "desired" when every edge is within
# 1 cm (`metrics.SHAPE_TOL`) of the designed equilibrium's and every signed area has its sign,
# "mirrored" when *every* area has the opposite sign (a mirror image, possibly distorted by the
# area term that resists it), "other" for the rest. Every number below is computed in the cell
# that prints it. `FORMATION_FAST=1` uses few runs.

# %%
# %matplotlib inline
import os
import warnings
from pathlib import Path

import numpy as np
from IPython.display import Markdown, display

from formation import Law, equilibria
from formation.analysis import equilibrium
from formation.geometry import non_neighbour_pairs
from formation.metrics import OUTCOMES
from formation.plots import outcomes as plots
from formation.scenarios import get_scenario
from formation.studies import Study, run_study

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
RESIDUAL_TOL = 1e-9  # m/s: every listed equilibrium is a zero of U to this
DPI = 120
scenario = get_scenario(SCENARIO)
base = scenario.formation
DELTA = base.delta
BARRIER = Law(avoid_radius=AVOID_RADIUS)
display(
    Markdown(
        f"Scenario `{SCENARIO}`: edges {', '.join(base.edge_names())}; triplets "
        f"{', '.join(base.triplet_names())}; delta = {DELTA:g} m. {RUNS} random starts per "
        f"setting (seed {SEED}), {PAIRED} of them also reflected, {GUESSES} Newton guesses."
    )
)

# %% [markdown]
# ## 1. The area term: desired, mirrored or other
#
# One study over K_T in {0, 5} with the same starts, with the paper's law and with the
# proximity barrier (section 3).

# %%
plain = run_study(Study(SCENARIO, runs=RUNS, seed=SEED, params={"k_t": K_T}))
avoid = run_study(Study(SCENARIO, runs=RUNS, seed=SEED, law=BARRIER, params={"k_t": K_T}))
TABLES = {"paper's law": plain, f"+ proximity barrier, R_s = {AVOID_RADIUS:g} m": avoid}

lines = [
    "| law | K_T | " + " | ".join(OUTCOMES) + " | runs closer than delta |",
    "|---" * (len(OUTCOMES) + 3) + "|",
]
for name, table in TABLES.items():
    for k_t in K_T:
        mask = table.where(k_t=k_t)
        c = table.counts(mask)
        close = int(np.sum(table.columns["min_pair_distance"][mask] < DELTA))
        lines.append(
            f"| {name} | {k_t:g} | "
            + " | ".join(str(c[o]) for o in OUTCOMES)
            + f" | {close} ({100 * close / mask.sum():.1f} %) |"
        )
display(Markdown("\n".join(lines)))
print(plain.summary())
print(avoid.summary())

# %%
fig = plots.plot_outcome_shares(list(TABLES.values()), labels=list(TABLES))
fig.savefig(OUT / "outcomes.png", dpi=DPI)
display(fig)

# %% [markdown]
# ### Mirror-image starts
#
# The first PAIRED starts of the study are run again reflected (y -> -y), as a study with
# explicit starts. With K_T = 0 the potential depends on edge lengths only, so the reflection
# of a trajectory is a trajectory: the reflected start must end in the reflected final state
# (same edge lengths, areas negated; `equilibria.ends_in_image`, to 1 mm). With K_T > 0 the
# S* < 0 target breaks that symmetry.

# %%
mirror = equilibria.reflection(base)
reflected = run_study(
    Study(
        SCENARIO,
        starts=mirror.apply_positions(plain.study.start_states()[:PAIRED]),
        params={"k_t": K_T},
    )
)
PAIRS, SYMMETRIC = {}, {}
rows = [
    "| K_T | pairs | reflected start ends in reflected final state | desired -> mirrored | "
    "desired -> desired |",
    "|---|---|---|---|---|",
]
for k_t in K_T:
    first = plain.where(k_t=k_t) & (plain.columns["run"] < PAIRED)
    second = reflected.where(k_t=k_t)
    same = equilibria.ends_in_image(
        equilibria.table_invariants(plain, first),
        equilibria.table_invariants(reflected, second),
        mirror,
    )
    SYMMETRIC[k_t] = int(same.sum())
    o1, o2 = plain.columns["outcome"][first], reflected.columns["outcome"][second]
    PAIRS[f"K_T = {k_t:g}"] = (o1, o2)
    rows.append(
        f"| {k_t:g} | {PAIRED} | {SYMMETRIC[k_t]} ({100 * same.mean():.1f} %) | "
        f"{int(np.sum((o1 == 'desired') & (o2 == 'mirrored')))} | "
        f"{int(np.sum((o1 == 'desired') & (o2 == 'desired')))} |"
    )
display(Markdown("\n".join(rows)))
fig = plots.plot_outcome_pairs(PAIRS)
fig.savefig(OUT / "mirror_pairs.png", dpi=DPI)
display(fig)

# %% [markdown]
# ## 2. Local minima: the distinct equilibria the runs settle in
#
# The converged runs of each setting are clustered by their invariants (5 edge lengths,
# 2 signed areas) to 1 mm (`equilibria.CLUSTER_TOL`); each cluster's final state is re-solved
# with `analysis.equilibrium`. Relabellings of the robots that map the graph and its
# parameters to itself (`equilibria.symmetry_group`) map equilibria to equilibria: for the
# rhombus, swapping robots 1 and 3 or 2 and 4 reverses the orientation of the triplets, so with
# K_T > 0 only "swap then reflect" and "swap both pairs" remain (4 symmetries; 8 with K_T = 0).
# Equilibria related by one are one *class* (letter). The verdict comes from the eigenvalues of
# dU/dP (CasADi AD of the law, barrier included): "stable" = no positive eigenvalue and only
# the three rigid-motion zero modes, "saddle" = a positive one.

# %%
display(
    Markdown(
        "\n".join(
            f"* K_T = {k_t:g}: {len(group)} symmetries: " + "; ".join(s.label(base) for s in group)
            for k_t in K_T
            for group in [equilibria.symmetry_group(base.with_params(k_t=k_t))]
        )
    )
)
CENSUS = {}
for name, table in TABLES.items():
    for k_t in K_T:
        CENSUS[name, k_t] = entries = equilibria.study_census(table, k_t=k_t)
        display(
            Markdown(
                f"**{name}, K_T = {k_t:g}** ({sum(e.count for e in entries)} converged runs)"
                "\n\n" + equilibria.census_markdown(entries)
            )
        )
worst = max(e.residual for entries in CENSUS.values() for e in entries)
assert worst < RESIDUAL_TOL, f"a cluster is not an equilibrium (max |U| = {worst:.2g} m/s)"

# %%
desired_eq = equilibrium(base, scenario.desired_shape)
gallery = {
    f"{'paper' if TABLES[name] is plain else 'barrier'}, K_T = {k_t:g}": entries
    for (name, k_t), entries in CENSUS.items()
}
fig = plots.plot_equilibria(gallery, reference=desired_eq.positions, per_class=True)
fig.savefig(OUT / "equilibria.png", dpi=110)
display(fig)

# %% [markdown]
# ### Rootfinding from varied guesses
#
# Newton (`analysis.equilibrium`) from random positions converges to any zero of U, stable or
# not. Listing them (one row per symmetry class) shows which equilibria exist besides those the
# simulations reach: the saddles (one or two positive eigenvalues) separate the basins.

# %%
guesses = Study(SCENARIO, runs=GUESSES, seed=SEED + 100).start_states()
SEARCH = {}
for k_t in K_T:
    f = base.with_params(k_t=k_t)
    SEARCH[k_t] = s = equilibria.find_equilibria(
        f, guesses, reference=equilibrium(f, scenario.desired_shape)
    )
    display(
        Markdown(
            f"**K_T = {k_t:g}**: {s.guesses - s.failed} of {s.guesses} guesses converged "
            f"({s.failed} failed), {len(s.entries)} distinct equilibria in {s.classes} "
            "symmetry classes.\n\n"
            + equilibria.census_markdown(s.entries, "guesses", by_class=True)
        )
    )
    assert all(e.residual < RESIDUAL_TOL for e in s.entries)
fig = plots.plot_equilibria(
    {f"Newton, K_T = {k_t:g}": s.entries for k_t, s in SEARCH.items()},
    reference=desired_eq.positions,
    count_label="guesses",
    title="Every symmetry class and outcome Newton finds (its most frequent member is drawn)",
    per_class=True,
    cols=5,
)
fig.savefig(OUT / "newton_equilibria.png", dpi=110)
display(fig)

# %% [markdown]
# ## 3. Collision avoidance over all pairs
#
# The Eq. 8 barrier acts along edges only; the rhombus has no 2-4 edge, so robots 2 and 4 can
# come arbitrarily close. The study records the smallest distance over all pairs and all times
# (on its 0.01 s grid). The fix adds, between non-neighbours closer than R_s,
#
#     psi(r) = alpha_p [g(r) - g(R_s) - (r - R_s) g'(R_s) - (r - R_s)^2 / 2 g''(R_s)],
#     g(r) = coth((r - delta) / k_p),
#
# zero with zero slope and curvature at R_s, repulsive on (delta, R_s), infinite at delta
# (`derivations/proximity.py`; k_p defaults to the formation's k, alpha_p = 1). Each robot
# needs only the relative positions of the robots within R_s: it stays decentralised. The
# figure evaluates it through the law: the potential and control with the barrier minus those
# without, for robots 2 and 4 at distance r.

# %%
fig = plots.plot_proximity_barrier(base, BARRIER)
fig.savefig(OUT / "proximity_barrier.png", dpi=DPI)
display(fig)

# %%
fig = plots.plot_closest_approach(list(TABLES.values()), labels=list(TABLES))
fig.savefig(OUT / "min_pair_distance.png", dpi=DPI)
display(fig)

# %% [markdown]
# ### Sensing radius
#
# The same starts for several R_s at the paper's K_T (one study with R_s in its grid). R_s must
# stay below the desired non-neighbour distance (the 2-4 diagonal), or the barrier would move
# the desired equilibrium; below it the desired rhombus is unchanged.

# %%
k_t = K_T[-1]
a, b = non_neighbour_pairs(base)
diag = float(np.linalg.norm(desired_eq.positions[a[0]] - desired_eq.positions[b[0]]))
scan = run_study(
    Study(SCENARIO, runs=RUNS, seed=SEED, params={"k_t": [k_t], "avoid_radius": RADII})
)
lines = [
    "| R_s (m) | desired | mirrored | other | not converged | runs closer than delta |",
    "|---|---|---|---|---|---|",
]
for radius in [None, *RADII]:
    table, setting = (plain, {}) if radius is None else (scan, {"avoid_radius": radius})
    mask = table.where(k_t=k_t, **setting)
    c = table.counts(mask)
    close = int(np.sum(table.columns["min_pair_distance"][mask] < DELTA))
    lines.append(
        f"| {'none (paper)' if radius is None else f'{radius:g}'} | {c['desired']} | "
        f"{c['mirrored']} | {c['other']} | {c['not converged']} | {close} |"
    )
display(Markdown(f"K_T = {k_t:g}; desired 2-4 distance {diag:.4f} m.\n\n" + "\n".join(lines)))
fig = plots.plot_scan(
    scan,
    "avoid_radius",
    baseline=("paper's law", plain, {"k_t": k_t}),
    marks={f"desired 2-4 distance {diag:.3f} m": diag},
    k_t=k_t,
)
fig.savefig(OUT / "sensing_radius.png", dpi=DPI)
display(fig)

# %% [markdown]
# ## Findings

# %%
lo, hi = K_T
barrier_name = list(TABLES)[1]
c_lo, c_hi = plain.counts(plain.where(k_t=lo)), plain.counts(plain.where(k_t=hi))
a_hi = avoid.counts(avoid.where(k_t=hi))
stuck = [e for e in CENSUS["paper's law", hi] if e.outcome != "desired" and e.verdict == "stable"]
close = {
    (name, k_t): int(np.sum(t.columns["min_pair_distance"][t.where(k_t=k_t)] < DELTA))
    for name, t in TABLES.items()
    for k_t in K_T
}
folded = [e for e in CENSUS["paper's law", lo] if e.outcome == "other"]
f_lo = base.with_params(k_t=lo)
gap_24 = [float(np.linalg.norm(e.positions[1] - e.positions[3])) for e in folded]
assert max(gap_24, default=0) < 1e-6, "K_T = 0 'other' states are not all folded"
assert all(Law().potential(f_lo, e.positions) < 1e-9 for e in folded)
saddles = {
    k_t: (
        sum(e.verdict == "saddle" for e in s.entries),
        len({e.symmetry_class for e in s.entries if e.verdict == "saddle"}),
    )
    for k_t, s in SEARCH.items()
}
stuck_classes = sorted({e.symmetry_class for e in stuck})
kinds = "; ".join(
    f"class {members[0].class_label}, {members[0].outcome}: {sum(e.count for e in members)} runs "
    f"in {len(members)} equilibri{'a related by symmetry' if len(members) > 1 else 'um'}, sides "
    + ", ".join(f"{x:.4f}" for x in members[0].invariants[:4])
    + " m, areas "
    + ", ".join(f"{x:+.4f}" for x in members[0].invariants[len(base.edges) :])
    + " m^2"
    for members in [[e for e in stuck if e.symmetry_class == c] for c in stuck_classes]
)
text = [
    f"* **K_T = {lo:g}**: desired {c_lo['desired']}, mirrored {c_lo['mirrored']}, other "
    f"{c_lo['other']} of {RUNS}. The other runs end *folded* (2 and 4 on the same side of the "
    "1-3 diagonal, on top of each other): every edge is at its minimiser, so the desired "
    "shape, its mirror and the folded states are all global minima (V = 0). In "
    f"{SYMMETRIC[lo]} of {PAIRED} mirror pairs the reflected start ends in the reflected "
    f"final state; at K_T = {hi:g}, {SYMMETRIC[hi]}.",
    f"* **K_T = {hi:g}**: desired {c_hi['desired']}, mirrored {c_hi['mirrored']}, other "
    f"{c_hi['other']}. The area term removes the exact mirror image, but "
    f"{sum(e.count for e in stuck)} runs ({100 * sum(e.count for e in stuck) / RUNS:.1f} %) "
    f"stop in {len(stuck)} other *stable* equilibria (local minima, no positive eigenvalue) of "
    f"{len(stuck_classes)} symmetry classes ({kinds}). The claim that the area term avoids "
    "local-minimum stagnation does not hold for these parameters. Newton from "
    f"{GUESSES} random guesses also finds {saddles[hi][0]} saddles in {saddles[hi][1]} classes "
    f"between the basins ({saddles[lo][0]} in {saddles[lo][1]} at K_T = {lo:g}).",
    f"* **Collisions**: with the paper's law {close[list(TABLES)[0], hi]} of {RUNS} runs "
    f"(K_T = {hi:g}) and {close[list(TABLES)[0], lo]} (K_T = {lo:g}) bring a pair closer than "
    "delta, necessarily the non-neighbours 2 and 4 (every edge keeps its Eq. 8 barrier). "
    f"With the proximity barrier (R_s = {AVOID_RADIUS:g} m): {close[barrier_name, hi]} and "
    f"{close[barrier_name, lo]}; the desired share at K_T = {hi:g} goes from "
    f"{c_hi['desired']} to {a_hi['desired']} of {RUNS}, and the desired equilibrium is "
    f"unchanged (its 2-4 distance, {diag:.3f} m, is beyond R_s).",
]
display(Markdown("\n".join(text)))

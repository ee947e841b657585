# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # Robustness: sensor noise, delay, saturation, motor lag and a stopped robot
#
# The paper claims the law is robust but tests only ideal robots. Here every run is the
# wheel-level sampled-data loop of `formation.faults.simulate_faults`: each robot evaluates
# Eq. 14 on its own view of the others every control period T, holds the command (zero-order
# hold), turns it into wheel speeds (Eq. 7), optionally saturates them and passes them through
# a first-order motor lag, and moves with the forward kinematics (Eq. 5, 6). With the heading
# held at 0 the wheel-to-world map is constant, so the discrete update is the *exact* solution
# of the held loop (tested against the CasADi/CVODES loop of `formation.simulate` to 1e-9 m,
# and to 1e-6 m with a motor lag).
#
# **Baseline**: scenario `paper-1-designed` (the paper's gains, k and S* designed so the 1 m
# rhombus is an exact equilibrium), T = 50 ms (the paper's CoppeliaSim step) and wheel speeds
# capped at 10 rad/s (0.5 m/s rim speed). The cap is part of the baseline because without it
# the 50 ms loop diverges from most random starts: near the barrier of Eq. 8 the commanded
# speed is huge and one held period overshoots. Each fault is then added alone, over the same
# random starts (`formation.sweep.random_starts`, so every level sees identical starts).
#
# **Success** of a run: final edge lengths within 1 cm of the no-fault equilibrium
# (`formation.analysis.equilibrium`) and both signed areas of the same sign (not mirrored).
# Settling time: every edge within 2 % of its final length from then on
# (`formation.sweep.settling_times`); medians are over the successful runs. Distances: the
# smallest distance between *any* two robots (the diagonal 2-4 is not an edge, so the barrier
# does not guard it) and between neighbours (guarded by the barrier; below delta = 0.5 m would
# mean a held step jumped it).

# %%
import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display
from matplotlib.ticker import NullFormatter

from formation.faults import SUCCESS_TOL, Faults, fault_study, reference_equilibrium
from formation.plots import robot_colors
from formation.scenarios import get_scenario
from formation.sweep import SweepSpec, random_starts, run_sweep

FAST = os.environ.get("FORMATION_FAST", "0") == "1"
OUT = Path(os.environ.get("FORMATION_REPORT_DIR", "build/reports/robustness"))
OUT.mkdir(parents=True, exist_ok=True)

RUNS = 16 if FAST else 400
T_FINAL = 8.0 if FAST else 30.0  # s
SEED = 2026
PERIOD = 0.05  # s
WHEEL_CAP = 10.0  # rad/s
BASE = Faults(max_wheel_speed=WHEEL_CAP)
SCENARIO = get_scenario("paper-1-designed")
DELTA = SCENARIO.formation.delta
STARTS = random_starts(SCENARIO, RUNS, SEED)
REFERENCE = reference_equilibrium(SCENARIO)
print(f"{RUNS} random starts (seed {SEED}), horizon {T_FINAL:g} s, T = {1e3 * PERIOD:g} ms")


def stats(o) -> dict:
    """Summary numbers of one FaultOutcomes."""
    ok = o.success
    settle = o.settling_time[ok]
    return {
        "success": 100.0 * ok.mean(),
        "diverged": 100.0 * o.diverged.mean(),
        "settle_median": float(np.median(settle)) if ok.any() else np.nan,
        "settle_q25": float(np.percentile(settle, 25)) if ok.any() else np.nan,
        "settle_q75": float(np.percentile(settle, 75)) if ok.any() else np.nan,
        "settle_p90": float(np.percentile(settle, 90)) if ok.any() else np.nan,
        "error_median": float(np.nanmedian(o.max_edge_error)) if (~o.diverged).any() else np.nan,
        "min_pair": float(np.nanmin(o.min_pair_distance)),
        "closer": int(np.sum(o.min_pair_distance < DELTA)),
        "min_edge": float(np.nanmin(o.min_edge_distance)),
    }


HEADER = (
    "| {what} | success (%) | diverged (%) | median settling (s) | 90 % settling (s) | "
    "median final edge error (m) | min pair distance (m) | runs with a pair < delta | "
    "min neighbour distance (m) |\n|---|---|---|---|---|---|---|---|---|"
)


def row(label, s: dict) -> str:
    return (
        f"| {label} | {s['success']:.1f} | {s['diverged']:.1f} | {s['settle_median']:.2f} | "
        f"{s['settle_p90']:.2f} | {s['error_median']:.2g} | {s['min_pair']:.3f} | "
        f"{s['closer']} | {s['min_edge']:.3f} |"
    )


def study(faults: Faults, scenario=SCENARIO, starts=STARTS, reference=REFERENCE, period=PERIOD):
    return fault_study(
        scenario, faults, RUNS, period=period, t_final=T_FINAL, starts=starts, reference=reference
    )


# %% [markdown]
# ## Baseline, and why it is saturated
#
# The continuous-time row is the ideal loop P_dot = U (batched DOP853 of `formation.sweep`) on
# the same starts; `paper-1` (the gains as printed, whose equilibrium is a 1.17 m rhombus) is
# shown for comparison, its success measured against its own equilibrium.


# %%
def continuous(scenario, reference, starts) -> dict:
    """The ideal loop on the same starts via the sweep engine, reduced like a fault study."""
    spec = SweepSpec(
        scenario.name, runs=RUNS, seed=SEED, t_final=T_FINAL, dt=PERIOD, rtol=1e-8, atol=1e-10
    )
    table = run_sweep(spec, workers=1)
    f = scenario.formation
    final = np.column_stack([table.columns[f"edge_{e}"] for e in f.edge_names()])
    areas = np.column_stack([table.columns[f"area_{t}"] for t in f.triplet_names()])
    error = np.abs(final - reference.edge_lengths).max(axis=1)
    ok = (error < SUCCESS_TOL) & np.all(np.sign(areas) == np.sign(reference.signed_areas), axis=1)
    settle = table.columns["settling_time"][ok]
    pair = table.columns["min_pair_distance"]
    return {
        "success": 100.0 * ok.mean(),
        "diverged": 0.0,
        "settle_median": float(np.median(settle)),
        "settle_p90": float(np.percentile(settle, 90)),
        "error_median": float(np.median(error)),
        "min_pair": float(pair.min()),
        "closer": int(np.sum(pair < scenario.formation.delta)),
        "min_edge": np.nan,  # the sweep table records all pairs only
    }


lines = [HEADER.format(what="scenario, loop")]
baseline_stats = {}
for name in ("paper-1-designed", "paper-1"):
    sc = get_scenario(name)
    ref = reference_equilibrium(sc)
    starts = random_starts(sc, RUNS, SEED)  # the same starts as the fault studies
    lines.append(row(f"{name}, continuous (ideal)", continuous(sc, ref, starts)))
    for label, faults, period in (
        ("50 ms, no cap", Faults(), PERIOD),
        (f"50 ms, cap {WHEEL_CAP:g} rad/s", BASE, PERIOD),
        ("10 ms, no cap", Faults(), 0.01),
    ):
        _, o = study(faults, sc, starts, ref, period)
        baseline_stats[name, label] = stats(o)
        lines.append(row(f"{name}, {label}", baseline_stats[name, label]))
display(Markdown("\n".join(lines)))
base_stats = baseline_stats["paper-1-designed", f"50 ms, cap {WHEEL_CAP:g} rad/s"]

# %% [markdown]
# (Numbers quoted in the text are from the full build, 400 starts and 30 s; the fast build
# runs 16 starts for 8 s.) Without the cap, the 50 ms loop diverges from most starts (82 % for
# paper-1-designed, 92 % for paper-1), although the linearisation at the rhombus is stable at
# 50 ms (stability report): the failure is global, near the barrier of Eq. 8 where the
# gradient is steep, and held steps jump it (min neighbour distance below delta). Capping the
# wheels at 10 rad/s (0.5 m/s) bounds every held step to 2.5 cm: no run diverges, neighbours
# stay outside delta, and the success rate (71 %) is close to the continuous loop's (76 %);
# the failures are mostly starts that end in another equilibrium, which the ideal loop has
# too. The price is time: the median settling time grows from 1.0 s to 2.7 s. Even at 10 ms
# the uncapped loop lets a few runs jump the barrier and diverge.
#
# **Collisions the graph does not see.** In every loop, the ideal one included, about a third
# of the runs bring two robots closer than delta, down to millimetres: robots 2 and 4 are not
# neighbours (the rhombus graph has no 2-4 edge), so the barrier never acts between them and
# they may cross. Neighbours never come within delta once the wheels are capped.
#
# ## One fault at a time

# %%
SIGMAS = [0.0, 0.002, 0.005, 0.01, 0.02, 0.05] if not FAST else [0.0, 0.01, 0.05]
DELAYS = [0, 1, 2, 3, 4, 6] if not FAST else [0, 2, 4]
CAPS = [2.0, 5.0, 10.0, 20.0, 40.0] if not FAST else [2.0, 10.0, 40.0]
TAUS = [0.0, 0.02, 0.05, 0.1, 0.2, 0.5] if not FAST else [0.0, 0.1, 0.5]
sweeps = {
    "sensor noise sigma [m]": [
        (s, Faults(max_wheel_speed=WHEEL_CAP, sensor_noise=s, seed=1)) for s in SIGMAS
    ],
    "delay [control periods of 50 ms]": [
        (d, Faults(max_wheel_speed=WHEEL_CAP, delay_steps=d)) for d in DELAYS
    ],
    "max wheel speed [rad/s]": [(w, Faults(max_wheel_speed=w)) for w in CAPS],
    "motor time constant tau [s]": [
        (t, Faults(max_wheel_speed=WHEEL_CAP, motor_time_constant=t or None)) for t in TAUS
    ],
}
results = {}
for label, levels in sweeps.items():
    results[label] = [(value, stats(study(faults)[1])) for value, faults in levels]
    lines = [HEADER.format(what=label)]
    lines += [row(f"{value:g}", s) for value, s in results[label]]
    display(Markdown(f"**{label}** (baseline otherwise)\n\n" + "\n".join(lines)))

# %%
fig, axes = plt.subplots(3, 4, figsize=(16, 10), sharex="col")
for col, (label, rows_) in enumerate(results.items()):
    x = np.array([v for v, _ in rows_], dtype=float)
    col_stats = [s for _, s in rows_]
    ax = axes[0, col]
    ax.plot(x, [s["success"] for s in col_stats], "o-", label="success")
    ax.plot(x, [s["diverged"] for s in col_stats], "s--", color="C3", label="diverged")
    ax.axhline(base_stats["success"], color="grey", ls=":", lw=1, label="baseline success")
    ax.set_ylim(-3, 103)
    ax.set_ylabel("runs [%]")
    ax.legend(fontsize=8)
    ax = axes[1, col]
    med = np.array([s["settle_median"] for s in col_stats])
    ax.plot(x, med, "o-", color="C1", label="median (successful runs)")
    ax.fill_between(
        x,
        [s["settle_q25"] for s in col_stats],
        [s["settle_q75"] for s in col_stats],
        color="C1",
        alpha=0.25,
        label="25-75 %",
    )
    ax.set_ylabel("settling time [s]")
    ax.legend(fontsize=8)
    ax = axes[2, col]
    ax.plot(x, [max(s["error_median"], 1e-16) for s in col_stats], "o-", color="C2")
    ax.axhline(SUCCESS_TOL, color="k", ls="--", lw=1, label="success tolerance 1 cm")
    ax.set_yscale("log")
    ax.set_ylabel("median final edge error [m]")
    ax.set_xlabel(label)
    ax.legend(fontsize=8)
    for a in axes[:, col]:
        a.grid(alpha=0.3)
    if "wheel" in label:
        for a in axes[:, col]:
            a.set_xscale("log")
            a.set_xticks(x, [f"{v:g}" for v in x])
            a.xaxis.set_minor_formatter(NullFormatter())
    else:
        for a in axes[:, col]:
            a.axvline(0.0, color="grey", lw=0.8, ls=":")
fig.suptitle(
    f"paper-1-designed, T = {1e3 * PERIOD:g} ms, wheel cap {WHEEL_CAP:g} rad/s unless varied: "
    f"{RUNS} random starts per point, horizon {T_FINAL:g} s"
)
fig.tight_layout()
fig.savefig(OUT / "fault_sweeps.png", dpi=110)
plt.show()

# %% [markdown]
# Reading the figure (full build):
#
# * **Sensor noise** never makes a run diverge, but it leaves the formation jittering: the
#   median final edge error is about 1.6 sigma (3 mm at sigma = 2 mm, 1.6 cm at 1 cm), so
#   success against the 1 cm tolerance drops from 71 % to 61 % at 5 mm and 19 % at 1 cm. With
#   noise the settling time is the last excursion outside the 2 % band, so it runs to the
#   horizon once the jitter reaches about 2 cm. The loop amplifies noise because T = 50 ms is
#   close to its stability limit: the fastest mode moves a robot by T |lambda_max| ~ 1.5
#   times a position error per period.
# * **Delay** of one or two periods (50-100 ms) costs little (settling 2.7 -> 3.0 s); from
#   three periods on the capped loop stops settling and keeps oscillating, bounded by the cap,
#   and the success rate collapses (11 % at 3 periods, 0.5 % at 6).
# * **Saturation** does not change where the runs end (success 68-73 % for every cap), only
#   how fast: the median settling time falls from 13 s at 2 rad/s to 1.2 s at 40 rad/s,
#   roughly 1 / cap at low caps since the transient is spent at the cap.
# * **Motor lag** up to tau = 0.1 s is harmless (settling +0.15 s); at 0.2 s it is 3.5 s and at
#   0.5 s 6.1 s, with the formation overshooting, but the success rate does not move.
#
# ## A robot that stops responding
#
# Robot 2 (index 1) stops at t_fail: its wheels stop and it stays where it is, while the
# others keep seeing it. The law is translation invariant, so the three others can still
# build the rhombus around it; the table shows how often they do.

# %%
STOPPED = 1
stop_rows = [HEADER.format(what="robot 2 stops at t [s]")]
stop_rows.append(row("never (baseline)", base_stats))
for t_fail in [0.0, 0.5, 1.0, 2.0] if not FAST else [0.0, 1.0]:
    faults = Faults(max_wheel_speed=WHEEL_CAP, stopped_robot=STOPPED, stop_time=t_fail)
    stop_rows.append(row(f"{t_fail:g}", stats(study(faults)[1])))
display(Markdown("\n".join(stop_rows)))

# %%
T_FAIL = 0.5
start = SCENARIO.initial_poses[None, :, :2]
horizon = 8.0 if FAST else 12.0
healthy, _ = fault_study(SCENARIO, BASE, 1, period=PERIOD, t_final=horizon, starts=start)
stopped, o_stop = fault_study(
    SCENARIO,
    Faults(max_wheel_speed=WHEEL_CAP, stopped_robot=STOPPED, stop_time=T_FAIL),
    1,
    period=PERIOD,
    t_final=horizon,
    starts=start,
)
f = SCENARIO.formation
colors = robot_colors(f.n_robots)
k_fail = int(round(T_FAIL / PERIOD))
fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 6.5), gridspec_kw={"width_ratios": [1.1, 1]})
for run, style, name in (
    (healthy, ":", "no fault"),
    (stopped, "-", f"robot 2 stops at {T_FAIL:g} s"),
):
    p = run.positions[0]
    for r in range(f.n_robots):
        ax.plot(p[:, r, 0], p[:, r, 1], style, color=colors[r], lw=1.5 if style == "-" else 1)
    for e, (i, j) in enumerate(f.edges):
        ax.plot(
            p[-1, [i, j], 0],
            p[-1, [i, j], 1],
            style,
            color="k",
            lw=1.2,
            label=f"final graph, {name}" if e == 0 else None,
        )
p = stopped.positions[0]
for r in range(f.n_robots):
    ax.plot(*p[0, r], "o", color=colors[r], ms=7, mfc="white")
    ax.plot(*p[-1, r], "o", color=colors[r], ms=8)
    ax.annotate(
        f"robot {f.labels[r]}",
        p[-1, r],
        xytext=(8, -14 if r == STOPPED else 6),
        textcoords="offset points",
        fontsize=10,
        bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
    )
ax.plot(
    *p[k_fail, STOPPED], "x", color="k", ms=10, mew=2, label=f"robot 2 stopped (t >= {T_FAIL:g} s)"
)
circle = plt.Circle(p[k_fail, STOPPED], DELTA, color="C3", fill=False, ls="--", lw=0.8)
ax.add_patch(circle)
ax.plot([], [], "--", color="C3", lw=0.8, label=f"safety distance delta = {DELTA:g} m")
ax.plot([], [], "o", color="grey", mfc="white", label="start")
ax.set_aspect("equal")
ax.set_xlabel("x [m]")
ax.set_ylabel("y [m]")
ax.set_title("trajectories (solid: robot 2 stops, dotted: no fault)")
ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2)
ax.grid(alpha=0.3)
for e, name in enumerate(f.edge_names()):
    ax2.plot(stopped.time, stopped.edge_lengths[0][:, e], color=f"C{e}", label=f"edge {name}")
    ax2.plot(healthy.time, healthy.edge_lengths[0][:, e], ":", color=f"C{e}")
ax2.axvline(T_FAIL, color="k", ls="-.", lw=1, label="robot 2 stops")
for length in np.unique(np.round(REFERENCE.edge_lengths, 9)):
    ax2.axhline(length, color="k", ls="--", lw=0.8)
ax2.plot([], [], "k--", lw=0.8, label="equilibrium length")
ax2.plot([], [], "k:", label="no fault")
ax2.set_xlim(0.0, min(horizon, 5.0))
ax2.set_xlabel("time [s]")
ax2.set_ylabel("edge length [m]")
ax2.set_title("edge lengths (solid: robot 2 stops)")
ax2.legend(fontsize=8, ncol=2)
ax2.grid(alpha=0.3)
fig.tight_layout()
fig.savefig(OUT / "stopped_robot.png", dpi=110)
plt.show()
print(
    f"stopped run: success {bool(o_stop.success[0])}, settling {o_stop.settling_time[0]:.2f} s, "
    f"final max edge error {o_stop.max_edge_error[0]:.2e} m"
)

# %% [markdown]
# The stopped robot becomes an anchor: the law is translation invariant, so the other three
# finish the rhombus around it, later (median settling 4.3 s if it never moves, 3.2 s if it
# stops at 2 s, against 2.7 s) and displaced from where the healthy team would have built it.
# The success rate does not drop; it is even a little higher (72-78 % against 71 %, the
# earlier the stop the higher), which this report does not explain further. A stopped robot
# costs time, not the shape.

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
# The paper claims the law is robust but tests only ideal robots. Here every sampled run is the
# wheel-level loop of the `zoh` engine (`formation.simulate(..., engine="zoh")`): each robot
# evaluates Eq. 14 on its own view of the others every control period T, holds the command
# (zero-order hold), turns it into wheel speeds (Eq. 7), optionally saturates them and passes
# them through a first-order motor lag, and moves with the forward kinematics (Eq. 5, 6). The
# heading stays at its start value, so the wheel-to-world map is constant and the discrete
# update is the *exact* solution of the held loop (tested against the CVODES engine to 1e-9 m,
# to 1e-6 m with a motor lag, and with non-zero headings).
#
# **Baseline**: scenario `paper-1-designed` (the paper's gains, k and S* designed so the 1 m
# rhombus is an exact equilibrium), T = 50 ms (the paper's CoppeliaSim step) and wheel speeds
# capped at 10 rad/s (0.5 m/s rim speed). The cap is part of the baseline because without it
# the 50 ms loop diverges from most random starts: near the barrier of Eq. 8 the commanded
# speed is huge and one held period overshoots. Each fault is then added alone, as a
# one-parameter grid of a `formation.studies.Study` on the same random starts.
#
# **Outcomes** (`formation.metrics.classify`): a run is *desired* when it has converged
# (every edge within 2 % of its final length before the last tenth of the horizon) to final
# edges within 1 cm of the study's reference equilibrium (`formation.analysis.equilibrium`
# from the desired shape) with both signed areas of the desired sign. Since a jittering run
# under noise may never settle, the tables also give the share whose *final shape* is within
# 1 cm, converged or not (the success criterion of earlier versions of this report).
# Settling times and their quantiles are over the desired runs. Distances: the smallest
# distance between *any* two robots (the diagonal 2-4 is not an edge, so the barrier does
# not guard it) and between neighbours (guarded by the barrier; below delta = 0.5 m would
# mean a held step jumped it), both over all runs and all control instants.

# %%
import os
from pathlib import Path

from IPython.display import Image, Markdown, display

from formation import simulate
from formation.analysis import equilibrium
from formation.metrics import classify
from formation.plots.faults import plot_fault_sweeps, plot_stopped_robot
from formation.scenarios import get_scenario
from formation.studies import Study, run_study

FAST = os.environ.get("FORMATION_FAST", "0") == "1"
OUT = Path(os.environ.get("FORMATION_REPORT_DIR", "build/reports")) / "robustness"
OUT.mkdir(parents=True, exist_ok=True)

RUNS = 16 if FAST else 400
T_FINAL = 8.0 if FAST else 30.0  # s
SEED = 2026
PERIOD = 0.05  # s
WHEEL_CAP = 10.0  # rad/s
WORKERS = None  # local processes (None: every core)
SCENARIO = get_scenario("paper-1-designed")
BASE = SCENARIO.spec(control_period=PERIOD, max_wheel_speed=WHEEL_CAP)
# The same random starts for every study (paper-1 has the same desired rhombus and spread).
STARTS = Study(SCENARIO, runs=RUNS, seed=SEED).start_states()
print(
    f"{RUNS} random starts (seed {SEED}), horizon {T_FINAL:g} s, T = {1e3 * PERIOD:g} ms, "
    f"baseline {BASE.label()}"
)


def study(spec=BASE, params=None, scenario=SCENARIO, engine="zoh", **options):
    """The table of a study of ``spec`` (and a grid ``params``) on STARTS."""
    options.update(starts=STARTS, spec=spec, engine=engine, t_final=T_FINAL, params=params or {})
    return run_study(Study(scenario, **options), workers=WORKERS)


COLUMNS = (
    "desired (%)", "other shape (%)", "not converged (%)", "diverged (%)",
    "final shape within 1 cm (%)", "median settling (s)", "90 % settling (s)",
    "median final edge error (m)", "min pair distance (m)", "runs with a pair < delta",
    "min neighbour distance (m)",
)  # fmt: skip
CELLS = (
    "| {desired:.1f} | {other:.1f} | {not_converged:.1f} | {diverged:.1f} | {final_shape:.1f} | "
    "{settle_median:.2f} | {settle_p90:.2f} | {error_median:.2g} | {min_pair:.3f} | {closer} | "
    "{min_edge:.3f} |"
)


def table(what: str, rows: dict) -> Markdown:
    """A Markdown table of ``rows`` (row label -> StudyTable.statistics)."""
    head = f"| {what} | " + " | ".join(COLUMNS) + " |\n" + "|---" * (len(COLUMNS) + 1) + "|"
    return Markdown("\n".join([head] + [f"| {k} " + CELLS.format(**s) for k, s in rows.items()]))


# %% [markdown]
# ## Baseline, and why it is saturated
#
# The continuous-time row is the ideal loop P_dot = U of the `batch` engine (DOP853) on the
# same starts, recorded every 50 ms; `paper-1` (the gains as printed, whose equilibrium is a
# 1.17 m rhombus) is shown for comparison, its outcomes measured against its own equilibrium.

# %%
LOOPS = {"control_period": [PERIOD, 0.01], "max_wheel_speed": [None, WHEEL_CAP]}
baseline = {}
for name in ("paper-1-designed", "paper-1"):
    sc = get_scenario(name)
    ideal = study(sc.spec(), scenario=sc, engine="batch", dt=PERIOD, rtol=1e-8, atol=1e-10)
    baseline[f"{name}, continuous (ideal)"] = ideal.statistics()
    sampled = study(sc.spec(control_period=PERIOD), LOOPS, scenario=sc)
    for setting in sampled.study.settings():
        period, cap = setting["control_period"], setting["max_wheel_speed"]
        label = f"{1e3 * period:g} ms, " + ("no cap" if cap is None else f"cap {cap:g} rad/s")
        baseline[f"{name}, {label}"] = sampled.statistics(sampled.where(**setting))
display(table("scenario, loop", baseline))
base_stats = baseline[f"paper-1-designed, 50 ms, cap {WHEEL_CAP:g} rad/s"]

# %% [markdown]
# (Numbers quoted in the text are from the full build, 400 starts and 30 s; the fast build
# runs 16 starts for 8 s.) Without the cap, the 50 ms loop diverges from most starts (82 % for
# paper-1-designed, 92 % for paper-1), although the linearisation at the rhombus is stable at
# 50 ms (stability report): the failure is global, near the barrier of Eq. 8 where the
# gradient is steep, and held steps jump it (min neighbour distance below delta). Capping the
# wheels at 10 rad/s (0.5 m/s) bounds every held step to 2.5 cm: no run diverges, neighbours
# stay outside delta, and the desired share (71 %) is close to the continuous loop's (76 %).
# The other starts head for another, folded equilibrium with robots 2 and 4 about 0.2 m
# apart, which the ideal loop settles in (24 % "other shape"); the 50 ms held loop does not
# settle there but keeps oscillating around it with a period of two control periods (edges
# alternating by about 4 cm, bounded by the cap), so those runs count as "not converged". At
# 10 ms they settle in it as in the ideal loop. The price of the cap is time: the median
# settling time grows from 1.0 s to 2.7 s. Even at 10 ms the uncapped loop lets a few runs
# jump the barrier and diverge; the cap prevents that there too.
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
TAUS = [None, 0.02, 0.05, 0.1, 0.2, 0.5] if not FAST else [None, 0.1, 0.5]  # None: ideal motors
FAULTS = {  # level axis label: (grid key, levels, base spec)
    "sensor noise sigma [m]": ("sensor_noise", SIGMAS, BASE.replace(seed=1)),
    f"delay [control periods of {1e3 * PERIOD:g} ms]": ("delay_steps", DELAYS, BASE),
    "max wheel speed [rad/s]": ("max_wheel_speed", CAPS, BASE),
    "motor time constant tau [s] (0: ideal)": ("motor_time_constant", TAUS, BASE),
}
sweeps = {}
for label, (key, levels, spec) in FAULTS.items():
    sweeps[label] = (study(spec, {key: levels}), key)
    rows = zip(*sweeps[label][0].statistics_by(key))
    rows = {"0 (ideal)" if level is None else f"{level:g}": s for level, s in rows}
    display(Markdown(f"**{label}** (baseline otherwise)"), table(label, rows))

# %%
title = f"paper-1-designed, T = {1e3 * PERIOD:g} ms, wheel cap {WHEEL_CAP:g} rad/s unless varied"
title += f": {RUNS} random starts per level, horizon {T_FINAL:g} s"
fig = plot_fault_sweeps(sweeps, base_stats, log_x={"max wheel speed [rad/s]"}, title=title)
fig.savefig(OUT / "fault_sweeps.png", dpi=100)
display(Image(filename=str(OUT / "fault_sweeps.png")))

# %% [markdown]
# Reading the figure (full build):
#
# * **Sensor noise** never makes a run diverge, but it leaves the formation jittering: the
#   median final edge error is about 1.5-1.6 sigma (3.2 mm at sigma = 2 mm, 1.5 cm at 1 cm),
#   so the share of final shapes within the 1 cm tolerance drops from 71 % to 62 % at 5 mm
#   and 16 % at 1 cm. With noise the settling time is the last excursion outside the 2 %
#   band (2 cm on a 1 m edge), so the jitter also stops runs from counting as converged: the
#   desired share is 49 % at 5 mm (median settling 14 s, the last excursion) and 0 from 1 cm
#   on. The loop amplifies noise because T = 50 ms is close to its stability limit: the
#   fastest mode moves a robot by T |lambda_max| ~ 1.5 times a position error per period.
# * **Delay** of one or two periods (50-100 ms) costs little (settling 2.7 -> 3.0 s); from
#   three periods on the capped loop stops settling and keeps oscillating, bounded by the cap:
#   no run converges, and only 11 % (3 periods) to 0.5 % (6) end within 1 cm of the rhombus.
# * **Saturation** hardly changes how many runs reach the rhombus (68-73 % desired for every
#   cap), only how fast: the median settling time falls from 13 s at 2 rad/s to 1.15 s at
#   40 rad/s, roughly 1 / cap at low caps since the transient is spent at the cap. At 2 rad/s
#   the other runs do not settle either: their commands stay pinned at the cap near the folded
#   equilibrium and they keep creeping (a few mm a step, edges swinging inside the 2 % band),
#   so they count as "not converged" (`metrics.saturated`: a run that ends at the wheel limit
#   is not at rest).
# * **Motor lag** up to tau = 0.1 s is harmless (settling +0.15 s); at 0.2 s it is 3.5 s and at
#   0.5 s 6.1 s, with the formation overshooting, but the desired share does not move.
#
# ## A robot that stops responding
#
# Robot 2 (index 1) stops at t_fail: its wheels stop and it stays where it is, while the
# others keep seeing it.

# %%
STOPPED = 1
STOP_TIMES = [0.0, 0.5, 1.0, 2.0] if not FAST else [0.0, 1.0]
stops = study(BASE.replace(stopped_robot=STOPPED), {"stop_time": STOP_TIMES})
rows = {f"{t_fail:g}": s for t_fail, s in zip(*stops.statistics_by("stop_time"))}
display(table("robot 2 stops at t [s]", {"never (baseline)": base_stats} | rows))

# %%
T_FAIL = 0.5  # s
HORIZON = 8.0 if FAST else 12.0  # s
start = SCENARIO.initial_poses
failing = BASE.replace(stopped_robot=STOPPED, stop_time=T_FAIL)
healthy = simulate(SCENARIO.formation, start, HORIZON, spec=BASE, engine="zoh")
stopped = simulate(SCENARIO.formation, start, HORIZON, spec=failing, engine="zoh")
reference = equilibrium(SCENARIO.formation, SCENARIO.desired_shape)
fig = plot_stopped_robot(stopped, healthy, reference, t_max=5.0)
fig.savefig(OUT / "stopped_robot.png", dpi=110)
display(Image(filename=str(OUT / "stopped_robot.png")))
error = abs(stopped.edge_lengths[0, -1] - reference.edge_lengths).max()  # to the equilibrium
print(
    f"stopped run from the scenario's start: outcome {classify(stopped, reference)[0]}, "
    f"settling {stopped.settling_time[0]:.2f} s, final max edge error {error:.2e} m"
)

# %% [markdown]
# The stopped robot becomes an anchor: the law is translation invariant, so the other three
# finish the rhombus around it, later (median settling 4.3 s if it never moves, 3.2 s if it
# stops at 2 s, against 2.7 s) and displaced from where the healthy team would have built it.
# The desired share does not drop; it is even a little higher (72-78 % against 71 %, the
# earlier the stop the higher), which this report does not explain further. A stopped robot
# costs time, not the shape.

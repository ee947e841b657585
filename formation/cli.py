"""The ``formation`` command line: scenarios, simulate, equilibrium, stability, sweep, design.

Every command prints a readable table, or JSON with ``--json``. A user error (unknown name, bad
value, a run that cannot be done) prints one line ``formation: error: ...`` and exits 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from formation import design
from formation.analysis import EquilibriumError, equilibrium, stability
from formation.errors import FormationError, StateError, UnknownNameError
from formation.law import LAWS, POTENTIALS
from formation.scenarios import SCENARIOS, get_scenario
from formation.simulate import LoopOptions, SimulationError, simulate

USER_ERRORS = (
    UnknownNameError,
    FormationError,
    StateError,
    SimulationError,
    EquilibriumError,
    ValueError,
    ImportError,  # an optional extra is missing (mujoco, dask, pyarrow): the message says which
    OSError,  # cannot write --out, or reach --scheduler
)


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return value


def _non_negative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (np.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a number >= 0")
    return value


def _named(names, values) -> dict:
    return {n: float(v) for n, v in zip(names, values)}


def _table(title: str, rows: list[tuple[str, str]]) -> str:
    width = max(len(k) for k, _ in rows)
    return "\n".join([title] + [f"  {k:<{width}}  {v}" for k, v in rows])


def cmd_scenarios(args) -> dict:
    out = {name: s.description for name, s in SCENARIOS.items()}
    if not args.json:
        width = max(map(len, out))
        print("\n".join(f"{n:<{width}}  {d}" for n, d in out.items()))
    return out


def cmd_simulate(args) -> dict:
    s = get_scenario(args.name)
    options = LoopOptions(
        law=args.law, control_period=args.control_period, max_wheel_speed=args.max_wheel_speed
    )
    t_final = args.t_final or s.t_final
    if args.engine == "mujoco":
        from formation.physics import simulate_mujoco

        r = simulate_mujoco(s, t_final, options)
    else:
        r = simulate(s.formation, s.initial_poses, t_final, geometry=s.geometry, options=options)
    f = s.formation
    out = {
        "scenario": s.name,
        "law": args.law,
        "engine": args.engine,
        "t_final": float(r.time[-1]),
        "final_edge_lengths": _named(f.edge_names(), r.edge_lengths[-1]),
        "final_signed_areas": _named(f.triplet_names(), r.signed_areas[-1]),
        "min_pair_distance": float(r.min_pair_distance.min()),
        "settling_time": r.settling_time,
        "converged": r.converged(),
    }
    if not args.json:
        rows = [(f"edge {k} [m]", f"{v:.6f}") for k, v in out["final_edge_lengths"].items()]
        rows += [(f"area {k} [m^2]", f"{v:.6f}") for k, v in out["final_signed_areas"].items()]
        rows += [
            ("min pair distance [m]", f"{out['min_pair_distance']:.4f}"),
            ("settling time (2 %) [s]", f"{out['settling_time']:.3f}"),
            ("converged", str(out["converged"])),
        ]
        print(_table(f"{s.name}, {args.law} law, {out['t_final']:g} s ({args.engine})", rows))
    return out


def cmd_equilibrium(args) -> dict:
    s = get_scenario(args.name)
    e = equilibrium(s.formation, s.desired_shape, args.law)
    f = s.formation
    out = {
        "scenario": s.name,
        "law": args.law,
        "edge_lengths": _named(f.edge_names(), e.edge_lengths),
        "signed_areas": _named(f.triplet_names(), e.signed_areas),
        "residual": e.residual,
    }
    if not args.json:
        rows = [(f"edge {k} [m]", f"{v:.9f}") for k, v in out["edge_lengths"].items()]
        rows += [(f"area {k} [m^2]", f"{v:.9f}") for k, v in out["signed_areas"].items()]
        print(_table(f"{s.name}, {args.law} law: equilibrium (|U| = {e.residual:.1e} m/s)", rows))
    return out


def cmd_stability(args) -> dict:
    s = get_scenario(args.name)
    st = stability(s.formation, s.desired_shape, args.law)
    out = {
        "scenario": s.name,
        "law": args.law,
        "zero_modes": st.zero_modes,
        "eigenvalues": [float(v) for v in st.eigenvalues],
        "slowest_rate": st.slowest_rate,
        "fastest_rate": st.fastest_rate,
        "max_control_period": st.max_control_period,
    }
    if not args.json:
        print(
            _table(
                f"{s.name}, {args.law} law: linearisation at the equilibrium",
                [
                    ("zero modes (rigid motions)", str(st.zero_modes)),
                    ("slowest rate [1/s]", f"{st.slowest_rate:.4f}"),
                    ("fastest rate [1/s]", f"{st.fastest_rate:.4f}"),
                    ("max control period (ZOH) [s]", f"{st.max_control_period:.5f}"),
                    ("eigenvalues [1/s]", " ".join(f"{v:.3f}" for v in st.eigenvalues)),
                ],
            )
        )
    return out


def cmd_sweep(args) -> dict:
    from formation.sweep import SweepSpec, run_sweep

    spec = SweepSpec(
        args.name, runs=args.runs, seed=args.seed, law=args.law, t_final=args.t_final or 30.0
    )
    if args.out and Path(args.out).suffix not in (".csv", ".parquet"):
        raise ValueError(
            f"--out {args.out!r}: the table format is chosen by the suffix, use .csv or .parquet"
        )
    client = None
    if args.scheduler:
        from dask.distributed import Client

        client = Client(args.scheduler)
    try:
        table = run_sweep(
            spec,
            client=client,
            workers=args.workers,
            progress=sys.stderr.isatty() and not args.json,
        )
    finally:
        if client is not None:
            client.close()
    out = {
        "scenario": spec.scenario,
        "runs": table.rows,
        "seed": spec.seed,
        "law": spec.law,
        "outcomes": {
            o: int(np.sum(table.columns["outcome"] == o))
            for o in ("desired", "mirrored", "other", "not converged")
        },
        "runs_closer_than_delta": int(
            np.sum(table.columns["min_pair_distance"] < get_scenario(spec.scenario).formation.delta)
        ),
        "median_settling_time": float(np.nanmedian(table.columns["settling_time"])),
    }
    if args.out:
        out["table"] = str(table.write(args.out))
    if not args.json:
        print(table.summary())
        if args.out:
            print(f"table written to {out['table']}")
    return out


def cmd_design(args) -> dict:
    k = design.k_for_length(args.distance, args.delta, args.potential)
    out = {"distance": args.distance, "delta": args.delta, "potential": args.potential, "k": k}
    if not args.json:
        print(
            _table(
                "edge parameter design",
                [
                    ("distance [m]", f"{args.distance:g}"),
                    ("delta [m]", f"{args.delta:g}"),
                    ("potential", args.potential),
                    ("k", f"{k:.10g}"),
                ],
            )
        )
    return out


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="formation", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    def add(name, func, help_):
        p = sub.add_parser(name, help=help_)
        p.add_argument("--json", action="store_true", help="print JSON for scripting")
        p.set_defaults(func=func)
        return p

    add("scenarios", cmd_scenarios, "list the named scenarios")
    p = add("simulate", cmd_simulate, "run a scenario's closed loop")
    p.add_argument("name", help="scenario name (see `formation scenarios`)")
    p.add_argument("--law", choices=LAWS, default="printed")
    p.add_argument("--t-final", type=_positive, default=None, help="horizon, s")
    p.add_argument(
        "--control-period",
        type=_positive,
        default=None,
        help="zero-order-hold period, s (default: continuous control)",
    )
    p.add_argument("--max-wheel-speed", type=_positive, default=None, help="saturation, rad/s")
    p.add_argument("--engine", choices=("kinematic", "mujoco"), default="kinematic")
    p = add("equilibrium", cmd_equilibrium, "solve for a scenario's steady state")
    p.add_argument("name")
    p.add_argument("--law", choices=LAWS, default="printed")
    p = add("stability", cmd_stability, "linearise at the equilibrium: modes, safe period")
    p.add_argument("name")
    p.add_argument("--law", choices=LAWS, default="printed")
    p = add("sweep", cmd_sweep, "many random starts: outcome table and summary")
    p.add_argument("name")
    p.add_argument("--runs", type=int, default=100, help="number of random starts")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--law", choices=LAWS, default="printed")
    p.add_argument("--t-final", type=_positive, default=None, help="horizon, s (default 30)")
    p.add_argument("--out", default=None, help="table file: .csv or .parquet")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: cores)")
    p.add_argument("--scheduler", default=None, help="dask.distributed scheduler address")
    p = add("design", cmd_design, "the edge parameter k for a wanted edge length")
    p.add_argument("--distance", type=_positive, required=True, help="wanted edge length, m")
    p.add_argument("--delta", type=_non_negative, required=True, help="safety distance, m")
    p.add_argument("--potential", choices=POTENTIALS, default="quadratic")
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        out = args.func(args)
    except USER_ERRORS as err:
        print(f"formation: error: {err}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(out, indent=2, allow_nan=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The ``formation`` command line: scenarios, simulate, equilibrium, stability, sweep, design.

Every command prints a readable table, or JSON with ``--json``. A user error (unknown name, bad
value, a run that cannot be done) prints one line ``formation: error: ...`` and exits 2. The
law options (``--law``, ``--potential``, ``--avoid-radius`` ...) are the same on every command
that runs the law, and build one :class:`formation.Law`; the loop options build one
:class:`formation.LoopSpec`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

import numpy as np

__all__ = ["build_parser", "main"]

ENGINE_CHOICES = ("auto", "cvodes", "batch", "zoh", "mujoco", "kinematic")  # kinematic = cvodes
MUJOCO_PERIOD = 0.05  # s: the control period of the mujoco engine unless given (CoppeliaSim's)


def _number(kind: str):
    """An argparse type: a finite number, > 0 ("positive") or >= 0 ("non-negative")."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        ok = value > 0 if kind == "positive" else value >= 0
        if not (math.isfinite(value) and ok):
            bound = "a positive number" if kind == "positive" else "a number >= 0"
            raise argparse.ArgumentTypeError(f"{text!r} must be {bound}")
        return value

    return parse


_positive, _non_negative = _number("positive"), _number("non-negative")


def _named(names, values) -> dict:
    return {n: float(v) for n, v in zip(names, values)}


def _finite_or_none(value):
    """JSON has no NaN: a missing number (a run that did not settle) is null."""
    value = float(value)
    return value if math.isfinite(value) else None


def _table(title: str, rows: list[tuple[str, str]]) -> str:
    width = max(len(k) for k, _ in rows)
    return "\n".join([title] + [f"  {k:<{width}}  {v}" for k, v in rows])


def _law(args):
    from formation.law import Law

    return Law(**{field: getattr(args, "law_" + field) for field in _law_options()})


def _spec(args, scenario, engine: str | None = None):
    fields = {field: getattr(args, "loop_" + field) for field in _loop_options()}
    if engine == "mujoco" and fields["control_period"] is None:
        fields["control_period"] = MUJOCO_PERIOD
    return scenario.spec(**fields)


def cmd_scenarios(args) -> dict:
    from formation.scenarios import SCENARIOS

    out = {name: s.description for name, s in SCENARIOS.items()}
    if not args.json:
        width = max(map(len, out))
        print("\n".join(f"{n:<{width}}  {d}" for n, d in out.items()))
    return out


def cmd_simulate(args) -> dict:
    from formation.engines import simulate
    from formation.scenarios import get_scenario

    s = get_scenario(args.name)
    engine = "cvodes" if args.engine == "kinematic" else args.engine
    law, spec = _law(args), _spec(args, s, engine)
    t_final = args.t_final or s.t_final
    traj = simulate(s.formation, s.initial_poses, t_final, law=law, spec=spec, engine=engine)
    if traj.diverged[0]:
        from formation.errors import SimulationError

        raise SimulationError(
            f"the closed loop diverged ({traj.engine} engine): the control period is above the "
            "stability limit (formation stability NAME); use a smaller control period or "
            "wheel-speed saturation"
        )
    f = s.formation
    out = {
        "scenario": s.name,
        "law": law.name,
        "engine": traj.engine,
        "t_final": float(traj.time[-1]),
        "final_edge_lengths": _named(f.edge_names(), traj.edge_lengths[0, -1]),
        "final_signed_areas": _named(f.triplet_names(), traj.signed_areas[0, -1]),
        "min_pair_distance": float(np.nanmin(traj.min_pair_distance[0])),
        "settling_time": _finite_or_none(traj.settling_time[0]),
        "converged": bool(traj.converged[0]),
    }
    if not args.json:
        settle = out["settling_time"]
        rows = [(f"edge {k} [m]", f"{v:.6f}") for k, v in out["final_edge_lengths"].items()]
        rows += [(f"area {k} [m^2]", f"{v:.6f}") for k, v in out["final_signed_areas"].items()]
        rows += [
            ("min pair distance [m]", f"{out['min_pair_distance']:.4f}"),
            ("settling time (2 %) [s]", "not settled" if settle is None else f"{settle:.3f}"),
            ("converged", str(out["converged"])),
        ]
        title = f"{s.name}, {law.label()}, {spec.label()}, {out['t_final']:g} s ({traj.engine})"
        print(_table(title, rows))
    return out


def cmd_equilibrium(args) -> dict:
    from formation.analysis import equilibrium
    from formation.scenarios import get_scenario

    s = get_scenario(args.name)
    law = _law(args)
    e = equilibrium(s.formation, s.desired_shape, law)
    f = s.formation
    out = {
        "scenario": s.name,
        "law": law.name,
        "edge_lengths": _named(f.edge_names(), e.edge_lengths),
        "signed_areas": _named(f.triplet_names(), e.signed_areas),
        "residual": e.residual,
    }
    if not args.json:
        rows = [(f"edge {k} [m]", f"{v:.9f}") for k, v in out["edge_lengths"].items()]
        rows += [(f"area {k} [m^2]", f"{v:.9f}") for k, v in out["signed_areas"].items()]
        print(_table(f"{s.name}, {law.label()}: equilibrium (|U| = {e.residual:.1e} m/s)", rows))
    return out


def cmd_stability(args) -> dict:
    from formation.analysis import stability
    from formation.scenarios import get_scenario

    s = get_scenario(args.name)
    law = _law(args)
    st = stability(s.formation, s.desired_shape, law, s.spec())
    out = {
        "scenario": s.name,
        "law": law.name,
        "zero_modes": st.zero_modes,
        "eigenvalues": [float(v) for v in st.eigenvalues],
        "slowest_rate": st.slowest_rate,
        "fastest_rate": st.fastest_rate,
        "max_control_period": st.max_control_period,
    }
    if not args.json:
        print(
            _table(
                f"{s.name}, {law.label()}: linearisation at the equilibrium",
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
    from pathlib import Path

    from formation.errors import OptionError
    from formation.scenarios import get_scenario
    from formation.studies import TABLE_SUFFIXES, Study, run_study

    s = get_scenario(args.name)
    engine = "cvodes" if args.engine == "kinematic" else args.engine
    if args.out and Path(args.out).suffix not in TABLE_SUFFIXES:
        raise OptionError(
            f"--out {args.out!r}: the table format is chosen by the suffix, use .csv or .parquet"
        )
    study = Study(
        s,
        runs=args.runs,
        seed=args.seed,
        law=_law(args),
        spec=_spec(args, s, engine),
        engine=engine,
        t_final=args.t_final or 30.0,
    )
    client = None
    if args.scheduler:
        from dask.distributed import Client

        client = Client(args.scheduler)
    try:
        table = run_study(
            study,
            client=client,
            workers=args.workers,
            progress=sys.stderr.isatty() and not args.json,
        )
    finally:
        if client is not None:
            client.close()
    settle = table.columns["settling_time"]
    out = {
        "scenario": s.name,
        "runs": table.rows,
        "seed": study.seed,
        "law": study.law.name,
        "outcomes": table.counts(),
        "runs_closer_than_delta": int(
            np.sum(table.columns["min_pair_distance"] < s.formation.delta)
        ),
        "median_settling_time": _finite_or_none(
            np.nanmedian(settle) if np.isfinite(settle).any() else np.nan
        ),
    }
    if args.out:
        out["table"] = str(table.write(args.out))
    if not args.json:
        print(table.summary())
        if args.out:
            print(f"table written to {out['table']}")
    return out


def cmd_design(args) -> dict:
    from formation import design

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


#: Flags that are not ``--`` + the field name with dashes.
_FLAGS = {
    "name": ("--law",),
    "attraction": ("--potential", "--attraction"),
    "seed": ("--noise-seed",),
}


def _law_options() -> dict:
    """field -> (choices or type, help) of every formation.Law field the CLI sets."""
    from formation.law import ATTRACTIONS, BACKENDS, LAWS

    return {
        "name": (LAWS, "Eq. 14-16 as printed, or the exact gradient of Eq. 12"),
        "attraction": (ATTRACTIONS, "attraction term of Eq. 8"),
        "avoid_radius": (
            _positive,
            "radius of the barrier between non-neighbours, m (default off)",
        ),
        "avoid_gain": (_positive, "gain of that barrier"),
        "avoid_width": (_positive, "width k_p of that barrier, m (default the median k)"),
        "backend": (BACKENDS, "kernels for numpy input"),
    }


def _loop_options() -> dict:
    """field -> (choices or type, help) of every formation.LoopSpec field the CLI sets."""
    from formation.loop import PLANTS

    return {
        "plant": (PLANTS, "mecanum wheels, or P_dot = U"),
        "heading_gain": (_non_negative, "heading hold, 1/s"),
        "control_period": (_positive, "zero-order-hold period, s (default: continuous control)"),
        "delay_steps": (int, "age of the positions the law sees, control periods"),
        "max_wheel_speed": (_positive, "wheel-speed saturation, rad/s (default none)"),
        "motor_time_constant": (_positive, "first-order motor lag, s (default none)"),
        "sensor_noise": (_non_negative, "std of the neighbour positions a robot sees, m"),
        "seed": (int, "seed of the sensor noise"),
    }


def _add_options(p: argparse.ArgumentParser, title: str, prefix: str, options, defaults) -> None:
    """Add ``options`` as ``prefix + field``, with the defaults of ``defaults`` (defined there)."""
    group = p.add_argument_group(title)
    for field, (kind, help_) in options.items():
        default = getattr(defaults, field)
        if default is not None and "(default" not in help_:
            help_ += (
                f" (default {default:g})" if isinstance(default, float) else f" (default {default})"
            )
        flags = _FLAGS.get(field, ("--" + field.replace("_", "-"),))
        metavar = flags[0][2:].upper().replace("-", "_")
        how = {"choices": kind} if isinstance(kind, tuple) else {"type": kind, "metavar": metavar}
        group.add_argument(*flags, dest=prefix + field, default=default, help=help_, **how)


def _add_law_options(p: argparse.ArgumentParser) -> None:
    from formation.law import Law

    _add_options(p, "control law", "law_", _law_options(), Law())


def _add_loop_options(p: argparse.ArgumentParser) -> None:
    from formation.loop import LoopSpec

    _add_options(p, "closed loop", "loop_", _loop_options(), LoopSpec())


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``formation`` command.

    Returns
    -------
    argparse.ArgumentParser
    """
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
    p.add_argument("--t-final", type=_positive, default=None, help="horizon, s")
    p.add_argument(
        "--engine",
        choices=ENGINE_CHOICES,
        default="auto",
        help="backend (default auto; kinematic = cvodes)",
    )
    _add_law_options(p)
    _add_loop_options(p)
    p = add("equilibrium", cmd_equilibrium, "solve for a scenario's steady state")
    p.add_argument("name")
    _add_law_options(p)
    p = add("stability", cmd_stability, "linearise at the equilibrium: modes, safe period")
    p.add_argument("name")
    _add_law_options(p)
    p = add("sweep", cmd_sweep, "many random starts: outcome table and summary")
    p.add_argument("name")
    p.add_argument("--runs", type=int, default=100, help="number of random starts")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--t-final", type=_positive, default=None, help="horizon, s (default 30)")
    p.add_argument(
        "--engine", choices=ENGINE_CHOICES, default="auto", help="backend (default auto)"
    )
    p.add_argument("--out", default=None, help="table file: .csv or .parquet")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: cores)")
    p.add_argument("--scheduler", default=None, help="dask.distributed scheduler address")
    _add_law_options(p)
    _add_loop_options(p)
    p = add("design", cmd_design, "the edge parameter k for a wanted edge length")
    p.add_argument("--distance", type=_positive, required=True, help="wanted edge length, m")
    p.add_argument("--delta", type=_non_negative, required=True, help="safety distance, m")
    p.add_argument("--potential", choices=("quadratic", "linear"), default="quadratic")
    return parser


def main(argv=None) -> int:
    """Run the command line.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0, or 2 for a user error.
    """
    from formation.errors import FormationError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        out = args.func(args)
        if args.json:
            print(json.dumps(out, indent=2, allow_nan=False))
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
    except BrokenPipeError:  # `formation scenarios | head -1`: the reader has what it wanted
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (FormationError, ImportError, OSError) as err:
        # ImportError: an optional extra is missing (mujoco, dask, pyarrow), the message says
        # which; OSError: cannot write --out, or reach --scheduler
        print(f"formation: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

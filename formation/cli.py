"""The ``formation`` command line: scenarios, simulate, equilibrium, stability, sweep, design.

Every command prints a readable table, or JSON with ``--json``. A user error (unknown name, bad
value, a run that cannot be done) prints one line ``formation: error: ...`` and exits 2. The
law options (``--law``, ``--potential``, ``--avoid-radius`` ...) are the same on every command
that runs the law, and build one :class:`formation.Law`; the loop options build one
:class:`formation.LoopSpec`.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

from formation import design
from formation.analysis import equilibrium, stability
from formation.engines import simulate
from formation.errors import FormationError, OptionError, SimulationError
from formation.law import ATTRACTIONS, BACKENDS, LAWS, Law
from formation.loop import PLANTS, LoopSpec
from formation.scenarios import SCENARIOS, get_scenario
from formation.studies import TABLE_SUFFIXES, Study, run_study

__all__ = ["build_parser", "main"]

ENGINE_CHOICES = ("auto", "cvodes", "batch", "zoh", "mujoco", "kinematic")  # kinematic = cvodes
MUJOCO_PERIOD = 0.05  # s: the control period of the mujoco engine unless given (CoppeliaSim's)


def _number(strict: bool):
    """An argparse type: a finite number, > 0 (``strict``) or >= 0."""
    bound = "a positive number" if strict else "a number >= 0"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not (math.isfinite(value) and (value > 0 if strict else value >= 0)):
            raise argparse.ArgumentTypeError(f"{text!r} must be {bound}")
        return value

    return parse


_positive, _non_negative = _number(True), _number(False)


def _engine(name: str) -> str:
    """An argparse type: the engine name, with the old name "kinematic" for cvodes."""
    return "cvodes" if name == "kinematic" else name


#: The Law and LoopSpec fields the CLI sets: field -> (choices or type, help, *flags); the
#: flag is ``--`` + the field name with dashes unless given.
_LAW_OPTIONS = {
    "name": (LAWS, "Eq. 14-16 as printed, or the exact gradient of Eq. 12", "--law"),
    "attraction": (ATTRACTIONS, "attraction term of Eq. 8", "--potential", "--attraction"),
    "avoid_radius": (_positive, "radius of the barrier between non-neighbours, m (default off)"),
    "avoid_gain": (_positive, "gain of that barrier"),
    "avoid_width": (_positive, "width k_p of that barrier, m (default the median k)"),
    "backend": (BACKENDS, "kernels for numpy input"),
}
_LOOP_OPTIONS = {
    "plant": (PLANTS, "mecanum wheels, or P_dot = U"),
    "heading_gain": (_non_negative, "heading hold, 1/s"),
    "control_period": (_positive, "zero-order-hold period, s (default: continuous control)"),
    "delay_steps": (int, "age of the positions the law sees, control periods"),
    "max_wheel_speed": (_positive, "wheel-speed saturation, rad/s (default none)"),
    "motor_time_constant": (_positive, "first-order motor lag, s (default none)"),
    "sensor_noise": (_non_negative, "std of the neighbour positions a robot sees, m"),
    "seed": (int, "seed of the sensor noise", "--noise-seed"),
}
#: Option groups by the prefix of their ``args`` names: title, the defaults, the options.
_GROUPS = {
    "law_": ("control law", Law(), _LAW_OPTIONS),
    "loop_": ("closed loop", LoopSpec(), _LOOP_OPTIONS),
}


def _fields(args, prefix: str) -> dict:
    """The options of one group of :data:`_GROUPS`, by field name."""
    return {k.removeprefix(prefix): v for k, v in vars(args).items() if k.startswith(prefix)}


def _law_and_spec(args, scenario) -> tuple[Law, LoopSpec]:
    loop = _fields(args, "loop_")
    if args.engine == "mujoco" and loop["control_period"] is None:
        loop["control_period"] = MUJOCO_PERIOD
    return Law(**_fields(args, "law_")), scenario.spec(**loop)


def _shape(formation, lengths, areas, digits: int) -> tuple[dict, dict, list]:
    """Edge lengths and signed areas named by robot labels, and their table rows."""
    edges = {name: float(v) for name, v in zip(formation.edge_names(), lengths)}
    areas = {name: float(v) for name, v in zip(formation.triplet_names(), areas)}
    rows = [(f"edge {k} [m]", f"{v:.{digits}f}") for k, v in edges.items()]
    return edges, areas, rows + [(f"area {k} [m^2]", f"{v:.{digits}f}") for k, v in areas.items()]


def _table(title: str, rows: list[tuple[str, str]]) -> str:
    width = max(len(k) for k, _ in rows)
    return "\n".join([title] + [f"  {k:<{width}}  {v}" for k, v in rows])


# Every command returns its JSON dict and its table text.
def cmd_scenarios(args) -> tuple[dict, str]:
    out = {name: s.description for name, s in SCENARIOS.items()}
    width = max(map(len, out))
    return out, "\n".join(f"{n:<{width}}  {d}" for n, d in out.items())


def cmd_simulate(args) -> tuple[dict, str]:
    s = get_scenario(args.name)
    law, spec = _law_and_spec(args, s)
    t_final = args.t_final or s.t_final
    traj = simulate(s.formation, s.initial_poses, t_final, law=law, spec=spec, engine=args.engine)
    if traj.diverged[0]:
        raise SimulationError(
            f"the closed loop diverged ({traj.engine} engine): the control period is above the "
            "stability limit (formation stability NAME); use a smaller control period or "
            "wheel-speed saturation"
        )
    edges, areas, rows = _shape(s.formation, traj.edge_lengths[0, -1], traj.signed_areas[0, -1], 6)
    settle = float(traj.settling_time[0])
    out = {
        "scenario": s.name,
        "law": law.name,
        "engine": traj.engine,
        "t_final": float(traj.time[-1]),
        "final_edge_lengths": edges,
        "final_signed_areas": areas,
        "min_pair_distance": float(np.nanmin(traj.min_pair_distance[0])),
        "settling_time": settle if math.isfinite(settle) else None,
        "converged": bool(traj.converged[0]),
    }
    rows += [
        ("min pair distance [m]", f"{out['min_pair_distance']:.4f}"),
        ("settling time (2 %) [s]", f"{settle:.3f}" if math.isfinite(settle) else "not settled"),
        ("converged", str(out["converged"])),
    ]
    title = f"{s.name}, {law.label()}, {spec.label()}, {out['t_final']:g} s ({traj.engine})"
    return out, _table(title, rows)


def cmd_equilibrium(args) -> tuple[dict, str]:
    s = get_scenario(args.name)
    law = Law(**_fields(args, "law_"))
    e = equilibrium(s.formation, s.desired_shape, law)
    edges, areas, rows = _shape(s.formation, e.edge_lengths, e.signed_areas, 9)
    out = {
        "scenario": s.name,
        "law": law.name,
        "edge_lengths": edges,
        "signed_areas": areas,
        "residual": e.residual,
    }
    title = f"{s.name}, {law.label()}: equilibrium (|U| = {e.residual:.1e} m/s)"
    return out, _table(title, rows)


def cmd_stability(args) -> tuple[dict, str]:
    s = get_scenario(args.name)
    law = Law(**_fields(args, "law_"))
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
    rows = [
        ("zero modes (rigid motions)", str(st.zero_modes)),
        ("slowest rate [1/s]", f"{st.slowest_rate:.4f}"),
        ("fastest rate [1/s]", f"{st.fastest_rate:.4f}"),
        ("max control period (ZOH) [s]", f"{st.max_control_period:.5f}"),
        ("eigenvalues [1/s]", " ".join(f"{v:.3f}" for v in st.eigenvalues)),
    ]
    return out, _table(f"{s.name}, {law.label()}: linearisation at the equilibrium", rows)


def cmd_sweep(args) -> tuple[dict, str]:
    s = get_scenario(args.name)
    if args.out and Path(args.out).suffix not in TABLE_SUFFIXES:
        raise OptionError(
            f"--out {args.out!r}: the table format is chosen by the suffix, use .csv or .parquet"
        )
    law, spec = _law_and_spec(args, s)
    t_final = args.t_final or 30.0
    study = Study(
        s, args.runs, seed=args.seed, law=law, spec=spec, engine=args.engine, t_final=t_final
    )
    client = None
    if args.scheduler:
        from dask.distributed import Client

        client = Client(args.scheduler)
    with contextlib.nullcontext() if client is None else client:  # closes the client
        progress = sys.stderr.isatty() and not args.json
        table = run_study(study, client=client, workers=args.workers, progress=progress)
    columns = table.columns
    settled = columns["settling_time"][np.isfinite(columns["settling_time"])]
    out = {
        "scenario": s.name,
        "runs": table.rows,
        "seed": study.seed,
        "law": study.law.name,
        "outcomes": table.counts(),
        "runs_closer_than_delta": int(np.sum(columns["min_pair_distance"] < s.formation.delta)),
        "median_settling_time": float(np.median(settled)) if settled.size else None,
    }
    text = table.summary()
    if args.out:
        out["table"] = str(table.write(args.out))
        text += f"\ntable written to {out['table']}"
    return out, text


def cmd_design(args) -> tuple[dict, str]:
    k = design.k_for_length(args.distance, args.delta, args.potential)
    out = {"distance": args.distance, "delta": args.delta, "potential": args.potential, "k": k}
    rows = [
        ("distance [m]", f"{args.distance:g}"),
        ("delta [m]", f"{args.delta:g}"),
        ("potential", args.potential),
        ("k", f"{k:.10g}"),
    ]
    return out, _table("edge parameter design", rows)


def _add_options(p: argparse.ArgumentParser, prefix: str) -> None:
    """Add the fields of one group of :data:`_GROUPS` as ``prefix + field``."""
    title, defaults, options = _GROUPS[prefix]
    group = p.add_argument_group(title)
    for field, (kind, help_, *flags) in options.items():
        default = getattr(defaults, field)
        if default is not None and "(default" not in help_:
            help_ += f" (default {default if isinstance(default, str) else format(default, 'g')})"
        flags = flags or ["--" + field.replace("_", "-")]
        metavar = flags[0][2:].upper().replace("-", "_")
        how = {"choices": kind} if isinstance(kind, tuple) else {"type": kind, "metavar": metavar}
        group.add_argument(*flags, dest=prefix + field, default=default, help=help_, **how)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``formation`` command.

    Returns
    -------
    argparse.ArgumentParser
    """
    parser = argparse.ArgumentParser(prog="formation", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    def add(func, help_, *groups):
        """A sub-command; one that runs the law (has option ``groups``) runs a named scenario."""
        p = sub.add_parser(func.__name__.removeprefix("cmd_"), help=help_)
        p.add_argument("--json", action="store_true", help="print JSON for scripting")
        p.set_defaults(func=func)
        if groups:
            p.add_argument("name", help="scenario name (see `formation scenarios`)")
        for prefix in groups:
            _add_options(p, prefix)
        return p

    engine_help = "backend (default auto; kinematic = cvodes)"
    engine = dict(type=_engine, choices=ENGINE_CHOICES, default="auto", help=engine_help)
    add(cmd_scenarios, "list the named scenarios")
    p = add(cmd_simulate, "run a scenario's closed loop", "law_", "loop_")
    p.add_argument("--t-final", type=_positive, default=None, help="horizon, s")
    p.add_argument("--engine", **engine)
    add(cmd_equilibrium, "solve for a scenario's steady state", "law_")
    add(cmd_stability, "linearise at the equilibrium: modes, safe period", "law_")
    p = add(cmd_sweep, "many random starts: outcome table and summary", "law_", "loop_")
    p.add_argument("--runs", type=int, default=100, help="number of random starts")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--t-final", type=_positive, default=None, help="horizon, s (default 30)")
    p.add_argument("--engine", **engine)
    p.add_argument("--out", default=None, help="table file: .csv or .parquet")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: cores)")
    p.add_argument("--scheduler", default=None, help="dask.distributed scheduler address")
    p = add(cmd_design, "the edge parameter k for a wanted edge length")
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
    args = build_parser().parse_args(argv)
    try:
        out, text = args.func(args)
        print(json.dumps(out, indent=2, allow_nan=False) if args.json else text)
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

"""Command line: parses the arguments, runs the command body (:mod:`tfcbf_gen.commands`)
and maps exceptions to exit codes.  ``tfcbf-gen --help`` lists the commands.

Exit codes: 0 success, 1 a check failed (``generate --check`` differs, ``compare`` over
tolerance), 2 bad input (spec, trajectory or arguments), 3 an internal error.
"""

from __future__ import annotations

import argparse
import os
import sys

from .errors import CheckFailed, SpecError, TfcbfError

__all__ = ["build_parser", "main", "CheckFailed"]


def _commands():
    """The command bodies, imported on first use so that ``--help`` stays fast."""
    from . import commands
    return commands


def cmd_check(args) -> int:
    return _commands().check(args.spec)


def cmd_bounds(args) -> int:
    return _commands().bounds(args.spec, as_json=args.json)


def cmd_simulate(args) -> int:
    return _commands().simulate(args.spec, backend=args.backend, qp=args.qp,
                                output=args.output, plots=args.plots, as_json=args.json)


def cmd_generate(args) -> int:
    return _commands().generate(args.spec, out=args.output, check=args.check)


def cmd_compare(args) -> int:
    return _commands().compare(args.spec, as_json=args.json, qp=args.qp)


def cmd_robustness(args) -> int:
    return _commands().robustness(args.spec, args.trajectory, as_json=args.json)


def cmd_plot(args) -> int:
    return _commands().plot(args.trajectory, spec_path=args.spec, out=args.output)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="tfcbf-gen",
        description="Compile STL tasks of multi-agent systems into fixed-time convergent "
                    "control barrier functions and embeddable C controllers.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    s = sub.add_parser("check", help="validate a spec and print what it means")
    s.add_argument("spec")
    s.set_defaults(run=cmd_check)

    s = sub.add_parser("bounds", help="delta, eps_max and the fixed-time bound T per agent")
    s.add_argument("spec")
    s.add_argument("--json", action="store_true")
    s.set_defaults(run=cmd_bounds)

    s = sub.add_parser("simulate", help="closed-loop simulation")
    s.add_argument("spec")
    s.add_argument("--backend", choices=("python", "c"), default="python")
    s.add_argument("--qp", choices=("osqp", "tiny"), default="tiny")
    s.add_argument("-o", "--output", default=None, help="trajectory CSV (default: "
                   "out/<name>/trajectory.csv)")
    s.add_argument("--plots", default=None, metavar="DIR", help="also write figures to DIR")
    s.add_argument("--json", action="store_true",
                   help="print the run's summary (chatter per agent) as JSON")
    s.set_defaults(run=cmd_simulate)

    s = sub.add_parser("generate", help="write the C controller")
    s.add_argument("spec")
    s.add_argument("-o", "--output", default=None, metavar="DIR",
                   help="target folder (default: generated/<name>)")
    s.add_argument("--check", action="store_true",
                   help="do not write; exit 1 with a diff if DIR differs from a fresh generation")
    s.set_defaults(run=cmd_generate)

    s = sub.add_parser("compare", help="Python vs C closed loop")
    s.add_argument("spec")
    s.add_argument("--qp", choices=("osqp", "tiny"), default="tiny",
                   help="QP back end of the Python side (the C side always uses the exact QP)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(run=cmd_compare)

    s = sub.add_parser("robustness", help="STL robustness of each task on a trajectory")
    s.add_argument("spec")
    s.add_argument("trajectory")
    s.add_argument("--json", action="store_true")
    s.set_defaults(run=cmd_robustness)

    s = sub.add_parser("plot", help="figures from a trajectory CSV")
    s.add_argument("trajectory")
    s.add_argument("--spec", default=None)
    s.add_argument("-o", "--output", required=True, metavar="DIR")
    s.set_defaults(run=cmd_plot)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    filename = getattr(args, "spec", None) or getattr(args, "trajectory", None)
    from . import interrupt
    interrupt.install()
    try:
        return args.run(args)
    except (SpecError, TfcbfError) as exc:
        if interrupt.requested():  # a failure caused by a swallowed Ctrl-C
            sys.stderr.write("interrupted\n")
            return 130
        if isinstance(exc, CheckFailed):
            sys.stderr.write(f"{filename}: {exc}\n")
            return 1
        if not isinstance(exc, SpecError):
            sys.stderr.write(f"{filename}: error: {exc}\n")
            return 2
        sys.stderr.write(exc.render(getattr(exc, "filename", None) or filename) + "\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        return 130
    except Exception as exc:  # noqa: BLE001 - the user gets one line, never a traceback
        if interrupt.requested():  # a Ctrl-C that a C extension turned into another error
            sys.stderr.write("interrupted\n")
            return 130
        if os.environ.get("TFCBF_DEBUG"):
            raise
        sys.stderr.write(f"{filename}: internal error: {type(exc).__name__}: {exc} "
                         "(set TFCBF_DEBUG=1 for the traceback)\n")
        return 3


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

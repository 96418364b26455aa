"""Command line: parses the arguments, runs the command body (:mod:`tfcbf_gen.cli.commands`)
and maps exceptions to exit codes.  ``tfcbf-gen --help`` lists the commands, the exit codes
(:data:`EXIT_CODES`) and the environment variables.
"""

from __future__ import annotations

import argparse
import os
import sys
import textwrap

from .. import __version__
from ..errors import CheckFailed, SpecError, TfcbfError

__all__ = ["build_parser", "main", "CheckFailed", "EXIT_CODES"]

# One exit-code scheme for every command (README "Exit codes"); each error class in
# tfcbf_gen.errors carries its code.
EXIT_CODES = {
    0: "success",
    1: "a check failed: `generate --check` found a difference, `compare` exceeded its "
       "tolerance",
    2: "bad input: a spec, trajectory CSV or argument problem, printed as FILE: error: "
       "WHERE: WHAT",
    3: "internal error (a bug: one line; TFCBF_DEBUG=1 shows the traceback)",
    4: "environment problem: no make or C compiler, the C harness failed to build or run, an "
       "output cannot be written (permissions, full or read-only disk)",
    5: "the closed loop diverged: the simulated state became non-finite or a controller "
       "returned an error status (the spec is valid, its closed loop is not)",
    130: "interrupted (Ctrl-C)",
}

ENVIRONMENT = {
    "TFCBF_CACHE": "folder for cached delta estimates and C harness builds "
                   "(default ~/.cache/tfcbf_gen)",
    "TFCBF_DEBUG": "if set, an internal error prints its traceback",
    "CC": "C compiler used to build the C harness (default cc)",
}


def _table(rows: dict, key_width: int) -> str:
    return "\n".join(textwrap.fill(v, 88, initial_indent=f"  {k:<{key_width}} ",
                                    subsequent_indent=" " * (key_width + 3))
                      for k, v in rows.items())


def _epilog() -> str:
    return (f"exit codes:\n{_table(EXIT_CODES, 4)}\n\n"
            f"environment variables:\n{_table(ENVIRONMENT, 12)}")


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
        prog="tfcbf-gen", epilog=_epilog(), formatter_class=argparse.RawDescriptionHelpFormatter,
        description=textwrap.fill(
            "Compile STL tasks of multi-agent systems into fixed-time convergent control "
            "barrier functions and embeddable C controllers.  `tfcbf-gen COMMAND --help` "
            "describes a command.", 88))
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name: str, help: str, run) -> argparse.ArgumentParser:
        s = sub.add_parser(name, help=help, description=help[0].upper() + help[1:] + ".",
                           epilog=_epilog(), formatter_class=argparse.RawDescriptionHelpFormatter)
        s.set_defaults(run=run)
        return s

    def spec_arg(s: argparse.ArgumentParser) -> None:
        s.add_argument("spec", help="the spec file (TOML; see docs/spec.md)")

    def json_arg(s: argparse.ArgumentParser) -> None:
        s.add_argument("--json", action="store_true",
                       help="print JSON (sorted keys, NaN and infinities as null) instead of "
                            "text (default: text)")

    def qp_arg(s: argparse.ArgumentParser, what: str) -> None:
        s.add_argument("--qp", choices=("tiny", "osqp"), default="tiny",
                       help=f"QP solver of {what}: tiny = the exact closed-form QP of the "
                            "generated C, osqp = OSQP (default: tiny)")

    s = command("check", "validate a spec and print what it means", cmd_check)
    spec_arg(s)

    s = command("bounds", "delta, eps_max and the fixed-time bound T per agent", cmd_bounds)
    spec_arg(s)
    json_arg(s)

    s = command("simulate", "closed-loop simulation, written as a trajectory CSV", cmd_simulate)
    spec_arg(s)
    s.add_argument("--backend", choices=("python", "c"), default="python",
                   help="python = the Python closed loop; c = the generated C controller in "
                        "the C harness, built with make and a C compiler (default: python)")
    qp_arg(s, "the Python closed loop (the C backend always uses tiny)")
    s.add_argument("-o", "--output", default=None, metavar="CSV",
                   help="trajectory CSV (default: out/<spec name>/trajectory.csv)")
    s.add_argument("--plots", default=None, metavar="DIR",
                   help="also write the figures (those of `plot --spec`) to DIR "
                        "(default: no figures)")
    s.add_argument("--json", action="store_true",
                   help="print the run's summary (chatter per agent) as JSON instead of text "
                        "(default: text)")

    s = command("generate", "write the C controller folder", cmd_generate)
    spec_arg(s)
    s.add_argument("-o", "--output", default=None, metavar="DIR",
                   help="target folder (default: generated/<spec name>)")
    s.add_argument("--check", action="store_true",
                   help="write nothing; exit 1 with a diff if DIR differs from a fresh "
                        "generation (default: write)")

    s = command("compare", "Python vs C closed loop: the largest deviations", cmd_compare)
    spec_arg(s)
    qp_arg(s, "the Python side (the C side always uses tiny)")
    json_arg(s)

    s = command("robustness", "STL robustness of each task on a trajectory", cmd_robustness)
    spec_arg(s)
    s.add_argument("trajectory", help="a trajectory CSV (from simulate)")
    json_arg(s)

    s = command("plot", "figures from a trajectory CSV", cmd_plot)
    s.add_argument("trajectory", help="a trajectory CSV (from simulate)")
    s.add_argument("--spec", default=None, metavar="SPEC",
                   help="the spec the CSV was simulated from: adds the task regions, the "
                        "switching instants, T_k and -eps_max, the same figures as "
                        "`simulate --plots` (default: none, the raw signals only)")
    s.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="folder for the figures (required)")
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    default_name = getattr(args, "spec", None) or getattr(args, "trajectory", None)
    from ..synthesis import interrupt
    interrupt.install()
    try:
        return args.run(args)
    except TfcbfError as exc:
        if interrupt.requested():  # a failure caused by a swallowed Ctrl-C
            sys.stderr.write("interrupted\n")
            return 130
        if isinstance(exc, SpecError):
            sys.stderr.write(exc.render(exc.filename or default_name) + "\n")
            return 2
        sys.stderr.write(f"{exc.filename or default_name}: error: {exc}\n")
        return exc.exit_code
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        return 130
    except Exception as exc:  # noqa: BLE001 - the user gets one line, never a traceback
        if interrupt.requested():  # a Ctrl-C that a C extension turned into another error
            sys.stderr.write("interrupted\n")
            return 130
        if os.environ.get("TFCBF_DEBUG"):
            raise
        sys.stderr.write(f"{default_name}: internal error: {type(exc).__name__}: {exc} "
                         "(set TFCBF_DEBUG=1 for the traceback)\n")
        return 3


def exit_code_after_interrupt(code: int) -> int:
    """``code``, and for ``python -m tfcbf_gen`` an interrupted run (130) that really exits
    with 130.  CPython's ``-m`` path ends the process by SIGINT (exit status -2, no
    traceback) when *any* nested evaluation of the run saw a KeyboardInterrupt, even one
    this module caught and turned into 130 (``_Py_UnhandledKeyboardInterrupt`` stays set
    once a C extension's callback was interrupted); a console script or ``-c`` exits with
    130.  The flag is cleared where the interpreter exposes it."""
    if code == 130:
        try:
            import ctypes
            ctypes.c_int.in_dll(ctypes.pythonapi, "_Py_UnhandledKeyboardInterrupt").value = 0
        except (ImportError, ValueError, AttributeError, OSError):  # another interpreter
            pass
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(exit_code_after_interrupt(main()))

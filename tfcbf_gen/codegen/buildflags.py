"""The compiler flags of the generated C: the one place they are written down.

They are rendered into every build file (the generated ``Makefile`` and ``CMakeLists.txt``),
the C harness's Makefile reads them from the generated ``Makefile``, and the tests'
compiler driver (``tests/cbuild.py``) uses these tuples (adding ``-Werror``).

* ``-std=c99`` and ``-ffp-contract=off``: no fused multiply-add (gnu modes and clang
  contract ``a*b + c`` by default), so the double build computes exactly what the Python
  reference computes, operation for operation (docs/c_api.md §1).
* ``STRICT`` for the hand-written runtime and the controller files; ``CASADI`` for the files
  CasADi generates (-Wpedantic clean after the generator's rewrite, ``tfcbf_gen.codegen.cfloat``;
  their implicit int/real conversions are CasADi's style, so no -Wconversion).
"""

from __future__ import annotations

STD = "-std=c99"
NO_CONTRACT = "-ffp-contract=off"

STRICT_WARNINGS = ("-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wshadow")
CASADI_WARNINGS = ("-Wall", "-Wextra", "-Wpedantic")

STRICT = (STD, NO_CONTRACT) + STRICT_WARNINGS
CASADI = (STD, NO_CONTRACT) + CASADI_WARNINGS


def make_words(flags: tuple[str, ...]) -> str:
    """Flags as a Makefile variable value."""
    return " ".join(flags)


def cmake_words(flags: tuple[str, ...]) -> str:
    """Flags as a CMake list, without ``-std=`` (CMake sets the standard itself through
    ``C_STANDARD 99`` and ``C_EXTENSIONS OFF``)."""
    return " ".join(f for f in flags if not f.startswith("-std="))

"""The names of a spec that reach C, file names and CasADi: the spec's ``name`` and the
agents' names, checked once, when the spec is read, against every rule downstream.

Where each goes (tfcbf_gen/codegen):

* the spec name ``N`` prefixes every generated file (``N.c``, ``N.h``, ``N_fns.c``,
  ``N_team.c``, ``N_plant.c``, ... beside the runtime's ``tfcbf_*.c/.h``), every C symbol
  (``N_<agent>_step``) and, upper-cased, every macro (``N_DT``, include guards ``N_H``);
* an agent name ``A`` makes the prefix ``N_A`` of the agent's C symbols (``N_A_step``,
  ``N_A_config``, static ``N_A_eval``, ...), of its CasADi functions (``N_A_barrier``,
  ``N_A_dyn``, ``N_A_curv``, whose C helpers are ``N_A_barrier_work``, ...) and,
  upper-cased, of its macros (``N_A_M``, ``N_A_XBAR_<B>``); the example names its arrays
  ``A_t`` and ``A_xbar``.

The rules that follow:

* C identifiers: a letter first, then letters, digits and ``_`` (at most 32 characters);
  no C keyword; no leading ``_`` and no ``__`` (C reserves those);
* CasADi function names: ``N_A_barrier`` may hold no ``__`` and ``N`` no trailing ``_``
  (CasADi's rule: a letter, then letters, digits and non-consecutive underscores), so no
  name ends in ``_`` or holds ``__``;
* reserved names (:data:`RESERVED_PREFIXES`): the runtime's files and symbols are
  ``tfcbf_*`` and ``TFCBF_*`` (tests/test_hardening_names_numbers.py checks that every
  runtime file is), CasADi's own identifiers in its C are ``casadi_*`` and ``CASADI_*``:
  neither the spec name nor an agent name is ``tfcbf``/``casadi`` or starts with
  ``tfcbf_``/``casadi_``, in any case;
* one namespace per agent: macros upper-case the names, so agent names must differ in more
  than case, and no agent name may be another's followed by ``_`` (``a`` and ``a_xbar``:
  ``N_A_XBAR_M``, a neighbour offset of ``a``, would be the input count of ``a_xbar``), nor
  one of the words after ``N_`` of the folder's own files (:data:`FOLDER_WORDS`) or start
  with one and ``_`` (``plant``: ``N_plant_step`` beside CasADi's ``N_plant_*``);
* the example's ``A_t`` must not be a type of the C library (:data:`C_LIBRARY_TYPES`).
"""

from __future__ import annotations

import re
from typing import Sequence

from ..errors import SpecError
from .validate import C_KEYWORDS, identifier

#: the runtime's files (tfcbf_gen/codegen/runtime, generate.RUNTIME_FILES,
#: SAFETY_RUNTIME_FILES) and symbols, and CasADi's own identifiers in the C it writes
RESERVED_PREFIXES = ("tfcbf", "casadi")

#: the words after ``<spec>_`` in the generated folder's file names (``<spec>_fns.c``,
#: ``<spec>_plant.c``, ``<spec>_team.c``): each also opens a namespace of C symbols
FOLDER_WORDS = ("fns", "plant", "team")

#: stems ``X`` of the C library's types ``X_t`` that the example's headers (<stdio.h>,
#: <math.h>, and through them <stddef.h>, <stdint.h>, <sys/types.h> of glibc and newlib)
#: may declare, plus the other C99/C11 ones: an agent ``size`` would make the example's
#: array ``size_t``
C_LIBRARY_TYPES = frozenset("""
    blkcnt blksize caddr char16 char32 clock clockid cnd daddr dev div double errno fenv
    fexcept float fpos fsblkcnt fsfilcnt gid id imaxdiv ino int8 int16 int32 int64
    int_fast8 int_fast16 int_fast32 int_fast64 int_least8 int_least16 int_least32
    int_least64 intmax intptr key ldiv lldiv max_align mbstate mode mtx nlink off pid
    ptrdiff register rsize sbintime sig_atomic size ssize suseconds thrd time timer tss
    u_int8 u_int16 u_int32 u_int64 uid uint8 uint16 uint32 uint64 uint_fast8 uint_fast16
    uint_fast32 uint_fast64 uint_least8 uint_least16 uint_least32 uint_least64 uintmax
    uintptr useconds wchar wctrans wctype wint""".split())

SPEC_NAME = re.compile(r"[a-z][a-z0-9_]{0,31}")


def _starts(name: str, word: str) -> bool:
    """``name`` is ``word`` or ``word_...``, ignoring case."""
    name, word = name.lower(), word.lower()
    return name == word or name.startswith(word + "_")


def _underscores(name: str, where: str, what: str) -> None:
    if name.startswith("_") or name.endswith("_") or "__" in name:
        raise SpecError(where, f"{what} {name!r} must not start or end with '_' or hold '__': "
                               "it becomes part of C and CasADi function names (CasADi "
                               "allows only single underscores between letters and digits, "
                               "C reserves a leading '_' and '__')")


def _reserved(name: str, where: str, what: str) -> None:
    for prefix in RESERVED_PREFIXES:
        if _starts(name, prefix):
            owner = "the runtime's files and symbols" if prefix == "tfcbf" else \
                "CasADi's own identifiers in the C it writes"
            raise SpecError(where, f"{what} {name!r} is reserved: names '{prefix}' and "
                                   f"'{prefix}_...' (in any case) are {owner}")


def check_spec_name(name: str, where: str = "name") -> str:
    """The spec's ``name``: the prefix of every generated file, C symbol and macro."""
    if not SPEC_NAME.fullmatch(name) or name in C_KEYWORDS:
        raise SpecError(where, f"{name!r} must match [a-z][a-z0-9_]{{0,31}} and not be a C "
                               "keyword (it prefixes every generated C symbol and file)")
    _underscores(name, where, "the spec name")
    _reserved(name, where, "the spec name")
    return name


def check_agent_name(value, where: str) -> str:
    """One agent's ``name`` on its own (:func:`check_agent_names` relates them)."""
    name = identifier(value, where, "agent name")
    _underscores(name, where, "agent name")  # so it starts with a letter
    _reserved(name, where, "agent name")
    for word in FOLDER_WORDS:
        if _starts(name, word):
            raise SpecError(where, f"agent name {name!r} is reserved: '<spec>_{word}' names "
                                   f"files of the generated folder and their symbols, so an "
                                   f"agent may not be called '{word}' or '{word}_...' (in "
                                   "any case)")
    if name.lower() in C_LIBRARY_TYPES:
        raise SpecError(where, f"agent name {name!r} would name the example's array "
                               f"'{name}_t' (example/main.c), a type of the C library")
    return name


def check_agent_names(names: Sequence[str], wheres: Sequence[str]) -> None:
    """The agents' names together: unique ignoring case, and no name another's followed by
    ``_`` (each agent's C symbols and macros ``<spec>_<agent>_*`` stay apart)."""
    for i, (name, where) in enumerate(zip(names, wheres)):
        for other in names[:i]:
            if name == other:
                raise SpecError(where, f"agent name {name!r} is used twice")
            if name.lower() == other.lower():
                raise SpecError(where, f"agent names {other!r} and {name!r} differ only in "
                                       "case: the generated macros upper-case them "
                                       f"(<NAME>_{name.upper()}_M), so they would collide")
            longer, shorter = (name, other) if len(name) > len(other) else (other, name)
            if _starts(longer, shorter):
                raise SpecError(where, f"agent names {shorter!r} and {longer!r}: one is the "
                                       "other followed by '_', so their C symbols and macros "
                                       f"(<spec>_{shorter}_*, <spec>_{longer}_*) can collide; "
                                       "rename one")

"""The tokenizer of tasks and expressions (:mod:`.parser` reads the tokens).

Numbers, names and the operators of the grammar are tokens; so are the operators and words
outside the supported fragment (``!``, ``|``, ``->``, ``<``, ``==``, ``not``, ...), which
are lexed only so that the parser can refuse them with a message naming the construct
(:data:`REFUSED`, :data:`WORDS_REFUSED`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..errors import Location, SpecError

_TOKEN = re.compile(
    r"""
    (?P<ws>\s+)
  | (?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)
  | (?P<name>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<op><=|>=|==|!=|->|=>|<->|\*\*|&&|\|\||[-+*/^()\[\],.&|<>!~=])
    """,
    re.VERBOSE | re.ASCII,  # digits and letters are ASCII: 1, not a Unicode digit
)
# What runs on from a number token without a space: ``_`` (``1_000``, TOML's digit
# separator), letters or digits (``0x10``, ``1e``, ``2x``).  Refused as one malformed number.
_NUMBER_TAIL = re.compile(r"[\w.]+")

# Tokens that are lexed only to be refused with a precise message.
REFUSED = {
    "!": "negation is outside the supported STL fragment (the paper's Section II-D); "
         "state the complement as a predicate instead",
    "~": "negation is outside the supported STL fragment (the paper's Section II-D); "
         "state the complement as a predicate instead",
    "|": "disjunction is outside the supported STL fragment; only conjunction '&' is supported",
    "||": "disjunction is outside the supported STL fragment; only conjunction '&' is supported",
    "&&": "write a conjunction as a single '&'",
    "->": "implication is outside the supported STL fragment",
    "=>": "implication is outside the supported STL fragment",
    "<->": "equivalence is outside the supported STL fragment",
    "<": "strict inequalities are not supported; use '<=' or '>='",
    ">": "strict inequalities are not supported; use '<=' or '>='",
    "==": "equality predicates are not supported; use '<=' and '>=' (two predicates joined by &)",
    "=": "'=' is not an operator; predicates use '<=' or '>='",
    "!=": "'!=' is outside the supported STL fragment",
    "**": "powers are written with '^'",
}
WORDS_REFUSED = {
    "not": REFUSED["!"],
    "or": REFUSED["|"],
    "and": "write a conjunction as '&'",
    "implies": REFUSED["->"],
}


@dataclass(frozen=True)
class Token:
    kind: str  # "num", "name", "op", "end"
    text: str
    start: int
    end: int


def tokenize(text: str, where: str) -> list[Token]:
    tokens: list[Token] = []
    pos, n = 0, len(text)
    while pos < n:
        m = _TOKEN.match(text, pos)
        if m is None:
            hint = " (write numbers with the digits 0-9)" if text[pos].isdigit() else ""
            raise SpecError(Location(where, text, pos, pos + 1),
                            f"unexpected character {text[pos]!r}{hint}")
        kind = m.lastgroup
        assert kind is not None
        if kind == "num":
            tail = _NUMBER_TAIL.match(text, m.end())
            if tail is not None:
                raise SpecError(Location(where, text, m.start(), tail.end()),
                                _malformed(text[m.start():tail.end()]))
        if kind != "ws":
            tokens.append(Token(kind, m.group(), m.start(), m.end()))
        pos = m.end()
    tokens.append(Token("end", "", n, n))
    return tokens


def _malformed(run: str) -> str:
    if "_" in run:
        return (f"malformed number {run!r}: '_' digit separators are TOML's (in TOML values "
                f"such as x0 = [1_000]), not part of the formula grammar; write "
                f"{run.replace('_', '')!r}" if re.fullmatch(r"[0-9_.eE+-]+", run) else
                f"malformed number {run!r}: a number must not run into a name ('_' digit "
                "separators are TOML's, not the formula grammar's)")
    return (f"malformed number {run!r}: write numbers in decimal (1.5, 2e-3), with an "
            "operator between a number and a name (2 * x)")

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
    re.VERBOSE,
)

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
            raise SpecError(Location(where, text, pos, pos + 1),
                            f"unexpected character {text[pos]!r}")
        kind = m.lastgroup
        assert kind is not None
        if kind != "ws":
            tokens.append(Token(kind, m.group(), m.start(), m.end()))
        pos = m.end()
    tokens.append(Token("end", "", n, n))
    return tokens

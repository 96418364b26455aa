"""Recursive-descent parser for tasks (the paper's STL fragment) and expressions.

Grammar (``&`` binds the conjunctions; ``^`` is right-associative)::

    task     := op ('&' op)*
    op       := ('G' | 'F') interval '(' psi ')'
              | '(' psi ')' 'U' interval '(' psi ')'
    interval := '[' number ',' number ']'
    psi      := atom ('&' atom)*
    atom     := pred | '(' psi ')'
    pred     := expr ('<=' | '>=') expr
    expr     := term (('+' | '-') term)*
    term     := unary (('*' | '/') unary)*
    unary    := '-' unary | power
    power    := postfix ('^' unary)?
    postfix  := primary ('[' integer ']')*
    primary  := number | name | name '.' name | name '(' expr (',' expr)* ')'
              | '(' expr ')' | '[' expr (',' expr)* ']'

Constructs outside the fragment (negation, disjunction, implication, nested temporal
operators, open intervals, strict or equality comparisons) are refused with a message
that names the construct.  The text is never evaluated: the result is a tree of
:mod:`tfcbf_gen.lang.syntax` nodes.
"""

from __future__ import annotations

import math
import re

from ..errors import Location, SpecError
from .syntax import (AgentRef, Always, BinOp, Call, Eventually, Expr, Index, Interval, Name,
                     Neg, Num, Predicate, Psi, Task, Until, Vector, children)
from .tokens import REFUSED, WORDS_REFUSED, Token, tokenize

MAX_TEXT = 65_536  # characters in one formula or expression
MAX_DEPTH = 64  # nesting of parentheses, calls, brackets and unary minus
MAX_TREE_DEPTH = 200  # depth of the resulting tree (long chains such as a + b + c + ...)


class _Parser:
    def __init__(self, text: str, where: str):
        if len(text) > MAX_TEXT:
            raise SpecError(where, f"text is {len(text)} characters long; the limit is {MAX_TEXT}")
        self.text = text
        self.where = where
        self.toks = tokenize(text, where)
        self.psi_groups = self._psi_groups()
        self.i = 0
        self.depth = 0

    # -- helpers ---------------------------------------------------------------------------
    def peek(self, k: int = 0) -> Token:
        return self.toks[min(self.i + k, len(self.toks) - 1)]

    def next(self) -> Token:
        tok = self.toks[self.i]
        self.i = min(self.i + 1, len(self.toks) - 1)
        return tok

    def error(self, tok: Token, what: str) -> SpecError:
        end = tok.end if tok.end > tok.start else tok.start + 1
        return SpecError(Location(self.where, self.text, tok.start, end), what)

    def at(self, text: str) -> bool:
        tok = self.peek()
        return tok.kind == "op" and tok.text == text

    def accept(self, text: str) -> Token | None:
        return self.next() if self.at(text) else None

    def expect(self, text: str, context: str) -> Token:
        tok = self.peek()
        if self.at(text):
            return self.next()
        self.refuse_if_known(tok)
        found = "the end of the text" if tok.kind == "end" else repr(tok.text)
        raise self.error(tok, f"expected {text!r} {context}, found {found}")

    def refuse_if_known(self, tok: Token) -> None:
        if tok.kind == "op" and tok.text in REFUSED:
            raise self.error(tok, REFUSED[tok.text])
        if tok.kind == "name" and tok.text in WORDS_REFUSED:
            raise self.error(tok, WORDS_REFUSED[tok.text])

    def enter(self, tok: Token) -> None:
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise self.error(tok, f"nesting deeper than {MAX_DEPTH} levels")

    def leave(self) -> None:
        self.depth -= 1

    def finish(self) -> None:
        tok = self.peek()
        if tok.kind != "end":
            self.refuse_if_known(tok)
            raise self.error(tok, f"unexpected {tok.text!r} after a complete formula")

    def is_temporal(self, k: int = 0) -> bool:
        tok = self.peek(k)
        nxt = self.peek(k + 1)
        return (tok.kind == "name" and tok.text in ("G", "F", "U")
                and nxt.kind == "op" and nxt.text in ("[", "("))

    def group_is_psi(self) -> bool:
        """At '(' : does this parenthesised group hold predicates (see :meth:`_psi_groups`)?"""
        return self.i in self.psi_groups

    def _psi_groups(self) -> frozenset[int]:
        """Token indices of the '(' that open a group of predicates: a comparison or a
        temporal operator occurs inside it outside any call, index or vector, either at its
        top level or inside nested grouping parentheses such as ``((a <= b))``.  One pass."""
        groups: set[int] = set()
        stack: list[tuple[int, bool]] = []  # open brackets: (token index, grouping '(' ?)
        for k, tok in enumerate(self.toks):
            if tok.kind == "op" and tok.text in ("(", "["):
                call = k > 0 and self.toks[k - 1].kind == "name"
                stack.append((k, tok.text == "(" and not call))
            elif tok.kind == "op" and tok.text in (")", "]"):
                if stack:
                    stack.pop()
            elif ((tok.kind == "op" and tok.text in ("<=", ">=", "<", ">", "=="))
                  or self._is_temporal_tok(tok)):
                for j, grouping in reversed(stack):
                    if not grouping or j in groups:
                        break
                    groups.add(j)
        return frozenset(groups)

    def _is_temporal_tok(self, tok: Token) -> bool:
        return tok.kind == "name" and tok.text in ("G", "F")

    # -- formulas --------------------------------------------------------------------------
    def task(self) -> Task:
        first = self.peek()
        if first.kind == "end":
            raise self.error(first, "the task is empty; write e.g. G[0,10](norm(a.p) <= 1)")
        ops = [self.operator()]
        while self.accept("&"):
            ops.append(self.operator())
        self.finish()
        return Task(tuple(ops), (first.start, self.peek().start))

    def operator(self):
        tok = self.peek()
        self.refuse_if_known(tok)
        if self.is_temporal():
            if tok.text == "U":
                raise self.error(tok, "until needs a left operand: (psi1) U[a,b] (psi2)")
            self.next()
            interval = self.interval(tok.text)
            self.expect("(", f"after {tok.text}[a,b]")
            psi = self.psi()
            close = self.expect(")", f"to close {tok.text}[a,b](...)")
            node = Always if tok.text == "G" else Eventually
            return node(interval, psi, (tok.start, close.end))
        if self.at("(") and self.group_is_psi():
            open_ = self.next()
            left = self.psi()
            self.expect(")", "to close the left operand of until")
            u = self.peek()
            if not (u.kind == "name" and u.text == "U"):
                raise self.error(u, "a parenthesised predicate at task level must be the left "
                                    "operand of until: (psi1) U[a,b] (psi2); other operators "
                                    "are G[a,b](psi) and F[a,b](psi)")
            self.next()
            interval = self.interval("U")
            self.expect("(", "after U[a,b]")
            right = self.psi()
            close = self.expect(")", "to close the right operand of until")
            return Until(left, interval, right, (open_.start, close.end))
        if tok.kind == "end":
            raise self.error(tok, "expected a temporal operator after '&'")
        raise self.error(tok, "expected a temporal operator: G[a,b](psi), F[a,b](psi) or "
                              "(psi1) U[a,b] (psi2); a predicate must sit inside one")

    def interval(self, op: str) -> Interval:
        open_ = self.peek()
        if self.at("("):
            raise self.error(open_, f"open intervals are not supported; write {op}[a,b] with "
                                    "a closed interval")
        self.expect("[", f"after {op}")
        a = self.number(f"as the start of the interval of {op}")
        self.expect(",", "between the interval bounds")
        b = self.number(f"as the end of the interval of {op}")
        close = self.peek()
        if self.at(")"):
            raise self.error(close, "half-open intervals are not supported; close it with ']'")
        self.expect("]", "to close the interval")
        return Interval(a, b, (open_.start, close.end))

    def number(self, context: str) -> float:
        tok = self.peek()
        if tok.kind != "num":
            raise self.error(tok, f"expected a number {context}")
        self.next()
        return float(tok.text)

    def psi(self) -> Psi:
        atoms = list(self.psi_atom())
        while self.accept("&"):
            atoms.extend(self.psi_atom())
        tok = self.peek()
        self.refuse_if_known(tok)
        return tuple(atoms)

    def psi_atom(self) -> Psi:
        tok = self.peek()
        self.refuse_if_known(tok)
        if self.is_temporal():
            raise self.error(tok, "nested temporal operators are outside the supported STL "
                                  "fragment: inside G, F and U only predicates and '&' are allowed")
        if self.at("(") and self.group_is_psi():
            self.enter(tok)
            self.next()
            inner = self.psi()
            self.expect(")", "to close the group of predicates")
            self.leave()
            return inner
        return (self.predicate(),)

    def predicate(self) -> Predicate:
        start = self.peek()
        lhs = self.expr()
        tok = self.peek()
        if not (tok.kind == "op" and tok.text in ("<=", ">=")):
            self.refuse_if_known(tok)
            raise self.error(tok, "expected '<=' or '>=' after the expression: a predicate "
                                  "compares two expressions")
        self.next()
        rhs = self.expr()
        again = self.peek()
        if again.kind == "op" and again.text in ("<=", ">=", "<", ">"):
            raise self.error(again, "chained comparisons are not supported; write two "
                                    "predicates joined by '&'")
        return Predicate(lhs, tok.text, rhs, (start.start, self.toks[self.i - 1].end))

    # -- expressions -----------------------------------------------------------------------
    def expr(self) -> Expr:
        start = self.peek().start
        node = self.term()
        while self.peek().kind == "op" and self.peek().text in ("+", "-"):
            op = self.next().text
            node = BinOp(op, node, self.term(), (start, self.toks[self.i - 1].end))
        return node

    def term(self) -> Expr:
        start = self.peek().start
        node = self.unary()
        while self.peek().kind == "op" and self.peek().text in ("*", "/"):
            op = self.next().text
            node = BinOp(op, node, self.unary(), (start, self.toks[self.i - 1].end))
        return node

    def unary(self) -> Expr:
        tok = self.peek()
        if self.at("-"):
            self.enter(tok)
            self.next()
            operand = self.unary()
            self.leave()
            return Neg(operand, (tok.start, self.toks[self.i - 1].end))
        if self.at("+"):
            raise self.error(tok, "unary '+' is not supported; drop it")
        return self.power()

    def power(self) -> Expr:
        start = self.peek()
        base = self.postfix()
        if self.at("^"):
            self.enter(start)
            self.next()
            exponent = self.unary()
            self.leave()
            return BinOp("^", base, exponent, (start.start, self.toks[self.i - 1].end))
        return base

    def postfix(self) -> Expr:
        start = self.peek()
        node = self.primary()
        while self.at("["):
            self.next()
            tok = self.peek()
            if tok.kind != "num" or not re.fullmatch(r"\d+", tok.text):
                raise self.error(tok, "an index must be a non-negative integer literal")
            self.next()
            close = self.expect("]", "to close the index")
            node = Index(node, int(tok.text), (start.start, close.end))
        return node

    def primary(self) -> Expr:
        tok = self.peek()
        self.refuse_if_known(tok)
        if tok.kind == "num":
            self.next()
            value = float(tok.text)
            if not math.isfinite(value):
                raise self.error(tok, "number out of range")
            return Num(value, (tok.start, tok.end))
        if tok.kind == "name":
            return self.named()
        if self.at("("):
            self.enter(tok)
            self.next()
            inner = self.expr()
            self.expect(")", "to close the parenthesis")
            self.leave()
            return inner
        if self.at("["):
            self.enter(tok)
            self.next()
            items = [self.expr()]
            while self.accept(","):
                items.append(self.expr())
            close = self.expect("]", "to close the vector")
            self.leave()
            return Vector(tuple(items), (tok.start, close.end))
        if tok.kind == "end":
            raise self.error(tok, "the expression ends too early")
        raise self.error(tok, f"expected a number, a name or '(', found {tok.text!r}")

    def named(self) -> Expr:
        tok = self.next()
        if self.is_temporal(-1):
            raise self.error(tok, "nested temporal operators are outside the supported STL "
                                  "fragment: inside G, F and U only predicates and '&' are allowed")
        if self.at("("):
            self.enter(tok)
            self.next()
            args = [self.expr()]
            while self.accept(","):
                args.append(self.expr())
            close = self.expect(")", f"to close the call of {tok.text}")
            self.leave()
            return Call(tok.text, tuple(args), (tok.start, close.end))
        if self.at("."):
            self.next()
            out = self.peek()
            if out.kind != "name":
                raise self.error(out, f"expected an output name after '{tok.text}.'")
            self.next()
            return AgentRef(tok.text, out.text, (tok.start, out.end))
        return Name(tok.text, (tok.start, tok.end))


def _check_tree_depth(root, text: str, where: str) -> None:
    """Refuse trees too deep for the recursive consumers (printer, evaluators)."""
    stack = [(root, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_TREE_DEPTH:
            start, end = node.span
            raise SpecError(Location(where, text, start, max(end, start + 1)),
                            f"the expression tree is more than {MAX_TREE_DEPTH} levels deep "
                            "(a chain a + b + c + ... counts one level per term); split it up")
        stack.extend((child, depth + 1) for child in children(node))


def parse_task(text: str, where: str) -> Task:
    """Parse a task ``phi`` of the fragment; errors are located at ``where``."""
    task = _Parser(text, where).task()
    _check_tree_depth(task, text, where)
    return task


def parse_expr(text: str, where: str) -> Expr:
    """Parse one expression (used for custom dynamics and constants-free formulas)."""
    p = _Parser(text, where)
    if p.peek().kind == "end":
        raise p.error(p.peek(), "the expression is empty")
    node = p.expr()
    p.finish()
    _check_tree_depth(node, text, where)
    return node

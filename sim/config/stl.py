"""Requirements as signal temporal logic: the language of ``[requirements]``, parsed once.

A scenario names its requirements, one formula each::

    [requirements]
    keep_margin = "always (border_distance >= 0.2)"
    recover = "always ((border_distance < 0.3) -> eventually[0:2] (border_distance >= 0.5))"
    calm = "always (abs(lateral_accel) <= 3.0 or abs(curvature) > 0.004)"

**The language** is the discrete-time STL that rtamt reads (its offline, discrete-time
semantics are the reference; :mod:`sim.run.requirements` evaluates them):

- future ``always``, ``eventually``, ``until`` and past ``historically``, ``once``,
  ``since``, each with an optional bound ``[a:b]`` in seconds (``0 <= a <= b``, each a
  whole number of the run's steps ``dt``);
- ``not``, ``and``, ``or``, ``implies`` (also ``->``);
- comparisons ``<  <=  >  >=  ==`` of expressions: signals, numbers, ``abs(...)`` and
  ``+ - *``.

Precedence, tightest first: ``abs``/``*``, ``+ -``, comparisons; ``not`` and the unary
temporal operators (they take what follows: ``always x >= 0`` is ``always (x >= 0)``);
``until``/``since``; ``and``; ``or``; ``implies``/``->`` (left-associative, as rtamt's:
``a -> b -> c`` is ``(a -> b) -> c``).
Parentheses group.

**Signals** are the run's per-step series of :data:`sim.config.catalog.SIGNALS` (names,
units and signs there). A formula is parsed by lark (Earley) when its scenario loads; a
mistake is one line naming the file, the requirement, the column and what was expected.
Refused before parsing: an empty formula, one over ``MAX_LENGTH`` characters or nested
deeper than ``MAX_DEPTH`` parentheses, a character outside the language (unicode
operators, quotes).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

MAX_LENGTH = 2000  # characters of one formula
MAX_DEPTH = 40  # nested parentheses
NAME = re.compile(r"^[A-Za-z0-9_-]{1,64}$")  # a requirement's name: a TOML bare key
ALLOWED = re.compile(r"^[A-Za-z0-9_ \t\n().,:\[\]<>=+\-*]*$")

GRAMMAR = r"""
?start: imp
?imp: disj
    | imp IMPLIES disj -> implies
?disj: conj
    | disj "or" conj -> or_
?conj: temp
    | conj "and" temp -> and_
?temp: un
    | un UNTIL bound? un -> binary_temporal
?un: "not" un -> not_
    | UNARY bound? un -> unary_temporal
    | prim
?prim: cmp
    | "(" imp ")"
cmp: expr CMP expr
?expr: term
    | expr PLUS term -> add
    | expr MINUS term -> sub
?term: fac
    | term "*" fac -> mul
?fac: NUMBER -> num
    | NAME -> sig
    | "abs" "(" expr ")" -> abs_
    | "(" expr ")"
    | MINUS fac -> neg
bound: "[" NUMBER ":" NUMBER "]"
IMPLIES: "->" | "implies"
UNTIL: "until" | "since"
UNARY: "always" | "eventually" | "historically" | "once"
CMP: "<=" | ">=" | "==" | "<" | ">"
PLUS: "+"
MINUS: "-"
NAME: /(?!(KEYWORDS)\b)[a-z_][a-z0-9_]*/
NUMBER: /\d+(\.\d+)?([eE][-+]?\d+)?/
%ignore /\s+/
"""
KEYWORDS = ("always", "eventually", "historically", "once", "until", "since", "and", "or",
            "not", "implies", "abs")  # fmt: skip
GRAMMAR = GRAMMAR.replace("KEYWORDS", "|".join(KEYWORDS))

WORDS = {
    "IMPLIES": "'->' or 'implies'", "UNTIL": "'until' or 'since'", "CMP": "a comparison",
    "UNARY": "a temporal operator", "NAME": "a signal", "NUMBER": "a number",
    "LPAR": "'('", "RPAR": "')'", "LSQB": "'['", "RSQB": "']'", "COLON": "':'",
    "PLUS": "'+'", "MINUS": "'-'", "STAR": "'*'", "OR": "'or'", "AND": "'and'",
    "NOT": "'not'", "ABS": "'abs'",
}  # fmt: skip


# -- the formula as a tree -------------------------------------------------------------


@dataclass(frozen=True)
class Num:
    value: float


@dataclass(frozen=True)
class Sig:
    name: str


@dataclass(frozen=True)
class Arith:
    op: str  # + - * abs neg
    args: tuple[Any, ...]


@dataclass(frozen=True)
class Cmp:
    op: str  # < <= > >= ==
    left: Any
    right: Any


@dataclass(frozen=True)
class Logic:
    op: str  # not and or implies
    args: tuple[Any, ...]


@dataclass(frozen=True)
class Temporal:
    op: str  # always eventually historically once until since
    bound: tuple[float, float] | None  # [s]; None: unbounded
    args: tuple[Any, ...]


Formula = Num | Sig | Arith | Cmp | Logic | Temporal


class FormulaError(ValueError):
    """A formula that is not one: the message says where and what was expected."""


@lru_cache(maxsize=1)
def _parser() -> Any:
    from lark import Lark

    return Lark(GRAMMAR, parser="earley", ambiguity="resolve", propagate_positions=False)


def _tree(node: Any) -> Formula:
    from lark import Token, Tree

    if isinstance(node, Token):
        raise FormulaError(f"unexpected {node!s}")
    assert isinstance(node, Tree)
    kids = [k for k in node.children if not isinstance(k, Token) or k.type not in ("PLUS",
            "MINUS", "IMPLIES")]  # fmt: skip
    rule = node.data
    if rule == "num":
        return Num(float(str(node.children[0])))
    if rule == "sig":
        return Sig(str(node.children[0]))
    if rule in ("add", "sub", "mul"):
        return Arith({"add": "+", "sub": "-", "mul": "*"}[rule], tuple(_tree(k) for k in kids))
    if rule == "abs_":
        return Arith("abs", (_tree(kids[0]),))
    if rule == "neg":
        return Arith("neg", (_tree(kids[0]),))
    if rule == "cmp":
        return Cmp(str(kids[1]), _tree(kids[0]), _tree(kids[2]))
    if rule in ("not_", "and_", "or_", "implies"):
        return Logic(rule.rstrip("_"), tuple(_tree(k) for k in kids))
    if rule == "unary_temporal":
        op, *rest = node.children
        bound = _bound(rest[0]) if len(rest) == 2 else None
        return Temporal(str(op), bound, (_tree(rest[-1]),))
    if rule == "binary_temporal":
        left, op, *rest = node.children
        bound = _bound(rest[0]) if len(rest) == 2 else None
        return Temporal(str(op), bound, (_tree(left), _tree(rest[-1])))
    raise FormulaError(f"unexpected {rule}")  # pragma: no cover (the grammar's rules)


def _bound(node: Any) -> tuple[float, float]:
    a, b = (float(str(t)) for t in node.children)
    if not (math.isfinite(a) and math.isfinite(b)):
        raise FormulaError(f"the bound [{a:g}:{b:g}] is not finite")
    if a > b:
        raise FormulaError(f"the bound [{a:g}:{b:g}] ends before it begins (a <= b)")
    return a, b


def parse(text: str) -> Formula:
    """The formula of ``text`` (a :class:`FormulaError` says what is wrong, and where);
    parsed once per text in a process (a sweep's runs share their scenario's)."""
    if not isinstance(text, str):
        raise FormulaError("empty: a formula is needed, e.g. 'always (border_distance >= 0)'")
    return _parse(text)


@lru_cache(maxsize=512)
def _parse(text: str) -> Formula:
    from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput

    if not text.strip():  # parse() let only strings through
        raise FormulaError("empty: a formula is needed, e.g. 'always (border_distance >= 0)'")
    if len(text) > MAX_LENGTH:
        raise FormulaError(f"{len(text)} characters: at most {MAX_LENGTH}")
    bad = next((i for i, c in enumerate(text) if not ALLOWED.match(c)), None)
    if bad is not None:
        raise FormulaError(f"column {bad + 1}: {text[bad]!r} is not part of the language")
    depth = most = 0
    for c in text:
        depth += (c == "(") - (c == ")")
        most = max(most, depth)
    if most > MAX_DEPTH:
        raise FormulaError(f"nested {most} parentheses deep: at most {MAX_DEPTH}")
    try:
        tree = _parser().parse(text)
    except UnexpectedEOF as exc:
        raise FormulaError(f"it ends early; expected {_expected(exc.expected)}") from None
    except UnexpectedCharacters as exc:
        allowed = _expected(exc.allowed) if exc.allowed else "nothing more"
        raise FormulaError(
            f"column {exc.column}: unexpected {text[exc.pos_in_stream :][:12]!r}; expected "
            f"{allowed}"
        ) from None
    except UnexpectedInput as exc:  # pragma: no cover (Earley raises the two above)
        raise FormulaError(f"column {getattr(exc, 'column', '?')}: {exc}") from None
    except RecursionError:
        raise FormulaError("nested too deep") from None
    return _tree(tree)


def _expected(names: Any) -> str:
    words = sorted({WORDS.get(str(n), str(n).lower()) for n in names})
    return ", ".join(words[:8]) if words else "nothing more"


def signals_of(f: Formula) -> set[str]:
    """The signals a formula names."""
    if isinstance(f, Sig):
        return {f.name}
    if isinstance(f, Num):
        return set()
    if isinstance(f, Cmp):
        return signals_of(f.left) | signals_of(f.right)
    return set().union(*(signals_of(a) for a in f.args))


def bounds_of(f: Formula) -> list[tuple[str, tuple[float, float]]]:
    """Every bound of a formula, with its operator."""
    if isinstance(f, (Num, Sig)):
        return []
    if isinstance(f, Cmp):
        return bounds_of(f.left) + bounds_of(f.right)
    own = [(f.op, f.bound)] if isinstance(f, Temporal) and f.bound is not None else []
    return own + [b for a in f.args for b in bounds_of(a)]


def check(name: str, text: str, dt: float, known: dict[str, Any]) -> Formula:
    """A requirement parsed and checked against the run's signals and step: its name a
    TOML bare key, its signals known, its bounds whole numbers of steps."""
    if not NAME.match(name):
        raise FormulaError(
            f"the name {name!r} is no bare key: letters, digits, '_' and '-', 1-64 of them"
        )
    f = parse(text)
    unknown = sorted(signals_of(f) - set(known))
    if unknown:
        raise FormulaError(f"unknown signal(s) {unknown}; the signals are {sorted(known)}")
    for op, (a, b) in bounds_of(f):
        for v in (a, b):
            steps = v / dt
            if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
                raise FormulaError(
                    f"{op}[{a:g}:{b:g}]: {v:g} s is not a whole number of the run's steps "
                    f"(dt = {dt:g} s)"
                )
    return f

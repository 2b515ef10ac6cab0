"""Conditions over a table's columns (``abm discover --condition``), parsed by a small grammar
of our own over Python's ``ast`` and evaluated with numpy; nothing is ever ``eval``-ed.

A condition is a comparison of a column with a number, a string, ``True``/``False`` or another
column (``==``, ``!=``, ``<``, ``<=``, ``>``, ``>=``, chained as in ``0.1 < eta <= 0.3``), a
column's membership in a list of values (``mode in ['a', 'b']``, ``not in``), a column of
``True``/``False`` on its own, and these combined with ``and``, ``or``, ``not`` and
parentheses. A column is named as it is spelt (``eta``) or between backquotes when its name
is not a Python identifier (```p_time to leave` >= 0.05``). Anything else (calls,
attributes, subscripts, arithmetic, ``@`` variables, a name that is no column) is refused in
one line naming what was refused. Column names taken from a folder are only ever compared
with the names in the condition as strings (:func:`all_of` builds a condition from data).
"""

from __future__ import annotations

import ast
import operator
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from abm.core.errors import UsageError

#: Longest condition accepted (characters) and deepest nesting of and/or/not.
MAX_LENGTH = 10_000
MAX_DEPTH = 50

#: The comparisons of the grammar, by their spelling.
COMPARE: dict[str, Callable[[object, object], object]] = {
    "==": operator.eq,
    "!=": operator.ne,
    "<": operator.lt,
    "<=": operator.le,
    ">": operator.gt,
    ">=": operator.ge,
}
_AST_OPS = {
    ast.Eq: "==", ast.NotEq: "!=", ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=",
    ast.In: "in", ast.NotIn: "not in",
}  # fmt: skip
_FLIPPED = {"==": "==", "!=": "!=", "<": ">", "<=": ">=", ">": "<", ">=": "<="}
_ARITHMETIC = {
    ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.FloorDiv: "//",
    ast.Mod: "%", ast.Pow: "**", ast.MatMult: "@", ast.BitAnd: "&", ast.BitOr: "|",
    ast.BitXor: "^", ast.LShift: "<<", ast.RShift: ">>",
}  # fmt: skip
GRAMMAR = (
    "a condition compares columns with numbers, strings or True/False (==, !=, <, <=, >, >=, "
    "in [...], not in [...]) and joins comparisons with and, or, not and parentheses"
)

Value = float | str | bool


class ConditionError(UsageError):
    """A condition that is refused or cannot be evaluated (one line, exit code 2)."""


@dataclass(frozen=True)
class Column:
    name: str


@dataclass(frozen=True)
class Literal:
    value: Value


@dataclass(frozen=True)
class Compare:
    left: Column | Literal
    op: str  # a key of COMPARE, "in" or "not in"
    right: Column | Literal | tuple[Literal, ...]


@dataclass(frozen=True)
class Truth:
    """A column of True/False on its own."""

    column: Column


@dataclass(frozen=True)
class BoolOp:
    op: str  # "and", "or"
    parts: tuple[Node, ...]


@dataclass(frozen=True)
class Not:
    part: Node


Node = Compare | Truth | BoolOp | Not


@dataclass(frozen=True)
class Condition:
    """A parsed condition: ``text`` as shown to the user, ``tree`` what is evaluated."""

    text: str
    tree: Node

    def evaluate(self, df: pd.DataFrame) -> np.ndarray:
        """True or False per row of ``df`` (a missing number compares False, ``!=`` True)."""
        return _Evaluator(self.text, df).node(self.tree)


def show_name(name: str) -> str:
    """A column's name as a condition spells it (between backquotes, or as a Python
    string when the backquotes cannot hold it)."""
    if "`" in name or not name.isprintable():
        return repr(name)
    return f"`{name}`"


def _show_value(value: Value) -> str:
    return repr(value)


def all_of(clauses: Sequence[tuple[str, str, Value]]) -> Condition:
    """The condition "every (column, op, value) holds", built as data (no text is parsed)."""
    if not clauses:
        raise UsageError("all_of needs at least one (column, op, value)")
    parts = []
    for column, op, value in clauses:
        if op not in COMPARE:
            raise UsageError(f"op must be one of {', '.join(COMPARE)}; got {op!r}")
        parts.append(Compare(Column(str(column)), op, Literal(value)))
    text = " and ".join(f"{show_name(c)} {op} {_show_value(v)}" for c, op, v in clauses)
    return Condition(text, parts[0] if len(parts) == 1 else BoolOp("and", tuple(parts)))


def parse_condition(text: str, option: str = "--condition") -> Condition:
    """Parse ``text`` by the grammar of this module, or raise :class:`ConditionError` naming
    what is refused."""
    if not isinstance(text, str):
        raise ConditionError(f"{option} must be a string; got {type(text).__name__}")
    where = f"{option} {_clip(text)!r}"
    if not text.strip():
        raise ConditionError(f"{option} is empty: {GRAMMAR}")
    if len(text) > MAX_LENGTH:
        raise ConditionError(f"{option} is {len(text)} characters long; at most {MAX_LENGTH}")
    source, names = _hide_backquotes(text, where)
    try:
        with warnings.catch_warnings():  # "invalid escape sequence": the text is refused
            warnings.simplefilter("ignore", SyntaxWarning)
            tree = ast.parse(source.strip(), mode="eval")
    except SyntaxError as exc:
        raise ConditionError(f"{where} is not a condition ({exc.msg}): {GRAMMAR}") from None
    except (RecursionError, MemoryError, ValueError):
        raise ConditionError(f"{where} is nested too deeply or too large") from None
    return Condition(text, _Parser(where, names).condition(tree.body, 0))


def _clip(text: str, width: int = 120) -> str:
    return text if len(text) <= width else text[: width - 3] + "..."


def _hide_backquotes(text: str, where: str) -> tuple[str, dict[str, str]]:
    """``text`` with each backquoted name replaced by an identifier that occurs nowhere in
    it, and what each stands for; ``@`` outside a string is refused."""
    prefix = "_column"
    while prefix in text:
        prefix += "_"
    out: list[str] = []
    names: dict[str, str] = {}
    i, quote = 0, ""
    while i < len(text):
        ch = text[i]
        if quote:
            out.append(ch)
            if ch == "\\" and i + 1 < len(text):
                out.append(text[i + 1])
                i += 1
            elif ch == quote:
                quote = ""
        elif ch in "'\"":
            quote = ch
            out.append(ch)
        elif ch == "@":
            raise ConditionError(f"{where}: '@' (a variable outside the table) is refused")
        elif ch == "`":
            end = text.find("`", i + 1)
            if end < 0:
                raise ConditionError(f"{where}: a backquote is not closed")
            if end == i + 1:
                raise ConditionError(f"{where}: `` names no column")
            key = f"{prefix}{len(names)}"
            names[key] = text[i + 1 : end]
            out.append(f" {key} ")
            i = end
        else:
            out.append(ch)
        i += 1
    return "".join(out), names


class _Parser:
    """From Python's ``ast`` to the grammar's nodes; every other node is refused."""

    def __init__(self, where: str, names: dict[str, str]):
        self.where = where
        self.names = names

    def refuse(self, node: ast.AST, what: str) -> ConditionError:
        shown = ast.unparse(node)
        for key, name in self.names.items():
            shown = shown.replace(key, show_name(name))
        return ConditionError(f"{self.where}: {what} is refused ({_clip(shown, 60)}): {GRAMMAR}")

    def condition(self, node: ast.expr, depth: int) -> Node:
        if depth > MAX_DEPTH:
            raise ConditionError(f"{self.where} is nested more than {MAX_DEPTH} deep")
        if isinstance(node, ast.BoolOp):
            op = "and" if isinstance(node.op, ast.And) else "or"
            return BoolOp(op, tuple(self.condition(v, depth + 1) for v in node.values))
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
            return Not(self.condition(node.operand, depth + 1))
        if isinstance(node, ast.Compare):
            return self.compare(node)
        if isinstance(node, ast.Name):
            return Truth(self.column(node))
        if isinstance(node, ast.Constant | ast.UnaryOp):
            raise self.refuse(node, "a value where a comparison is expected")
        raise self.refuse(node, self.kind(node))

    def compare(self, node: ast.Compare) -> Node:
        parts: list[Node] = []
        left = node.left
        for op_node, right in zip(node.ops, node.comparators, strict=True):
            if type(op_node) not in _AST_OPS:  # is, is not
                raise self.refuse(node, "'is' (compare with == or !=)")
            op = _AST_OPS[type(op_node)]
            if op in ("in", "not in"):
                if not isinstance(left, ast.Name):
                    raise self.refuse(node, f"'{op}' without a column on its left")
                if not isinstance(right, ast.List | ast.Tuple | ast.Set):
                    raise self.refuse(node, f"'{op}' without a list [...] on its right")
                values = tuple(self.literal(v) for v in right.elts)
                parts.append(Compare(self.column(left), op, values))
            else:
                a, b = self.operand(left), self.operand(right)
                if isinstance(a, Literal) and isinstance(b, Literal):
                    raise self.refuse(node, "a comparison of two values (name a column)")
                if isinstance(a, Literal):  # 0.05 <= p  ->  p >= 0.05
                    a, b, op = b, a, _FLIPPED[op]
                parts.append(Compare(a, op, b))
            left = right
        return parts[0] if len(parts) == 1 else BoolOp("and", tuple(parts))

    def operand(self, node: ast.expr) -> Column | Literal:
        if isinstance(node, ast.Name):
            return self.column(node)
        return self.literal(node)

    def column(self, node: ast.Name) -> Column:
        return Column(self.names.get(node.id, node.id))

    def literal(self, node: ast.expr) -> Literal:
        sign = 1
        inner = node
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
            sign = -1 if isinstance(node.op, ast.USub) else 1
            inner = node.operand
            if not _is_number(inner):
                raise self.refuse(node, "a sign before something other than a number")
        if not isinstance(inner, ast.Constant):
            raise self.refuse(node, self.kind(node))
        value = inner.value
        if isinstance(value, bool | str):
            return Literal(value)
        if _is_number(inner):
            try:
                number = float(value)
            except OverflowError:
                raise self.refuse(node, "a number too large for a float") from None
            return Literal(sign * number)
        raise self.refuse(node, f"the value {_clip(repr(value), 40)}")

    @staticmethod
    def kind(node: ast.AST) -> str:
        if isinstance(node, ast.Call):
            return "a call"
        if isinstance(node, ast.Attribute):
            return "an attribute"
        if isinstance(node, ast.Subscript):
            return "a subscript"
        if isinstance(node, ast.BinOp):
            return f"arithmetic ({_ARITHMETIC.get(type(node.op), '?')})"
        if isinstance(node, ast.UnaryOp):
            return "arithmetic (~)" if isinstance(node.op, ast.Invert) else "a sign"
        if isinstance(node, ast.List | ast.Tuple | ast.Set):
            return "a list outside 'in [...]'"
        if isinstance(node, ast.JoinedStr):
            return "an f-string"
        if isinstance(node, ast.Lambda):
            return "a lambda"
        if isinstance(node, ast.NamedExpr):
            return "an assignment (:=)"
        return f"a {type(node).__name__} expression"


def _is_number(node: ast.AST) -> bool:
    return (
        isinstance(node, ast.Constant)
        and isinstance(node.value, int | float)
        and not isinstance(node.value, bool)
    )


class _Evaluator:
    """The nodes' truth over a frame's columns (numbers as floats, text as strings)."""

    def __init__(self, text: str, df: pd.DataFrame):
        self.where = f"--condition {_clip(text)!r}"
        self.df = df
        self.cache: dict[str, tuple[str, np.ndarray]] = {}

    def node(self, node: Node) -> np.ndarray:
        if isinstance(node, BoolOp):
            values = [self.node(p) for p in node.parts]
            join = np.logical_and if node.op == "and" else np.logical_or
            return join.reduce(values)
        if isinstance(node, Not):
            return ~self.node(node.part)
        if isinstance(node, Truth):
            kind, values = self.column(node.column.name)
            if kind == "bool":
                return values.copy()
            if kind == "text" and set(values) <= {"True", "False"}:
                return values == "True"
            raise ConditionError(
                f"{self.where}: column {node.column.name!r} is not True/False; compare it "
                f"(e.g. {show_name(node.column.name)} > 0)"
            )
        if node.op in ("in", "not in"):
            hits = np.zeros(len(self.df), dtype=bool)
            for value in node.right:
                hits |= self.compare(node.left, "==", value)
            return hits if node.op == "in" else ~hits
        return self.compare(node.left, node.op, node.right)

    def column(self, name: str) -> tuple[str, np.ndarray]:
        if name not in self.cache:
            if name not in self.df.columns:
                shown = ", ".join(map(show_name, map(str, self.df.columns[:12])))
                more = ", ..." if len(self.df.columns) > 12 else ""
                raise ConditionError(
                    f"{self.where}: no column {name!r} in the cases (columns: {shown}{more})"
                )
            series = self.df[name]
            if isinstance(series, pd.DataFrame):
                raise ConditionError(f"{self.where}: the cases hold two columns named {name!r}")
            self.cache[name] = _as_array(series)
        return self.cache[name]

    def compare(self, left: Column, op: str, right: Column | Literal) -> np.ndarray:
        kind, a = self.column(left.name)
        if isinstance(right, Column):
            other, b = self.column(right.name)
            what = f"column {right.name!r}"
        else:
            b = right.value
            other = "bool" if isinstance(b, bool) else "text" if isinstance(b, str) else "number"
            what = _show_value(b)
            if kind == "text" and other == "bool":  # a choice True/False read back as text
                b, other = str(b), "text"
        if kind != other:
            holds = f"holds {_KINDS[other]}" if isinstance(right, Column) else _VALUES[other]
            raise ConditionError(
                f"{self.where}: column {left.name!r} holds {_KINDS[kind]}, {what} {holds}"
            )
        if kind != "number" and op not in ("==", "!=", "in", "not in"):
            raise ConditionError(
                f"{self.where}: column {left.name!r} holds {_KINDS[kind]}: compare it with "
                "==, != or in [...], not with " + op
            )
        with np.errstate(invalid="ignore"):
            return np.asarray(COMPARE[op](a, b), dtype=bool)


_KINDS = {"number": "numbers", "text": "text", "bool": "True/False"}
_VALUES = {"number": "is a number", "text": "is text", "bool": "is True/False"}


def _as_array(series: pd.Series) -> tuple[str, np.ndarray]:
    if pd.api.types.is_bool_dtype(series):
        return "bool", series.to_numpy(dtype=bool)
    if pd.api.types.is_numeric_dtype(series) and not pd.api.types.is_complex_dtype(series):
        return "number", series.to_numpy(dtype=float)
    return "text", series.astype(object).map(str).to_numpy(dtype=object)  # missing: 'nan'

"""Safe parsing of expression strings from problem files into sympy.

Problem files may come from anyone, so their expressions are never handed to
``eval``, ``sympify`` or ``parse_expr`` (all of which execute Python). Instead
the text is parsed by :func:`ast.parse` — which only builds a syntax tree,
running nothing — and the tree is walked with a strict whitelist that builds
the sympy expression node by node:

* numbers (``int`` and ``float`` literals; no booleans, complex or strings);
* declared names (parameters, germs, coordinates, ``t`` where allowed);
* the constant ``pi``;
* binary ``+ - * / **``, unary ``+ -``, parentheses;
* calls of the functions in :data:`FUNCTIONS`, positional arguments only.

Anything else (calls of other names, attribute access, subscripts, lambdas,
comprehensions, strings, comparisons, boolean operators, conditional
expressions, keyword arguments, ...) raises
:class:`~mbuq.errors.UnsafeExpressionError`. Unknown names raise
:class:`~mbuq.errors.ProblemFileError`.

Units: numbers are SI (m, rad, s). A number may be followed by the unit
``deg`` (converted to radians, exactly ``value*pi/180``) or ``rad`` (no
change), as in ``"60 deg"`` or ``"30 deg + 0.1*sin(t)"``. Any other word
directly after a number is rejected as an unknown unit.
"""

from __future__ import annotations

import ast
import keyword
import math
import re
from collections.abc import Mapping

import sympy

from ..errors import ProblemFileError, UnsafeExpressionError

__all__ = ["FUNCTIONS", "CONSTANTS", "UNITS", "parse_expression", "parse_value", "RESERVED"]

#: Whitelisted functions: name -> (sympy function, number of arguments).
FUNCTIONS: dict[str, tuple[object, int]] = {
    "sin": (sympy.sin, 1),
    "cos": (sympy.cos, 1),
    "tan": (sympy.tan, 1),
    "asin": (sympy.asin, 1),
    "acos": (sympy.acos, 1),
    "atan": (sympy.atan, 1),
    "atan2": (sympy.atan2, 2),
    "sqrt": (sympy.sqrt, 1),
    "exp": (sympy.exp, 1),
    "log": (sympy.log, 1),
    "abs": (sympy.Abs, 1),
    "sinh": (sympy.sinh, 1),
    "cosh": (sympy.cosh, 1),
    "tanh": (sympy.tanh, 1),
}

#: Whitelisted constants.
CONSTANTS: dict[str, sympy.Expr] = {"pi": sympy.pi}

#: Units accepted after a number: name -> factor to SI, as text spliced into the source.
UNITS: dict[str, str] = {"deg": "*pi/180", "rad": ""}

#: Names a problem file may not declare (functions, constants, the time ``t``).
RESERVED = frozenset(FUNCTIONS) | frozenset(CONSTANTS) | {"t"}

# Longest accepted expression; a guard against pathological inputs, far above
# anything a mechanism needs.
MAX_LENGTH = 10_000

# Numeric constants beyond this magnitude (in decimal digits) are refused
# before sympy computes them: ``9**9**9`` would otherwise run for minutes.
_MAX_DIGITS = 300

# A number literal, not glued to a preceding name (so "x2 deg" is not "2 deg"),
# followed by a word: the word is a unit. Keywords are left alone so that
# "1 if x else 2" reaches the whitelist and is refused there. The number is
# matched whole (atomic group, possessive exponent): otherwise "1e-3" would
# backtrack to the number "1" followed by the "unit" "e".
_NUMBER_UNIT = re.compile(
    r"(?<![\w.])((?>\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?+)\s*([A-Za-z][A-Za-z0-9_]*)"
)

# Human names of refused syntax, for messages.
_CONSTRUCTS = {
    ast.Attribute: "attribute access",
    ast.Subscript: "subscript",
    ast.Lambda: "lambda",
    ast.IfExp: "conditional expression",
    ast.Compare: "comparison",
    ast.BoolOp: "boolean operator",
    ast.List: "list",
    ast.Tuple: "tuple",
    ast.Set: "set",
    ast.Dict: "dict",
    ast.ListComp: "comprehension",
    ast.SetComp: "comprehension",
    ast.DictComp: "comprehension",
    ast.GeneratorExp: "generator expression",
    ast.JoinedStr: "f-string",
    ast.NamedExpr: "assignment expression",
    ast.Starred: "starred expression",
    ast.Await: "await",
    ast.Yield: "yield",
    ast.YieldFrom: "yield",
    ast.Slice: "slice",
}

_BINARY = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}

_OPERATOR_NAMES = {
    ast.FloorDiv: "//",
    ast.Mod: "%",
    ast.MatMult: "@",
    ast.LShift: "<<",
    ast.RShift: ">>",
    ast.BitOr: "|",
    ast.BitXor: "^",
    ast.BitAnd: "&",
    ast.Invert: "~",
    ast.Not: "not",
}


def _where(where: str, text) -> str:
    return f"{where} = {text!r}" if where else repr(text)


def _apply_units(text: str, where: str) -> str:
    """Replace ``<number> deg`` / ``<number> rad`` by plain arithmetic; refuse other units."""

    def replace(match: re.Match) -> str:
        number, word = match.group(1), match.group(2)
        if keyword.iskeyword(word) or word in ("j", "J"):  # "1j" is Python's complex literal
            return match.group(0)
        if word not in UNITS:
            hint = " (write a product with '*')" if word in FUNCTIONS or word in CONSTANTS else ""
            raise ProblemFileError(
                f"{_where(where, text)}: unknown unit {word!r} after {number}; "
                f"accepted units are {sorted(UNITS)} (numbers are otherwise SI: m, rad, s){hint}"
            )
        return f"({number}{UNITS[word]})"

    return _NUMBER_UNIT.sub(replace, text)


def parse_expression(
    text: str,
    names: Mapping[str, sympy.Symbol],
    *,
    where: str = "",
    forbidden: Mapping[str, str] | None = None,
) -> sympy.Expr:
    """Parse ``text`` into a sympy expression, allowing only whitelisted syntax.

    Parameters
    ----------
    text : str
        The expression, e.g. ``"L1*cos(theta1) - L0"`` or ``"60 deg"``.
    names : mapping of str to sympy.Symbol
        The names the expression may use, with the symbols they stand for.
    where : str
        Location for error messages, e.g. ``"fourbar.toml: constraints.loop_x"``.
    forbidden : mapping of str to str, optional
        Names that exist but may not be used here, each with the reason given
        in the error (e.g. germs outside ``[parameters]``).

    Returns
    -------
    sympy.Expr
        A finite expression in the symbols of ``names``.

    Raises
    ------
    UnsafeExpressionError
        For any syntax outside the whitelist; the message names the construct.
    ProblemFileError
        For syntax errors, unknown names, unknown units, wrong argument counts
        or non-finite constants.
    """
    if not isinstance(text, str):
        raise ProblemFileError(f"{_where(where, text)}: expected an expression string")
    if len(text) > MAX_LENGTH:
        raise ProblemFileError(
            f"{where}: expression is {len(text)} characters long; at most {MAX_LENGTH} are accepted"
        )
    source = _apply_units(text, where)
    try:
        tree = ast.parse(source.strip(), mode="eval")
    except SyntaxError as exc:
        raise ProblemFileError(
            f"{_where(where, text)}: not a valid expression ({exc.msg})"
        ) from None
    except (ValueError, RecursionError, MemoryError) as exc:  # e.g. NUL bytes, deep nesting
        raise ProblemFileError(f"{_where(where, text)}: not a valid expression ({exc})") from None
    builder = _Builder(text, names, where, forbidden or {})
    try:
        expr = builder.build(tree.body)
    except RecursionError:
        raise ProblemFileError(f"{_where(where, text)}: expression nested too deeply") from None
    if expr.has(sympy.zoo, sympy.nan, sympy.oo, -sympy.oo):
        raise ProblemFileError(f"{_where(where, text)}: expression is not finite ({expr})")
    if expr.has(sympy.I):  # e.g. (-8)**(1/3): sympy's principal root is complex
        raise ProblemFileError(f"{_where(where, text)}: expression is not real ({expr})")
    return expr


def parse_value(value, names: Mapping[str, sympy.Symbol], *, where: str = "", forbidden=None):
    """Parse a TOML value that is a number or an expression string into sympy.

    Integers become ``sympy.Integer``, floats ``sympy.Float``, strings go
    through :func:`parse_expression`. Booleans, arrays, tables and dates are
    refused with a :class:`~mbuq.errors.ProblemFileError`.
    """
    if isinstance(value, bool):
        raise ProblemFileError(f"{_where(where, value)}: expected a number or an expression string")
    if isinstance(value, int):
        return sympy.Integer(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ProblemFileError(f"{_where(where, value)}: number must be finite")
        return sympy.Float(value)
    if isinstance(value, str):
        return parse_expression(value, names, where=where, forbidden=forbidden)
    raise ProblemFileError(
        f"{_where(where, value)}: expected a number or an expression string, "
        f"got a {type(value).__name__}"
    )


class _Builder:
    """Walks a syntax tree and builds sympy; refuses every node outside the whitelist."""

    def __init__(self, text, names, where, forbidden):
        self.text, self.names, self.where, self.forbidden = text, names, where, forbidden

    def _unsafe(self, what: str):
        return UnsafeExpressionError(
            f"{_where(self.where, self.text)}: {what} is not allowed in an expression; "
            "only numbers, declared names, pi, + - * / **, parentheses and the functions "
            f"{', '.join(FUNCTIONS)} are"
        )

    def _error(self, what: str):
        return ProblemFileError(f"{_where(self.where, self.text)}: {what}")

    def build(self, node):
        if isinstance(node, ast.Constant):
            return self._constant(node.value)
        if isinstance(node, ast.Name):
            return self._name(node.id)
        if isinstance(node, ast.BinOp):
            op = _BINARY.get(type(node.op))
            if op is None:
                raise self._unsafe(f"operator {_OPERATOR_NAMES.get(type(node.op), '?')!r}")
            left, right = self.build(node.left), self.build(node.right)
            if isinstance(node.op, ast.Pow):
                self._check_power(left, right)
            return op(left, right)
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                return -self.build(node.operand)
            if isinstance(node.op, ast.UAdd):
                return self.build(node.operand)
            raise self._unsafe(f"operator {_OPERATOR_NAMES.get(type(node.op), '?')!r}")
        if isinstance(node, ast.Call):
            return self._call(node)
        what = _CONSTRUCTS.get(type(node), f"syntax {type(node).__name__!r}")
        raise self._unsafe(what)

    def _constant(self, value):
        # bool is a subclass of int: test it first.
        if isinstance(value, bool):
            raise self._unsafe(f"boolean literal {value!r}")
        if isinstance(value, int):
            if abs(value) >= 10**_MAX_DIGITS:
                raise self._error(f"integer literal with more than {_MAX_DIGITS} digits")
            return sympy.Integer(value)
        if isinstance(value, float):
            if not math.isfinite(value):
                raise self._error(f"number {value!r} is not finite")
            return sympy.Float(value)
        if isinstance(value, str):
            raise self._unsafe(f"string literal {value!r}")
        if isinstance(value, bytes):
            raise self._unsafe(f"bytes literal {value!r}")
        if isinstance(value, complex):
            raise self._unsafe(f"complex literal {value!r}")
        raise self._unsafe(f"constant {value!r}")

    def _name(self, name: str):
        if name in self.names:
            return self.names[name]
        if name in CONSTANTS:
            return CONSTANTS[name]
        if name in self.forbidden:
            raise self._error(f"name {name!r} may not be used here: {self.forbidden[name]}")
        if name in FUNCTIONS:
            raise self._error(f"function {name!r} used without calling it")
        known = sorted(self.names)
        raise self._error(f"unknown symbol {name!r}; declared names usable here: {known}")

    def _call(self, node: ast.Call):
        if not isinstance(node.func, ast.Name):
            if isinstance(node.func, ast.Attribute):
                raise self._unsafe(f"call of attribute '.{node.func.attr}'")
            raise self._unsafe("call of a computed object")
        name = node.func.id
        if name not in FUNCTIONS:
            raise self._unsafe(f"call of {name!r}")
        if node.keywords:
            raise self._unsafe(f"keyword argument in call of {name!r}")
        func, arity = FUNCTIONS[name]
        for arg in node.args:
            if isinstance(arg, ast.Starred):
                raise self._unsafe(f"starred argument in call of {name!r}")
        if len(node.args) != arity:
            raise self._error(
                f"function {name!r} takes {arity} argument(s), got {len(node.args)}"
            )
        return func(*(self.build(arg) for arg in node.args))

    def _check_power(self, base, exponent):
        # Only a power of two numbers is evaluated eagerly by sympy; bound its size.
        if isinstance(base, sympy.Number) and isinstance(exponent, sympy.Number):
            if base < 0 and not exponent.is_integer:
                raise self._error(
                    f"negative number to a fractional power, {base}**{exponent}, is not real"
                )
            magnitude = abs(float(base)) if base != 0 else 1.0
            if magnitude > 0 and math.isfinite(magnitude):
                digits = abs(float(exponent)) * abs(math.log10(magnitude)) if magnitude != 1 else 0
                if digits > _MAX_DIGITS:
                    raise self._error(
                        f"constant power {base}**{exponent} has more than {_MAX_DIGITS} digits"
                    )

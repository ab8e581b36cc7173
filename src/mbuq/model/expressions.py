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
directly after a number is rejected as an unknown unit. ``deg`` binds to the
plain number literal right before it, so it is refused where that number is an
operand of ``*``, ``/`` or ``**`` (``"120/2 deg"`` would read 120/(2°)), after
a name or a parenthesis (``"L1 deg"``, ``"(120/2) deg"``), and before ``**``.

Refused input (each with a message naming the file, key and value; see
``docs/problem-files.md``, "Refused input"): ``#`` anywhere (Python would read
the rest as a comment), non-ASCII characters (Python's parser would NFKC-fold
``ｃｏｓ`` into ``cos``), powers whose numeric exponent exceeds
:data:`MAX_EXPONENT` in magnitude (unless the base is exactly 0, 1 or -1), and
constants (whole expressions or constant parts of one) that are not finite
real numbers in floating point (``acos(2)``, ``exp(1000)``, ``10**200*10**200``).

Non-smooth functions: :func:`differentiate` and :func:`jacobian`, used for every
derivative of a problem's expressions, differentiate ``abs(f)`` as ``sign(f)*f'``
for any real ``f`` and ``sign`` as 0, i.e. away from the kink (sympy alone would
leave Dirac deltas, and ``re``/``im`` terms where it cannot prove ``f`` real).
"""

from __future__ import annotations

import ast
import io
import keyword
import math
import re
import tokenize
import unicodedata
from collections.abc import Mapping

import numpy as np
import sympy

from ..errors import ProblemFileError, UnsafeExpressionError

__all__ = ["FUNCTIONS", "CONSTANTS", "UNITS", "parse_expression", "parse_value", "RESERVED",
           "MAX_EXPONENT", "differentiate", "jacobian", "drop_impulses", "constant_value",
           "numeric_value"]


class _Sign(sympy.sign):
    """sign(f) while differentiating: its derivative is 0 (true away from the kink f = 0,
    where sympy would put a Dirac delta that no kernel evaluates)."""

    def _eval_derivative(self, x):
        return sympy.S.Zero


class _Abs(sympy.Abs):
    """abs(f) while differentiating: d/dx abs(f) = sign(f) f' for any real f.

    sympy's ``Abs`` gives that only when it can prove f real (otherwise a formula in
    ``re``, ``im`` and unevaluated ``Derivative`` that no kernel evaluates). Every
    quantity of a problem file is real, so this is exact away from the kink.
    """

    def _eval_derivative(self, x):
        arg = self.args[0]
        return _Sign(arg) * sympy.diff(arg, x)


_SMOOTH = {sympy.Abs: _Abs, sympy.sign: _Sign}
_PLAIN = {_Abs: sympy.Abs, _Sign: sympy.sign}


def _swap(expr, table):
    if not isinstance(expr, sympy.Basic) or not expr.has(*table):
        return expr
    return expr.replace(lambda e: type(e) in table, lambda e: table[type(e)](*e.args))


def drop_impulses(expr):
    """``expr`` with Dirac deltas (derivatives of sympy's ``sign``) replaced by 0.

    Derivatives of non-smooth functions are used away from their kinks, where the
    impulse terms vanish. Applies elementwise to matrices.
    """
    if isinstance(expr, sympy.MatrixBase):
        return expr.applyfunc(drop_impulses)
    if isinstance(expr, sympy.Basic) and expr.has(sympy.DiracDelta):
        return expr.replace(sympy.DiracDelta, lambda *args: sympy.S.Zero)
    return expr


def differentiate(expr, symbol):
    """d expr / d symbol with the non-smooth functions differentiated away from their
    kinks: d abs(f) = sign(f) df for real f, d sign(f) = 0, no Dirac deltas. The result
    is in sympy's own ``Abs`` and ``sign``."""
    return _swap(drop_impulses(sympy.diff(_swap(expr, _SMOOTH), symbol)), _PLAIN)


def jacobian(f, symbols) -> sympy.Matrix:
    """The Jacobian of the column ``f`` in ``symbols``, differentiated as by
    :func:`differentiate`; shape ``(rows, len(symbols))`` even when empty."""
    symbols = list(symbols)
    if not f.rows or not symbols:
        return sympy.zeros(f.rows, len(symbols))
    smooth = f.applyfunc(lambda e: _swap(e, _SMOOTH))
    return drop_impulses(smooth.jacobian(symbols)).applyfunc(lambda e: _swap(e, _PLAIN))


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

#: Largest magnitude of a numeric exponent (a number or a constant expression) accepted
#: in a power whose base is not exactly 0, 1 or -1. sympy expands ``(2*L0)**(10**299)``
#: and ``sqrt(2)**(10**299)`` into exact integers of 10**299 digits (a hang); no mechanism
#: needs a power beyond 1000 (2**1000 already overflows a float).
MAX_EXPONENT = 1000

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


def _precheck(text: str, where: str) -> None:
    """Refuse what Python's parser would silently change: comments and non-ASCII text."""
    if "#" in text:
        raise ProblemFileError(
            f"{_where(where, text)}: '#' inside an expression would start a Python comment "
            "and silently cut the rest; a TOML comment belongs after the closing quote"
        )
    for ch in text:
        if ch.isascii():
            continue
        folded = unicodedata.normalize("NFKC", ch)
        name = unicodedata.name(ch, f"U+{ord(ch):04X}")
        if folded != ch and folded.isascii():
            reading = f"; Python's parser would silently read it as {folded!r}"
        else:
            reading = ""
        raise ProblemFileError(
            f"{_where(where, text)}: character {ch!r} ({name}) is not ASCII{reading}; "
            "expressions are written in ASCII (names, digits, operators)"
        )


def _unit_term(text: str, start: int) -> str:
    """The product/quotient/power term of ``text`` that ends at the number starting at
    ``start``: what the reader probably meant the unit to apply to."""
    depth, i = 0, start - 1
    while i >= 0:
        c = text[i]
        if c == ")":
            depth += 1
        elif c == "(":
            if depth == 0:
                break
            depth -= 1
        elif depth == 0 and c == ",":
            break
        elif depth == 0 and c in "+-":
            j = i - 1
            while j >= 0 and text[j].isspace():
                j -= 1
            exponent = (j >= 1 and text[j] in "eE" and text[j - 1].isdigit()
                        and (j < 2 or not (text[j - 2].isalpha() or text[j - 2] == "_")))
            if j >= 0 and (text[j].isalnum() or text[j] in "_.)") and not exponent:
                break  # a binary + or -: the term starts after it
        i -= 1
    return text[i + 1:start].strip()


def _unit_hint(term: str, number: str, word: str, names) -> str:
    """A spelling of ``term`` in unit ``word`` that the parser reads as meant."""
    full = f"{term}{number}"
    factor = UNITS[word]
    spelled = f"({full}){factor}" if not re.fullmatch(r"[A-Za-z_]\w*", full) else \
        f"{full}{factor}"
    try:
        value = parse_expression(full, names)
    except ProblemFileError:
        value = None
    if value is not None and value.is_Number and value.is_finite:
        shown = f"{float(value):.15g}"
        if value.is_Rational and value.q == 1 and abs(value.p) < 10**15:
            shown = str(value.p)
        return f"write {shown} {word}, or {spelled}"
    return f"write {spelled}"


def _apply_units(text: str, where: str, names=None) -> str:
    """Replace ``<number> deg`` / ``<number> rad`` by plain arithmetic; refuse other units
    and a unit that does not bind to a plain number (see the module docstring)."""
    names = names or {}

    def ambiguous(match, reason: str, hint: str = ""):
        number, word = match.group(1), match.group(2)
        term = _unit_term(text, match.start())
        return ProblemFileError(
            f"{_where(where, text)}: the unit in {(term + number + ' ' + word).strip()!r} is "
            f"ambiguous ({reason}); a unit applies only to the plain number right before "
            f"it, so {hint or _unit_hint(term, number, word, names)}"
        )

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
        if UNITS[word]:  # a unit with a factor (deg): where it binds changes the value
            before = text[:match.start()].rstrip()
            while before and before[-1] in "+-":  # signs commute with the factor
                before = before[:-1].rstrip()
            if before and before[-1] in "*/%@":
                op = "**" if before.endswith("**") else before[-1]
                raise ambiguous(match, f"the number is an operand of {op!r}")
            if text[match.end():].lstrip().startswith("**"):
                raise ambiguous(match, "the number with its unit is raised to a power",
                                f"put it in parentheses: ({number} {word})**...")
        return f"({number}{UNITS[word]})"

    source = _NUMBER_UNIT.sub(replace, text)
    _refuse_detached_units(text, source, where)
    return source


def _refuse_detached_units(text: str, source: str, where: str) -> None:
    """A unit word after a name or a parenthesis (``"L1 deg"``, ``"(120/2) deg"``) is
    a syntax error for Python; say what to write instead."""
    try:
        tokens = [tok for tok in tokenize.generate_tokens(io.StringIO(source).readline)
                  if tok.type in (tokenize.NAME, tokenize.NUMBER, tokenize.OP)]
    except (tokenize.TokenError, SyntaxError, IndentationError):
        return  # ast.parse reports it
    for previous, tok in zip(tokens, tokens[1:]):
        if tok.type != tokenize.NAME or tok.string not in UNITS:
            continue
        after_operand = (previous.type == tokenize.NAME and not keyword.iskeyword(previous.string)
                         or previous.type == tokenize.OP and previous.string in ")]")
        if after_operand:
            word = tok.string
            fix = (f"multiply explicitly, e.g. (expression){UNITS[word]}" if UNITS[word]
                   else f"drop it ({word} changes nothing)")
            raise ProblemFileError(
                f"{_where(where, text)}: unit {word!r} after {previous.string!r}: a unit applies "
                f"only to the plain number right before it (\"60 {word}\"); for a name or a "
                f"parenthesised expression {fix}"
            )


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
    _precheck(text, where)
    source = _apply_units(text, where, names)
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
    try:
        builder.check_constants(expr)
    except RecursionError:
        raise ProblemFileError(f"{_where(where, text)}: expression nested too deeply") from None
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
        velocities = [n for n in known if n.endswith("_dot")]
        if name.endswith("_dot") and velocities:
            raise self._error(f"unknown symbol {name!r}: {name[:-4]!r} is not a coordinate, so "
                              f"it has no velocity; velocities usable here: {velocities}; "
                              f"declared names usable here: {known}")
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
        # sympy evaluates a power of numbers eagerly, and expands a power of a product or
        # of a power with a numeric exponent ((2*L0)**n = 2**n * L0**n): bound both.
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
        trivial = isinstance(base, sympy.Number) and base in (0, 1, -1)
        if exponent.free_symbols or trivial:
            return
        size = abs(constant_value(exponent))
        if not size <= MAX_EXPONENT:  # also nan: an exponent that is not a finite number
            raise self._error(
                f"power {_operand(base)}**{_operand(exponent)}: the exponent's magnitude exceeds "
                f"{MAX_EXPONENT} (the limit unless the base is exactly 0, 1 or -1); such a "
                "power overflows or underflows floating point and is not computed"
            )

    def check_constants(self, expr) -> None:
        """Refuse constant parts of ``expr`` (all of it, or maximal constant
        subexpressions) that are not finite real numbers in floating point, where every
        kernel evaluates them: ``acos(2)``, ``exp(1000)``, ``10**200*10**200``."""
        constant: dict = {}

        def visit(e) -> bool:
            if e in constant:
                return constant[e]
            if e.is_Symbol:
                result = False
            elif not e.args:
                result = True
            else:
                flags = [visit(a) for a in e.args]
                result = all(flags)
                if not result:
                    for a, flag in zip(e.args, flags):
                        if flag:
                            check(a, whole=False)
            constant[e] = result
            return result

        def check(e, whole: bool) -> None:
            value = constant_value(e)
            if math.isfinite(value):
                return
            what = "not a finite real number" if math.isnan(value) else "infinite"
            if whole:
                raise self._error(f"the constant value is {what} in floating point "
                                  f"({_short(e)} = {value})")
            raise self._error(f"the constant {_short(e)} is {what} in floating point "
                              f"(= {value})")

        if visit(expr):
            check(expr, whole=True)


def _short(expr, limit: int = 60) -> str:
    text = sympy.sstr(expr, full_prec=False)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _operand(expr) -> str:
    """``expr`` as an operand of ``**`` in a message: parenthesised unless an atom."""
    if expr.is_Number and expr.is_finite and abs(expr) > 10**6:
        return f"({float(expr):.6g})"  # 1e+299, not three hundred digits
    text = _short(expr, 40)
    return text if expr.is_Atom and not (expr.is_Number and expr < 0) else f"({text})"


# Numeric evaluation in float64, as the kernels evaluate: sympy class -> numpy function.
_NUMPY_FUNCTIONS = {
    sympy.sin: np.sin, sympy.cos: np.cos, sympy.tan: np.tan,
    sympy.asin: np.arcsin, sympy.acos: np.arccos, sympy.atan: np.arctan,
    sympy.sinh: np.sinh, sympy.cosh: np.cosh, sympy.tanh: np.tanh,
    sympy.exp: np.exp, sympy.log: np.log, sympy.Abs: np.abs, sympy.sign: np.sign,
    sympy.atan2: np.arctan2,
    sympy.cot: lambda x: 1.0 / np.tan(x), sympy.sec: lambda x: 1.0 / np.cos(x),
    sympy.csc: lambda x: 1.0 / np.sin(x),
}


def numeric_value(expr, values: Mapping | None = None, memo: dict | None = None) -> float:
    """``expr`` evaluated in float64 (numpy semantics: overflow gives inf, a real
    function outside its domain nan), the symbols taken from ``values``.

    Never raises for a sympy expression: anything it cannot evaluate is nan. Shared
    subexpressions are evaluated once (``memo``), so the cost is linear in the number of
    distinct subexpressions.
    """
    values = values or {}
    memo = {} if memo is None else memo
    with np.errstate(all="ignore"):
        try:
            return float(_numeric(expr, values, memo))
        except (RecursionError, MemoryError):
            return math.nan


def constant_value(expr) -> float:
    """A constant expression in float64 (see :func:`numeric_value`); nan if not constant."""
    return numeric_value(expr) if not expr.free_symbols else math.nan


def _numeric(e, values, memo):
    if e in memo:
        return memo[e]
    if e.is_Symbol:
        result = np.float64(values[e]) if e in values else np.float64(math.nan)
    elif e.is_Number or e.is_NumberSymbol:
        try:
            result = np.float64(float(e))
        except OverflowError:  # an Integer beyond the float range
            result = np.float64(math.inf if e > 0 else -math.inf)
        except (TypeError, ValueError):
            result = np.float64(math.nan)
    else:
        args = [_numeric(a, values, memo) for a in e.args]
        if e.is_Add:
            result = np.float64(0.0)
            for a in args:
                result = result + a
        elif e.is_Mul:
            result = np.float64(1.0)
            for a in args:
                result = result * a
        elif e.is_Pow:
            result = np.power(args[0], args[1])
        else:
            function = next((_NUMPY_FUNCTIONS[c] for c in type(e).__mro__
                             if c in _NUMPY_FUNCTIONS), None)
            if function is None:
                result = np.float64(_evalf(e, values))
            else:
                try:
                    result = np.float64(function(*args))
                except (TypeError, ValueError, ArithmeticError):
                    result = np.float64(math.nan)
    memo[e] = result
    return result


def _evalf(e, values) -> float:
    """Fallback for a function outside the table: sympy's evaluation, nan if not real."""
    try:
        value = complex(e.evalf(17, subs=dict(values) or None))
    except (TypeError, ValueError, ArithmeticError, AttributeError):
        return math.nan
    return value.real if value.imag == 0 else math.nan

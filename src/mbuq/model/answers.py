"""What a designer asks of a propagation beyond mean and std: quantiles and exceedances.

Two option values are parsed here (:mod:`mbuq.model.options` declares the options):

- probability levels (``quantiles``): ``"0.01,0.5,0.99"`` or a sequence of numbers, each
  in the open interval (0, 1); sorted, duplicates dropped;
- thresholds (``exceed``): ``"theta3>1.2"``, ``"velocity.theta3<0.5"``, one string or a
  sequence of them. The quantity is named as in a result: its name (the first level,
  positions) or ``level.name``; ``>`` asks for P(quantity > value), ``<`` for
  P(quantity < value). The value is a number or a constant expression of the problem-file
  syntax, units included (``"theta3>70 deg"``, ``"theta2<pi/8"``), in SI units.

Whether the quantity exists is checked against the model or result
(:func:`mbuq.engine.quantiles.request_of`), which knows the names; here only the syntax.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from ..errors import ProblemFileError
from .expressions import constant_value, parse_expression

__all__ = ["Threshold", "parse_threshold", "parse_thresholds", "parse_probabilities",
           "probability_key"]

#: ``target OP value``: a target without spaces or comparison characters, one ``<``/``>``.
_SPEC = re.compile(r"\s*([^<>=!\s]+)\s*([<>])\s*([^<>=]+?)\s*")
_EXAMPLE = "expected QUANTITY>VALUE or QUANTITY<VALUE, e.g. 'theta3>1.2' or " \
           "'velocity.theta3<0.5'"


@dataclass(frozen=True)
class Threshold:
    """One exceedance question, ``target > value`` or ``target < value``.

    Attributes
    ----------
    spec : str
        The question as written, without spaces around the comparison
        (``"theta3>1.2"``): its key in results and JSON.
    target : str
        ``"name"`` or ``"level.name"``.
    above : bool
        True for ``>``, False for ``<``.
    value : float
        The threshold, SI units.
    """

    spec: str
    target: str
    above: bool
    value: float

    def exceeded(self, values):
        """Whether each of ``values`` passes the threshold (strictly)."""
        return np.greater(values, self.value) if self.above else np.less(values, self.value)


def _value(text: str, spec: str) -> float:
    try:
        value = float(text)
    except ValueError:
        try:
            value = constant_value(parse_expression(text, {}, where="exceed"))
        except ProblemFileError:
            value = math.nan
        if math.isnan(value):
            raise ValueError(f"{spec!r}: the value {text!r} is not a number or a constant "
                             "expression (e.g. 1.2, '70 deg', 'pi/8'); " + _EXAMPLE) from None
    if not math.isfinite(value):
        raise ValueError(f"{spec!r}: the value {text!r} is not finite; " + _EXAMPLE)
    return value


def parse_threshold(spec) -> Threshold:
    """One :class:`Threshold` from ``"NAME>VALUE"`` or ``"NAME<VALUE"``.

    Raises
    ------
    ValueError
        Naming ``spec`` and what was expected: no or two comparisons, ``=``, ``>=``,
        an empty name or a value that is not a number or a constant expression.
    """
    if not isinstance(spec, str):
        raise ValueError(f"{spec!r}: expected a string; " + _EXAMPLE)
    if "=" in spec:
        raise ValueError(f"{spec!r}: only > and < compare (the probability of equality of a "
                         "continuous quantity is 0); " + _EXAMPLE)
    match = _SPEC.fullmatch(spec)
    if match is None:
        raise ValueError(f"{spec!r}: " + _EXAMPLE)
    target, op, text = match.groups()
    value = _value(text, spec)
    return Threshold(f"{target}{op}{text}", target, op == ">", value)


def parse_thresholds(value) -> tuple:
    """A tuple of :class:`Threshold` from one spec or a sequence of specs; a spec given
    twice is asked once."""
    specs = [value] if isinstance(value, (str, Threshold)) else value
    try:
        specs = list(specs)
    except TypeError:
        raise ValueError(f"{value!r}: expected a string or a list of strings; "
                         + _EXAMPLE) from None
    if not specs:
        raise ValueError("expected at least one threshold; " + _EXAMPLE)
    out: dict = {}
    for spec in specs:
        threshold = spec if isinstance(spec, Threshold) else parse_threshold(spec)
        out.setdefault(threshold.spec, threshold)
    return tuple(out.values())


def parse_probabilities(value) -> tuple:
    """Sorted distinct probability levels in (0, 1) from ``"0.01,0.5"``, a number, or a
    sequence of numbers.

    Raises
    ------
    ValueError
        Naming the entry that is not a number strictly between 0 and 1.
    """
    if isinstance(value, str):
        items = [item.strip() for item in value.split(",")]
    elif isinstance(value, (int, float, np.number)) and not isinstance(value, (bool, np.bool_)):
        items = [value]
    else:
        try:
            items = list(value)
        except TypeError:
            raise ValueError(f"{value!r}: expected probabilities such as 0.01,0.5,0.99") \
                from None
    if not items:
        raise ValueError("expected at least one probability, such as 0.01,0.5,0.99")
    levels = set()
    for item in items:
        try:
            if isinstance(item, (bool, np.bool_)):
                raise ValueError
            p = float(item)
        except (TypeError, ValueError):
            raise ValueError(f"{item!r} is not a probability; expected numbers in (0, 1) such "
                             "as 0.01,0.5,0.99") from None
        if not 0.0 < p < 1.0:
            raise ValueError(f"{item!r} is not in (0, 1): a quantile's probability level is "
                             "strictly between 0 and 1 (the minimum and maximum of an "
                             "expansion or a sample are not estimates of a quantile)")
        levels.add(p)
    return tuple(sorted(levels))


def probability_key(p: float) -> str:
    """The key of probability level ``p`` in results and JSON: the shortest text that
    reads back as the same float (``0.01`` → ``"0.01"``)."""
    return repr(float(p))

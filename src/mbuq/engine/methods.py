"""The method registry: every propagation method once, with the options it accepts.

A method is a function ``run(model, **options)`` of a :class:`~mbuq.engine.Model`.
Its options are names from :data:`mbuq.model.options.OPTIONS` (which checks
values and holds defaults); a model adds its own (:attr:`Model.options`, and for
an intrusive scheme :attr:`Model.intrusive`). :func:`resolve` turns what a
caller and a problem file's ``[analysis]`` gave into the checked keyword
arguments of one run, and refuses anything else.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import OptionError, ProblemFileError
from ..model.options import OPTIONS
from . import budget
from .intrusive import intrusive
from .model import model_class, model_for
from .monte_carlo import monte_carlo
from .nisp import nisp, regression
from .sparse import sparse

__all__ = ["Method", "METHODS", "DEFAULT_METHOD", "method_for", "methods_of", "option_names",
           "answer_options", "ANSWERS", "accepts", "resolve", "budget_of", "expected_seconds"]

DEFAULT_METHOD = "galerkin"
#: Options every method takes (see :func:`answer_options`).
ANSWERS = ("quantiles", "exceed")
_BASIS = ("order", "truncation", "q")


@dataclass(frozen=True)
class Method:
    """A propagation method: its name, function, options and kind.

    ``intrusive`` methods run a scheme of the model (:attr:`Model.intrusive`), so
    they apply only to models that implement one. ``defaults`` (pairs ``(option,
    value)``) replace an option's default of :data:`~mbuq.model.options.OPTIONS` for
    this method alone; ``None`` there means the method chooses the value from the problem
    (``sparse``'s design size).
    """

    name: str
    run: object
    options: tuple
    summary: str
    intrusive: bool = False
    defaults: tuple = ()

    @property
    def polynomial_chaos(self) -> bool:
        return "order" in self.options


METHODS = {m.name: m for m in (
    Method("galerkin", intrusive("galerkin"), _BASIS,
           "intrusive stochastic Galerkin", intrusive=True),
    Method("projected-newton", intrusive("projected-newton"), _BASIS,
           "the thesis's projected Newton scheme", intrusive=True),
    Method("nisp", nisp, _BASIS + ("quadrature", "nodes", "level", "backend"),
           "non-intrusive spectral projection (quadrature)"),
    Method("regression", regression, _BASIS + ("oversampling", "seed"),
           "least-squares polynomial chaos on random points"),
    Method("sparse", sparse, ("order", "samples", "seed", "design", "selector"),
           "sparse adaptive least-squares polynomial chaos (LARS/OMP, leave-one-out)",
           defaults=(("samples", None),)),
    Method("monte-carlo", monte_carlo,
           ("samples", "seed", "grid", "drop_failed", "chunk", "workers", "progress",
            "backend", "executor", "block"),
           "Monte Carlo sampling"),
)}


def method_for(name: str | None, model_class, analysis: dict) -> Method:
    """The method ``name`` (default: the file's ``[analysis] method``, else galerkin),
    checked against what ``model_class`` implements."""
    name = name or analysis.get("method") or DEFAULT_METHOD
    method = METHODS.get(name)
    valid = methods_of(model_class)
    if method is None or name not in valid:
        kind = f" for {model_class.kind} problems" if method is not None else ""
        raise OptionError(f"unknown method {name!r}{kind}; expected one of {valid}")
    return method


def methods_of(model_class) -> list:
    """Names of the methods that apply to models of ``model_class``, sorted."""
    return sorted(name for name, m in METHODS.items()
                  if not m.intrusive or name in model_class.intrusive)


def option_names(method: Method, model_class) -> tuple:
    """Every option ``method`` accepts on models of ``model_class``."""
    scheme = model_class.intrusive.get(method.name, ()) if method.intrusive else ()
    return method.options + answer_options(method) + tuple(model_class.options) + tuple(scheme)


def answer_options(method: Method) -> tuple:
    """What every method answers beyond mean and std (:mod:`mbuq.engine.quantiles`):
    quantiles and exceedance probabilities, and for a PCE method the number of draws from
    its expansion they are computed from."""
    return ANSWERS + (("draws",) if method.polynomial_chaos else ())


def accepts(problem, method: str | None, option: str) -> bool:
    """Whether ``method`` (None: the file's, else the default) takes ``option`` on
    ``problem``."""
    cls = model_class(problem)
    return option in option_names(method_for(method, cls, problem.analysis), cls)


def resolve(method: Method, model_class, given: dict, analysis: dict, source: str) -> tuple:
    """``(method options, model options, scheme options)`` for one run, checked.

    A value given by the caller wins; else the file's ``[analysis]`` value; else
    the method's own default (:attr:`Method.defaults`), else the option's. ``None`` means
    not given.

    Raises
    ------
    OptionError
        An option the method does not know (named, with the valid ones listed), or
        a value the option refuses.
    ProblemFileError
        A value in the file's ``[analysis]`` that the option refuses.
    """
    names = option_names(method, model_class)
    unknown = sorted(set(given) - set(names))
    if unknown:
        listing = ", ".join(unknown)
        raise OptionError(f"unknown option{'s' if len(unknown) > 1 else ''} {listing} for "
                          f"method {method.name!r} on {model_class.kind} problems; valid "
                          f"options: {', '.join(sorted(names))}")
    values = {}
    defaults = dict(method.defaults)
    for name in names:
        option = OPTIONS[name]
        value = given.get(name)
        if value is not None:
            try:
                values[name] = option.check(value)
            except ValueError as exc:
                raise OptionError(f"option {name}={value!r} of method {method.name!r}: "
                                  f"{exc}") from None
        elif analysis.get(name) is not None:
            # The loader checked it already; a problem built in code may not have been.
            value = analysis[name]
            try:
                values[name] = option.check(value)
            except ValueError as exc:
                raise ProblemFileError(f"{source}: analysis.{name}: {exc}, got "
                                       f"{value!r}") from None
        else:
            values[name] = defaults.get(name, option.default)
    if values.get("truncation") == "hyperbolic" and values.get("q") is None:
        raise OptionError("truncation='hyperbolic' needs q (0 < q <= 1)")
    if values.get("q") is not None and values.get("truncation") != "hyperbolic":
        raise OptionError(f"q={values['q']} needs truncation='hyperbolic'")
    model_options = {n: values.pop(n) for n in model_class.options}
    scheme_options = {n: values.pop(n) for n in model_class.intrusive.get(method.name, ())
                      if method.intrusive}
    return values, model_options, scheme_options


def budget_of(problem, method: str | None = None, **options) -> budget.Estimate:
    """The :class:`~mbuq.engine.budget.Estimate` of ``propagate(problem, method,
    **options)``, checked as :func:`~mbuq.engine.propagate` checks it first, without
    running anything (a study checks every run it plans before the first).

    Raises
    ------
    OptionError
        As :func:`~mbuq.engine.propagate`, a :class:`~mbuq.engine.budget.BudgetError`
        included.
    """
    cls = model_class(problem)
    chosen = method_for(method, cls, problem.analysis)
    run_options, model_options, _ = resolve(chosen, cls, options, problem.analysis,
                                            problem.source)
    return budget.check(chosen, model_for(problem, **model_options), run_options,
                        given={k for k, v in options.items() if v is not None})


def expected_seconds(problem, estimates) -> float:
    """Seconds that runs of ``estimates`` (from :func:`budget_of`) on ``problem`` are
    expected to take together: their linear algebra at
    :data:`~mbuq.engine.budget.FLOPS` and their solves at the cost of the model's own
    batched solve, measured on pilot chunks when they are many (an upper estimate for
    Monte Carlo with compiled kernels, which are several times faster)."""
    flops = sum(e.flops for e in estimates)
    points = sum(e.points for e in estimates)
    seconds = flops / budget.FLOPS
    if points > budget.PILOT_FROM:
        model = model_for(problem)
        model.prepare()
        seconds += budget.pce_seconds(budget.Estimate("", points=points), model)
    return seconds

"""``propagate``: one entry point for every problem kind and method."""

from __future__ import annotations

import time

from ..errors import OptionError
from . import budget
from .methods import method_for, resolve
from .model import Model, model_class, model_for
from .quantiles import ANSWER_KEYS, answer_from_expansion, request_of
from .result import PropagationResult

__all__ = ["propagate", "prepare"]


def propagate(problem, method: str | None = None, **options) -> PropagationResult:
    """Propagate the uncertainty of a problem's random variables to its quantities.

    Parameters
    ----------
    problem : mbuq.model.Problem or mbuq.engine.Model
        From :func:`mbuq.load` (any problem kind: a kinematic chain, a
        computed-torque closed loop).
    method : str, optional
        ``"galerkin"`` (intrusive stochastic Galerkin, the default),
        ``"projected-newton"`` (the thesis's scheme; kinematic chains),
        ``"nisp"`` (quadrature projection), ``"regression"`` (least squares),
        ``"sparse"`` (least squares on selected terms) or ``"monte-carlo"``.
        Default: the problem file's ``[analysis] method``.
    **options
        The method's options (:data:`mbuq.engine.methods.METHODS`), the model's
        (e.g. ``controller_model`` of a closed loop) and those of its intrusive
        scheme (e.g. ``tol``); see ``docs/propagation.md``. Options not given take
        the file's ``[analysis]`` value, else their default. An option the method
        does not know is an error that lists the valid ones. Every method also takes
        ``quantiles`` (probability levels, e.g. ``[0.01, 0.5, 0.99]``) and ``exceed``
        (thresholds, e.g. ``["theta3>1.2"]``), and a PCE method ``draws`` (default
        10⁶), answered on each quantity (:mod:`mbuq.engine.quantiles`).

    Returns
    -------
    PropagationResult
        ``wall_time_s`` is the propagation alone; deriving the equations,
        generating kernels and one-time imports are in ``setup_time_s``.

    Raises
    ------
    OptionError
        An unknown method or option, or a refused value.
    mbuq.engine.budget.BudgetError
        A run that cannot fit in the memory available (the message gives the estimate),
        or a Monte Carlo run of more than 2**62 samples; raised before any work.

    Warns
    -----
    mbuq.engine.budget.LongRunWarning
        Before a run expected to take more than a day (it runs anyway).
    AssemblyError, SingularConfigurationError, ConvergenceError, NonPhysicalParameterError
        Where the model fails for values in the support of the random variables.

    Examples
    --------
    >>> import mbuq
    >>> problem = mbuq.loads('''
    ... [parameters]
    ... L1 = { distribution = "uniform", low = 1.8, high = 2.2 }
    ... L0 = 5.0
    ... L2 = 6.0
    ... L3 = 4.0
    ... [coordinates]
    ... theta1 = { driven = true, value = "60 deg" }
    ... theta2 = { guess = "20 deg" }
    ... theta3 = { guess = "65 deg" }
    ... [constraints]
    ... x = "L1*cos(theta1) + L2*cos(theta2) - L3*cos(theta3) - L0"
    ... y = "L1*sin(theta1) + L2*sin(theta2) - L3*sin(theta3)"
    ... ''')
    >>> result = mbuq.propagate(problem, "galerkin", order=4)
    >>> theta2 = result["position"]["theta2"]   # rad; the closed form integrated by
    >>> print(f"{theta2.mean:.6f} {theta2.std:.5f}")  # Gauss-Legendre: 0.320647, 0.026390
    0.320647 0.02639
    >>> mbuq.propagate(problem, "nisp", nodez=50)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    mbuq.errors.OptionError: unknown option nodez for method 'nisp' ...; valid options: ...
    """
    cls = type(problem) if isinstance(problem, Model) else model_class(problem)
    analysis = problem.analysis
    chosen = method_for(method, cls, analysis)
    run_options, model_options, scheme_options = resolve(chosen, cls, options, analysis,
                                                         problem.source)
    start = time.perf_counter()
    model = model_for(problem, **model_options)
    # A threshold naming no quantity is refused before anything runs.
    request = request_of(run_options, model)
    if options.get("draws") is not None and not request:
        # draws only sizes the sample that quantiles and exceedances are read from: alone
        # it would change nothing, which a strict option must not do silently.
        raise OptionError(f"option draws={options['draws']!r} of method {chosen.name!r}: "
                          "draws are taken only for quantiles or exceedances; give "
                          "quantiles=[...] or exceed=[...] too (mbuq run --quantiles, "
                          "--exceed), or leave draws out")
    # What cannot fit in memory is refused now, before deriving or solving anything.
    estimate = budget.check(chosen, model, run_options,
                            given={k for k, v in options.items() if v is not None})
    for key in ANSWER_KEYS:
        run_options.pop(key, None)
    model.prepare()
    if chosen.polynomial_chaos:  # Monte Carlo announces itself once its kernel is known
        budget.note_long_run(budget.pce_seconds(estimate, model), estimate.what)
    prepared = time.perf_counter() - start
    if chosen.polynomial_chaos:
        result = chosen.run(model, **run_options, **scheme_options)
        if request:
            answer_from_expansion(result, request)
    else:  # a sampling method answers from its own samples, as they stream
        result = chosen.run(model, **run_options, **scheme_options, answers=request)
    result.setup_time_s += prepared
    return result


def prepare(problem) -> None:
    """Derive ``problem``'s equations and generate its kernels now (they are cached on the
    problem), e.g. before timing calls of :func:`propagate` by hand."""
    model_class(problem)(problem).prepare()

"""Every option of the propagation methods and models, declared once.

An option has a name, a default and a check that turns a given value into the
one used (or says what was expected). The engine's method registry and each
model name the options they accept from this table; the problem-file loader
accepts exactly these names (and ``method``) in ``[analysis]``, where they give
defaults; the command line takes its choices from here. So an option is spelled,
checked and documented in one place.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import BackendError, MissingDependencyError
from ..pce.multi_index import TRUNCATIONS
from .answers import parse_probabilities, parse_thresholds
from .dynamics import CONTROLLER_MODELS

__all__ = ["Option", "OPTIONS", "ANALYSIS_KEYS", "METHOD_NAMES", "KINDS", "METHOD_KINDS",
           "choose_backend", "analysis_keys", "methods_for", "TRUNCATIONS", "QUADRATURES",
           "BACKENDS", "CONTROLLER_MODELS", "MOTIONS", "DEFAULT_ORDER", "DEFAULT_SAMPLES",
           "DEFAULT_DRAWS", "DESIGNS", "SELECTORS"]

#: The propagation methods, by name (the engine's registry implements each).
METHOD_NAMES = ("galerkin", "projected-newton", "nisp", "regression", "sparse", "monte-carlo")
#: The problem kinds (``Problem.kind``), each propagated by one model of ``mbuq.models``.
KINDS = ("kinematic", "control", "robot")
#: Methods that apply to some kinds only (the models' intrusive schemes; tested to agree).
METHOD_KINDS = {"projected-newton": ("kinematic",)}
#: PCE order when neither the call nor the file gives one.
DEFAULT_ORDER = 3
#: Monte Carlo samples when neither the call nor the file gives a count.
DEFAULT_SAMPLES = 10_000
#: Draws from an expansion for its quantiles and exceedance probabilities.
DEFAULT_DRAWS = 10**6
QUADRATURES = ("tensor", "smolyak")
BACKENDS = ("auto", "numba", "numpy")
#: Experimental designs of the sparse method (germ space): Latin hypercube, scrambled
#: Sobol points, independent draws.
DESIGNS = ("lhs", "sobol", "random")
#: Basis selection of the sparse method: least angle regression, orthogonal matching pursuit.
SELECTORS = ("lars", "omp")
#: Where a closed loop's motion comes from: its closed form (plant setting only) or
#: integration (of each sample, or of the stochastic Galerkin state system).
MOTIONS = ("closed-form", "integrate")


def _integer(minimum: int):
    def check(value):
        # A whole number in exponent notation (TOML reads `samples = 1e6` as a float) is
        # the integer it names; 2.5 or 1e400 is not an integer.
        if isinstance(value, (float, np.floating)) and np.isfinite(value) \
                and float(value).is_integer():
            value = int(value)
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) \
                or value < minimum:
            raise ValueError("expected a non-negative integer" if minimum == 0
                             else f"expected an integer >= {minimum}")
        return int(value)

    return check


def _real(low: float, high: float = np.inf, closed_low: bool = False):
    def check(value):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
            raise ValueError("expected a number")
        value = float(value)
        inside = (value >= low if closed_low else value > low) and value <= high
        if not inside:
            bracket = "[" if closed_low else "("
            raise ValueError(f"expected a number in {bracket}{low:g}, {high:g}]")
        return value

    return check


def _choice(choices):
    def check(value):
        if value not in choices:
            raise ValueError(f"expected one of {list(choices)}")
        return value

    return check


def _flag(value):
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError("expected true or false")
    return bool(value)


def _optional_flag(value):
    return None if value is None else _flag(value)


def _executor(value):
    if isinstance(value, str):
        if value in ("local", "dask") or (value.startswith("dask://") and len(value) > 7):
            return value
        raise ValueError("expected 'local', 'dask' or 'dask://HOST:PORT'")
    return value  # a dask.distributed.Client


def _mapping(value):
    if not isinstance(value, dict):
        raise ValueError("expected a table of solve_ivp settings")
    return dict(value)


@dataclass(frozen=True)
class Option:
    """One option: ``check(value)`` returns the value used or raises ``ValueError``
    saying what was expected; ``None`` always means "not given" (the default)."""

    name: str
    default: object
    check: object
    doc: str
    in_file: bool = True
    #: The problem kinds whose model or scheme takes it (tested to agree with the models).
    kinds: tuple = KINDS

    def resolve(self, value):
        return self.default if value is None else self.check(value)


OPTIONS = {option.name: option for option in (
    # Polynomial chaos
    Option("order", DEFAULT_ORDER, _integer(0), "total order P of the expansion"),
    Option("truncation", "total", _choice(TRUNCATIONS),
           "multi-index set: total, tensor, hyperbolic (with q)"),
    Option("q", None, _real(0.0, 1.0), "q-norm of the hyperbolic truncation, 0 < q <= 1"),
    Option("quadrature", "tensor", _choice(QUADRATURES), "NISP grid: tensor or smolyak"),
    Option("nodes", None, _integer(1),
           "NISP tensor-grid nodes per variable (default 2P + 1)"),
    Option("level", None, _integer(0), "NISP Smolyak level (default P)"),
    Option("oversampling", 3.0, _real(1.0, closed_low=True),
           "regression design points per basis term"),
    Option("design", "lhs", _choice(DESIGNS),
           "sparse: experimental design, lhs (Latin hypercube), sobol or random"),
    Option("selector", "lars", _choice(SELECTORS),
           "sparse: basis selection, lars (least angle regression) or omp"),
    Option("tol", 1e-9, _real(0.0), "relative Newton tolerance of the intrusive schemes",
           kinds=("kinematic",)),
    Option("max_iter", 50, _integer(1), "Newton iteration budget per time step",
           kinds=("kinematic",)),
    # Sampling
    Option("seed", None, _integer(0),
           "seed of numpy's SeedSequence (default: fresh entropy, reported)"),
    Option("samples", DEFAULT_SAMPLES, _integer(1),
           "Monte Carlo samples (with grid: values per random variable); sparse: design "
           "points (default from the number of random variables)"),
    Option("grid", False, _flag, "Monte Carlo on all n^N combinations of n values per variable"),
    Option("drop_failed", False, _flag,
           "leave failed samples out of the statistics instead of stopping"),
    Option("backend", "auto", _choice(BACKENDS),
           "compiled kernels (Monte Carlo, nisp, galerkin, projected-newton): numba, numpy, "
           "or auto"),
    Option("block", None, _integer(1), "Monte Carlo samples per seeded block (default 2**18)"),
    Option("chunk", None, _integer(1), "Monte Carlo samples solved together (memory only)"),
    Option("workers", None, _integer(1), "threads in this process (default 1), or processes "
           "of a local Dask cluster (default: one per CPU)", in_file=False),
    Option("executor", None, _executor, "local, dask or dask://HOST:PORT", in_file=False),
    Option("progress", None, _optional_flag, "progress bar on stderr (default: on a terminal)",
           in_file=False),
    # What a designer asks of any method (mbuq.model.answers; not in [analysis]: a file's
    # defaults serve every run of a study, where they would multiply the cost)
    Option("quantiles", (), parse_probabilities,
           "probability levels in (0, 1) of the quantiles to report, e.g. 0.01,0.5,0.99",
           in_file=False),
    Option("exceed", (), parse_thresholds,
           "probabilities of exceedance per time, e.g. theta3>1.2 or velocity.theta3<0.5",
           in_file=False),
    Option("draws", DEFAULT_DRAWS, _integer(1),
           "draws from the expansion for quantiles and exceedances (PCE methods)",
           in_file=False),
    # Closed loops
    Option("controller_model", None, _choice(CONTROLLER_MODELS),
           "the controller's parameters: the plant's own, or their nominal values",
           kinds=("control",)),
    Option("motion", None, _choice(MOTIONS),
           "closed loop motion: closed-form (plant setting) or integrate", kinds=("control",)),
    Option("solver", None, _mapping, "solve_ivp settings (method, rtol, atol, ...)",
           kinds=("control",)),
)}

#: Keys a problem file's ``[analysis]`` table may hold (any kind).
ANALYSIS_KEYS = ("method",) + tuple(name for name, o in OPTIONS.items() if o.in_file)


def analysis_keys(kind: str) -> tuple:
    """The ``[analysis]`` keys of a problem of ``kind``."""
    return ("method",) + tuple(n for n, o in OPTIONS.items() if o.in_file and kind in o.kinds)


def methods_for(kind: str) -> tuple:
    """The method names that apply to a problem of ``kind``."""
    return tuple(m for m in METHOD_NAMES if kind in METHOD_KINDS.get(m, KINDS))


def choose_backend(backend: str, build) -> tuple:
    """What a ``backend`` option selects: ``(build(), "numba", None)``, or
    ``(None, "numpy", why)``: ``"numpy"`` never builds; ``"auto"`` falls back where numba
    is missing or the code cannot be generated, saying why; ``"numba"`` raises that
    (:class:`~mbuq.errors.MissingDependencyError`, :class:`~mbuq.errors.BackendError`)."""
    if backend == "numpy":
        return None, "numpy", None
    try:
        return build(), "numba", None
    except MissingDependencyError as exc:
        if backend == "numba":
            raise MissingDependencyError(f"backend='numba': {exc} (or use backend='numpy')") \
                from exc
        return None, "numpy", str(exc)
    except BackendError as exc:
        if backend == "numba":
            raise
        return None, "numpy", str(exc)

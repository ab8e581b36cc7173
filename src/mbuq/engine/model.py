"""The model protocol: what a problem kind gives the propagation engine.

Every method of :mod:`mbuq.engine` (Monte Carlo, NISP, regression, the intrusive
schemes) is written once against :class:`Model`. A problem kind — a kinematic
chain, a computed-torque closed loop, and any kind added later — is one subclass
of it in :mod:`mbuq.models`, registered with :func:`register_model` under the
``kind`` of its problems; :func:`model_class` finds it. The engine never imports
the adapters: they register themselves when :mod:`mbuq.models` is imported
(which ``import mbuq`` does).

Data layout
-----------
Random-variable values go in *variables first*: ``x`` has shape
``(n_random, B)`` (physical units), one row per random variable, one column per
sample. A solve returns :class:`Solution`, whose arrays put the *sample axis
last*: ``values[level]`` has shape ``(n_quantities, n_t, B)`` (``n_t = 1`` for a
single configuration), ``status`` has shape ``(n_t, B)``. Reductions over
samples (moments, projections) then read contiguous memory.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..errors import OptionError
from ..pce.inputs import InputLaw
from ..status import Status

__all__ = ["Model", "Solution", "register_model", "model_class", "model_for", "MODEL_KINDS"]


@dataclass(eq=False)
class Solution:
    """A batch of deterministic solves.

    Attributes
    ----------
    values : dict of str to ndarray or None
        ``{level: (n_quantities, n_t, B)}``, quantities in :attr:`Model.quantities`
        order; None when the solve only screened the samples (:meth:`Model.screen`).
    status : ndarray of int, shape (n_t, B)
        :class:`~mbuq.status.Status` code of every sample at every time.
    state : dict of str to ndarray
        Whatever else the model keeps of the solve (e.g. all joint coordinates, the
        starting iterate of an intrusive scheme), sample axis last; the engine only
        selects samples from it.
    """

    values: dict | None
    status: np.ndarray
    state: dict = field(default_factory=dict)

    @property
    def failed(self) -> np.ndarray:
        """Whether each sample failed at some time, shape ``(B,)``."""
        return np.any(self.status != Status.OK, axis=0)

    def keep(self, mask: np.ndarray) -> dict:
        """The level values of the samples where ``mask`` holds."""
        return {level: array[..., mask] for level, array in self.values.items()}


class Model:
    """One problem kind, as the propagation engine sees it (subclass and register).

    Attributes every model sets
    ---------------------------
    problem : object
        The problem definition it was made from (``name``, ``source``, ``analysis``).
    random_variables : tuple of str
        Names of the random variables, in the order of the rows of ``x``.
    distributions : tuple of mbuq.pce.Distribution
        Their marginal distributions (physical units); their joint law, with the
        problem's copulas, is :attr:`inputs`.
    levels : tuple of str
        The levels a result reports (``"position"``, ``"velocity"``, ...).
    quantities : tuple of str
        The quantities reported at every level.
    times : ndarray or None
        The output times (s), or None for a single configuration.

    Class attributes
    ----------------
    kind : str
        The ``problem.kind`` this model adapts.
    options : tuple of str
        Names of the model options (:data:`mbuq.model.options.OPTIONS`) that every
        method accepts: the keywords of the constructor (e.g. the controller model
        of a closed loop).
    intrusive : dict
        ``{method name: tuple of option names}``: the intrusive schemes this model
        implements (:meth:`galerkin_coefficients`), with their own options.
    """

    kind: str = ""
    options: tuple = ()
    intrusive: dict = {}

    def __init__(self, problem):
        self.problem = problem

    # -- identity ------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.problem.name

    @property
    def source(self) -> str:
        return self.problem.source

    @property
    def analysis(self) -> dict:
        """The problem file's ``[analysis]`` defaults."""
        return self.problem.analysis

    @cached_property
    def inputs(self) -> InputLaw:
        """The joint law of the random variables (:class:`~mbuq.pce.InputLaw`): the
        :attr:`distributions` as marginals, coupled by the problem's Gaussian copulas
        (``problem.correlation``) where it has any. The PCE methods build their basis on
        ``inputs.germs`` and map germ values to physical ones by ``inputs.transform``;
        Monte Carlo draws through the same map."""
        return InputLaw(self.random_variables, self.distributions,
                        getattr(self.problem, "correlation", ()))

    @property
    def n_times(self) -> int:
        return 1 if self.times is None else len(self.times)

    def batch_size(self) -> int:
        """Samples a batched :meth:`solve` handles best: Monte Carlo's default chunk."""
        return 2**14

    def settings(self) -> dict:
        """The model options in force, JSON-ready, for the result's ``extra``."""
        return {}

    # -- what every method needs ----------------------------------------------------
    def prepare(self) -> None:
        """Derive equations, generate kernels and import what the solves use, so that
        propagation timings exclude them (called before the clock starts)."""

    def solve(self, x: np.ndarray) -> Solution:
        """Deterministic solves at random-variable values ``x`` of shape ``(n_random, B)``."""
        raise NotImplementedError

    def check_support(self) -> None:
        """Refuse, before a polynomial chaos expansion, random variables whose support
        reaches where the model is undefined with a non-negligible probability (an
        unbounded mass that goes negative); by default nothing is refused. The spectral
        and intrusive methods call it before screening their nodes; Monte Carlo does not
        (its samples there fail one by one)."""

    def screen(self, x: np.ndarray) -> Solution:
        """Whether the model exists at ``x`` (statuses); by default a full :meth:`solve`.

        The intrusive methods call it at their quadrature nodes and at probes of the
        support before solving their Galerkin system; a model whose check is cheaper
        than a solve (a closed loop: the mass matrix along the desired motion)
        overrides it.
        """
        return self.solve(x)

    def describe(self, x: np.ndarray) -> list:
        """Per sample of ``x`` (``(n_random, B)``), ``name=value`` strings of the
        parameters a failure message names beyond the random variables (by default
        the problem's other parameters, when it has any)."""
        problem = self.problem
        if not hasattr(problem, "parameter_values"):
            return [[] for _ in range(np.shape(x)[1])]
        parameters = problem.parameter_values(np.asarray(x, dtype=float).T)
        random = set(self.random_variables)
        return [[f"{n}={v:.6g}" for n, v in zip(problem.parameter_names, row) if n not in random]
                for row in parameters]

    def __getstate__(self):
        # Cached properties (solvers holding generated functions) are rebuilt where the
        # model is unpickled (a Dask worker), not shipped.
        return {k: v for k, v in self.__dict__.items()
                if not isinstance(getattr(type(self), k, None), cached_property)}

    # -- optional -------------------------------------------------------------------
    def compiled_kernel(self):
        """A compiled Monte Carlo kernel (:mod:`mbuq.compiled`), or None (numpy path).

        Raises :class:`~mbuq.errors.MissingDependencyError` when the compiler is not
        installed, :class:`~mbuq.errors.BackendError` when the model could provide a
        kernel but this problem cannot be compiled.
        """
        return None

    def node_solver(self, backend: str, setup, required: bool = True) -> tuple:
        """``(function, backend name, note)``: the function the spectral methods solve
        their nodes, corners and probes with (:meth:`SpectralSetup.solve_nodes
        <mbuq.engine.spectral.SpectralSetup.solve_nodes>`) for the ``backend`` option
        (``"numpy"``, ``"numba"``, ``"auto"``) on ``setup``'s grid, prepared now (its
        compiled code loaded) before the timed run; None for the model's own
        :meth:`solve` and :meth:`screen`; the name of what it runs on; why ``"auto"`` (or,
        not ``required``, ``"numba"``) fell back to numpy. ``required`` is False for an
        intrusive scheme, whose ``backend`` also compiles the scheme itself. Default:
        numpy; ``"numba"`` required is refused (no compiled node solver for this kind)."""
        if backend == "numba" and required:
            raise OptionError(f"backend='numba': {self.kind} problems have no compiled solver "
                              "for quadrature nodes; use backend='numpy' or 'auto'")
        return None, "numpy", None

    def prepare_scheme(self, method: str, setup, options: dict) -> dict:
        """The options :meth:`galerkin_coefficients` takes, from the scheme's options
        (:attr:`intrusive`), with what they need prepared now for ``setup`` (a
        :class:`~mbuq.engine.spectral.SpectralSetup`): the compiled kernels of a
        ``backend`` option, whose compiling or loading the run's time excludes.
        Default: the options unchanged."""
        return dict(options)

    def galerkin_coefficients(self, method: str, setup, screened: Solution, **options):
        """Coefficients of an intrusive scheme ``method`` (a key of :attr:`intrusive`).

        Parameters
        ----------
        setup : mbuq.engine.spectral.SpectralSetup
            Basis, quadrature grid and projection operator.
        screened : Solution
            :meth:`screen` at the grid's nodes (the assembly check already passed).

        Returns
        -------
        (dict, dict)
            ``{level: (n_terms, n_t, n_quantities)}`` coefficients and JSON-ready
            information for the result's ``extra``.
        """
        raise NotImplementedError


#: ``{problem kind: Model subclass}``, filled by :func:`register_model`.
MODEL_KINDS: dict = {}


def register_model(cls):
    """Class decorator: make ``cls`` the model of problems of kind ``cls.kind``."""
    if not cls.kind:
        raise TypeError(f"{cls.__name__} has no kind")
    MODEL_KINDS[cls.kind] = cls
    return cls


def model_class(problem) -> type:
    """The :class:`Model` subclass for ``problem`` (by its ``kind``)."""
    kind = getattr(problem, "kind", None)
    cls = MODEL_KINDS.get(kind)
    if cls is None:
        raise TypeError(f"no model for problems of kind {kind!r}; known kinds: "
                        f"{sorted(MODEL_KINDS)}")
    return cls


def model_for(problem, **options) -> Model:
    """The model of ``problem`` with model ``options``; a :class:`Model` passes through
    (options left at ``None``: an existing model is already configured)."""
    if isinstance(problem, Model):
        given = sorted(name for name, value in options.items() if value is not None)
        if given:
            raise OptionError(f"options {given} configure a model; pass the problem, not a "
                              "model, to set them")
        return problem
    return model_class(problem)(problem, **options)

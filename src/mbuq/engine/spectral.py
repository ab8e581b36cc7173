"""What the polynomial chaos methods share: a model's basis and quadrature, the solves
at the nodes with the assembly check of the support, projection, and the conversion
of coefficient arrays into a :class:`~mbuq.engine.result.PropagationResult`."""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field
from itertools import product

import numpy as np

from ..errors import OptionError
from ..pce import Basis, Empirical, Normal, PolynomialChaos, polynomials
from ..pce import quadrature as quadrature_rules
from ..pce.projection import projection_operator
from ..pce.quadrature import (
    Grid,
    product_grid,
    product_grid_counts,
    smolyak_grid,
    tensor_grid,
)
from ..status import Status
from .failures import describe_failures, describe_regions, error_class, first_failures
from .model import Model, Solution
from .probes import Probes, sweep_regions
from .result import PropagationResult, QuantityResult

__all__ = ["SpectralSetup", "default_grid", "quadrature_grid", "basis_of"]

#: Problems with at most this many bounded random variables also probe the
#: corners of the parameter support for assembly (2^d extra deterministic solves).
MAX_CORNER_VARIABLES = 10
#: Bases of recent runs kept by :func:`basis_of` (least recently used dropped first), so
#: that what is derived from one — its grids, projection operators, the physical nodes,
#: corners and probes of the support — is built once per problem, not on every run: on
#: the four-bar at one configuration that was a quarter of a galerkin run (#15). A few:
#: a convergence study over the orders of one problem keeps each order's, and the grids
#: of a large problem hold megabytes.
MAX_CACHED_BASES = 8
_BASES: OrderedDict = OrderedDict()


def default_grid(basis: Basis) -> Grid:
    """The quadrature grid of the PCE methods' inner products on ``basis``.

    A tensor Gauss grid with ``2 p_j + 1`` nodes in variable ``j`` (``p_j``
    its highest degree), exact to degree ``4 p_j + 1`` (a measured input: at most its
    ``n_j`` distinct values, where the rule is the empirical measure itself); beyond
    :data:`~mbuq.pce.quadrature.MAX_TENSOR_NODES` nodes (many random variables), a
    Smolyak grid of level ``P + 1``, exact to total degree ``2P + 3`` — enough for
    integrands ``Φ Λ_l`` in which Φ is up to cubic in the expansions, at a node count
    that grows polynomially, not exponentially, with the number of variables.
    Built once per basis (arrays read-only).
    """
    return quadrature_grid(basis)


def quadrature_grid(basis: Basis, quadrature: str = "tensor", nodes=None, level=None) -> Grid:
    """The grid a user asked for by name: ``"tensor"`` with ``nodes`` per variable
    (``None``: :func:`default_grid`) or ``"smolyak"`` of ``level`` (default the order).
    Built once per basis (arrays read-only)."""
    key = _grid_key(basis, quadrature, nodes, level)
    _, kind, count, level_or_limit = key

    def build():
        if kind == "smolyak":
            grid = smolyak_grid(basis.distributions, level_or_limit)
        elif count is None:
            grid = product_grid(basis, basis.order + 1)
        else:
            grid = tensor_grid(basis.distributions, count)
        _read_only(grid.nodes, grid.weights)
        return grid

    return basis.derived(key, build)


def _grid_key(basis: Basis, quadrature: str, nodes, level) -> tuple:
    """The key of the grid of :func:`quadrature_grid` on ``basis`` (what a
    :class:`SpectralSetup` derives from the grid is kept under it too)."""
    if quadrature == "smolyak":
        return ("spectral grid", "smolyak", None, basis.order if level is None else int(level))
    if nodes is None:
        # The default grid turns Smolyak beyond the tensor limit in force when it is built.
        return ("spectral grid", "tensor", None, quadrature_rules.MAX_TENSOR_NODES)
    return ("spectral grid", "tensor", int(nodes), None)


def basis_of(model: Model, order: int, truncation: str = "total", q=None, *,
             quadrature: str = "tensor", nodes=None, level=None) -> Basis:
    """The basis of ``model``'s random variables; refuses a model without any, and, before
    any solve, an order or grid that needs more distinct values than a measured input
    (``distribution = "data"``) has. ``quadrature``, ``nodes``, ``level``: the grid the
    method integrates on, as for :func:`quadrature_grid` (default: :func:`default_grid`)."""
    if not model.distributions:
        raise OptionError(f"problem {model.name!r} has no random variables: nothing to propagate")
    germs = tuple(model.inputs.germs)
    try:
        key = (tuple(_identity(d) for d in germs), order, truncation, q)
        basis = _BASES.pop(key, None)
    except TypeError:  # an unhashable option: no cache, Basis says what is wrong with it
        key = basis = None
    if basis is None:
        basis = Basis(list(germs), order, truncation=truncation, q=q)
    if key is not None:
        _BASES[key] = basis  # the most recently used last
        while len(_BASES) > MAX_CACHED_BASES:
            _BASES.popitem(last=False)
    _check_measured(model, basis, quadrature, nodes, level)
    return basis


def _identity(distribution):
    """What a cache key holds of a distribution: itself (equal by its parameters), but a
    data measure by identity: its equality ignores its source (named in messages) and
    the order of its samples (which its recurrence is computed in)."""
    return (id(distribution), distribution) if isinstance(distribution, Empirical) \
        else distribution


def _law_key(law) -> tuple:
    """Everything ``law.transform`` and the probes of the support depend on: the
    marginals and the Cholesky factors of the copulas (none: independent)."""
    return (tuple(_identity(d) for d in law.marginals),
            tuple((index.tobytes(), factor.tobytes()) for index, factor in law.groups))


def _read_only(*arrays):
    """``arrays`` made read-only: they are shared by every later run on the basis."""
    for a in arrays:
        if isinstance(a, np.ndarray):
            a.flags.writeable = False
    return arrays


def _check_measured(model: Model, basis: Basis, quadrature: str, nodes, level) -> None:
    """Refuse a basis or grid beyond a data measure: ``n`` distinct values have orthogonal
    polynomials up to degree ``n - 1`` and Gauss rules up to ``n`` nodes. The default tensor
    grid needs no more than the degree (its rule of a data variable stops at the ``n``
    points, where it is the measure itself: :func:`~mbuq.pce.quadrature.product_grid_counts`);
    ``nodes=m`` needs ``m``, a Smolyak grid of level ``L`` its ``L + 1``-node rules."""
    capped = [(j, polynomials.max_nodes(f)) for j, f in enumerate(basis.families)]
    capped = [(j, top) for j, top in capped if top is not None]
    if not capped:
        return
    # (nodes every data variable's rule needs, what needs them, why)
    if quadrature == "smolyak":
        lv = basis.order if level is None else int(level)
        grid = (lv + 1, f"a Smolyak grid of level {lv}", f"its Gauss rules of up to {lv + 1} "
                                                          "nodes")
    elif nodes is not None:
        grid = (int(nodes), f"nodes={int(nodes)}", f"{int(nodes)} Gauss nodes per variable")
    elif np.prod(product_grid_counts(basis.distributions, basis.max_degrees)
                 .astype(float)) > quadrature_rules.MAX_TENSOR_NODES:
        lv = basis.order + 1
        grid = (lv + 1, f"order {basis.order} with {basis.n_vars} random variables",
                f"its default grid, a Smolyak grid of level {lv}, has Gauss rules of up to "
                f"{lv + 1} nodes")
    else:
        grid = (0, "", "")
    for j, top in capped:
        family, degree = basis.families[j], int(basis.max_degrees[j])
        dist, name = basis.distributions[j], model.random_variables[j]
        source = f" ({dist.source})" if getattr(dist, "source", None) else ""
        need, what, why = max([(degree + 1, f"order {basis.order}",
                                f"polynomials of degree {degree}: n distinct values have "
                                "orthogonal polynomials up to degree n - 1"), grid])
        if need <= top:
            continue
        if top < family.points:  # a measure of many points: the terms mbuq computes
            raise OptionError(
                f"random variable {name}{source}: {what} needs {need} recurrence terms of "
                f"its data measure ({why}); mbuq computes {top} (degree {top - 1}, "
                f"{top}-node rules); use a lower order or fewer nodes")
        raise OptionError(
            f"random variable {name}{source} has {family.points} distinct measured values; "
            f"{what} needs at least {need} ({why}); give more data, or a lower order"
            + (" or a smaller grid" if need > degree + 1 else ""))


@dataclass(eq=False)
class SpectralSetup:
    """A model's basis, a quadrature (or design) grid and its projection operator.

    Attributes
    ----------
    model : Model
    basis : Basis
    grid : Grid
        Germ-space nodes and weights.
    design : ndarray, shape (n_nodes, n_terms)
        ``Λ_i`` at the nodes.
    projector : ndarray, shape (n_terms, n_nodes)
        ``P[i, k] = w_k Λ_i(ζ_k) / c_i²``: coefficients of a function from its
        node values, ``c = P @ f`` (for regression: the least-squares pseudo-inverse).
    points : ndarray, shape (n_random, n_nodes)
        The nodes in physical units, in the variables-first layout of :meth:`Model.solve`.
    """

    model: Model
    basis: Basis
    grid: Grid
    design: np.ndarray
    projector: np.ndarray
    points: np.ndarray
    #: The corners and probes of the support (:meth:`solve_nodes`), when already built.
    support: tuple | None = field(default=None, repr=False)

    @classmethod
    def build(cls, model: Model, basis: Basis, grid: Grid | None = None) -> SpectralSetup:
        """The setup on ``grid`` (default: :func:`default_grid`, see :meth:`on`)."""
        if grid is None:
            return cls.on(model, basis)
        design, projector = projection_operator(basis, grid)
        return cls(model, basis, grid, design, projector, model.inputs.physical(basis, grid.nodes))

    @classmethod
    def on(cls, model: Model, basis: Basis, quadrature: str = "tensor", nodes=None,
           level=None) -> SpectralSetup:
        """The setup on the grid of :func:`quadrature_grid`, with what depends only on the
        basis, the grid and the input law (design, projector, physical nodes, corners and
        probes of the support) built once per basis and law and shared, read-only."""
        grid = quadrature_grid(basis, quadrature, nodes, level)
        key = _grid_key(basis, quadrature, nodes, level)
        design, projector = basis.derived(
            ("spectral operator",) + key, lambda: _read_only(*projection_operator(basis, grid)))

        def support():  # everything below depends on the input law too: it is in the key
            points = model.inputs.physical(basis, grid.nodes)
            setup = cls(model, basis, grid, design, projector, points)
            corners, probes = setup._corners(), setup._probes()
            _read_only(points, corners, probes.points, probes.variable, probes.low,
                       probes.high, probes.bounded, probes.center)
            return points, corners, probes

        points, corners, probes = basis.derived(
            ("spectral support", _law_key(model.inputs)) + key, support)
        return cls(model, basis, grid, design, projector, points, (corners, probes))

    @property
    def n_nodes(self) -> int:
        return self.grid.n_nodes

    # -- solves at the nodes ------------------------------------------------------------
    def solve_nodes(self, screen: bool = False, solver=None) -> Solution:
        """The model solved (or screened) at the nodes, after checking the support.

        The check also covers the corners of the support of the bounded random
        variables and probes of the support itself (:mod:`mbuq.engine.probes`:
        per-variable sweeps and a space-filling set, statuses only), so a mechanism that
        cannot assemble near the edge of the support, or in a gap between the nodes, is
        reported even when every node assembles. A model whose :meth:`Model.screen` is
        its solve gets one call on everything; one with a cheaper screen is screened
        everywhere first and solved (``screen=False``) at the nodes and corners only.
        ``solver`` (:meth:`Model.node_solver`), when given, replaces the model's solve
        (and a screen that is its solve) there.

        Raises
        ------
        AssemblyError, SingularConfigurationError, ConvergenceError, NonPhysicalParameterError
            When the model fails at a node, a corner or a probe, naming the values (for
            a sweep: the intervals of the variable where it fails).
        """
        self.model.check_support()
        corners, probes = (self._corners(), self._probes()) if self.support is None \
            else self.support
        checked = [self.points] + ([] if corners is None else [corners])
        n_checked = sum(block.shape[1] for block in checked)
        points = np.hstack(checked + [probes.points])
        model = self.model
        if screen or type(model).screen is Model.screen:
            # One call on nodes, corners and probes together (a model without a screen of
            # its own screens by solving).
            solution = (solver or (model.screen if screen else model.solve))(points)
            status = solution.status
        else:
            # A model with a screen of its own (a closed loop: the mass matrix along the
            # motion) screens everything first, so that a refusal costs no solve, then
            # solves the nodes and corners only.
            status = model.screen(points).status
            if np.all(status == Status.OK):
                solution = model.solve(points[:, :n_checked])
                status = np.hstack([solution.status, status[:, n_checked:]])
        failed = np.flatnonzero(np.any(status != Status.OK, axis=0))
        if failed.size:
            self._refuse(points, status, failed, n_checked - self.n_nodes, probes)
        if solution.status.shape[1] == self.n_nodes:
            return solution
        return _take(solution, self.n_nodes)

    def _probes(self) -> Probes:
        """The probes of the support, in physical values of each variable's marginal: with
        copulas, the nodes' reach in each marginal's own germ bounds an unbounded one (a
        Gaussian copula's support is the product of its marginals' supports)."""
        law = self.model.inputs
        if law.independent:
            return Probes.of(self.basis.distributions, self.grid.nodes)
        reach = np.column_stack([d.to_germ(row) for d, row in zip(law.marginals, self.points)])
        return Probes.of(law.marginals, reach)

    def _corners(self):
        """Corners ``(n_random, 2^d)`` of the support of the bounded random variables."""
        dists = self.model.inputs.marginals
        bounds = []
        for d in dists:
            low, high = d.support
            bounds.append([v for v in (low, high) if np.isfinite(v)] or [d.mean])
        if sum(len(b) > 1 for b in bounds) == 0 or len(dists) > MAX_CORNER_VARIABLES:
            return None
        return np.array(list(product(*bounds)), dtype=float).T

    def _refuse(self, points, status, failed, n_corners, probes):
        """Raise the error of where the model fails: counts per kind of point (nodes,
        corners, sweeps, space-filling set), the bisected intervals of the failing sweeps,
        then the other failing points; its class is that of the first failure listed."""
        model = self.model
        points_name = "design points" if self.grid.kind == "random" else "quadrature nodes"
        n_nodes = self.n_nodes
        start = n_nodes + n_corners  # the first probe column
        sweep = probes.variable >= 0
        counts = {"nodes": int(np.count_nonzero(failed < n_nodes)),
                  "corners": int(np.count_nonzero((failed >= n_nodes) & (failed < start)))}
        probe_failed = np.zeros(probes.n_probes, dtype=bool)
        probe_failed[failed[failed >= start] - start] = True
        where = f"{counts['nodes']} of the {n_nodes} {points_name}" + (
            f" and {counts['corners']} of the {n_corners} corners of the support"
            if n_corners else "")
        if probes.n_probes:
            where += (f", {np.count_nonzero(probe_failed & sweep)} of the "
                      f"{probes.n_sweep} points of per-variable sweeps and "
                      f"{np.count_nonzero(probe_failed & ~sweep)} of the "
                      f"{probes.n_probes - probes.n_sweep} points of a space-filling set "
                      "of the support")
        probe_status = status[:, start:]
        regions = sweep_regions(
            probes, probe_failed, probe_status,
            lambda x: np.any(model.screen(x).status != Status.OK, axis=0))
        lines = [describe_regions(model, probes, regions, probe_status, points_name)] \
            if regions else []
        # Points not already covered by a sweep's interval: nodes, corners, space-filling
        # points (minus those on a swept axis inside a reported interval).
        covered = np.zeros(points.shape[1], dtype=bool)
        covered[start:] = sweep
        covered |= _inside(points, probes, regions)
        others = failed[~covered[failed]]
        if others.size:
            lines.append(describe_failures(model, points, status, others))
        # The error is that of the first failure listed: a sweep's interval, else a point.
        first = start + regions[0].sample if regions else others[0]
        _, codes = first_failures(status, np.array([first]))
        message = (
            f"problem {model.name!r}: the deterministic solve fails at {where}; a polynomial "
            "chaos expansion needs the model to work everywhere in the support of "
            f"{list(model.random_variables)}:\n" + "\n".join(lines))
        raise error_class(codes[0])(message)

    # -- projection -----------------------------------------------------------------------
    def project(self, node_values: np.ndarray) -> np.ndarray:
        """Coefficients ``(n_terms, ...)`` of node values ``(n_nodes, ...)``."""
        return np.tensordot(self.projector, node_values, axes=(1, 0))

    def at_nodes(self, coefficients: np.ndarray) -> np.ndarray:
        """Node values ``(n_nodes, ...)`` of coefficients ``(n_terms, ...)``."""
        return np.tensordot(self.design, coefficients, axes=(1, 0))

    def project_solution(self, solution: Solution) -> dict:
        """Coefficients ``{level: (n_terms, n_t, n_quantities)}`` of a node solution."""
        return {level: np.einsum("qtk,pk->ptq", values, self.projector, optimize=True)
                for level, values in solution.values.items()}

    def result(self, method: str, coefficients: dict, wall_time_s: float,
               estimate=None, **fields) -> PropagationResult:
        """A :class:`PropagationResult` from ``{level: (n_terms, n_t, n_quantities)}``.

        ``estimate`` (a :class:`~mbuq.engine.error_estimate.Estimate`, arrays
        ``(n_t, n_quantities)`` per level) becomes each quantity's ``error_estimate``
        and its ``info`` the result's ``extra["error_estimate"]``.
        """
        model = self.model
        names = model.random_variables
        timed = model.times is not None
        results = {}
        for level in model.levels:
            c = np.asarray(coefficients[level], dtype=float)
            if not timed:
                c = c[:, 0]
            expansion = PolynomialChaos(c, self.basis)
            mean, std = expansion.mean, expansion.std
            first, total = expansion.sobol_first(), expansion.sobol_total()
            results[level] = {
                name: QuantityResult(
                    mean=mean[..., j], std=std[..., j], coefficients=c[..., j],
                    sobol_first={v: first[i][..., j] for i, v in enumerate(names)},
                    sobol_total={v: total[i][..., j] for i, v in enumerate(names)},
                    error_estimate=None if estimate is None else
                    estimate.quantity(level, j, timed))
                for j, name in enumerate(model.quantities)}
        extra = {**model.settings(), **fields.pop("extra", {})}
        if estimate is not None:
            extra["error_estimate"] = dict(estimate.info)
        law = model.inputs
        if not law.independent:
            extra["correlation"] = law.to_dict()["copulas"]
            fields["warnings"] = tuple(fields.get("warnings", ())) + (
                f"the random variables {list(law.correlated)} are correlated: their Sobol "
                "indices are those of the independent germs of the Nataf map (in the order "
                "of the variables, each beyond the ones before it), not of the correlated "
                "variables themselves",)
            fields["warnings"] += _copula_warnings(law, estimate)
        return PropagationResult(
            problem=model.name, method=method, order=self.basis.order,
            terms=self.basis.n_terms, wall_time_s=wall_time_s, results=results,
            random_variables=tuple(names), time=model.times, basis=self.basis,
            extra=extra, **fields)


def _copula_warnings(law, estimate) -> tuple:
    """What a copula's non-normal marginals mean for a PCE result: they are nonlinear
    functions of their normal germs, so expansions in those germs converge more slowly
    than in their own Askey germs, which the ``tail`` estimate (decay of the expansion's
    energy) can miss; measured marginals are step functions of their germs."""
    coupled = [(name, d) for name, d in zip(law.names, law.marginals)
               if name in law.correlated and not isinstance(d, Normal)]
    out = []
    estimator = "" if estimate is None else str(estimate.info.get("estimator", ""))
    if coupled and "tail" in estimator.split("+"):
        out.append(f"the correlated inputs {[n for n, _ in coupled]} are not normal: they are "
                   "nonlinear functions of their normal germs (a uniform one odd, with no "
                   "even-degree terms), and the error estimate from the expansion's decay "
                   "('tail') can miss the slower convergence this causes; check the result "
                   "against nisp or a higher order")
    measured = [n for n, d in coupled if isinstance(d, Empirical)]
    if measured:
        out.append(f"the measured inputs {measured} are in a copula: they are step functions "
                   "of their normal germs, so expansions converge slowly (even their own "
                   "moments); keep measured inputs independent where you can")
    return tuple(out)


def _inside(points: np.ndarray, probes: Probes, regions: list) -> np.ndarray:
    """Which columns of ``points`` lie on a swept axis (the other variables at their
    means) inside one of the failing ``regions`` of that sweep."""
    inside = np.zeros(points.shape[1], dtype=bool)
    for region in regions:
        j = region.variable
        others = np.delete(np.arange(points.shape[0]), j)
        on_axis = np.all(np.isclose(points[others], probes.center[others, None], rtol=1e-12,
                                    atol=0.0), axis=0)
        inside |= on_axis & (points[j] >= region.low) & (points[j] <= region.high)
    return inside


def _take(solution: Solution, n: int) -> Solution:
    """The first ``n`` samples of a solution."""
    values = None if solution.values is None else \
        {level: array[..., :n] for level, array in solution.values.items()}
    state = {key: array[..., :n] for key, array in solution.state.items()}
    return Solution(values, solution.status[:, :n], state)

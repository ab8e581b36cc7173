"""Sparse adaptive polynomial chaos: least squares on an experimental design, the basis
selected by least angle regression (LARS) or orthogonal matching pursuit (OMP), its degree
and q-norm by leave-one-out cross-validation (Blatman & Sudret 2011, "hybrid LARS").

1. **Design.** ``samples`` points in germ space: a Latin hypercube (``design="lhs"``, the
   default), scrambled Sobol points (``"sobol"``) or independent draws (``"random"``),
   drawn with ``seed``; uniform points ``u`` become germ values through each germ's
   inverse CDF ``ζ_j = F_j⁻¹(u_j)``. :class:`~mbuq.engine.spectral.SpectralSetup` maps
   them to physical values, checks the support and solves the model there (one batched
   solve). Default size: :func:`default_samples`.
2. **Candidates.** For degree ``p = 1 .. order`` and q-norm ``q`` in :data:`Q_NORMS`, the
   hyperbolic set ``(Σ_j β_j^q)^(1/q) ≤ p``; a set equal to the previous one is not tried
   twice, and one whose candidate matrix (points × terms, 8 bytes each) would exceed
   :data:`MAX_CANDIDATE_BYTES` is skipped (``extra["sparse"]["candidates"]`` says so).
   Its columns are the orthonormal polynomials at the design points.
3. **Selection**, per quantity and candidate: the selector, run on the centred columns
   scaled to unit norm and the centred response, orders the terms; along that order,
   ordinary least squares on each active set with the constant (an incremental QR) gives
   the leave-one-out error in closed form, ``mean_i (r_i / (1 - h_i))²`` (PRESS, ``h`` the
   leverages), times Chapelle's correction ``T = N / (N - k) · (1 + tr((ΨᵀΨ)⁻¹))`` for
   ``k`` terms and ``N`` points, relative to the response's variance. The active set with
   the smallest corrected error is kept, of at most :func:`most_terms` (``N / 2``) terms;
   the path is computed for 32 steps (or twice the quantity's last set) and doubled while
   the minimum lies in its last 40 %. Over a motion the selection runs on the
   principal components of the quantity's centred time series (those carrying all but
   1e-14 of its variance, at most :data:`MAX_COMPONENTS`; Blatman & Sudret 2013), and the
   quantity's set is the union of theirs; its least-squares fit at every time step and
   the corrected error summed over time (relative to the variance summed over time)
   score the candidate.
4. **Degree and q-norm**: each quantity keeps the candidate of smallest score; degrees stop
   increasing for a quantity once its score failed to improve at two successive degrees,
   or reached :data:`LOO_FLOOR` (a fit exact to rounding; errors below it count as equal,
   so the smallest set wins).
5. **Result.** One basis for every quantity: the union of their selected multi-indices in
   graded order (:meth:`mbuq.pce.Basis.from_indices`); each quantity's coefficients are
   the least-squares fit of its own terms (zero on the others). Its error estimate is
   ``e = sqrt(T · PRESS / N)`` per time step, the leave-one-out estimate of the
   surrogate's L2 error ``‖f - f̂‖``, which bounds both ``|E f - E f̂|`` and
   ``|σ_f - σ_f̂|``: the mean's and the std's estimate are both ``e``
   (:mod:`mbuq.engine.error_estimate`, ``loo``).

scikit-learn provides the selectors (``lars_path``, ``orthogonal_mp``); it is an optional
dependency (``pip install 'mbuq[sparse]'``), imported on the first run.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..errors import MissingDependencyError, OptionError
from ..pce import Basis
from ..pce.multi_index import count_terms, multi_indices
from ..pce.polynomials import max_nodes
from ..pce.quadrature import Grid
from .error_estimate import Estimate
from .kinks import kink_warnings
from .spectral import SpectralSetup, basis_of

__all__ = ["sparse", "default_samples", "minimum_samples", "most_terms", "design_points",
           "Q_NORMS", "MAX_CANDIDATE_BYTES", "MAX_COMPONENTS", "LOO_FLOOR", "SAMPLES_CAP"]

#: The q-norms of the candidate sets at each degree, largest (total degree) first.
Q_NORMS = (1.0, 0.75, 0.5)
#: Largest candidate matrix (design points × terms, 8-byte floats) a candidate may need;
#: a constant, so that the terms tried do not depend on the machine.
MAX_CANDIDATE_BYTES = 2**27
#: Most principal components of a quantity's time series that select terms.
MAX_COMPONENTS = 10
#: Relative leave-one-out errors below this count as equal (a fit exact to rounding).
LOO_FLOOR = 1e-20
#: Most design points :func:`default_samples` chooses.
SAMPLES_CAP = 2000
#: Steps of the first selection path (doubled while its best step lies near its end).
_PATH_START = 32
#: Principal components kept: all but this fraction of the time series' variance.
_COMPONENT_TAIL = 1e-14


def default_samples(n_vars: int, design: str = "lhs") -> int:
    """Design points when neither the call nor the file gives ``samples``.

    ``max(3 (d + 1)(d + 2) / 2, 10 (d + 1))`` for ``d`` random variables — three points per
    term of the full order-2 basis, so that an order-2 expansion is resolved by least
    squares alone, and at least ten per term of order 1 — capped at :data:`SAMPLES_CAP`
    (beyond about 30 variables the full order-2 basis is no longer the aim: sparsity is).
    A Sobol design is rounded up to a power of two (its balance properties hold for those).
    """
    d = int(n_vars)
    n = min(SAMPLES_CAP, max(3 * math.comb(d + 2, 2), 10 * (d + 1)))
    if design == "sobol":
        n = 1 << (n - 1).bit_length()
    return n


def minimum_samples(n_vars: int) -> int:
    """Fewest design points accepted: two per term of order 1, ``2 (d + 1)``, so that the
    full order-1 set fits within :func:`most_terms`."""
    return 2 * (int(n_vars) + 1)


def most_terms(n_points: int) -> int:
    """Most terms (the constant included) a selected set may have: half the design points.

    Near interpolation the leave-one-out error of a set selected on the same points is
    biased low — on an 8-link arm like the tests' (459 points), OMP's corrected error
    falls by three orders of magnitude between ``0.95 N`` and ``N`` terms while the
    surrogate's true error grows — so the paths stop at ``N / 2``, where Chapelle's factor
    is already about 4.
    """
    return max(1, int(n_points) // 2)


def _selectors():
    """scikit-learn's selectors, or :class:`MissingDependencyError`; also imports
    ``scipy.stats.qmc`` (most of a second the first time), so that a first run's imports
    count as setup, not as propagation."""
    try:
        from sklearn.linear_model import lars_path, orthogonal_mp, orthogonal_mp_gram
        from threadpoolctl import threadpool_limits  # a dependency of scikit-learn
    except ImportError as exc:
        raise MissingDependencyError(
            "method 'sparse' needs scikit-learn for its basis selection (LARS, OMP): pip "
            "install 'mbuq[sparse]'") from exc
    from scipy.stats import qmc  # noqa: F401  (the designs' first import, timed as setup)

    return {"lars_path": lars_path, "omp": orthogonal_mp, "omp_gram": orthogonal_mp_gram,
            "limits": threadpool_limits}


def design_points(distributions, n: int, design: str, seed) -> np.ndarray:
    """``n`` germ points ``(n, d)`` of an experimental design.

    Parameters
    ----------
    distributions : sequence of mbuq.pce.Distribution
        The germs' distributions (a basis's).
    n : int
    design : {"lhs", "sobol", "random"}
        Latin hypercube (one point in each of ``n`` equal-probability slices of every
        variable), scrambled Sobol points (the first ``n`` of ``2^m ≥ n``), or independent
        draws (each germ's own sampler).
    seed : int
        Seed of the design's generator.

    Returns
    -------
    ndarray, shape (n, d)
        Germ values (dimensionless).
    """
    rng = np.random.default_rng(seed)
    d = len(distributions)
    if design == "random":
        return np.column_stack([dist.sample_germ(n, rng) for dist in distributions])
    from scipy.stats import qmc  # scipy.stats costs most of a second to import

    kind = qmc.LatinHypercube if design == "lhs" else qmc.Sobol
    try:
        engine = kind(d, scramble=True, rng=rng)
    except TypeError:  # scipy < 1.15 names the generator `seed`
        engine = kind(d, scramble=True, seed=rng)
    if design == "lhs":
        u = engine.random(n)
    else:
        u = engine.random_base2(max(0, (n - 1).bit_length()))[:n]
    # Keep away from 0 and 1, where an unbounded germ's inverse CDF is infinite.
    u = np.clip(u, 2.0**-53, 1.0 - 2.0**-53)
    return np.column_stack([dist.germ.ppf(u[:, j]) for j, dist in enumerate(distributions)])


def _candidate_matrix(distributions, germ: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Orthonormal polynomials ``ψ_β(ζ_k)`` ``(N, n_terms)`` of the multi-indices (each
    product over the non-zero entries of its index only: :meth:`Basis.evaluate`)."""
    return Basis.from_indices(list(distributions), indices, normalized=True).evaluate(germ)


@dataclass(eq=False)
class _Candidate:
    """One candidate basis: its terms and the matrices the selectors work on."""

    degree: int
    q: float
    indices: np.ndarray                  # (P, d)
    matrix: np.ndarray                   # (N, P) orthonormal polynomials, column 0 = 1
    scaled: np.ndarray = field(init=False)   # (N, P - 1) centred, unit-norm columns
    gram: np.ndarray | None = field(init=False)

    def __post_init__(self):
        x = self.matrix[:, 1:]
        centred = x - x.mean(axis=0)
        norms = np.linalg.norm(centred, axis=0)
        ok = norms > 1e-12 * math.sqrt(x.shape[0])  # a column constant on the design
        self.scaled = np.where(ok, centred / np.where(ok, norms, 1.0), 0.0)
        # The selectors' correlations from the Gram matrix when it is the smaller object.
        n, p = self.scaled.shape
        self.gram = self.scaled.T @ self.scaled if p <= n else None


def _path(candidate: _Candidate, y: np.ndarray, selector: str, steps: int, tools) -> np.ndarray:
    """Columns of ``candidate.matrix`` (≥ 1) in the order the selector takes them, at most
    ``steps``."""
    yc = y - y.mean()
    correlation = float(np.max(np.abs(candidate.scaled.T @ yc), initial=0.0))
    if not correlation > 0:
        return np.zeros(0, dtype=int)
    # Both selectors stop at absolute tolerances of the correlations (LARS: max |Xᵀr| / N
    # below float32's eps; OMP: (xᵀr)² below float64's): scaled so that the largest
    # correlation starts at 1e8 N, they stop only when the residual's correlations fall
    # to rounding level relative to the response, whatever its units.
    yc = yc * (1e8 * yc.size / correlation)
    with warnings.catch_warnings():
        # Both stop early, with a warning, once the residual vanishes or the columns left
        # are dependent on the active ones: the shorter path is the answer.
        warnings.simplefilter("ignore")
        if selector == "lars":
            _, active, _ = tools["lars_path"](
                candidate.scaled, yc, Gram=candidate.gram, method="lar", max_iter=steps,
                return_path=False)
            return np.asarray(active, dtype=int) + 1
        if candidate.gram is not None:
            path = tools["omp_gram"](candidate.gram, candidate.scaled.T @ yc,
                                     n_nonzero_coefs=steps, return_path=True)
        else:
            path = tools["omp"](candidate.scaled, yc, n_nonzero_coefs=steps, return_path=True)
    path = np.asarray(path).reshape(candidate.scaled.shape[1], -1)  # (features, steps)
    nonzero = path != 0
    entered = np.where(nonzero.any(axis=1), nonzero.argmax(axis=1), path.shape[1])
    chosen = np.flatnonzero(entered < path.shape[1])
    return chosen[np.argsort(entered[chosen], kind="stable")] + 1


def _corrected(residual, leverage, terms: int, trace: float) -> np.ndarray:
    """Chapelle-corrected leave-one-out mean squared error(s) of a least-squares fit."""
    n = leverage.shape[0]
    if terms >= n or np.any(leverage >= 1.0 - 1e-12):
        return np.full(residual.shape[1:], np.inf)
    loo = residual / (1.0 - leverage).reshape((n,) + (1,) * (residual.ndim - 1))
    return n / (n - terms) * (1.0 + trace) * np.mean(loo ** 2, axis=0)


def _loo_path(matrix: np.ndarray, order: np.ndarray, y: np.ndarray) -> tuple:
    """``(errors, kept)``: the corrected leave-one-out errors (absolute, mean squared) of
    least squares on the constant and ``order[:k]``, ``k = 0 .. len(order)``, and which of
    ``order`` added a column independent of the ones before (a dependent one is skipped).

    An incremental modified Gram-Schmidt QR (orthogonalised twice): each step updates the
    residual, the leverages ``h_i = Σ_j Q_ij²`` and ``tr((ΨᵀΨ)⁻¹) = ‖R⁻¹‖_F²`` in
    ``O(N k)``.
    """
    n = matrix.shape[0]
    steps = len(order)
    basis = np.empty((n, steps + 1), order="F")  # columns contiguous: fast products
    basis[:, 0] = 1.0 / math.sqrt(n)
    inverse = np.zeros((steps + 1, steps + 1))      # R⁻¹, upper triangular
    inverse[0, 0] = 1.0 / math.sqrt(n)
    trace = 1.0 / n
    leverage = np.full(n, 1.0 / n)
    residual = y - y.mean()
    errors = np.full(steps + 1, np.inf)
    kept = np.zeros(steps, dtype=bool)
    errors[0] = _corrected(residual, leverage, 1, trace)
    used = 1
    for step, column in enumerate(order):
        a = matrix[:, column]
        q = basis[:, :used]
        c = q.T @ a
        v = a - q @ c
        again = q.T @ v
        v -= q @ again
        c += again
        rho = float(np.linalg.norm(v))
        if rho <= 1e-10 * float(np.linalg.norm(a)):
            errors[step + 1] = errors[step]
            continue
        kept[step] = True
        v /= rho
        basis[:, used] = v
        new = -inverse[:used, :used] @ c / rho
        inverse[:used, used] = new
        inverse[used, used] = 1.0 / rho
        trace += float(new @ new) + 1.0 / rho ** 2
        used += 1
        leverage += v ** 2
        residual -= v * float(v @ residual)
        errors[step + 1] = _corrected(residual, leverage, used, trace)
    return errors, kept


def _fit(matrix: np.ndarray, values: np.ndarray) -> tuple:
    """``(coefficients (k, n_t), corrected LOO mean squared errors (n_t,), columns kept)``
    of least squares of ``values`` ``(N, n_t)`` on the columns of ``matrix`` ``(N, k)``
    (column 0 the constant); a column dependent on the earlier ones is dropped."""
    keep = np.arange(matrix.shape[1])
    while True:
        q, r = np.linalg.qr(matrix[:, keep])
        diagonal = np.abs(np.diag(r))
        weak = np.flatnonzero(diagonal <= 1e-10 * max(diagonal.max(initial=0.0), 1e-300))
        if not weak.size or keep.size == 1:
            break
        keep = np.delete(keep, weak[0])
    coefficients = np.linalg.solve(r, q.T @ values)
    residual = values - matrix[:, keep] @ coefficients
    inverse = np.linalg.inv(r)
    mse = _corrected(residual, np.sum(q ** 2, axis=1), keep.size, float(np.sum(inverse ** 2)))
    return coefficients, mse, keep


def _components(values: np.ndarray) -> list:
    """The responses that select terms for a quantity ``(N, n_t)``: itself for one time
    step, else the scores of the principal components of its centred time series."""
    centred = values - values.mean(axis=0)
    if values.shape[1] == 1:
        return [centred[:, 0]]
    u, s, _ = np.linalg.svd(centred, full_matrices=False)
    energy = s ** 2
    total = float(energy.sum())
    before = np.concatenate([[0.0], np.cumsum(energy)[:-1]])
    count = int(np.count_nonzero(before < (1.0 - _COMPONENT_TAIL) * total))
    return [u[:, c] * s[c] for c in range(min(max(count, 1), MAX_COMPONENTS))]


@dataclass(eq=False)
class _Quantity:
    """One quantity's responses and its best candidate so far."""

    values: np.ndarray                   # (N, n_t)
    components: list
    variance: np.ndarray                 # (n_t,)
    score: float = np.inf
    choice: tuple | None = None          # (degree, q, multi-indices (k, d))
    worse: int = 0
    done: bool = False
    hint: int = 0                        # size of the last set selected: the next path's start

    @property
    def constant(self) -> bool:
        return not self.components


def _quantity(values: np.ndarray) -> _Quantity:
    values = np.ascontiguousarray(values, dtype=float)
    variance = values.var(axis=0, ddof=1)
    # A deterministic quantity (its spread at rounding level) keeps the constant alone, and
    # so does one a level does not report (not finite: extra["omitted"] drops it).
    constant = bool(np.all(np.sqrt(variance) <= 1e-13 * np.abs(values.mean(axis=0)))) \
        or not np.all(np.isfinite(values))
    return _Quantity(values, [] if constant else _components(values), variance)


def _select(candidate: _Candidate, quantity: _Quantity, selector: str, tools) -> tuple:
    """``(score, multi-indices)`` of a quantity's best set on one candidate."""
    n, terms = candidate.matrix.shape
    most = max(0, min(terms, most_terms(n)) - 1)   # non-constant terms on a path
    chosen: list = []
    for y in quantity.components:
        order, kept, best = np.zeros(0, dtype=int), np.zeros(0, dtype=bool), 0
        # Twice the last set's size: most paths then need no second, longer run.
        steps = min(most, max(_PATH_START, 2 * quantity.hint))
        while steps:
            order = _path(candidate, y, selector, steps, tools)
            errors, kept = _loo_path(candidate.matrix, order, y)
            best = int(np.argmin(np.maximum(errors, LOO_FLOOR * float(y.var(ddof=1)))))
            if order.size < steps or steps >= most or best < 0.6 * steps:
                break
            steps = min(most, 2 * steps)
        for column in order[:best][kept[:best]]:
            if column not in chosen and len(chosen) < most:
                chosen.append(int(column))
    quantity.hint = max(quantity.hint, len(chosen))
    columns = np.array([0] + chosen, dtype=int)
    _, mse, keep = _fit(candidate.matrix[:, columns], quantity.values)
    score = float(np.sum(mse) / np.sum(quantity.variance))
    return score, candidate.indices[columns[keep]]


def _candidates(distributions, germ, order: int):
    """``(degree, q, count, build, note)`` of every candidate basis in the order tried;
    ``build()`` makes its :class:`_Candidate` (None for a skipped one), so a degree the
    quantities no longer need costs nothing."""
    n, d = germ.shape
    cap_terms = MAX_CANDIDATE_BYTES // (8 * n)
    # A measured input of m distinct values has orthogonal polynomials up to degree m - 1
    # only: its candidates stop there (the method chooses its degrees, so it need not
    # refuse an order the other methods would).
    limits = np.array([np.inf if max_nodes(dist.family) is None else max_nodes(dist.family) - 1
                       for dist in distributions])
    for degree in range(1, order + 1):
        previous = None
        for q in Q_NORMS:
            count = count_terms(d, degree, "hyperbolic", q, cap=cap_terms)
            if count == previous:
                continue  # the same set as at the larger q
            previous = count
            if count > cap_terms:
                yield degree, q, count, None, (
                    f"skipped: more than {cap_terms} terms would not fit the candidate "
                    f"matrix's {MAX_CANDIDATE_BYTES // 2**20} MiB at {n} points")
                continue

            def build(degree=degree, q=q):
                indices = multi_indices(d, degree, "hyperbolic", q)
                indices = indices[np.all(indices <= limits, axis=1)]
                return _Candidate(degree, q, indices,
                                  _candidate_matrix(distributions, germ, indices))

            yield degree, q, count, build, "fitted"


def _graded(indices: np.ndarray) -> np.ndarray:
    """Distinct multi-indices in the graded order of :mod:`mbuq.pce.multi_index`."""
    rows = np.unique(indices, axis=0)
    keys = [-rows[:, j] for j in range(rows.shape[1] - 1, -1, -1)] + [rows.sum(axis=1)]
    return rows[np.lexsort(keys)]


def sparse(model, *, order, samples, seed, design, selector):
    """Sparse adaptive polynomial chaos; see the module docstring.

    Parameters
    ----------
    model : mbuq.engine.Model
    order : int
        Highest total degree tried (``≥ 1``).
    samples : int or None
        Design points (None: :func:`default_samples`; at least :func:`minimum_samples`).
    seed : int or None
        Seed of the design; drawn (and reported) when None.
    design : {"lhs", "sobol", "random"}
    selector : {"lars", "omp"}

    Returns
    -------
    PropagationResult
        ``extra["sparse"]``: the design, selector and candidates tried, and per level and
        quantity the selected terms (labels), the degree and q-norm of the candidate they
        came from and the corrected leave-one-out error relative to the variance (per
        time step over a motion); each quantity's ``error_estimate`` is its absolute
        leave-one-out L2 error, for the mean and the std alike.

    Raises
    ------
    MissingDependencyError
        Without scikit-learn.
    OptionError
        ``order`` 0, or fewer design points than :func:`minimum_samples`.
    """
    started = time.perf_counter()
    tools = _selectors()
    imported = time.perf_counter() - started  # the first run's imports are setup
    start = time.perf_counter()
    if order < 1:
        raise OptionError("order=0: the sparse method selects terms of degree 1 up to the "
                          "order; give order >= 1")
    if seed is None:
        seed = int(np.random.SeedSequence().entropy)  # reported, so the run can be repeated
    base = basis_of(model, 1)
    distributions = base.distributions
    d = base.n_vars
    count = default_samples(d, design) if samples is None else int(samples)
    if count < minimum_samples(d):
        raise OptionError(
            f"samples={count} is too few for the sparse method on {d} random variable"
            f"{'s' if d != 1 else ''}: even order 1 needs at least {minimum_samples(d)} "
            f"design points (two per term of its {d + 1}; a selected set has at most one "
            f"term per two points); the default for {d} is {default_samples(d, design)}")
    germ = design_points(distributions, count, design, seed)
    grid = Grid(germ, np.full(count, 1.0 / count), "random")
    setup = SpectralSetup.build(model, base, grid)
    solution = setup.solve_nodes()
    quantities = {(level, j): _quantity(values[j].T)
                  for level, values in solution.values.items()
                  for j in range(values.shape[0])}
    with tools["limits"](1, user_api="blas"):
        # The selection is a long run of matrix-vector products on (N × terms) arrays,
        # where BLAS threads cost more in synchronisation than they gain (on a loaded
        # 2-core machine, up to 10× slower).
        tried = _select_all(quantities, distributions, germ, order, selector, tools)
    basis, chosen = _union(quantities, distributions)
    final = SpectralSetup.build(model, basis, grid)
    coefficients, estimate, report = _coefficients(model, final, quantities, chosen)
    wall = time.perf_counter() - start
    warnings_found = kink_warnings(model, final, solution)
    report = {"design": design, "selector": selector, "samples": count, "order": order,
              "q_norms": list(Q_NORMS), "candidates": tried, **report}
    result = final.result("sparse", coefficients, wall, estimate, samples=count, seed=seed,
                          nodes=count, extra={"sparse": report}, warnings=warnings_found)
    result.setup_time_s += imported
    return result


def _select_all(quantities: dict, distributions, germ, order: int, selector: str,
                tools) -> list:
    """Run every candidate on the quantities that still need it (steps 2-4 of the module
    docstring); returns the candidates' report."""
    tried = []
    degree_best: dict = {}
    current = None
    for degree, q, terms, build, note in _candidates(distributions, germ, order):
        if degree != current:
            _close_degree(quantities, degree_best)
            current, degree_best = degree, {}
            if all(v.done or v.constant for v in quantities.values()):
                break
        tried.append({"degree": degree, "q": q, "terms": int(terms), "status": note})
        if build is None:
            continue
        candidate = build()
        for key, quantity in quantities.items():
            if quantity.done or quantity.constant:
                continue
            score, indices = _select(candidate, quantity, selector, tools)
            score = max(score, LOO_FLOOR)
            if key not in degree_best or score < degree_best[key][0]:
                degree_best[key] = (score, (degree, q, indices))
        del candidate  # the next candidate's matrix may be as large
    _close_degree(quantities, degree_best)
    return tried


def _close_degree(quantities: dict, degree_best: dict) -> None:
    """Fold one degree's best candidates into each quantity's best, and stop the quantities
    that failed to improve at two successive degrees or fit exactly."""
    for key, (score, choice) in degree_best.items():
        quantity = quantities[key]
        if score < max(quantity.score, LOO_FLOOR):
            quantity.score, quantity.choice, quantity.worse = score, choice, 0
        else:
            quantity.worse += 1
        quantity.done = quantity.worse >= 2 or quantity.score <= LOO_FLOOR


def _union(quantities: dict, distributions) -> tuple:
    """``(basis, chosen)``: the basis on the union of every quantity's selected
    multi-indices (graded order), and each quantity's own multi-indices."""
    constant = np.zeros((1, len(distributions)), dtype=np.int64)
    chosen = {key: constant if v.choice is None else v.choice[2]
              for key, v in quantities.items()}
    union = _graded(np.vstack([constant] + list(chosen.values())))
    return Basis.from_indices(distributions, union), chosen


def _coefficients(model, setup, quantities: dict, chosen: dict) -> tuple:
    """Each quantity's least-squares coefficients on its own terms of ``setup.basis``
    (zero elsewhere), the leave-one-out estimate and the report of every quantity."""
    basis = setup.basis
    position = {tuple(row): i for i, row in enumerate(basis.multi_indices.tolist())}
    scale = np.sqrt(basis.norms)       # columns of unit norm: a well-conditioned fit
    labels = basis.labels(list(model.random_variables))
    timed = model.times is not None
    n_t = len(model.times) if timed else 1
    names = list(model.quantities)
    coefficients, errors = {}, {}
    report = {key: {level: {} for level in model.levels}
              for key in ("loo_error", "selected_terms", "degree", "q")}
    for level in model.levels:
        coefficients[level] = np.zeros((basis.n_terms, n_t, len(names)))
        errors[level] = np.zeros((n_t, len(names)))
    for (level, j), quantity in quantities.items():
        columns = np.array([position[tuple(row)] for row in chosen[(level, j)].tolist()])
        fitted, mse, keep = _fit(setup.design[:, columns] / scale[columns], quantity.values)
        columns = columns[keep]
        coefficients[level][columns, :, j] = fitted / scale[columns, None]
        errors[level][:, j] = np.sqrt(mse)
        with np.errstate(divide="ignore", invalid="ignore"):
            relative = np.where(quantity.variance > 0, mse / quantity.variance,
                                np.where(mse > 0, np.inf, 0.0))
        name, choice = names[j], quantity.choice
        report["loo_error"][level][name] = _json(relative if timed else relative[0])
        report["selected_terms"][level][name] = [labels[i] for i in columns]
        report["degree"][level][name] = None if choice is None else int(choice[0])
        report["q"][level][name] = None if choice is None else float(choice[1])
    estimate = Estimate({level: (e, e.copy()) for level, e in errors.items()},
                        {"estimator": "loo", "solves": 0, "time_s": 0.0})
    return coefficients, estimate, report


def _json(value):
    """A float or a list of floats, non-finite as None."""
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        return float(array) if np.isfinite(array) else None
    return [float(v) if np.isfinite(v) else None for v in array]

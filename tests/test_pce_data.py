"""Measured inputs (``distribution = "data"``): arbitrary polynomial chaos on the empirical
measure of the samples.

References, each independent of mbuq's code for data measures:
- classical families: numpy.polynomial's Legendre and probabilists' Hermite series and the
  closed-form recurrences (α_k = 0; β_k = k²/(4k² - 1), β_k = k), against the data family
  of stratified samples x_i = F^{-1}((i + 1/2)/N), whose empirical moments converge to the
  exact ones (midpoint rule: O(N^-2) for the uniform; for the normal, ~N^-1 up to logs);
- the discrete measure itself: plain sample averages (math.fsum) of x^k and of products of
  the polynomials;
- the four-bar: the closed form of tests/reference/fourbar.py averaged over the data
  points (the exact moments of the empirical measure); Monte Carlo within 4 standard errors.
"""

from __future__ import annotations

import doctest
import math
import pickle

import numpy as np
import pytest
from numpy.polynomial import hermite_e, legendre
from scipy import special

import mbuq
from conftest import EXAMPLES
from mbuq.cli import EXIT_USAGE, main
from mbuq.errors import DistributionError, OptionError, ProblemFileError
from mbuq.models.kinematic_chain import KinematicChain
from mbuq.pce import Basis, Empirical, distribution_from_dict, polynomials
from mbuq.pce import distributions as distributions_module
from mbuq.pce.quadrature import product_grid_counts, smolyak_grid, smolyak_size
from reference.fourbar import fourbar

FOURBAR_TEXT = (EXAMPLES / "fourbar_1d.toml").read_text()
UNIFORM_L1 = 'L1 = { distribution = "uniform", low = 1.8, high = 2.2 }'
#: Ten crank lengths (m) with six distinct values: order 5 spans every function on them.
LENGTHS = [1.82, 1.9, 1.9, 1.97, 2.04, 2.04, 2.04, 2.11, 2.19, 2.19]


def fourbar_with(l1_table: str) -> str:
    assert UNIFORM_L1 in FOURBAR_TEXT
    return FOURBAR_TEXT.replace(UNIFORM_L1, f"L1 = {l1_table}")


def inline(values) -> str:
    return '{ distribution = "data", samples = [' + ", ".join(map(repr, values)) + "] }"


# -- the empirical measure's polynomials against the classical ones ---------------------
def stratified(quantile, n: int) -> np.ndarray:
    return quantile((np.arange(n) + 0.5) / n)


def legendre_error(n: int, degree: int = 6) -> tuple[float, float]:
    """Largest differences (polynomials on [-1, 1]; recurrence β_k in x units) between the
    data family of n stratified uniform samples on [-1, 1] and Legendre."""
    d = Empirical(stratified(lambda u: 2.0 * u - 1.0, n))
    x = np.linspace(-1.0, 1.0, 41)
    ours = polynomials.evaluate(d.family, degree, d.to_germ(x))
    exact = np.array([math.sqrt(2 * k + 1) * legendre.legval(x, np.eye(degree + 1)[k])
                      for k in range(degree + 1)])
    alpha, beta = polynomials.recurrence(d.family, degree + 1)
    k = np.arange(1, degree + 1)
    # In x = loc + scale ξ units: α_x = loc + scale α, β_x = scale² β.
    recurrence = max(np.max(np.abs(d.loc + d.scale * alpha)),
                     np.max(np.abs(d.scale**2 * beta[1:] - k**2 / (4.0 * k**2 - 1.0))))
    return float(np.max(np.abs(ours - exact))), float(recurrence)


def hermite_error(n: int, degree: int) -> tuple[float, float]:
    """As :func:`legendre_error` for n stratified standard normal samples and Hermite
    (orthonormal He_k / sqrt(k!)) on [-3, 3]."""
    d = Empirical(stratified(special.ndtri, n))
    x = np.linspace(-3.0, 3.0, 41)
    ours = polynomials.evaluate(d.family, degree, d.to_germ(x))
    exact = np.array([hermite_e.hermeval(x, np.eye(degree + 1)[k]) / math.sqrt(math.factorial(k))
                      for k in range(degree + 1)])
    alpha, beta = polynomials.recurrence(d.family, degree + 1)
    k = np.arange(1, degree + 1)
    recurrence = max(np.max(np.abs(d.loc + d.scale * alpha)),
                     np.max(np.abs(d.scale**2 * beta[1:] - k)))
    return float(np.max(np.abs(ours - exact))), float(recurrence)


def test_apc_of_uniform_data_is_legendre_at_the_midpoint_rate():
    # The midpoint rule's moments err by c h² + O(h⁴), h = 2/N: ten times the samples,
    # errors a hundred times smaller, to within 10 %.
    coarse, fine = legendre_error(100), legendre_error(1000)
    for c, f in zip(coarse, fine):
        assert 90.0 < c / f < 110.0, (coarse, fine)
    # β_1 is the variance of the midpoints, exactly 1/3 - h²/12.
    for n in (100, 1000):
        d = Empirical(stratified(lambda u: 2.0 * u - 1.0, n))
        beta = polynomials.recurrence(d.family, 2)[1]
        assert math.isclose(d.scale**2 * beta[1], 1.0 / 3.0 - (2.0 / n) ** 2 / 12.0,
                            rel_tol=1e-13)


def test_apc_of_normal_data_is_hermite_as_the_moments_converge():
    # The stratified normal sample misses the tails beyond t = Φ^{-1}(1 - 1/2N), where
    # t² ≈ 2 ln N: its moment of degree 2m errs by about t^(2m) φ(t) / t ≈ (2 ln N)^m / 2N.
    # Degree 3 uses the moments up to degree 6: the error follows (2 ln N)³ / N.
    errors = {n: hermite_error(n, degree=3) for n in (1000, 10_000, 100_000)}
    for n, pair in errors.items():
        assert max(pair) < 0.25 * (2.0 * math.log(n)) ** 3 / n, errors
    for coarse, fine in zip(list(errors.values()), list(errors.values())[1:]):
        assert all(f < c / 3.0 for c, f in zip(coarse, fine)), errors


# -- exactness on the discrete measure itself -------------------------------------------
def skewed_data(n: int = 200, decimals: int = 2) -> np.ndarray:
    """Asymmetric data with repeated values (rounded lognormal draws)."""
    rng = np.random.default_rng(11)
    return np.round(np.exp(0.3 * rng.standard_normal(n)), decimals)


@pytest.mark.parametrize("data", [
    skewed_data(),
    # Many distinct values (the blocks of points are merged into their Gauss rules),
    # heavy-tailed, with isolated outliers (where a plain Stieltjes recurrence fails).
    np.concatenate([np.exp(np.random.default_rng(3).standard_normal(30_000)), [40.0, 90.0]]),
], ids=["200 rounded", "30002 with outliers"])
def test_gauss_rules_of_the_data_integrate_like_the_sample_average(data):
    d = Empirical(data)
    xi = d.to_germ(d.samples)
    average = [math.fsum(xi**k) / xi.size for k in range(32)]
    scale = [math.fsum(np.abs(xi) ** k) / xi.size for k in range(32)]
    for n in (1, 3, 6, 10, 16):
        nodes, weights = polynomials.gauss(d.family, n)
        assert math.isclose(weights.sum(), 1.0, rel_tol=1e-14)
        for k in range(2 * n):
            assert abs(weights @ nodes**k - average[k]) <= 1e-12 * scale[k], (n, k)


def test_the_largest_rule_is_the_measure_and_the_polynomials_are_orthonormal_on_it():
    data = skewed_data(decimals=1)
    d = Empirical(data)
    values, counts = np.unique(data, return_counts=True)
    n = values.size
    assert d.n_distinct == n and str(d.family) == f"data({n} points)"
    nodes, weights = polynomials.gauss(d.family, n)
    assert np.allclose(d.to_physical(nodes), values, rtol=0, atol=1e-12)
    assert np.allclose(weights, counts / data.size, rtol=1e-10, atol=0)
    # Every degree the measure has, up to n - 1: Σ_i p_a(x_i) p_b(x_i) / N = δ_ab.
    p = polynomials.evaluate(d.family, n - 1, d.to_germ(data))
    gram = p @ p.T / data.size
    assert np.max(np.abs(gram - np.eye(n))) < 1e-9
    # The classical standardisation of data polynomials is the orthonormal one.
    assert np.array_equal(polynomials.evaluate(d.family, 4, nodes, normalized=False),
                          polynomials.evaluate(d.family, 4, nodes, normalized=True))
    assert np.array_equal(Basis(d, 3).norms, np.ones(4))


def test_more_degrees_or_nodes_than_distinct_values_are_refused():
    d = Empirical([1.0, 2.0, 2.0, 3.0, 5.0])  # 4 distinct values
    assert polynomials.gauss(d.family, 4)[0].size == 4
    with pytest.raises(DistributionError, match="5-node Gauss rule: needs at least 5 distinct"):
        polynomials.gauss(d.family, 5)
    with pytest.raises(DistributionError, match="degree 4: needs at least 5 distinct"):
        polynomials.evaluate(d.family, 4, 0.0)
    assert polynomials.evaluate(d.family, 3, 0.0).shape == (4,)
    # Beyond the terms computed for a measure of many distinct values.
    many = Empirical(np.arange(100.0))
    assert many.n_distinct == 100 and polynomials.gauss(many.family, 64)[0].size == 64
    with pytest.raises(DistributionError, match="up to degree 63"):
        polynomials.gauss(many.family, 65)


# -- the distribution ------------------------------------------------------------------
def test_statistics_are_those_of_the_empirical_measure():
    data = skewed_data(57)
    d = Empirical(data, source="lengths.csv, column L1")
    mean = math.fsum(data) / data.size
    var = math.fsum((data - mean) ** 2) / data.size
    assert math.isclose(d.mean, mean, rel_tol=1e-15)
    assert math.isclose(d.var, var, rel_tol=1e-13)
    assert d.support == (data.min(), data.max())
    assert d.germ_mean == 0.0 and d.germ_var == 1.0
    low, high = d.germ_support
    assert math.isclose(low, (data.min() - mean) / math.sqrt(var), rel_tol=1e-13)
    assert math.isclose(high, (data.max() - mean) / math.sqrt(var), rel_tol=1e-13)
    xi = d.to_germ(data)
    assert abs(math.fsum(xi) / xi.size) < 1e-14
    assert math.isclose(math.fsum(xi**2) / xi.size, 1.0, rel_tol=1e-13)


def test_cdf_ppf_are_the_empirical_ones_and_pdf_a_smoothing():
    data = skewed_data(57)
    d = Empirical(data)
    ordered = np.sort(data)
    x = np.linspace(data.min() - 0.1, data.max() + 0.1, 101)
    assert np.array_equal(d.cdf(x), np.array([np.count_nonzero(data <= v) for v in x]) / 57)
    # Quantiles away from the steps of the CDF: the ceil(pN)-th smallest sample.
    p = (np.arange(57) + 0.5) / 57
    assert np.allclose(d.ppf(p), ordered[np.ceil(p * 57).astype(int) - 1], rtol=0, atol=1e-14)
    assert np.allclose(d.ppf(d.cdf(data)), data, rtol=0, atol=1e-14)  # measured values
    assert d.ppf(0.0) == pytest.approx(data.min()) and d.ppf(1.0) == pytest.approx(data.max())
    assert np.isnan(d.ppf(1.5))
    germ = d.germ
    assert np.allclose(germ.sf(d.to_germ(x)) + germ.cdf(d.to_germ(x)), 1.0)
    # The kernel density of stratified normal data is close to the normal density.
    normal = Empirical(stratified(special.ndtri, 4000))
    z = np.linspace(-3.0, 3.0, 61)
    assert np.max(np.abs(normal.germ.pdf(z) - np.exp(-z * z / 2) / math.sqrt(2 * math.pi))) \
        < 0.02
    grid = np.linspace(-8.0, 8.0, 4001)
    assert math.isclose(np.trapezoid(normal.pdf(grid), grid), 1.0, rel_tol=1e-6)


def test_sampling_resamples_the_data():
    data = skewed_data(200)
    d = Empirical(data)
    draws = d.sample(20_000, rng=5)
    assert np.all(np.isin(draws, data))
    values, counts = np.unique(data, return_counts=True)
    drawn = np.array([np.count_nonzero(draws == v) for v in values]) / draws.size
    weight = counts / data.size
    assert np.all(np.abs(drawn - weight) < 4.0 * np.sqrt(weight * (1 - weight) / draws.size))
    assert np.allclose(d.sample_germ(1000, rng=7), d.to_germ(d.sample(1000, rng=7)),
                       rtol=0, atol=1e-14)


def test_bad_samples_are_refused_with_what_is_wrong():
    cases = [([1.0, 1.0, 1.0], "1 distinct value"), ([2.0], "at least 2 distinct"),
             ([], "0 sample"), ([1.0, float("nan"), 2.0], "sample 1 is nan"),
             ([1.0, float("inf")], "must be finite"), (["a", "b"], "real numbers"),
             (["1.5", "2"], "real numbers"),
             ([[1.0, 2.0], [3.0, 4.0]], "1-D"), ([True, False], "1-D sequence of real")]
    for samples, message in cases:
        with pytest.raises(DistributionError, match=message):
            Empirical(samples, source="m.csv, column L1")
    with pytest.raises(DistributionError, match=r"data distribution \(m.csv, column L1\)"):
        Empirical([3.0, 3.0], source="m.csv, column L1")


def test_to_dict_round_trip_equality_hash_and_pickle():
    d = Empirical(skewed_data(30), source="lengths.csv, column L1")
    spec = d.to_dict()
    assert spec["distribution"] == "data" and spec["source"] == "lengths.csv, column L1"
    again = distribution_from_dict(spec)
    assert again == d and hash(again) == hash(d) and again.family == d.family
    shuffled = Empirical(np.random.default_rng(1).permutation(d.samples))
    assert shuffled == d and hash(shuffled) == hash(d)  # the same measure
    assert Empirical(d.samples[1:]) != d
    assert pickle.loads(pickle.dumps(d)) == d
    assert "30 values" in repr(d)


def test_the_docstring_example():
    failures, tried = doctest.testmod(distributions_module, verbose=False)[:2]
    assert failures == 0 and tried > 0


def test_grid_sizes_with_data_measures():
    asymmetric = Empirical(skewed_data())
    symmetric = Empirical(np.concatenate([np.arange(1.0, 9.0), -np.arange(1.0, 9.0)]))
    uniform = mbuq.Uniform(0.0, 1.0)
    for distributions in ([asymmetric] * 2, [symmetric] * 3, [asymmetric, uniform, symmetric]):
        for level in range(0, 5):
            nodes, built = smolyak_size(distributions, level)
            assert nodes == smolyak_grid(distributions, level).n_nodes, (level, distributions)
            assert built >= nodes
    # The default tensor grid's rule of a data variable stops at its distinct values.
    assert product_grid_counts([Empirical([1.0, 2.0, 4.0]), uniform], [4, 4]).tolist() == [3, 9]


# -- propagation through the four-bar ---------------------------------------------------
def exact_moments(lengths):
    """Mean and population std of every coordinate of the closed form over the data."""
    (t2, t3), (w2, w3), (a2, a3) = fourbar(np.asarray(lengths, dtype=float), 6.0)
    values = {"position": {"theta2": t2, "theta3": t3},
              "velocity": {"theta2": w2, "theta3": w3},
              "acceleration": {"theta2": a2, "theta3": a3}}
    return {level: {name: (float(np.mean(v)), float(np.std(v))) for name, v in group.items()}
            for level, group in values.items()}


def check_exact(result, exact, rtol):
    for level, group in exact.items():
        for name, (mean, std) in group.items():
            q = result[level][name]
            assert abs(float(q.mean) - mean) <= rtol * abs(mean), (level, name, q.mean, mean)
            assert abs(float(q.std) - std) <= rtol * std, (level, name, q.std, std)


@pytest.fixture(scope="module")
def data_fourbar():
    return mbuq.loads(fourbar_with(inline(LENGTHS)), source="<data four-bar>")


def test_nisp_and_galerkin_of_order_five_on_six_points_are_exact(data_fourbar):
    exact = exact_moments(LENGTHS)
    # Six distinct values: the degree-5 polynomials span every function on them, and the
    # 6-node rule is the measure, so both methods reproduce the plain data averages up to
    # rounding (the kinematic solves converge to ~1e-15 here).
    check_exact(mbuq.propagate(data_fourbar, "nisp", order=5, nodes=6), exact, 1e-11)
    galerkin = mbuq.propagate(data_fourbar, "galerkin", order=5)
    assert galerkin.extra["quadrature"] == "tensor" and galerkin.terms == 6
    assert galerkin.nodes == 6  # the default grid's rule stops at the six values
    check_exact(galerkin, exact, 1e-11)


def test_monte_carlo_resamples_the_data_and_agrees_with_the_exact_moments(data_fourbar):
    exact = exact_moments(LENGTHS)
    result = mbuq.propagate(data_fourbar, "monte-carlo", samples=4000, seed=3)
    for level, group in exact.items():
        for name, (mean, std) in group.items():
            q = result[level][name]
            assert abs(float(q.mean) - mean) <= 4.0 * float(q.stderr_mean), (level, name)
            assert abs(float(q.std) - std) <= 4.0 * float(q.stderr_std), (level, name)


CSV = """# crank lengths of ten parts, m
part,L1,L2

P01,1.82,6.01
P02,1.9,6.00
P03,1.9,5.99
  # a comment line inside
P04,1.97,6.02
P05,2.04,6.00
P06,2.04,5.98
P07,2.04,6.01
P08,2.11,6.00
P09,2.19,5.99
P10,2.19,6.00
"""


def write_problem(folder, table: str, csv_text: str = CSV):
    folder.mkdir(exist_ok=True)
    (folder / "lengths.csv").write_text(csv_text)
    path = folder / "fourbar_data.toml"
    path.write_text(fourbar_with(table))
    return path


FROM_FILE = '{ distribution = "data", file = "lengths.csv", column = "L1" }'


def test_a_csv_column_relative_to_the_problem_file(tmp_path, monkeypatch, data_fourbar):
    path = write_problem(tmp_path / "problem", FROM_FILE)
    monkeypatch.chdir(tmp_path)  # not the problem file's directory
    problem = mbuq.load(path)
    (d,) = problem.distributions
    assert isinstance(d, Empirical) and d == data_fourbar.distributions[0]
    assert d.source == "lengths.csv, column L1"
    from_file = mbuq.propagate(problem, "nisp", order=5, nodes=6)
    check_exact(from_file, exact_moments(LENGTHS), 1e-11)
    # A string without a path: relative to the current directory.
    monkeypatch.chdir(tmp_path / "problem")
    assert mbuq.loads(path.read_text()).distributions[0] == d


def test_too_few_distinct_values_for_the_order_fail_before_any_solve(monkeypatch):
    seven = [1.82, 1.88, 1.95, 2.0, 2.06, 2.13, 2.19, 2.0]
    problem = mbuq.loads(fourbar_with(inline(seven)))

    def refuse(*args, **kwargs):
        raise AssertionError("the model was solved")

    cases = [("galerkin", {"order": 7}, "order 7 needs at least 8"),
             ("nisp", {"order": 7}, "order 7 needs at least 8"),
             ("regression", {"order": 7, "seed": 1}, "order 7 needs at least 8"),
             ("nisp", {"order": 3, "nodes": 9}, "nodes=9 needs at least 9"),
             ("nisp", {"order": 3, "quadrature": "smolyak", "level": 7},
              "Smolyak grid of level 7 needs at least 8")]
    monkeypatch.setattr(KinematicChain, "solve", refuse)
    monkeypatch.setattr(KinematicChain, "screen", refuse)
    for method, options, message in cases:
        with pytest.raises(OptionError, match=message) as info:
            mbuq.propagate(problem, method, **options)
        assert "random variable L1 has 7 distinct measured values" in str(info.value)
        assert "give more data" in str(info.value)


# -- bad input in problem files ---------------------------------------------------------
BAD = [
    ('{ distribution = "data", file = "missing.csv", column = "L1" }', None,
     r"parameters\.L1\.file = 'missing\.csv': .*missing\.csv: cannot read the data file"),
    ('{ distribution = "data", file = ".", column = "L1" }', None,
     r"parameters\.L1\.file = '\.': .*not a regular file"),
    ('{ distribution = "data", file = "lengths.csv", column = "L9" }', None,
     r"parameters\.L1\.column = 'L9': no such column in .*lengths\.csv; its columns are "
     r"\['part', 'L1', 'L2'\]"),
    (FROM_FILE, CSV.replace("P05,2.04", "P05,2.04mm"),
     r"parameters\.L1\.column = 'L1': .*lengths\.csv line 9 \(data row 5\): '2\.04mm' is "
     "not a finite number"),
    (FROM_FILE, CSV.replace("P05,2.04", "P05,"),
     r"line 9 \(data row 5\): an empty cell"),
    (FROM_FILE, CSV.replace("P05,2.04", "P05,nan"), r"'nan' is not a finite number"),
    (FROM_FILE, CSV.replace("P05,2.04,6.00", "P05,2.04"),
     r"parameters\.L1\.file = 'lengths\.csv': .*line 9: 2 cell\(s\)"),
    (FROM_FILE, "# nothing\n\n", r"has no header row"),
    (FROM_FILE, "part,L1,L2\n", r"has a header row but no data rows"),
    (FROM_FILE, "L1,L1\n1,2\n", r"repeated column names \['L1'\]"),
    (FROM_FILE, "part,L1\nA,2.0\nB,2.0\n",
     r"parameters\.L1: data distribution \(lengths\.csv, column L1\): 2 sample\(s\) with 1 "
     r"distinct value\(s\); a data distribution needs at least 2 distinct values"),
    ('{ distribution = "data", file = "lengths.csv" }', None,
     r"parameters\.L1: .*has 3 columns \['part', 'L1', 'L2'\]: name one with column"),
    ('{ distribution = "data", file = 7, column = "L1" }', None,
     r"parameters\.L1\.file = 7: expected a file name"),
    ('{ distribution = "data", samples = [2.0, 2.0, 2.0] }', None,
     r"parameters\.L1: data distribution: 3 sample\(s\) with 1 distinct value"),
    ('{ distribution = "data", samples = [1.9, "2 +", 2.1] }', None,
     r"parameters\.L1\.samples\[1\]"),
    ('{ distribution = "data", samples = [1.9, "L0", 2.1] }', None,
     r"parameters\.L1\.samples\[1\] = 'L0'"),
    ('{ distribution = "data", samples = [] }', None,
     r"parameters\.L1\.samples = \[\]: expected a non-empty array"),
    ('{ distribution = "data", samples = 2.0 }', None,
     r"parameters\.L1\.samples = 2\.0: expected a non-empty array"),
    ('{ distribution = "data", samples = [1.9, 2.1], file = "lengths.csv" }', None,
     r"parameters\.L1: a data distribution takes either 'file' \(and 'column'\) or "
     "'samples', not both"),
    ('{ distribution = "data" }', None,
     r"parameters\.L1: a data distribution needs file = .* or samples = \[\.\.\.\]"),
    ('{ distribution = "data", samples = [1.9, 2.1], low = 1 }', None,
     r"parameters\.L1\.low: unknown key for a data distribution given inline; expected "
     r"\['distribution', 'samples'\]"),
    ('{ distribution = "data", file = "lengths.csv", column = "L1", sep = ";" }', None,
     r"parameters\.L1\.sep: unknown key for a data distribution from a file"),
]


@pytest.mark.parametrize(("table", "csv_text", "message"), BAD)
def test_bad_data_tables_name_the_file_key_and_value(tmp_path, table, csv_text, message):
    path = write_problem(tmp_path, table, CSV if csv_text is None else csv_text)
    with pytest.raises(ProblemFileError, match=message) as info:
        mbuq.load(path)
    assert str(info.value).startswith(str(path) + ": parameters.L1")


def test_constant_expressions_and_integers_inline():
    d = mbuq.loads(fourbar_with('{ distribution = "data", samples = [2, "2 - 0.1", '
                                '"1.8 + 0.3", 2.05] }')).distributions[0]
    assert sorted(d.samples.tolist()) == pytest.approx([1.9, 2.0, 2.05, 2.1], abs=1e-15)


def test_data_in_germs_control_and_robot_files():
    text = fourbar_with('"0.2*zeta + 2.0"') + "\n[germs]\nzeta = " + inline([-1.0, 0.5, 1.0]) \
        + "\n"
    (d,) = mbuq.loads(text).distributions
    assert isinstance(d, Empirical) and d.n_samples == 3
    control = (EXAMPLES / "two_link_ctc.toml").read_text()
    lines = [line for line in control.splitlines() if 'distribution = "' in line]
    name = lines[0].split("=")[0].strip()
    replaced = control.replace(lines[0], f"{name} = " + inline([0.9, 1.0, 1.2]))
    problem = mbuq.loads(replaced, source=str(EXAMPLES / "two_link_data.toml"))
    assert isinstance(problem.distributions[problem.random_variable_names.index(name)],
                      Empirical)
    # A robot's uncertain URDF quantity, its samples written from the URDF's nominal value.
    robot = (EXAMPLES / "ur5_tolerances.toml").read_text()
    line = next(line for line in robot.splitlines() if line.startswith('"elbow_joint.origin.z"'))
    table = ('{ distribution = "data", samples = ["nominal", "nominal + 0.001", '
             '"nominal - 0.0005"] }')
    problem = mbuq.loads(robot.replace(line, f'"elbow_joint.origin.z" = {table}'),
                         source=str(EXAMPLES / "ur5_data.toml"))
    d = problem.distributions[problem.random_variable_names.index("elbow_joint.origin.z")]
    assert isinstance(d, Empirical)
    assert np.diff(np.sort(d.samples)) == pytest.approx([0.0005, 0.001], abs=1e-12)


def test_cli_reports_a_bad_column_without_a_traceback(tmp_path, capsys):
    path = write_problem(tmp_path, '{ distribution = "data", file = "lengths.csv", '
                                   'column = "crank" }')
    assert main(["run", str(path), "--method", "monte-carlo", "--samples", "10"]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "parameters.L1.column = 'crank': no such column" in err and "['part', 'L1', 'L2']" \
        in err
    assert "Traceback" not in err

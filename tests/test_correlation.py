"""Correlated inputs: Gaussian copulas ([correlation]) through every method.

References, independent of mbuq's Nataf map:

- a four-bar with bivariate-normal lengths: moments by tensor Gauss–Hermite quadrature
  over the eigen-decomposition of the covariance (not a Cholesky factor), of the four-bar's
  closed form (tests/reference/fourbar.py);
- non-normal marginals: the copula's definition written with scipy.stats
  (x = F^{-1}(Φ(z)), z ~ N(0, R)), integrated by Gauss–Hermite quadrature; and the exact
  Spearman rank correlation of a Gaussian copula, (6/π) arcsin(ρ/2), against sampled inputs.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats
from tests.reference.fourbar import fourbar

import mbuq
from conftest import EXAMPLES
from mbuq.cli import main
from mbuq.engine.blocks import Block, Design
from mbuq.errors import ProblemFileError
from mbuq.pce import GaussianCopula, InputLaw, Normal, Uniform

FOURBAR = """
[parameters]
L1 = {L1}
L2 = {L2}
L0 = 5.0
L3 = 4.0
[correlation]
variables = ["L1", "L2"]
matrix = [[1.0, {rho}], [{rho}, 1.0]]
[coordinates]
theta1 = {{ driven = true, value = "60 deg", velocity = 3.0, acceleration = -2.0 }}
theta2 = {{ guess = "20 deg" }}
theta3 = {{ guess = "65 deg" }}
[constraints]
x = "L1*cos(theta1) + L2*cos(theta2) - L3*cos(theta3) - L0"
y = "L1*sin(theta1) + L2*sin(theta2) - L3*sin(theta3)"
"""
NORMAL_L1 = '{ distribution = "normal", mean = 2.0, std = 0.05 }'
NORMAL_L2 = '{ distribution = "normal", mean = 6.0, std = 0.1 }'
UNIFORM_L1 = '{ distribution = "uniform", low = 1.9, high = 2.1 }'
BETA_L2 = '{ distribution = "beta", alpha = 2.0, beta = 3.0, low = 5.8, high = 6.2 }'


def fourbar_problem_text(L1=NORMAL_L1, L2=NORMAL_L2, rho=0.6):
    return FOURBAR.format(L1=L1, L2=L2, rho=rho)


def fourbar_problem(L1=NORMAL_L1, L2=NORMAL_L2, rho=0.6):
    return mbuq.loads(fourbar_problem_text(L1, L2, rho))


def bivariate_normal_reference(rho, n=40):
    """Moments of θ2, θ3 (and rates) for (L1, L2) ~ N(μ, Σ), by Gauss–Hermite quadrature in
    the principal axes of Σ."""
    mean = np.array([2.0, 6.0])
    std = np.array([0.05, 0.1])
    cov = np.outer(std, std) * np.array([[1.0, rho], [rho, 1.0]])
    eigenvalues, vectors = np.linalg.eigh(cov)
    x, w = np.polynomial.hermite_e.hermegauss(n)
    w = w / w.sum()
    g1, g2 = np.meshgrid(x, x, indexing="ij")
    germ = np.stack([g1.ravel(), g2.ravel()])
    weights = np.outer(w, w).ravel()
    lengths = mean[:, None] + vectors @ (np.sqrt(eigenvalues)[:, None] * germ)
    levels = fourbar(lengths[0], lengths[1])
    out = {}
    for level, (v2, v3) in zip(("position", "velocity", "acceleration"), levels):
        for name, v in (("theta2", v2), ("theta3", v3)):
            m = weights @ v
            out[level, name] = (m, np.sqrt(weights @ (v - m) ** 2))
    return out


def copula_reference(rho, marginals, n=60):
    """Moments of θ2 for a Gaussian copula with the given scipy marginals, from its
    definition, by Gauss–Hermite quadrature of the correlated normals."""
    x, w = np.polynomial.hermite_e.hermegauss(n)
    w = w / w.sum()
    g1, g2 = np.meshgrid(x, x, indexing="ij")
    z1 = g1.ravel()
    z2 = rho * g1.ravel() + np.sqrt(1 - rho**2) * g2.ravel()
    weights = np.outer(w, w).ravel()
    L1 = marginals[0].ppf(stats.norm.cdf(z1))
    L2 = marginals[1].ppf(stats.norm.cdf(z2))
    with np.errstate(invalid="ignore"):
        (t2, _), _, _ = fourbar(L1, L2)
    # Nodes beyond ~8 standard deviations of a normal length may not assemble; their
    # weights are negligible (checked), so they are left out.
    finite = np.isfinite(t2)
    assert weights[~finite].sum() < 1e-14
    weights, t2 = weights[finite] / weights[finite].sum(), t2[finite]
    m = weights @ t2
    return m, np.sqrt(weights @ (t2 - m) ** 2)


def two_link_correlated(rho):
    """The two-link computed-torque example with its forearm and payload masses coupled."""
    text = (EXAMPLES / "two_link_ctc.toml").read_text() + (
        f'[correlation]\nvariables = ["m2", "mp"]\nmatrix = [[1.0, {rho}], [{rho}, 1.0]]\n')
    return mbuq.loads(text, source="two_link_correlated.toml")


@pytest.fixture(scope="module")
def normal_problem():
    return fourbar_problem()


@pytest.fixture(scope="module")
def normal_reference():
    return bivariate_normal_reference(0.6)


@pytest.mark.parametrize("method", ["galerkin", "projected-newton", "nisp"])
def test_bivariate_normal_fourbar_against_gauss_hermite(normal_problem, normal_reference,
                                                        method):
    result = mbuq.propagate(normal_problem, method, order=5)
    for (level, name), (mean, std) in normal_reference.items():
        q = result[level, name]
        assert q.mean == pytest.approx(mean, rel=1e-9, abs=1e-12), (level, name)
        assert q.std == pytest.approx(std, rel=1e-6), (level, name)


def test_correlation_changes_the_answer(normal_reference):
    # The same marginals, independent: the std of θ2 differs by far more than the tolerance.
    independent = bivariate_normal_reference(0.0)
    a, b = normal_reference["position", "theta2"][1], independent["position", "theta2"][1]
    assert abs(a - b) > 1e-2 * a


def test_monte_carlo_within_its_confidence_interval(normal_problem, normal_reference):
    result = mbuq.propagate(normal_problem, "monte-carlo", samples=50_000, seed=3)
    for (level, name), (mean, std) in normal_reference.items():
        q = result[level, name]
        assert abs(q.mean - mean) < 4 * q.stderr_mean, (level, name)
        assert abs(q.std - std) < 4 * q.stderr_std, (level, name)


def test_regression_agrees(normal_problem, normal_reference):
    result = mbuq.propagate(normal_problem, "regression", order=5, seed=1)
    mean, std = normal_reference["position", "theta2"]
    assert result["theta2"].mean == pytest.approx(mean, rel=1e-7)
    assert result["theta2"].std == pytest.approx(std, rel=1e-4)


def test_non_normal_marginals_against_the_copula_definition():
    problem = fourbar_problem(UNIFORM_L1, BETA_L2, rho=-0.5)
    mean, std = copula_reference(-0.5, [stats.uniform(1.9, 0.2),
                                        stats.beta(2.0, 3.0, loc=5.8, scale=0.4)])
    for method in ("galerkin", "nisp"):
        result = mbuq.propagate(problem, method, order=6)
        assert result["theta2"].mean == pytest.approx(mean, rel=1e-7), method
        assert result["theta2"].std == pytest.approx(std, rel=2e-3), method
    mc = mbuq.propagate(problem, "monte-carlo", samples=40_000, seed=11)
    assert abs(mc["theta2"].mean - mean) < 4 * mc["theta2"].stderr_mean
    assert abs(mc["theta2"].std - std) < 4 * mc["theta2"].stderr_std


def test_sampled_inputs_have_the_copulas_law():
    law = InputLaw(["a", "b", "c"], [Uniform(0.0, 1.0), Normal(3.0, 2.0), Uniform(-1.0, 1.0)],
                   [GaussianCopula(("b", "a"), ((1.0, 0.7), (0.7, 1.0)))])
    assert law.correlated == ("a", "b")
    design = Design(law, 0, seed=4, grid=False)
    n = 200_000
    x = np.array(design.draw(design.generators(Block(0, 0, n)), n))
    # Marginals kept: Kolmogorov–Smirnov against each marginal.
    assert stats.kstest(x[0], stats.uniform(0, 1).cdf).pvalue > 1e-3
    assert stats.kstest(x[1], stats.norm(3, 2).cdf).pvalue > 1e-3
    # Spearman's rho of a Gaussian copula is (6/pi) arcsin(rho/2), whatever the marginals.
    exact = 6 / np.pi * np.arcsin(0.35)
    spearman = stats.spearmanr(x[0], x[1]).statistic
    assert abs(spearman - exact) < 4 * (1 - exact**2) / np.sqrt(n - 3) * 1.1
    # The uncoupled variable stays independent of both.
    assert abs(stats.spearmanr(x[0], x[2]).statistic) < 4 / np.sqrt(n)
    # For the normal pair: the Pearson correlation of the normal scores is rho.
    scores = stats.norm.ppf(x[0])
    assert np.corrcoef(scores, x[1])[0, 1] == pytest.approx(0.7, abs=4 * 0.51 / np.sqrt(n))


def test_transform_and_inverse_are_each_others_inverse():
    law = InputLaw(["a", "b", "c"], [Uniform(1.0, 2.0), mbuq.Beta(2.0, 5.0, 0.0, 1.0),
                                     Normal(0.0, 1.0)],
                   [GaussianCopula(("a", "b", "c"), ((1.0, 0.3, -0.2), (0.3, 1.0, 0.5),
                                                     (-0.2, 0.5, 1.0)))])
    # Within 5 standard deviations: beyond, a bounded marginal's value rounds to its bound.
    u = np.random.default_rng(0).uniform(-5.0, 5.0, (3, 1000))
    x = law.transform(u)
    assert np.all((x[0] > 1.0) & (x[0] < 2.0)) and np.all((x[1] > 0.0) & (x[1] < 1.0))
    np.testing.assert_allclose(law.inverse(x), u, atol=1e-7)


def test_galerkin_input_expansions_project_the_map():
    # a = 1 + Φ(u1) (uniform on [1, 2], first of its group), b = 0.4 u1 + sqrt(0.84) u2.
    law = InputLaw(["a", "b"], [Uniform(1.0, 2.0), Normal(0.0, 1.0)],
                   [GaussianCopula(("a", "b"), ((1.0, 0.4), (0.4, 1.0)))])
    u = np.random.default_rng(1).uniform(-1.5, 1.5, (200, 2))
    exact = law.transform(u.T)
    errors = []
    for order in (4, 8, 12):
        basis = mbuq.pce.Basis(list(law.germs), order)
        a, b = law.expansions(basis)
        np.testing.assert_allclose(b(u), exact[1], atol=1e-12)
        errors.append(np.max(np.abs(a(u) - exact[0])))
        assert a.mean == pytest.approx(1.5, abs=1e-12)
        # Stein's lemma: E[Φ(U) U] = E[φ(U)] = 1 / (2 sqrt(pi)), the He_1(u1) coefficient;
        # Φ(u) - 1/2 is odd, so no even Hermite term of u1 (nor any term of u2) appears.
        linear = int(np.flatnonzero((basis.multi_indices == [1, 0]).all(axis=1))[0])
        assert a.coefficients[linear] == pytest.approx(0.5 / np.sqrt(np.pi), rel=1e-12)
        even = (basis.multi_indices[:, 0] % 2 == 0) & (basis.degrees > 0)
        assert np.max(np.abs(a.coefficients[even | (basis.multi_indices[:, 1] > 0)])) < 1e-14
    # The Hermite series of Φ converges, slowly (Φ is entire but grows like a step).
    assert errors[0] > errors[1] > errors[2] and errors[2] < 1e-3


@pytest.mark.slow  # in CI's `pytest -m slow` run
def test_closed_loop_galerkin_with_correlated_masses():
    # The closed loop's Galerkin scheme computes with the inputs' expansions; NISP with the
    # same order solves at the mapped nodes. Both see the same law.
    problem = two_link_correlated(0.8)
    galerkin = mbuq.propagate(problem, "galerkin", order=3)
    nisp = mbuq.propagate(problem, "nisp", order=3)
    for level in ("position", "force"):
        for name in ("theta1", "theta2"):
            g, n = galerkin[level, name], nisp[level, name]
            scale = np.max(n.std)
            np.testing.assert_allclose(g.std, n.std, atol=2e-3 * scale)
    independent = mbuq.propagate(mbuq.load("examples/two_link_ctc.toml"), "nisp", order=3)
    assert np.max(np.abs(independent["force", "theta1"].std - nisp["force", "theta1"].std)) \
        > 1e-2 * np.max(nisp["force", "theta1"].std)


def test_results_say_the_sobol_indices_are_of_the_germs(normal_problem):
    result = mbuq.propagate(normal_problem, "nisp", order=3)
    assert any("correlated" in w and "Sobol" in w for w in result.warnings)
    assert result.extra["correlation"] == [{"variables": ["L1", "L2"],
                                            "matrix": [[1.0, 0.6], [0.6, 1.0]]}]
    independent = mbuq.propagate(mbuq.load("examples/fourbar_2d.toml"), "nisp", order=3)
    assert "correlation" not in independent.extra


BAD = [
    ('[correlation]\nvariables = ["L1", "L2"]\nmatrix = [[1.0, 1.2], [1.2, 1.0]]',
     "correlation.matrix", "outside [-1, 1]"),
    ('[correlation]\nvariables = ["L1", "L2"]\nmatrix = [[1.0, 0.5], [0.4, 1.0]]',
     "correlation.matrix", "not symmetric"),
    ('[correlation]\nvariables = ["L1", "L2"]\nmatrix = [[1.0, 1.0], [1.0, 1.0]]',
     "correlation.matrix", "not positive definite"),
    ('[correlation]\nvariables = ["L1", "L2"]\nmatrix = [[2.0, 0.5], [0.5, 1.0]]',
     "correlation.matrix", "diagonal"),
    ('[correlation]\nvariables = ["L1", "L2"]\nmatrix = [[1.0, 0.5]]',
     "correlation.matrix", "2x2"),
    ('[correlation]\nvariables = ["L1", "L3"]\nmatrix = [[1.0, 0.5], [0.5, 1.0]]',
     "correlation.variables", "'L3' is declared in [parameters] but is not random"),
    ('[correlation]\nvariables = ["L1", "L9"]\nmatrix = [[1.0, 0.5], [0.5, 1.0]]',
     "correlation.variables", "'L9' is not declared"),
    ('[correlation]\nvariables = ["L1", "L1"]\nmatrix = [[1.0, 0.5], [0.5, 1.0]]',
     "correlation.variables", "named twice"),
    ('[correlation]\nvariables = ["L1"]\nmatrix = [[1.0]]',
     "correlation.variables", "at least two"),
    ('[correlation]\nvariables = ["L1", "L2"]\nmatrix = [[1.0, "a"], [0.5, 1.0]]',
     "correlation.matrix", "rows of 2 numbers"),
    ('[correlation]\nvariables = ["L1", "L2"]\nmatrix = [[1.0, 0.5], [0.5, 1.0]]\nrho = 1',
     "correlation.rho", "unknown key"),
    ('[correlation]\nvariables = ["L1", "L2"]', "[correlation]", "'matrix' is required"),
    ('[[correlation]]\nvariables = ["L1", "L2"]\nmatrix = [[1.0, 0.5], [0.5, 1.0]]\n'
     '[[correlation]]\nvariables = ["L2", "L1"]\nmatrix = [[1.0, 0.5], [0.5, 1.0]]',
     "correlation[1].variables", "already coupled by correlation[0]"),
]


@pytest.mark.parametrize("section, key, reason", BAD)
def test_bad_correlation_sections_name_file_key_and_reason(section, key, reason):
    text = FOURBAR.split("[correlation]")[0] + section + "\n[coordinates]" + \
        FOURBAR.split("[coordinates]")[1]
    text = text.format(L1=NORMAL_L1, L2=NORMAL_L2)
    with pytest.raises(ProblemFileError) as info:
        mbuq.loads(text, source="bad.toml")
    message = str(info.value)
    assert message.startswith("bad.toml: ") and key in message and reason in message, message


def test_several_groups_as_an_array_of_tables():
    text = fourbar_problem_text().split("[correlation]")[0]
    text = text.replace("L3 = 4.0", 'L3 = { distribution = "uniform", low = 3.9, high = 4.1 }')
    text = text.replace("L0 = 5.0", 'L0x = { distribution = "normal", mean = 0.0, std = 1.0 }'
                        '\nL0 = "5.0 + 0*L0x"')
    text += '[[correlation]]\nvariables = ["L1", "L2"]\nmatrix = [[1.0, 0.5], [0.5, 1.0]]\n' \
        '[[correlation]]\nvariables = ["L3", "L0x"]\nmatrix = [[1.0, 0.5], [0.5, 1.0]]\n'
    text += "[coordinates]" + fourbar_problem_text().split("[coordinates]")[1]
    problem = mbuq.loads(text)
    assert [c.variables for c in problem.correlation] == [("L1", "L2"), ("L3", "L0x")]
    # In the order of the random variables (declaration order), not of the groups.
    assert problem.inputs.correlated == ("L1", "L2", "L0x", "L3")


def test_cli_run_reports_the_correlation(tmp_path, capsys):
    path = tmp_path / "corr.toml"
    path.write_text(FOURBAR.format(L1=NORMAL_L1, L2=NORMAL_L2, rho=0.6))
    out = tmp_path / "out.json"
    assert main(["run", str(path), "--method", "nisp", "--order", "3", "--json", str(out),
                 "--quiet"]) == 0
    document = json.loads(out.read_text())
    assert document["extra"]["correlation"][0]["variables"] == ["L1", "L2"]
    reference = bivariate_normal_reference(0.6)["position", "theta2"]
    assert document["results"]["position"]["theta2"]["mean"] == pytest.approx(reference[0],
                                                                              rel=1e-8)


@pytest.mark.parametrize("grid", [False, True])
def test_compiled_kernels_draw_the_same_correlated_samples(grid):
    pytest.importorskip("numba")
    problem = fourbar_problem(UNIFORM_L1, NORMAL_L2, rho=0.7)
    samples = 60 if grid else 5000
    runs = {backend: mbuq.propagate(problem, "monte-carlo", samples=samples, seed=8,
                                    grid=grid, backend=backend)
            for backend in ("numpy", "numba")}
    assert runs["numba"].extra["backend"] == "numba"
    for level in ("position", "velocity"):
        a, b = runs["numpy"][level, "theta3"], runs["numba"][level, "theta3"]
        assert a.mean == pytest.approx(b.mean, rel=1e-12)
        assert a.std == pytest.approx(b.std, rel=1e-9)
    mean, std = copula_reference(0.7, [stats.uniform(1.9, 0.2), stats.norm(6.0, 0.1)])
    q = runs["numpy"]["theta2"]
    assert abs(q.mean - mean) < 4 * q.stderr_mean


def test_non_normal_coupled_inputs_warn_where_the_tail_estimate_is_used():
    # The closed loop's Galerkin state system estimates its error from the expansion's
    # decay ('tail'); a uniform input in a copula is odd in its germ, which that estimate
    # can take for convergence, so the result says so.
    problem = two_link_correlated(0.3)
    galerkin = mbuq.propagate(problem, "galerkin", order=2)
    assert "tail" in galerkin.extra["error_estimate"]["estimator"]
    assert any("not normal" in w and "['m2', 'mp']" in w for w in galerkin.warnings)
    nisp = mbuq.propagate(problem, "nisp", order=2)   # its estimate solves: no such warning
    assert not any("not normal" in w for w in nisp.warnings)
    normal = mbuq.propagate(fourbar_problem(), "galerkin", order=2)
    assert not any("not normal" in w for w in normal.warnings)


def test_measured_inputs_in_a_copula_warn():
    text = fourbar_problem_text(L1='{ distribution = "data", samples = [1.95, 1.98, 2.0, '
                                   '2.01, 2.03, 2.05, 2.06, 2.1] }')
    result = mbuq.propagate(mbuq.loads(text), "nisp", order=3)
    assert any("measured inputs ['L1'] are in a copula" in w for w in result.warnings)

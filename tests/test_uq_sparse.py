"""Sparse adaptive PCE (method ``sparse``) against exact references.

References, all independent of mbuq:

- the planar open-chain arm of tests/reference/planar_chain.py: closed-form moments of the
  tool point for normal joint offsets and normal or uniform lengths (checked here once
  against tensor Gauss quadrature on 2 links);
- polynomials in uniform lengths, whose Legendre coefficients are written out by hand;
- the SCARA of examples/scara_kinematics.toml, whose tool point over the motion has
  closed-form moments (uniform lengths and angle errors, ``E cos(c + U) = cos c sin w / w``);
- the four-bar's closed form integrated by Gauss-Legendre quadrature (tests/reference/fourbar.py).
"""

import json
import sys
from itertools import combinations

import numpy as np
import pytest

import mbuq
from conftest import EXAMPLES
from mbuq.cli import EXIT_OK, EXIT_USAGE, main
from mbuq.engine.budget import BudgetError
from mbuq.engine.methods import budget_of
from mbuq.engine.sparse import MAX_CANDIDATE_BYTES, default_samples, minimum_samples
from mbuq.errors import MissingDependencyError, OptionError
from mbuq.pce import Basis
from reference import fourbar
from reference.planar_chain import arm, moments, problem_text, quadrature_moments

pytest.importorskip("sklearn")


@pytest.fixture(scope="module")
def arms():
    """Prepared problems of the 10-link arm (20 random variables), by law of the lengths."""
    out = {}
    for law in ("normal", "uniform"):
        a = arm(10, law)
        problem = mbuq.loads(problem_text(a))
        mbuq.engine.prepare(problem)
        out[law] = (a, problem)
    return out


# -- the reference ------------------------------------------------------------------------
@pytest.mark.parametrize("law", ["normal", "uniform"])
@pytest.mark.parametrize("absolute", [False, True])
def test_closed_form_of_the_arm_agrees_with_quadrature(law, absolute):
    # Large spreads, so that the exponential damping terms matter.
    a = arm(2, law, length_spread=0.05, sigma=0.3, absolute=absolute)
    exact, quadrature = moments(a), quadrature_moments(a, nodes=24)
    for name in ("x", "y"):
        np.testing.assert_allclose(exact[name], quadrature[name], rtol=1e-12)


# -- accuracy against the closed form ---------------------------------------------------------
@pytest.mark.parametrize("law, selector", [("normal", "lars"), ("uniform", "lars"),
                                           ("normal", "omp")])
def test_sparse_recovers_the_arm_moments_within_its_estimate(arms, law, selector):
    a, problem = arms[law]
    result = mbuq.propagate(problem, "sparse", seed=3, selector=selector)
    assert result.samples == default_samples(20) == 693
    exact = moments(a)
    for name in ("x", "y"):
        q = result["position", name]
        mean, std = exact[name]
        # The leave-one-out L2 error bounds both errors; the std is resolved to 1e-3 at least.
        assert abs(q.mean - mean) <= q.error_estimate.mean
        assert abs(q.std - std) <= q.error_estimate.std
        assert abs(q.std - std) <= 1e-3 * std and abs(q.mean - mean) <= 1e-3 * std
        loo = result.extra["sparse"]["loo_error"]["position"][name]
        assert 0 < loo < 1e-4
    # The joint angles are linear in one offset each: found exactly, by the first term.
    for j, (theta0, sigma) in enumerate(zip(a.theta0, a.sigma), 1):
        q = result["position", f"theta{j}"]
        assert abs(q.mean - theta0) <= 1e-12 and abs(q.std - sigma) <= 1e-12 * sigma
        assert result.extra["sparse"]["selected_terms"]["position"][f"theta{j}"] == ["1",
                                                                                    f"d{j}"]


def _scara_exact(t):
    """Exact mean and std of the SCARA's tool point (x4, y4) over the motion (m)."""
    w = np.radians(0.05)
    m1, h1, m2, h2 = 0.4, 0.0005, 0.25, 0.0005
    c1 = np.radians(30 + 40 * np.sin(t))
    c12 = c1 + np.radians(60 - 30 * np.sin(2 * t))
    s1, s2 = np.sin(w) / w, np.sin(2 * w) / (2 * w)
    a1_sq, a2_sq = m1**2 + h1**2 / 3, m2**2 + h2**2 / 3
    out = {}
    for name, f, sign in (("x4", np.cos, 1.0), ("y4", np.sin, -1.0)):
        mean = m1 * f(c1) * s1 + m2 * f(c12) * s1**2
        second = (a1_sq * 0.5 * (1 + sign * np.cos(2 * c1) * s2)
                  + a2_sq * 0.5 * (1 + sign * np.cos(2 * c12) * s2**2)
                  + m1 * m2 * (np.cos(c12 - c1) * s1 + sign * np.cos(c1 + c12) * s2 * s1))
        out[name] = (mean, np.sqrt(second - mean**2))
    return out


def test_sparse_over_a_motion_selects_one_set_per_quantity():
    problem = mbuq.load(EXAMPLES / "scara_kinematics.toml")
    result = mbuq.propagate(problem, "sparse", order=3, seed=1)
    exact = _scara_exact(result.time)
    for name, (mean, std) in exact.items():
        q = result["position", name]
        assert q.mean.shape == q.std.shape == result.time.shape
        # The reference's variance is E[x²] - E[x]², second moments 1e6 times larger: its
        # rounding (~1e-10 of the std) is a floor here, as the expansion resolves the
        # nearly linear tool point to about that.
        floor = 1e-9 * np.max(std)
        assert np.all(np.abs(q.mean - mean) <= q.error_estimate.mean + floor)
        assert np.all(np.abs(q.std - std) <= q.error_estimate.std + floor)
        assert np.max(np.abs(q.std - std)) <= 1e-3 * np.max(std)
        loo = result.extra["sparse"]["loo_error"]["position"][name]
        assert len(loo) == result.time.size and max(loo) < 1e-4
        # One set of terms for the whole motion; coefficients per time step on the union.
        assert q.coefficients.shape == (result.terms, result.time.size)
    assert result.basis.truncation == "custom" and result.terms == result.basis.n_terms


# -- exact polynomials: the right terms, exact coefficients --------------------------------------
UNIFORM = {"L1": (1.0, 0.1), "L2": (2.0, 0.2), "L3": (0.5, 0.05), "L4": (3.0, 0.1),
           "L5": (0.2, 0.1)}
POLYNOMIALS = {"q": "L1*L2 + 3*L3", "w": "L4 - 2*L5 + 0.5*L1*L4*L5"}


def _products(factors, weight):
    """Legendre coefficients ``{multi-index: c}`` of ``weight * Π (m_i + h_i ξ_i)``
    (``P1(ξ) = ξ``): every subset of the factors contributes its ``h`` times the others'
    ``m``."""
    out = {}
    names = list(UNIFORM)
    for size in range(len(factors) + 1):
        for subset in combinations(factors, size):
            index = tuple(int(n in subset) for n in names)
            value = weight
            for n in factors:
                value *= UNIFORM[n][1] if n in subset else UNIFORM[n][0]
            out[index] = out.get(index, 0.0) + value
    return out


def _sum(*parts):
    out = {}
    for part in parts:
        for index, value in part.items():
            out[index] = out.get(index, 0.0) + value
    return out


def _expected():
    """The coefficients of :data:`POLYNOMIALS`, by hand."""
    return {"q": _sum(_products(["L1", "L2"], 1.0), _products(["L3"], 3.0)),
            "w": _sum(_products(["L4"], 1.0), _products(["L5"], -2.0),
                      _products(["L1", "L4", "L5"], 0.5))}


def _polynomial_problem():
    lines = ["[parameters]"]
    for name, (m, h) in UNIFORM.items():
        lines.append(f'{name} = {{ distribution = "uniform", low = {m - h}, high = {m + h} }}')
    lines += ["[coordinates]", 'theta = { driven = true, value = "0.3" }', "[outputs]"]
    lines += [f'{name} = "{text}"' for name, text in POLYNOMIALS.items()]
    return mbuq.loads("\n".join(lines) + "\n")


@pytest.mark.parametrize("selector", ["lars", "omp"])
def test_sparse_finds_the_terms_of_a_polynomial_and_its_coefficients(selector):
    problem = _polynomial_problem()
    result = mbuq.propagate(problem, "sparse", order=3, seed=2, selector=selector)
    names = list(UNIFORM)
    rows = [tuple(r) for r in result.basis.multi_indices.tolist()]
    for name, expected in _expected().items():
        coefficients = result.expansion("position", name).coefficients
        scale = max(abs(v) for v in expected.values())
        for row, c in zip(rows, coefficients):
            assert abs(c - expected.get(row, 0.0)) <= 1e-10 * scale, (name, row)
        labels = result.extra["sparse"]["selected_terms"]["position"][name]
        for row, value in expected.items():
            if value != 0:
                term = "·".join(n for n, b in zip(names, row) if b) or "1"
                assert term in labels, (name, term)
        assert result.extra["sparse"]["loo_error"]["position"][name] <= 1e-20
    # Degree 3 (the product of three lengths) only where it is needed; q-norm 1 for it.
    assert result.extra["sparse"]["degree"]["position"] == {"q": 2, "w": 3}
    assert result.extra["sparse"]["q"]["position"]["w"] == 1.0


# -- the basis of explicit multi-indices --------------------------------------------------------
def test_basis_from_indices_matches_the_full_basis():
    dists = [mbuq.Uniform(1.0, 2.0), mbuq.Normal(0.0, 1.0), mbuq.Uniform(-1.0, 1.0)]
    full = Basis(dists, 3)
    pick = [0, 1, 5, 7, 15, 19]
    sub = Basis.from_indices(dists, full.multi_indices[pick])
    assert sub.n_terms == 6 and sub.order == 3 and sub.truncation == "custom"
    np.testing.assert_array_equal(sub.norms, full.norms[pick])
    germ = full.sample_germ(50, np.random.default_rng(0))
    np.testing.assert_allclose(sub.evaluate(germ), full.evaluate(germ)[:, pick], rtol=1e-14)
    assert sub == Basis.from_indices(dists, full.multi_indices[pick]) and sub != full
    assert Basis.from_indices(dists, full.multi_indices) == full
    assert sub.to_dict()["multi_indices"] == full.multi_indices[pick].tolist()
    with pytest.raises(ValueError, match="constant term"):
        Basis.from_indices(dists, full.multi_indices[[1, 0]])
    with pytest.raises(ValueError, match="distinct"):
        Basis.from_indices(dists, full.multi_indices[[0, 1, 1]])
    with pytest.raises(ValueError, match="shape"):
        Basis.from_indices(dists, np.zeros((2, 2), dtype=int))


# -- determinism, options, dependencies ---------------------------------------------------------
def test_a_seed_repeats_the_run(fourbar_2d):
    a = mbuq.propagate(fourbar_2d, "sparse", order=3, seed=7)
    b = mbuq.propagate(fourbar_2d, "sparse", order=3, seed=7)
    c = mbuq.propagate(fourbar_2d, "sparse", order=3, seed=8)
    assert a.seed == 7 and a.basis == b.basis
    for level, quantities in a.results.items():
        for name, q in quantities.items():
            np.testing.assert_array_equal(q.coefficients, b[level, name].coefficients)
    assert a["position", "theta2"].mean != c["position", "theta2"].mean
    drawn = mbuq.propagate(fourbar_2d, "sparse", order=2)
    assert isinstance(drawn.seed, int)  # drawn and reported


@pytest.mark.parametrize("design", ["lhs", "sobol", "random"])
def test_every_design_meets_its_estimate_on_the_fourbar(fourbar_2d, design):
    exact = fourbar.moments_2d()
    result = mbuq.propagate(fourbar_2d, "sparse", order=4, seed=4, design=design)
    assert result.samples == (32 if design == "sobol" else 30)
    assert result.extra["sparse"]["design"] == design
    for level, quantities in exact.items():
        for name, (mean, std) in quantities.items():
            q = result[level, name]
            assert abs(q.mean - mean) <= q.error_estimate.mean, (level, name)
            assert abs(q.std - std) <= q.error_estimate.std, (level, name)
            assert abs(q.std - std) <= 1e-2 * std, (level, name)


def test_options_are_refused_with_what_is_expected(fourbar_2d):
    with pytest.raises(OptionError, match=r"option design='grid' of method 'sparse': expected "
                                          r"one of \['lhs', 'sobol', 'random'\]"):
        mbuq.propagate(fourbar_2d, "sparse", design="grid")
    with pytest.raises(OptionError, match=r"option selector='lasso' .*\['lars', 'omp'\]"):
        mbuq.propagate(fourbar_2d, "sparse", selector="lasso")
    assert minimum_samples(2) == 6
    with pytest.raises(OptionError, match=r"samples=5 is too few for the sparse method on 2 "
                                          r"random variables: even order 1 needs at least 6 "):
        mbuq.propagate(fourbar_2d, "sparse", samples=5)
    with pytest.raises(OptionError, match="order=0"):
        mbuq.propagate(fourbar_2d, "sparse", order=0)
    with pytest.raises(OptionError, match="unknown option oversampling for method 'sparse'"):
        mbuq.propagate(fourbar_2d, "sparse", oversampling=3)


def test_the_budget_counts_the_design_and_refuses_a_huge_one(fourbar_2d):
    estimate = budget_of(fourbar_2d, "sparse", order=3)
    assert "samples=30 (default for 2 variables)" in estimate.what
    assert estimate.memory["candidate matrix and working copies"] > 0
    # 3 terms of order 1 (2 variables) x 8 bytes per point within the cap.
    most = f"{MAX_CANDIDATE_BYTES // (3 * 8):,}".replace(",", " ")
    with pytest.raises(BudgetError, match=rf"order-1 candidate matrix .* expected at most "
                                          rf"{most} samples"):
        budget_of(fourbar_2d, "sparse", samples=10**8)


def test_without_scikit_learn_the_method_says_what_to_install(fourbar_2d, monkeypatch):
    monkeypatch.setitem(sys.modules, "sklearn.linear_model", None)  # import fails
    with pytest.raises(MissingDependencyError, match=r"pip install 'mbuq\[sparse\]'"):
        mbuq.propagate(fourbar_2d, "sparse", seed=1)


# -- the command line ---------------------------------------------------------------------------
def test_run_json_has_the_selected_terms_and_loo_errors(capsys):
    path = str(EXAMPLES / "fourbar_2d.toml")
    assert main(["run", path, "--method", "sparse", "--order", "3", "--seed", "2",
                 "--design", "sobol", "--selector", "omp", "--json", "-"]) == EXIT_OK
    document = json.loads(capsys.readouterr().out)
    assert document["method"] == "sparse" and document["seed"] == 2
    assert document["samples"] == 32
    report = document["extra"]["sparse"]
    assert report["design"] == "sobol" and report["selector"] == "omp"
    assert document["extra"]["error_estimate"]["estimator"] == "loo"
    union = set()
    for level, quantities in document["results"].items():
        for name, q in quantities.items():
            terms = report["selected_terms"][level][name]
            assert terms[0] == "1" and len(terms) > 1
            union.update(terms)
            assert 0 < report["loo_error"][level][name] < 1e-2
            assert q["error_estimate"]["mean"] == q["error_estimate"]["std"] > 0
            assert len(q["coefficients"]) == document["terms"]
    assert document["terms"] == len(union)
    with pytest.raises(SystemExit) as info:  # argparse knows the choices
        main(["run", path, "--method", "sparse", "--design", "grid"])
    assert info.value.code == EXIT_USAGE
    capsys.readouterr()
    assert main(["run", path, "--method", "monte-carlo", "--selector", "omp"]) == EXIT_USAGE
    assert "unknown option selector for method 'monte-carlo'" in capsys.readouterr().err


# -- many random variables ------------------------------------------------------------------------
@pytest.mark.slow
def test_sparse_on_the_25_link_arm_of_50_variables():
    # Absolute joint angles: the derivation of 25 joints in series nests its expressions
    # deeper than Python's compiler takes under pytest (benchmarks/bench_sparse.py runs it).
    a = arm(25, "normal", absolute=True)
    problem = mbuq.loads(problem_text(a))
    result = mbuq.propagate(problem, "sparse", seed=5)
    exact = moments(a)
    for name in ("x", "y"):
        q, (mean, std) = result["position", name], exact[name]
        assert abs(q.mean - mean) <= q.error_estimate.mean
        assert abs(q.std - std) <= q.error_estimate.std and abs(q.std - std) <= 1e-3 * std


@pytest.mark.slow
def test_sparse_on_100_random_variables():
    # Absolute joint angles keep the problem's expressions small (its derivation fast).
    a = arm(50, "uniform", absolute=True)
    problem = mbuq.loads(problem_text(a))
    result = mbuq.propagate(problem, "sparse", seed=6)
    assert len(result.random_variables) == 100 and result.samples == 2000
    skipped = [c for c in result.extra["sparse"]["candidates"] if c["status"] != "fitted"]
    assert skipped and skipped[0]["terms"] == 176851  # total degree 3: too large, skipped
    exact = moments(a)
    for name in ("x", "y"):
        q, (mean, std) = result["position", name], exact[name]
        assert abs(q.mean - mean) <= q.error_estimate.mean
        assert abs(q.std - std) <= q.error_estimate.std and abs(q.std - std) <= 1e-3 * std


def test_measured_input_candidates_stop_at_its_distinct_values():
    # Three measured values carry polynomials up to degree 2 only: sparse chooses its own
    # degrees, so its candidates stop there instead of failing after the solves.
    text = (EXAMPLES / "fourbar_tolerances.toml").read_text().replace(
        '{ distribution = "data", file = "data/fourbar_crank_lengths.csv", column = "L1" }',
        '{ distribution = "data", samples = [1.98, 2.0, 2.02] }')
    problem = mbuq.loads(text)
    result = mbuq.propagate(problem, "sparse", order=3, seed=1)
    assert result.basis.max_degrees[0] <= 2 and result.basis.max_degrees.max() == 3
    mc = mbuq.propagate(problem, "monte-carlo", samples=40_000, seed=2)
    for name in ("theta2", "theta3"):
        assert abs(result[name].mean - mc[name].mean) < 4 * mc[name].stderr_mean
        assert abs(result[name].std - mc[name].std) < 4 * mc[name].stderr_std

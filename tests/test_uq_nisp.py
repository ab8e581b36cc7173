"""Non-intrusive propagation (nisp, regression) against exact references.

References: tests/reference/fourbar.py (closed-form four-bar + Gauss quadrature), and
for every distribution family scipy.integrate.quad of a closed-form output against
the scipy.stats density.
"""


import numpy as np
import pytest
from scipy import integrate, stats

from conftest import EXAMPLES
from mbuq import propagate
from mbuq.errors import OptionError
from mbuq.io import loads
from reference import fourbar
from test_uq_galerkin import relative_errors


@pytest.fixture(scope="module")
def exact_2d():
    return fourbar.moments_2d()


@pytest.mark.parametrize("order", [2, 3, 4])
def test_nisp_at_least_as_accurate_as_galerkin(fourbar_2d, exact_2d, order):
    galerkin = relative_errors(propagate(fourbar_2d, "galerkin", order=order), exact_2d)
    nisp = relative_errors(propagate(fourbar_2d, "nisp", order=order), exact_2d)
    assert nisp[0] <= galerkin[0] and nisp[1] <= galerkin[1]


def test_nisp_grids(fourbar_2d, exact_2d):
    minimal = propagate(fourbar_2d, "nisp", order=4, nodes=5)
    assert minimal.nodes == 25
    sparse = propagate(fourbar_2d, "nisp", order=4, quadrature="smolyak")
    for result in (minimal, sparse):
        mean_err, std_err = relative_errors(result, exact_2d)
        assert mean_err < 1e-11 and std_err < 1e-8
    with pytest.raises(ValueError,
                       match=r"quadrature='simpson' .*expected one of \['tensor', 'smolyak'\]"):
        propagate(fourbar_2d, "nisp", order=2, quadrature="simpson")


def test_regression_converges_and_is_reproducible(fourbar_2d, exact_2d):
    errors = [relative_errors(propagate(fourbar_2d, "regression", order=p, seed=3), exact_2d)[1]
              for p in (1, 2, 3, 4, 5)]
    assert errors[-1] < 1e-5 and errors[-1] < errors[0] * 1e-3
    a = propagate(fourbar_2d, "regression", order=3, seed=11)
    b = propagate(fourbar_2d, "regression", order=3, seed=11)
    assert a.samples == b.samples == 30  # 3 x 10 terms
    np.testing.assert_array_equal(a["theta3"].coefficients, b["theta3"].coefficients)
    c = propagate(fourbar_2d, "regression", order=3)
    assert isinstance(c.seed, int)  # an unseeded run reports the seed it drew


FAMILY_PROBLEM = """
[parameters]
s = {spec}
[coordinates]
q = {{ driven = true, value = "0.8*s", velocity = "s", acceleration = 0.0 }}
[outputs]
x = "cos(q)"
"""

FAMILIES = [
    ('{ distribution = "uniform", low = 0.5, high = 1.5 }', stats.uniform(0.5, 1.0)),
    ('{ distribution = "normal", mean = 1.0, std = 0.1 }', stats.norm(1.0, 0.1)),
    ('{ distribution = "beta", alpha = 2.0, beta = 3.0, low = 0.5, high = 1.5 }',
     stats.beta(2.0, 3.0, loc=0.5, scale=1.0)),
    ('{ distribution = "exponential", rate = 10.0, shift = 0.9 }', stats.expon(0.9, 0.1)),
    ('{ distribution = "gamma", shape = 3.0, scale = 0.05, shift = 0.8 }',
     stats.gamma(3.0, loc=0.8, scale=0.05)),
]


def quad_moments(f, dist):
    low, high = dist.support()
    mean = integrate.quad(lambda s: f(s) * dist.pdf(s), low, high, epsabs=0, epsrel=1e-13)[0]
    var = integrate.quad(lambda s: (f(s) - mean) ** 2 * dist.pdf(s), low, high, epsabs=0,
                         epsrel=1e-13)[0]
    return mean, np.sqrt(var)


@pytest.mark.parametrize("spec, dist", FAMILIES, ids=[f[0].split('"')[1] for f in FAMILIES])
@pytest.mark.parametrize("method", ["galerkin", "projected-newton", "nisp", "regression"])
def test_every_family_every_pce_method(spec, dist, method):
    problem = loads(FAMILY_PROBLEM.format(spec=spec))
    options = {"seed": 0, "oversampling": 4} if method == "regression" else {}
    result = propagate(problem, method, order=8, **options)
    # x = cos(0.8 s), dx/dt = -sin(0.8 s) * s
    for level, f in (("position", lambda s: np.cos(0.8 * s)),
                     ("velocity", lambda s: -np.sin(0.8 * s) * s)):
        mean, std = quad_moments(f, dist)
        q = result[level, "x"]
        tolerance = 1e-5 if method == "regression" else 1e-9
        np.testing.assert_allclose(q.mean, mean, rtol=tolerance)
        np.testing.assert_allclose(q.std, std, rtol=100 * tolerance)


def test_regression_checks_assembly_in_the_tails_of_a_normal_parameter():
    # L2 ~ N(6, 0.9): the loop cannot close for L2 > 8.36 m (2.6 std out); the random
    # design points rarely go there, the Gauss-Hermite nodes do.
    from mbuq.errors import AssemblyError

    text = (EXAMPLES / "fourbar_1d.toml").read_text().replace(
        "L2 = 6.0", 'L2 = { distribution = "normal", mean = 6.0, std = 0.9 }')
    with pytest.raises(AssemblyError, match="L2="):
        propagate(loads(text), "regression", order=3, seed=1)


@pytest.mark.parametrize("options, expected", [
    ({"nodes": 1}, "nodes=1 is too few for order 2"),
    ({"nodes": 2}, "nodes=2 is too few for order 2"),
    ({"quadrature": "smolyak", "level": 1}, "level=1 is too low for order 2"),
])
def test_a_grid_too_coarse_for_the_order_is_refused(fourbar_1d, options, expected):
    # n Gauss nodes integrate f Λ_i exactly to degree 2n - 1: with n < p + 1 the top
    # coefficients alias (the UR5's joint std came out 1.99 rad instead of 5.2e-4).
    with pytest.raises(OptionError, match=expected):
        propagate(fourbar_1d, "nisp", order=2, **options)
    propagate(fourbar_1d, "nisp", order=2, nodes=3)  # the classical minimum runs

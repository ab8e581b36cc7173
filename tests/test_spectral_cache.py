"""What the PCE methods build once per basis and input law and share between runs (#15):
the grids, projection operators, physical nodes, corners and probes of the support."""

from types import SimpleNamespace

import numpy as np
import pytest

import mbuq
from conftest import EXAMPLES
from mbuq.engine.model import model_for
from mbuq.engine.spectral import SpectralSetup, basis_of
from mbuq.pce import Basis, GaussianCopula, InputLaw, Normal, Uniform


def _same_probes(a, b):
    for name in ("points", "variable", "low", "high", "bounded", "center"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def _fresh(model, basis, grid):
    """The setup built without the caches, as every run built it before."""
    setup = SpectralSetup.build(model, basis, grid)
    assert setup.support is None
    return setup, setup._corners(), setup._probes()


@pytest.mark.parametrize("correlated", [False, True])
def test_cached_support_equals_a_fresh_one(correlated):
    names = ("a", "b")
    marginals = (Uniform(1.8, 2.2), Normal(6.0, 0.02))
    copulas = (GaussianCopula(names, ((1.0, 0.8), (0.8, 1.0))),) if correlated else ()
    model = SimpleNamespace(inputs=InputLaw(names, marginals, copulas))
    basis = Basis(list(model.inputs.germs), 3)
    cached = SpectralSetup.on(model, basis)
    again = SpectralSetup.on(model, basis)
    assert again.support[1] is cached.support[1]  # built once
    fresh, corners, probes = _fresh(model, basis, cached.grid)
    for name in ("design", "projector", "points"):
        np.testing.assert_array_equal(getattr(cached, name), getattr(fresh, name))
        assert not getattr(cached, name).flags.writeable  # shared: read-only
    np.testing.assert_array_equal(cached.support[0], corners)
    _same_probes(cached.support[1], probes)


def test_another_input_law_gets_its_own_support():
    # Equal germs (standard normals), so one basis; the copula maps them elsewhere.
    names = ("a", "b")
    marginals = (Normal(0.0, 1.0), Normal(0.0, 1.0))
    plain = SimpleNamespace(inputs=InputLaw(names, marginals))
    coupled = SimpleNamespace(inputs=InputLaw(
        names, marginals, (GaussianCopula(names, ((1.0, 0.9), (0.9, 1.0))),)))
    assert plain.inputs.germs == coupled.inputs.germs
    basis = Basis(list(plain.inputs.germs), 2)
    a, b = SpectralSetup.on(plain, basis), SpectralSetup.on(coupled, basis)
    assert not np.array_equal(a.points, b.points)
    assert not np.array_equal(a.support[1].points, b.support[1].points)
    for setup, model in ((a, plain), (b, coupled)):
        fresh, corners, probes = _fresh(model, basis, setup.grid)
        np.testing.assert_array_equal(setup.points, fresh.points)
        _same_probes(setup.support[1], probes)


def test_runs_share_the_basis_of_a_problem():
    problem = mbuq.load(EXAMPLES / "fourbar_2d.toml")
    first, second = (basis_of(model_for(problem), 3) for _ in range(2))
    assert first is second
    assert basis_of(model_for(problem), 2) is not first
    # The grids of nisp's options are kept apart on it.
    setups = [SpectralSetup.on(model_for(problem), first, *spec)
              for spec in (("tensor", None, None), ("tensor", 4, None), ("smolyak", None, 3))]
    assert [s.n_nodes for s in setups] == [49, 16, setups[2].grid.n_nodes]
    assert setups[2].grid.kind == "smolyak"

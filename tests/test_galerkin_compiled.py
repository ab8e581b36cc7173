"""The intrusive schemes on compiled kernels (#15) against the same schemes on numpy.

Reference: ``backend="numpy"`` of the same call, itself tested against closed forms and
the per-time-step scheme (tests/test_galerkin_batched.py, tests/test_control_nominal.py).
The compiled kernels evaluate the same expressions in another order of operations, so
every coefficient must agree to 1e-12 of its quantity's largest (the kinematic Newton
solves stop at the same iterate to rounding; the control state system is integrated with
adaptive steps, which carry the rounding differences along the motion), with the same
Newton iteration counts. Also: the backend option's selection and errors, the generated
source (no text of the problem in it), the verified cache and the compiling notice.
"""

from pathlib import Path

import numpy as np
import pytest

import mbuq
from mbuq import compiled, propagate
from mbuq.compiled import loader, pointwise
from mbuq.errors import MissingDependencyError
from mbuq.models import closed_loop

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
needs_numba = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")

INTEGRAL = """
name = "one link under PID computed torque, nominal controller"
[parameters]
m = { distribution = "uniform", low = 0.9, high = 1.1 }
l = 0.5
g = 9.81
[coordinates]
theta = { driven = true }
[dynamics]
kinetic = "m*l**2*theta_dot**2/6"
potential = "m*g*l/2*sin(theta)"
[trajectory]
theta = "sin(t)"
[control]
law = "computed-torque"
kp = [25.0]
kd = [10.0]
ki = [4.0]
initial_error = [0.05]
controller_model = "nominal"
[time]
start = 0.0
stop = 1.0
steps = 11
"""


def assert_same(reference, compiled_result, rtol=1e-12):
    """Every coefficient within ``rtol`` of its quantity's largest."""
    assert compiled_result.extra["backend"] == "numba"
    assert reference.extra["backend"] == "numpy"
    for key in ("newton_iterations", "node_solves"):
        assert compiled_result.extra.get(key) == reference.extra.get(key)
    for level, quantities in reference.results.items():
        for name, want in quantities.items():
            got = compiled_result.results[level][name].coefficients
            scale = np.max(np.abs(want.coefficients), initial=0.0)
            np.testing.assert_allclose(got, want.coefficients, rtol=0, atol=rtol * scale,
                                       err_msg=f"{level} {name}")


def both(problem, method, **options):
    """The numpy and the compiled run of one scheme (compiled node solves too, for a
    kinematic chain: its ``extra["node_solves"]`` says which)."""
    reference = propagate(problem, method, backend="numpy", **options)
    fast = propagate(problem, method, backend="numba", **options)
    if "node_solves" in fast.extra and problem.kind == "kinematic":
        assert fast.extra["node_solves"] == "numba" or not problem.symbolic.u_index
        fast.extra["node_solves"] = reference.extra["node_solves"]
    return reference, fast


@needs_numba
@pytest.mark.parametrize("method", ["galerkin", "projected-newton"])
@pytest.mark.parametrize("name, order", [
    ("fourbar_2d.toml", 3), ("slider_crank.toml", 2),
    pytest.param("fourbar_torque.toml", 1, marks=pytest.mark.slow)])
def test_kinematic_schemes(name, order, method):
    """One configuration, a motion, and a motion with bodies (forces and reactions)."""
    assert_same(*both(mbuq.load(EXAMPLES / name), method, order=order))


@needs_numba
@pytest.mark.parametrize("name, options", [
    ("two_link_ctc.toml", {"order": 2}),
    pytest.param("scara_ctc.toml", {"order": 1}, marks=pytest.mark.slow),
])
def test_control_state_system(name, options):
    """The nominal setting's Galerkin state system with its right-hand side compiled."""
    problem = mbuq.load(EXAMPLES / name)
    assert_same(*both(problem, "galerkin", controller_model="nominal", **options))


@needs_numba
def test_control_state_system_with_integral_action():
    assert_same(*both(mbuq.loads(INTEGRAL, source="pid.toml"), "galerkin", order=3))


def test_auto_backend(monkeypatch):
    """auto: numpy below the size from which compiling pays (a one-configuration four-bar),
    numpy with the reason where numba is missing; numba asked for without it is an
    error."""
    problem = mbuq.load(EXAMPLES / "fourbar_2d.toml")
    result = propagate(problem, "galerkin", order=2)
    assert (result.extra["backend"], result.extra["node_solves"]) == ("numpy", "numpy")
    assert "auto" in result.extra["backend_note"] and "auto" in result.extra["node_solves_note"]
    monkeypatch.setattr(loader, "available", lambda: False)
    monkeypatch.setattr(closed_loop, "STATE_COMPILED_FROM", 0)
    control = mbuq.loads(INTEGRAL, source="pid.toml")
    result = propagate(control, "galerkin", order=1)
    assert result.extra["backend"] == "numpy" and "numba" in result.extra["backend_note"]
    with pytest.raises(MissingDependencyError, match="backend='numba'"):
        propagate(problem, "galerkin", order=2, backend="numba")


@needs_numba
def test_generated_source_holds_no_problem_text(tmp_path, monkeypatch):
    """Names that would be code if pasted into the source never reach it."""
    monkeypatch.setenv("MBUQ_CACHE_DIR", str(tmp_path / "cache"))
    text = (EXAMPLES / "fourbar_1d.toml").read_text()
    problem = mbuq.loads(text, source=f'{tmp_path}/"""evil""".toml')
    kernel = pointwise.PointwiseKernel([problem.kernels.phi_u, problem.kernels.phi])
    source = kernel.code.source
    names = problem.parameter_names + problem.coordinate_names
    assert not any(name in source for name in names if len(name) > 2)
    assert "evil" not in source
    q = np.array([[np.pi / 3, 0.3, 1.2]])
    s = problem.parameter_values()[None, :]
    for got, want in zip(kernel.values(q, s), (problem.kernels.phi_u.numpy(q, s),
                                               problem.kernels.phi.numpy(q, s))):
        np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-15)


@needs_numba
def test_cached_module_is_verified_and_compiling_is_announced(tmp_path, monkeypatch, capsys):
    """A tampered cached module is rewritten before use; compiling longer than the notice
    delay is said on stderr."""
    monkeypatch.setenv("MBUQ_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(loader, "_MODULES", {})
    monkeypatch.setattr(loader, "NOTICE_AFTER", 0.0)
    problem = mbuq.load(EXAMPLES / "fourbar_1d.toml")
    code = pointwise.PointwiseKernel([problem.kernels.phi]).code
    path = tmp_path / f"mbuq_pw_{code.digest[:32]}.py"
    path.write_text("raise SystemExit('a tampered kernel must never be imported')\n")
    monkeypatch.setattr(loader, "_MODULES", {})
    found = pointwise.compiled_kernels(problem, problem.kernels, ["phi"], "the test problem")
    assert path.read_text() == code.source
    assert "compiling the numba kernels of the test problem" in capsys.readouterr().err
    q = np.array([[np.pi / 3, 0.3, 1.2], [1.0, 0.2, 1.0]])
    s = problem.parameter_values()[None, :]
    np.testing.assert_allclose(found.phi.numpy(q, s), problem.kernels.phi.numpy(q, s),
                               rtol=1e-14, atol=1e-15)


@needs_numba
def test_broadcasting_matches_numpy():
    """Group arrays varying along trailing batch axes, along leading ones (copied), and
    scalar groups, as :meth:`Kernel.numpy`."""
    problem = mbuq.load(EXAMPLES / "slider_crank.toml")
    kernels = pointwise.compiled_kernels(problem, problem.kernels, ["phi_u", "drive"],
                                         "the test problem")
    rng = np.random.default_rng(3)
    n, m = len(problem.symbolic.q), len(problem.symbolic.s)
    s = problem.parameter_values()[None, :] * (1 + 0.01 * rng.standard_normal((7, m)))
    q = rng.standard_normal((5, 7, n))
    np.testing.assert_allclose(kernels.phi_u.numpy(q, s), problem.kernels.phi_u.numpy(q, s),
                               rtol=1e-14, atol=1e-14)
    lead = s[:, None, :]                                   # (7, 1, m) against (7, 5, n)
    q2 = rng.standard_normal((7, 5, n))
    np.testing.assert_allclose(kernels.phi_u.numpy(q2, lead),
                               problem.kernels.phi_u.numpy(q2, lead), rtol=1e-14, atol=1e-14)
    times = np.linspace(0, 1, 4)[:, None]
    np.testing.assert_allclose(kernels.drive.numpy(s, times), problem.kernels.drive.numpy(s, times),
                               rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(kernels.drive.numpy(s, 0.5), problem.kernels.drive.numpy(s, 0.5),
                               rtol=1e-14, atol=1e-14)


@needs_numba
@pytest.mark.parametrize("name, order", [
    ("slider_crank.toml", 3), ("fourbar_2d.toml", 2),
    pytest.param("fourbar_torque.toml", 1, marks=pytest.mark.slow)])
def test_nisp_on_compiled_node_solves(name, order):
    """NISP's nodes solved by the compiled kernel: the same expansion (the node values
    agree to rounding, the forces and reactions are the numpy path's functions of them)."""
    reference, fast = (propagate(mbuq.load(EXAMPLES / name), "nisp", order=order,
                                 backend=backend) for backend in ("numpy", "numba"))
    assert (reference.extra["backend"], fast.extra["backend"]) == ("numpy", "numba")
    fast.extra.pop("newton_iterations", None)
    assert_same(reference, fast)


@needs_numba
def test_compiled_node_solves_hand_failures_to_the_numpy_path():
    """Samples the compiled kernel cannot settle (a loop that does not close for part of
    the range) are solved by the numpy path: the same statuses and values."""
    from mbuq.models import KinematicChain
    from reference.fourbar import failing_fourbar_text

    problem = mbuq.loads(failing_fourbar_text(), source="failing.toml")
    model = KinematicChain(problem)
    model.prepare()
    x = np.linspace(5.5, 7.5, 41)[None, :]
    want, got = model.solve(x), model.solve_compiled(x)
    assert np.any(want.status != 0) and np.array_equal(got.status, want.status)
    for level, values in want.values.items():
        np.testing.assert_allclose(got.values[level], values, rtol=1e-12, atol=1e-13,
                                   equal_nan=True)


def test_a_kind_without_compiled_node_solves_refuses_numba():
    from mbuq.errors import OptionError

    problem = mbuq.load(EXAMPLES / "ur5_tolerances.toml")
    with pytest.raises(OptionError, match="no compiled solver for quadrature nodes"):
        propagate(problem, "nisp", order=1, backend="numba")


@needs_numba
def test_the_compiled_scheme_runs_and_hands_back_what_it_cannot_finish(monkeypatch):
    """Square systems (for galerkin: small ones) are iterated by the compiled schemes; a
    time step they cannot finish (here: the iteration budget) sends the motion to the numpy
    scheme, whose error the run raises, the same as on numpy."""
    from mbuq.compiled import galerkin as compiled_galerkin
    from mbuq.errors import ConvergenceError

    finished = []
    solve = compiled_galerkin.CompiledGalerkin.solve

    def spy(self, *args, **kwargs):
        out = solve(self, *args, **kwargs)
        finished.append(out is not None)
        return out

    monkeypatch.setattr(compiled_galerkin.CompiledGalerkin, "solve", spy)
    problem = mbuq.load(EXAMPLES / "fourbar_2d.toml")
    for method in ("galerkin", "projected-newton"):
        finished.clear()
        propagate(problem, method, order=3, backend="numba")
        assert finished == [True]
    finished.clear()
    errors = []
    for backend in ("numpy", "numba"):  # galerkin takes 2 iterations here
        with pytest.raises(ConvergenceError) as info:
            propagate(problem, "galerkin", order=3, backend=backend, max_iter=1)
        errors.append(str(info.value))
    assert finished == [False] and errors[0] == errors[1]


def test_numba_where_nothing_is_compiled_is_an_error():
    """The plant setting's closed-form motion, a control problem's nodes and a robot's
    Galerkin scheme have no compiled kernels: asked for, that is said, not silently run on
    numpy."""
    from mbuq.errors import OptionError

    problem = mbuq.load(EXAMPLES / "two_link_ctc.toml")
    with pytest.raises(OptionError, match="closed-form motion"):
        propagate(problem, "galerkin", order=1, controller_model="plant", backend="numba")
    with pytest.raises(OptionError, match="no compiled solver for quadrature nodes"):
        propagate(problem, "nisp", order=1, backend="numba")
    robot = mbuq.load(EXAMPLES / "ur5_tolerances.toml")
    with pytest.raises(OptionError, match="robot's Galerkin scheme"):
        propagate(robot, "galerkin", order=1, backend="numba")


@needs_numba
def test_problems_are_freed_after_compiled_runs():
    """The compiled code is kept per problem, weakly: a problem no longer used goes."""
    import gc
    import weakref

    refs = []
    for name, options in (("fourbar_2d.toml", {}),
                          ("two_link_ctc.toml", {"controller_model": "nominal"})):
        problem = mbuq.load(EXAMPLES / name)
        propagate(problem, "galerkin", order=1, backend="numba", **options)
        refs.append(weakref.ref(problem))
        del problem
    gc.collect()
    assert [ref() for ref in refs] == [None, None]

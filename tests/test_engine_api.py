"""The public Python API and the engine's contract with models.

References: the four-bar's closed form integrated by Gauss-Legendre quadrature
(tests/reference/fourbar.py), and for the toy model below its analytic moments.
"""

import doctest
import re

import numpy as np
import pytest

import mbuq
from conftest import EXAMPLES
from mbuq.engine import METHODS, Model, Solution, register_model
from mbuq.engine.methods import methods_of, option_names
from mbuq.engine.model import MODEL_KINDS
from mbuq.errors import OptionError, ProblemFileError
from mbuq.model.options import ANALYSIS_KEYS, KINDS, METHOD_NAMES, OPTIONS, methods_for
from mbuq.models import ComputedTorqueLoop, KinematicChain
from mbuq.status import Status
from reference.fourbar import moments_1d

EXACT = moments_1d()


def test_top_level_names():
    for name in ("load", "loads", "propagate", "PropagationResult", "Uniform", "Normal",
                 "Beta", "Exponential", "Gamma", "pce", "__version__"):
        assert hasattr(mbuq, name), name
    assert mbuq.propagate is mbuq.engine.propagate


def test_package_faces_do_not_reexport_internals():
    import mbuq.kinematics
    import mbuq.model

    for face, hidden in ((mbuq.kinematics, ("TOL", "MAX_ITER", "ASSEMBLY_TOL", "solve_stacked")),
                         (mbuq.model, ("Kernel", "KernelSet")),
                         (mbuq.pce, ("triple_product", "galerkin_product", "galerkin_matrix")),
                         (mbuq, ("triple_product", "Kernel", "SpectralSetup"))):
        for name in hidden:
            assert name not in face.__all__, (face.__name__, name)


def test_registry_matches_the_declared_method_names():
    assert tuple(METHODS) == METHOD_NAMES
    for method in METHODS.values():
        for name in method.options:
            assert name in OPTIONS
    assert set(ANALYSIS_KEYS) <= set(OPTIONS) | {"method"}


@pytest.mark.parametrize("kind", KINDS)
def test_the_options_table_knows_what_each_model_takes(kind):
    # The loader checks [analysis] by kind from the table; the models must agree with it.
    cls = MODEL_KINDS[kind]
    assert list(methods_for(kind)) == [m for m in METHOD_NAMES if m in methods_of(cls)]
    specific = {n for n, o in OPTIONS.items() if set(o.kinds) != set(KINDS) and kind in o.kinds}
    schemes = set().union(*map(set, cls.intrusive.values()))
    # A scheme may take an option every kind has (backend: Monte Carlo's too).
    general = {n for n, o in OPTIONS.items() if set(o.kinds) == set(KINDS)}
    assert specific == (set(cls.options) | schemes) - general


@pytest.mark.parametrize("cls", [KinematicChain, ComputedTorqueLoop])
def test_every_method_refuses_an_unknown_option_and_lists_the_valid_ones(cls):
    problem = mbuq.load(EXAMPLES / ("fourbar_1d.toml" if cls is KinematicChain
                                    else "two_link_ctc.toml"))
    for name in methods_of(cls):
        valid = option_names(METHODS[name], cls)
        with pytest.raises(OptionError) as info:
            mbuq.propagate(problem, name, nodez=50)
        message = str(info.value)
        assert "nodez" in message and f"method {name!r}" in message
        assert ", ".join(sorted(valid)) in message
        # Both a TypeError (unexpected keyword) and a ValueError (mbuq run exits 2).
        assert isinstance(info.value, TypeError) and isinstance(info.value, ValueError)


def test_option_values_are_checked_by_the_option():
    problem = mbuq.load(EXAMPLES / "fourbar_1d.toml")
    with pytest.raises(OptionError, match=r"option order=-1 of method 'nisp': expected a "
                                          "non-negative integer"):
        mbuq.propagate(problem, "nisp", order=-1)
    with pytest.raises(OptionError, match="unknown method 'gallerkin'"):
        mbuq.propagate(problem, "gallerkin")


def test_unknown_analysis_key_is_a_problem_file_error(tmp_path, capsys):
    text = (EXAMPLES / "fourbar_1d.toml").read_text() + "nodez = 50\n"
    with pytest.raises(ProblemFileError, match=r"analysis\.nodez: unknown key for a kinematic "
                                               "problem; expected one of"):
        mbuq.loads(text, source="bad.toml")
    # Keys and methods of another kind are refused too.
    control = (EXAMPLES / "two_link_ctc.toml").read_text()
    assert "[analysis]" in control
    for extra, message in (("tol = 1e-9", "analysis.tol: unknown key for a control problem"),
                           ('method = "projected-newton"', "analysis.method = "
                            "'projected-newton': expected one of ['galerkin', 'nisp', "
                            "'regression', 'sparse', 'monte-carlo'] for a control "
                            "problem")):
        bad = control.replace("[analysis]", f"[analysis]\n{extra}", 1)
        bad = bad.replace('method = "galerkin"\n', "", 1) if "method" in extra else bad
        with pytest.raises(ProblemFileError, match=re.escape(message)):
            mbuq.loads(bad, source="c.toml")
    with pytest.raises(ProblemFileError, match="analysis.motion: unknown key for a kinematic"):
        mbuq.loads((EXAMPLES / "fourbar_1d.toml").read_text() + 'motion = "integrate"\n')
    path = tmp_path / "bad.toml"
    path.write_text(text)
    from mbuq.cli import main

    assert main(["check", str(path)]) == 2
    assert "analysis.nodez" in capsys.readouterr().err


def test_expansion_and_sample_follow_the_closed_form(fourbar_1d):
    result = mbuq.propagate(fourbar_1d, "galerkin", order=6)
    theta2 = result.expansion("position", "theta2")
    assert isinstance(theta2, mbuq.pce.PolynomialChaos)
    mean, std = EXACT["position"]["theta2"]
    np.testing.assert_allclose([theta2.mean, theta2.std], [mean, std], rtol=1e-9)
    draws = result.sample(200_000, seed=4)
    x = draws["position"]["theta2"]
    assert x.shape == (200_000,)
    # Monte Carlo on the expansion: within 4 standard errors of the exact moments.
    assert abs(x.mean() - mean) < 4 * std / np.sqrt(x.size)
    assert abs(x.std() - std) < 4 * std / np.sqrt(2 * x.size)
    # One draw for every quantity: the coupler point is a function of the same L1.
    assert draws["position"]["Cx"].shape == x.shape
    again = result.sample(10, seed=4)["position"]["theta2"]
    np.testing.assert_array_equal(again, result.sample(10, seed=4)["position"]["theta2"])


def test_monte_carlo_results_have_no_expansion(fourbar_1d):
    result = mbuq.propagate(fourbar_1d, "monte-carlo", samples=100, seed=1)
    with pytest.raises(ValueError, match="no polynomial chaos expansion"):
        result.expansion("position", "theta2")
    with pytest.raises(ValueError, match="no polynomial chaos expansion"):
        result.sample(10)


def test_levels_and_item_access(fourbar_1d):
    result = mbuq.propagate(fourbar_1d, "nisp", order=3)
    assert result.levels == ("position", "velocity", "acceleration")
    assert result["velocity"]["theta3"] is result["velocity", "theta3"]
    assert result["theta3"] is result["position", "theta3"]
    with pytest.raises(KeyError, match="no quantity 'omega' at level 'velocity'"):
        result["velocity", "omega"]


def test_plot_single_configuration_and_motion(fourbar_1d):
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = mbuq.propagate(fourbar_1d, "galerkin", order=3).plot(["theta2", "theta3"])
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    mc = mbuq.propagate(fourbar_1d, "monte-carlo", samples=1000, seed=1)
    own = Figure()
    ax = own.subplots()
    assert mc.plot("theta2", "velocity", ax=ax) is own
    crank = mbuq.load(EXAMPLES / "slider_crank.toml")
    motion = mbuq.propagate(crank, "nisp", order=2)
    fig = motion.plot(level="velocity")
    assert len(fig.axes) == len(motion.quantities)
    line = fig.axes[0].get_lines()[0]
    np.testing.assert_allclose(line.get_ydata(), motion["velocity", motion.quantities[0]].mean)
    with pytest.raises(KeyError, match="no level 'jerk'"):
        motion.plot(level="jerk")


def test_to_dataframe_long_form(fourbar_1d):
    pd = pytest.importorskip("pandas")
    result = mbuq.propagate(fourbar_1d, "galerkin", order=3)
    frame = result.to_dataframe()
    assert isinstance(frame, pd.DataFrame)
    assert len(frame) == 3 * len(result.quantities)
    row = frame[(frame.level == "velocity") & (frame.quantity == "theta2")].iloc[0]
    assert row["mean"] == pytest.approx(float(result["velocity", "theta2"].mean), rel=1e-15)
    assert "sobol_total_L1" in frame.columns
    crank = mbuq.load(EXAMPLES / "slider_crank.toml")
    motion = mbuq.propagate(crank, "monte-carlo", samples=200, seed=2)
    frame = motion.to_dataframe()
    assert len(frame) == 3 * len(motion.quantities) * motion.time.size
    assert {"stderr_mean", "stderr_std"} <= set(frame.columns)


def test_doctests_of_the_entry_points(monkeypatch):
    import mbuq.engine.propagation
    import mbuq.io.problem_file

    monkeypatch.chdir(EXAMPLES.parent)  # the examples name files relative to the repository
    for module in (mbuq.engine.propagation, mbuq.engine.result, mbuq.io.problem_file, mbuq):
        failures, attempted = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
        assert failures == 0 and attempted > 0, module.__name__


# -- a new problem kind plugs into the engine ---------------------------------------------
class Quadratic:
    """A problem definition of a kind no mbuq model knows: y = a x^2 with x ~ U[0, 1]."""

    kind = "test-quadratic"
    name = "quadratic"
    source = "<test>"
    analysis: dict = {}


@register_model
class QuadraticModel(Model):
    """Its model: one random variable, one quantity at one level, no intrusive scheme."""

    kind = "test-quadratic"
    options = ()
    levels = ("value",)
    quantities = ("y",)
    times = None

    def __init__(self, problem):
        super().__init__(problem)
        self.random_variables = ("x",)
        self.distributions = (mbuq.Uniform(0.0, 1.0),)

    def solve(self, x):
        x = np.asarray(x, dtype=float)
        y = 3.0 * x[0] ** 2
        status = np.where(np.isfinite(y), Status.OK, Status.INVALID_INPUT)[None, :]
        return Solution({"value": y[None, None, :]}, status)


def test_a_new_kind_runs_through_every_sampling_method():
    # E[3x^2] = 1, Var[3x^2] = 9/5 - 1 = 4/5 for x ~ U[0, 1].
    problem = Quadratic()
    assert methods_of(QuadraticModel) == ["monte-carlo", "nisp", "regression", "sparse"]
    for method, options in (("nisp", {"order": 2}), ("regression", {"order": 2, "seed": 1}),
                            ("sparse", {"order": 2, "seed": 1})):
        y = mbuq.propagate(problem, method, **options)["value", "y"]
        np.testing.assert_allclose([y.mean, y.std], [1.0, np.sqrt(0.8)], rtol=1e-12)
    mc = mbuq.propagate(problem, "monte-carlo", samples=40_000, seed=3)["value", "y"]
    assert abs(mc.mean - 1.0) < 4 * mc.stderr_mean
    assert abs(mc.std - np.sqrt(0.8)) < 4 * mc.stderr_std
    with pytest.raises(OptionError, match="unknown method 'galerkin' for test-quadratic"):
        mbuq.propagate(problem, "galerkin")

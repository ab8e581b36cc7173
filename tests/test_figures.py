"""Figure functions take ``ax=`` and return the figure; writing files is the caller's choice.

Every figure function of the report (control, study) and the engine's ``plot_result``
returns a :class:`matplotlib.figure.Figure`: a new one (pyplot-free) without ``ax``, the
caller's with it — and then it leaves the caller's figure title and layout alone. The
bands drawn by :func:`mbuq.engine.plotting.draw_bands` hold the result's mean.
"""

import dataclasses

import numpy as np
import pytest

import mbuq
from conftest import EXAMPLES
from mbuq.studies.study import run_study

pytest.importorskip("matplotlib")

from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from mbuq.engine.plotting import draw_bands, plot_result  # noqa: E402
from mbuq.report import control, study_figures  # noqa: E402

CONTROL = [  # (figure function, level, label of the mean line)
    (control.trajectories_figure, "position", "mean q"),
    (control.forces_figure, "force", "mean f"),
    (control.tracking_error_figure, "error", "mean e"),
]


def suptitle(fig):
    """The figure's title text ("" when none), for matplotlib 3.7 too."""
    return fig._suptitle.get_text() if fig._suptitle is not None else ""


def mean_line(ax, label="mean"):
    lines = [line for line in ax.get_lines() if line.get_label() == label]
    assert len(lines) == 1, [line.get_label() for line in ax.get_lines()]
    return lines[0]


@pytest.fixture(scope="module")
def ctc_problem():
    return mbuq.load(EXAMPLES / "two_link_ctc.toml")


@pytest.fixture(scope="module")
def ctc(ctc_problem):
    return mbuq.propagate(ctc_problem, "galerkin", order=1)


@pytest.fixture(scope="module")
def point_study():
    """One configuration: the four-bar, position level only."""
    return run_study(mbuq.load(EXAMPLES / "fourbar_1d.toml"), "1,2", "100",
                     levels=("position",), reference="nisp:6")


@pytest.fixture(scope="module")
def motion_study():
    """Over a motion: the slider-crank, position level only."""
    return run_study(mbuq.load(EXAMPLES / "slider_crank.toml"), "1,2", "100",
                     levels=("position",), reference="nisp:4")


# -- draw_bands ---------------------------------------------------------------------------
def test_draw_bands_draws_the_mean_and_two_bands():
    ax = Figure().subplots()
    t = np.linspace(0.0, 1.0, 11)
    mean, std = np.sin(t), 0.1 + t
    line = draw_bands(ax, t, mean, std, label="mean x", color="C3")
    np.testing.assert_allclose(line.get_ydata(), mean)
    assert line.get_label() == "mean x"
    bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert [b.get_label() for b in bands] == ["±2σ", "±1σ"]
    for band, k in zip(bands, (2, 1)):
        y = band.get_paths()[0].vertices[:, 1]
        assert np.isclose(y.max(), (mean + k * std).max())
        assert np.isclose(y.min(), (mean - k * std).min())


# -- plot_result --------------------------------------------------------------------------
def test_plot_result_new_figure_is_pyplot_free_constrained_and_titled(ctc):
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    fig = plot_result(ctc, level="force")
    assert plt.get_fignums() == before  # no pyplot figure made
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    assert fig.get_layout_engine() is not None  # constrained, not tight_layout
    assert ctc.problem in suptitle(fig).replace("\n", " ")
    for ax, name in zip(fig.axes, ctc.results["force"]):
        np.testing.assert_allclose(mean_line(ax).get_ydata(), ctc["force", name].mean)


def test_plot_result_leaves_the_callers_figure_alone(ctc):
    own = Figure()
    axes = own.subplots(1, 2)
    assert plot_result(ctc, level="position", ax=axes) is own
    assert suptitle(own) == "" and own.get_layout_engine() is None
    for ax, name in zip(axes, ctc.results["position"]):
        np.testing.assert_allclose(mean_line(ax).get_ydata(), ctc["position", name].mean)
    with pytest.raises(ValueError, match="1 axes for 2 quantities"):
        plot_result(ctc, level="position", ax=Figure().subplots())


def test_plot_result_wraps_a_long_problem_name(ctc):
    long = dataclasses.replace(ctc, problem="a two-link arm under computed torque control "
                                            "with random link masses and lengths, " * 3)
    fig = plot_result(long, "theta1")
    lines = suptitle(fig).split("\n")
    assert len(lines) > 1
    assert max(map(len, lines)) <= 11 * fig.get_figwidth()


# -- control figures ----------------------------------------------------------------------
@pytest.mark.parametrize("function, level, label", CONTROL)
def test_control_figure_new(ctc, function, level, label):
    fig = function(ctc)
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    assert ctc.problem in suptitle(fig)
    for ax, name in zip(fig.axes, ctc.results[level]):
        line = mean_line(ax, label)
        np.testing.assert_allclose(line.get_xdata(), ctc.time)
        np.testing.assert_allclose(line.get_ydata(), ctc[level, name].mean)


@pytest.mark.parametrize("function, level, label", CONTROL)
def test_control_figure_into_given_axes(ctc, function, level, label):
    own = Figure()
    axes = own.subplots(2, 1)
    assert function(ctc, ax=axes) is axes[0].figure
    assert suptitle(own) == ""
    for ax, name in zip(axes, ctc.results[level]):
        np.testing.assert_allclose(mean_line(ax, label).get_ydata(), ctc[level, name].mean)
    with pytest.raises(ValueError, match="3 axes for 2 joints"):
        function(ctc, ax=Figure().subplots(3, 1))


def test_trajectories_figure_draws_the_desired_trajectory(ctc, ctc_problem):
    axes = Figure().subplots(2, 1)
    control.trajectories_figure(ctc, ctc_problem, ax=axes)
    desired = ctc_problem.dynamics_model.desired(np.asarray(ctc.time))[:, 0]
    for j, ax in enumerate(axes):
        np.testing.assert_allclose(mean_line(ax, "desired q_d").get_ydata(), desired[:, j])
    assert axes[0].get_ylabel() == "θ1 (rad)"


def test_plot_control_writes_the_three_files(ctc, ctc_problem, tmp_path):
    written = control.plot_control(ctc, tmp_path / "figs", ctc_problem, dpi=40)
    assert [p.name for p in written] == list(control.FILES)
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in written)


# -- study figures ------------------------------------------------------------------------
def test_study_figures_new(point_study, motion_study):
    for study in (point_study, motion_study):
        figures = [study_figures.convergence_figure(study, "position"),
                   study_figures.values_figure(study, "position"),
                   study_figures.accuracy_time_figure(study)]
        if study.timed:
            figures.append(study_figures.error_time_figure(study, "position"))
        for fig in figures:
            assert isinstance(fig, Figure) and study.problem in suptitle(fig)
        assert figures[0].legends  # one legend below the panels


@pytest.mark.parametrize("name, shape", [("convergence_figure", (2, 2)),
                                         ("values_figure", (2, 2)),
                                         ("error_time_figure", (2, 2)),
                                         ("accuracy_time_figure", (1, 2))])
def test_study_figure_into_given_axes(motion_study, name, shape):
    own = Figure()
    axes = own.subplots(*shape, squeeze=False)
    args = (motion_study,) if name == "accuracy_time_figure" else (motion_study, "position")
    assert getattr(study_figures, name)(*args, ax=axes) is axes[0, 0].figure
    assert suptitle(own) == "" and not own.legends  # the caller's figure is left alone
    assert all(ax.has_data() for ax in axes.flat)
    with pytest.raises(ValueError, match="3 axes for"):
        getattr(study_figures, name)(*args, ax=Figure().subplots(1, 3))


def test_values_figure_lines_hold_the_means(motion_study):
    axes = Figure().subplots(2, 2, squeeze=False)
    study_figures.values_figure(motion_study, "position", ax=axes)
    reference = motion_study.reference.result
    for row, name in enumerate(motion_study.levels["position"]):
        ax = axes[row, 0]  # the mean column
        np.testing.assert_allclose(mean_line(ax, "reference").get_ydata(),
                                   reference["position", name].mean)
        for run in motion_study.runs:
            np.testing.assert_allclose(mean_line(ax, run.label).get_ydata(),
                                       run.result["position", name].mean)


def test_convergence_figure_lines_hold_the_errors(point_study):
    fig = study_figures.convergence_figure(point_study, "position")
    axes = np.asarray(fig.axes).reshape(4, 2)
    for row, name in enumerate(point_study.levels["position"]):
        line = mean_line(axes[row, 0], "mean")
        expected = [max(r.errors["position"][name]["mean"], study_figures.ERROR_FLOOR)
                    for r in point_study.pce_runs]
        np.testing.assert_allclose(line.get_xdata(), [1, 2])
        np.testing.assert_allclose(line.get_ydata(), expected)


@pytest.mark.slow  # in CI's `pytest -m slow` run; seconds each
def test_study_figures_writes_the_same_files(motion_study, tmp_path):
    paths = study_figures.study_figures(motion_study, tmp_path)
    assert sorted(p.name for p in paths) == sorted(
        ["convergence_position.png", "values_position.png", "error_time_position.png",
         "accuracy_vs_time.png"])
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in paths)

"""Studies (`mbuq study`, `mbuq reproduce`): tables and JSON agree with the underlying
propagation runs; every figure is written; flags are validated."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

import mbuq
from conftest import EXAMPLES
from mbuq import propagate
from mbuq.cli import main
from mbuq.errors import StudyError
from mbuq.report.study_output import write_study
from mbuq.studies.study import (
    exact_reference_settings,
    parse_orders,
    parse_reference,
    parse_samples,
    relative_error,
    run_study,
)


@pytest.fixture(scope="module")
def fourbar():
    return mbuq.load(EXAMPLES / "fourbar_1d.toml")


@pytest.fixture(scope="module")
def study(fourbar):
    return run_study(fourbar, [1, 2, 3], [200, 2000], seed=7)


@pytest.fixture(scope="module")
def written(study, tmp_path_factory):
    return write_study(study, tmp_path_factory.mktemp("study"))


def test_parsers_accept_thesis_style_counts():
    assert parse_orders("3,1,2,2") == [1, 2, 3]
    assert parse_samples("1e4,1e5, 500") == [500, 10_000, 100_000]
    assert parse_samples("none") == []
    assert parse_reference("exact") == ("exact", None)
    assert parse_reference("monte-carlo:1e7") == ("monte-carlo", 10**7)
    assert parse_reference("nisp:12") == ("nisp", 12)


@pytest.mark.parametrize("text", ["", "1,,2", "1.5", "0", "-1", "two"])
def test_bad_orders_raise_with_the_value(text):
    with pytest.raises(StudyError, match="--orders"):
        parse_orders(text)


@pytest.mark.parametrize("text", ["1e4,0.5", "0", "-10", "many", "1e400"])
def test_bad_samples_raise_with_the_value(text):
    with pytest.raises(StudyError, match="--samples"):
        parse_samples(text)


@pytest.mark.parametrize("text", ["closed-form", "foo:3", "nisp", "nisp:x", "monte-carlo:0"])
def test_bad_reference_raises(text):
    with pytest.raises(StudyError, match="--reference"):
        parse_reference(text)


def test_exact_reference_exceeds_every_order():
    assert exact_reference_settings(1, 4) == (10, 14)
    order, nodes = exact_reference_settings(4, 3)
    assert order == 9 and nodes >= order + 1 and nodes**4 <= 30_000
    # capped grid: fewer nodes and a lower order, still above the studied ones
    order, nodes = exact_reference_settings(4, 3, max_nodes=1300)
    assert (order, nodes) == (5, 6)


def test_relative_error_definitions():
    assert relative_error(1.1, 1.0) == pytest.approx(0.1)
    # over a motion: largest error over the largest reference magnitude
    ref = np.array([1.0, -2.0, 0.0])
    assert relative_error(ref + [0.0, 0.1, 0.3], ref) == pytest.approx(0.15)
    # a zero std (deterministic quantity) has no relative error
    assert relative_error(1e-18, 0.0, "std", ref_mean=1.0) is None
    assert relative_error(1e-17, 1e-16, "std", ref_mean=1.0) is None


def test_study_matches_independent_propagate_runs(study, fourbar):
    # The study's numbers are those of plain propagate calls with the same options.
    again = propagate(fourbar, "galerkin", order=2)
    run = next(r for r in study.runs if r.label == "order 2")
    for level, names in study.levels.items():
        for name in names:
            np.testing.assert_allclose(run.result[level, name].std, again[level, name].std,
                                       rtol=1e-12)
    mc = propagate(fourbar, "monte-carlo", samples=2000, seed=7 + 1)
    run = next(r for r in study.runs if r.label == "MC 2e3")
    np.testing.assert_allclose(run.result["theta3"].mean, mc["theta3"].mean, rtol=1e-12)
    ref = propagate(fourbar, "nisp", order=9, nodes=13)
    np.testing.assert_allclose(study.reference.result["velocity", "theta2"].std,
                               ref["velocity", "theta2"].std, rtol=1e-12)
    assert "order 9, 13 nodes" in study.reference.description


def test_pce_converges_and_beats_monte_carlo(study):
    pce = [r.max_error("std") for r in study.pce_runs]
    assert pce[0] > pce[1] > pce[2]
    assert pce[2] < 1e-6
    assert all(r.max_error("std") > pce[2] for r in study.mc_runs)
    assert study.reference.check < 1e-12


@pytest.mark.slow  # in CI's `pytest -m slow` run; seconds each
def test_json_and_tables_agree_with_the_runs(study, written):
    doc = json.loads(Path(written["json"]).read_text())
    assert doc["orders"] == [1, 2, 3] and doc["samples"] == [200, 2000]
    assert doc["reference"]["spec"] == "exact"
    for entry, run in zip(doc["runs"], study.runs):
        assert entry["label"] == run.label
        assert entry["wall_time_s"] == run.result.wall_time_s
        for level, names in study.levels.items():
            for name in names:
                got = entry["results"][level][name]
                assert got["mean"] == pytest.approx(float(run.result[level, name].mean),
                                                    rel=1e-15)
                assert got["rel_error_std"] == run.errors[level][name]["std"]
    # CSV: full precision, same numbers
    with open(Path(written["json"]).parent / "values_position.csv") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    col = header.index("std theta3 [rad]")
    by_method = {row[0]: row for row in rows[1:]}
    assert float(by_method["order 3"][col]) == float(study.runs[2].result["theta3"].std)
    assert float(by_method["reference"][col]) == float(study.reference.result["theta3"].std)
    with open(Path(written["json"]).parent / "errors_acceleration.csv") as f:
        rows = list(csv.reader(f))
    col = rows[0].index("rel. error std theta2")
    assert float(rows[2][col]) == study.runs[1].errors["acceleration"]["theta2"]["std"]
    text = Path(written["tables"]).read_text()
    assert "Computation times" in text and "| order 3 |" in text and "| MC 2e3 |" in text


@pytest.mark.slow  # in CI's `pytest -m slow` run; seconds each
def test_every_figure_is_written(written, study):
    names = {Path(p).name for p in written["figures"]}
    for level in study.levels:
        assert f"convergence_{level}.png" in names
        assert f"values_{level}.png" in names
    assert "accuracy_vs_time.png" in names
    for path in written["figures"]:
        data = Path(path).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_accuracy_figure_labels_never_overlap():
    # PCE orders with the same error and nearly the same time (the control study's mean,
    # at the reference's ODE-tolerance floor) share one label instead of printing over
    # each other; a narrow log axis labels only powers of ten.
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mbuq.report.study_figures import _annotate_points, _whole_decades

    fig, ax = plt.subplots(layout="constrained")
    t, e = [1.30e-2, 1.36e-2, 1.56e-2, 1.0], [5.9e-11, 5.9e-11, 6.0e-11, 1e-3]
    ax.plot(t, e)
    ax.set_xscale("log")
    ax.set_yscale("log")
    _whole_decades(ax)
    fig.draw_without_rendering()
    _annotate_points(ax, t, e, ["order 1", "order 2", "order 3", "MC 1e3"], "k")
    texts = sorted(a.get_text() for a in ax.texts)
    assert texts == ["1e3", "P1, P2, P3"]
    lo, hi = ax.get_xlim()
    assert np.log10(lo) == int(np.log10(lo)) and np.log10(hi) == int(np.log10(hi))
    plt.close(fig)


def test_motion_study_drops_deterministic_quantities_and_plots_over_time(tmp_path):
    scara = mbuq.load(EXAMPLES / "scara_kinematics.toml")
    s = run_study(scara, [1, 2], "3", grid=True, reference="nisp:4")
    # the driven joints' offsets are constant: random in position, deterministic in velocity
    assert "theta1" in s.levels["position"] and "theta1" not in s.levels["velocity"]
    assert s.deterministic["velocity"] == ("theta1", "theta2")
    assert s.mc_runs[0].result.samples == 3**4 and s.mc_runs[0].label == "MC 3⁴"
    out = write_study(s, tmp_path, figures=False)
    doc = json.loads(out["json"].read_text())
    assert len(doc["time"]) == 41
    assert len(doc["runs"][0]["results"]["position"]["x4"]["std"]) == 41
    assert "max over time" in doc["relative_error"]


@pytest.mark.slow  # in CI's `pytest -m slow` run; seconds each
def test_control_study_drops_round_off_levels_and_checks_only_studied_quantities():
    # Every level studied (no `levels=`): the joint motion is deterministic in the plant
    # setting, and theta4 starts on its trajectory, so its tracking error is solver
    # tolerance (mean ~1e-12 rad, std ~1e-17) in the reference and exactly 0 in Galerkin.
    # It must not be studied as a random quantity (it gave a relative error of 1 at
    # every order), nor enter the reference's self-check.
    ctc = mbuq.load(EXAMPLES / "scara_ctc.toml")
    s = run_study(ctc, [1, 2], "none", exact_max_nodes=300)
    assert list(s.levels) == ["force"]
    assert "theta4" in s.deterministic["error"]
    assert s.pce_runs[1].max_error("std") < 1e-8
    assert s.reference.check is not None and s.reference.check < 1e-3
    # the reference integrates every node with tight tolerances: the order-2 forces' std
    # error is the truncation's (~2e-10), not the ODE solver's floor (~6e-11 at rtol 1e-10)
    assert "rtol 1e-12" in s.reference.description
    assert s.pce_runs[1].max_error("mean") < 1e-11


def test_cli_study_writes_outputs_and_validates_flags(tmp_path, capsys):
    file = str(EXAMPLES / "fourbar_1d.toml")
    out = tmp_path / "s"
    assert main(["study", file, "--orders", "1,2", "--samples", "100", "--out", str(out),
                 "--no-figures", "--reference", "nisp:8"]) == 0
    printed = capsys.readouterr().out
    assert "| order 2 |" in printed and "reference: nisp, order 8" in printed
    assert (out / "study.json").is_file() and (out / "times.csv").is_file()
    for flags, needle in [(["--orders", "1,x"], "--orders"),
                          (["--samples", "1e4,abc"], "--samples"),
                          (["--reference", "closed-form"], "--reference"),
                          (["--method", "monte-carlo"], "invalid choice: 'monte-carlo'")]:
        try:  # the library refuses values; argparse refuses a method outside the choices
            code = main(["study", file, "--out", str(out), "--no-figures"] + flags)
        except SystemExit as stop:
            code = stop.code
        assert code == 2
        assert needle in capsys.readouterr().err


def test_unwritable_output_exits_2_without_traceback(tmp_path, capsys):
    # --out below a plain file: a usage error, told before any study runs.
    blocker = tmp_path / "file"
    blocker.write_text("")
    file = str(EXAMPLES / "fourbar_1d.toml")
    assert main(["study", file, "--orders", "1", "--samples", "none", "--no-figures",
                 "--out", str(blocker / "out")]) == 2
    err = capsys.readouterr().err
    assert "mbuq: error:" in err and "Not a directory" in err and "Traceback" not in err
    assert main(["reproduce", "--smoke", "--out", str(blocker / "out"),
                 "--examples", str(EXAMPLES)]) == 2
    assert "Not a directory" in capsys.readouterr().err


@pytest.mark.slow  # in CI's `pytest -m slow` run; seconds each
def test_reproduce_smoke_end_to_end(tmp_path, capsys):
    # The reduced variant of `mbuq reproduce --quick` (same code path, tiny counts).
    assert main(["reproduce", "--smoke", "--out", str(tmp_path),
                 "--examples", str(EXAMPLES)]) == 0
    report = (tmp_path / "report.md").read_text()
    assert "MATLAB on 2016 hardware" in report
    assert "Times against the thesis" in report
    # Every study ran (a failing one fails the reproduction): none is skipped.
    for key in ("fourbar_1d", "fourbar_2d", "scara_kinematics", "scara_ctc", "fourbar_torque"):
        assert (tmp_path / key / "study.json").is_file()
        assert (tmp_path / key / "accuracy_vs_time.png").stat().st_size > 10_000
        assert f"({key}/accuracy_vs_time.png)" in report
    assert "Skipped" not in report
    assert (tmp_path / "scara_ctc" / "convergence_force.png").is_file()
    for name in ("trajectories.png", "forces.png", "tracking_error.png"):
        assert (tmp_path / "scara_ctc" / name).stat().st_size > 10_000
    assert "(scara_ctc/forces.png)" in report
    assert (tmp_path / "fourbar_torque" / "convergence_force.png").is_file()
    assert "The other levels (acceleration, position, reaction, velocity) are random" in report
    assert "(5 studies)" in capsys.readouterr().out


def test_a_failing_study_fails_the_reproduction(tmp_path, capsys):
    # A four-bar whose crank cannot assemble over part of its support: reproduce stops with
    # the study's error (exit 3) instead of writing a report without that study.
    examples = tmp_path / "examples"
    examples.mkdir()
    for path in EXAMPLES.glob("*.toml"):
        (examples / path.name).write_text(path.read_text())
    text = (EXAMPLES / "fourbar_1d.toml").read_text()
    broken = text.replace("low = 1.8, high = 2.2", "low = 1.8, high = 12.0")
    assert broken != text
    (examples / "fourbar_1d.toml").write_text(broken)
    assert main(["reproduce", "--smoke", "--out", str(tmp_path / "out"),
                 "--examples", str(examples)]) == 3
    assert "cannot be assembled" in capsys.readouterr().err
    assert not (tmp_path / "out" / "report.md").exists()


def test_reproduce_bad_examples_dir_exits_2(tmp_path, capsys):
    assert main(["reproduce", "--smoke", "--out", str(tmp_path),
                 "--examples", str(tmp_path)]) == 2
    assert "examples directory" in capsys.readouterr().err

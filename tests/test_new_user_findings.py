"""Findings of a new user's tour of the measured/correlated inputs, quantiles and reports."""

import pytest

import mbuq
from conftest import EXAMPLES
from mbuq.cli import EXIT_OK, EXIT_USAGE, main
from mbuq.errors import OptionError, OutputPathError
from mbuq.io.atomic import prepare_output_dir

FOURBAR = str(EXAMPLES / "fourbar_1d.toml")


def test_report_into_a_file_is_refused_before_the_run(tmp_path, capsys):
    # `--report DIR` naming an existing file used to run the whole analysis, print its
    # table, and only then fail with "file system error on 'x': File exists".
    target = tmp_path / "not_a_folder"
    target.write_text("keep me\n")
    assert main(["run", FOURBAR, "--order", "2", "--report", str(target)]) == EXIT_USAGE
    captured = capsys.readouterr()
    assert captured.out == ""                        # nothing ran, no table
    assert str(target) in captured.err and "not a folder" in captured.err
    assert target.read_text() == "keep me\n"


def test_report_creates_a_new_nested_folder(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    out = tmp_path / "figs" / "run1"
    assert main(["run", FOURBAR, "--order", "2", "--quiet", "--report", str(out)]) == EXIT_OK
    assert sorted(p.name for p in out.iterdir()) == [
        "density_acceleration.png", "density_position.png", "density_velocity.png"]


def test_prepare_output_dir(tmp_path):
    prepare_output_dir(tmp_path / "a" / "b")
    assert (tmp_path / "a" / "b").is_dir()
    prepare_output_dir(tmp_path / "a")               # an existing folder is fine
    (tmp_path / "f").write_text("")
    with pytest.raises(OutputPathError, match="not a folder"):
        prepare_output_dir(tmp_path / "f")


def test_draws_without_quantiles_or_exceed_is_refused(capsys):
    # draws alone changed nothing and was silently accepted; options are strict.
    problem = mbuq.load(FOURBAR)
    with pytest.raises(OptionError, match="draws"):
        mbuq.propagate(problem, "galerkin", order=2, draws=1000)
    assert main(["run", FOURBAR, "--order", "2", "--draws", "1000"]) == EXIT_USAGE
    assert "quantiles" in capsys.readouterr().err
    # with an exceedance it is taken
    result = mbuq.propagate(problem, "galerkin", order=2, draws=1000, exceed="theta3>1.13")
    assert result.extra["answers"]["draws"] == 1000


def test_a_level_the_problem_does_not_have_is_named(capsys):
    # fourbar_1d has no bodies: "force.theta3" named a level it lacks, and was reported
    # as an unknown quantity of the position level.
    problem = mbuq.load(FOURBAR)
    with pytest.raises(OptionError, match="no level 'force' in this problem; its levels are "
                                          "position, velocity, acceleration"):
        mbuq.propagate(problem, "nisp", order=2, exceed="force.theta3>1")
    assert main(["run", FOURBAR, "--exceed", "force.theta3>1"]) == EXIT_USAGE
    assert "no level 'force'" in capsys.readouterr().err
    ok = mbuq.propagate(problem, "nisp", order=2, exceed="velocity.theta3>1.4")
    assert "velocity.theta3>1.4" in ok["velocity", "theta3"].exceedance

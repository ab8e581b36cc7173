"""`mbuq run`: table, JSON to stdout and to a file, exit statuses, dropped failures."""

import json
import os
import stat
from pathlib import Path

import pytest

from conftest import EXAMPLES
from mbuq.cli import EXIT_FAILED, EXIT_OK, EXIT_USAGE, main
from reference.fourbar import failing_fourbar_text

FOURBAR = str(EXAMPLES / "fourbar_1d.toml")
MC = ["--method", "monte-carlo", "--samples", "2000", "--seed", "1"]
#: Top-level keys of the run JSON (docs/propagation.md) for one configuration without
#: failures; a motion adds "time", failures add "failed" and "dropped", quadrature
#: methods "nodes".
KEYS = {"problem", "method", "order", "terms", "samples", "seed", "wall_time_s",
        "setup_time_s", "random_variables", "extra", "results"}


def failing_file(tmp_path):
    path = tmp_path / "failing.toml"
    path.write_text(failing_fourbar_text())
    return str(path)


def test_table(capsys):
    assert main(["run", FOURBAR, *MC]) == EXIT_OK
    out = capsys.readouterr().out
    assert "method monte-carlo: 2000 samples, seed 1" in out
    for word in ("position", "velocity", "acceleration", "theta2", "theta3", "Cx", "Cy",
                 "stderr(mean)", "stderr(std)"):
        assert word in out


def test_json_to_stdout_is_only_the_result(capsys):
    assert main(["run", FOURBAR, *MC, "--json", "-"]) == EXIT_OK
    captured = capsys.readouterr()
    document = json.loads(captured.out)
    assert set(document) == KEYS
    assert document["method"] == "monte-carlo" and document["samples"] == 2000
    assert document["seed"] == 1 and document["order"] is None and document["terms"] is None
    assert document["setup_time_s"] > 0 and document["wall_time_s"] > 0
    theta2 = document["results"]["position"]["theta2"]
    assert set(theta2) == {"mean", "std", "stderr_mean", "stderr_std"}
    assert set(document["results"]) == {"position", "velocity", "acceleration"}


def test_json_over_a_motion_has_time_lists(capsys):
    scara = str(EXAMPLES / "scara_kinematics.toml")
    assert main(["run", scara, "--method", "monte-carlo", "--samples", "50", "--seed", "2",
                 "--json", "-"]) == EXIT_OK
    document = json.loads(capsys.readouterr().out)
    assert set(document) == KEYS | {"time"}
    assert len(document["results"]["acceleration"]["x4"]["mean"]) == len(document["time"])


def test_json_to_a_file_and_quiet(tmp_path, capsys):
    target = tmp_path / "result.json"
    assert main(["run", FOURBAR, *MC, "--json", str(target), "--quiet"]) == EXIT_OK
    assert capsys.readouterr().out == ""
    document = json.loads(target.read_text())
    assert set(document) == KEYS
    assert [p.name for p in tmp_path.iterdir()] == ["result.json"]  # no temporary left
    # the mode an ordinary open() gives (the umask's), not mkstemp's private 0600
    umask = os.umask(0o022)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask
    # without --quiet the table is printed as well
    assert main(["run", FOURBAR, *MC, "--json", str(target)]) == EXIT_OK
    assert "theta3" in capsys.readouterr().out


def test_file_defaults_and_flag_overrides(tmp_path, capsys):
    path = tmp_path / "mc.toml"
    path.write_text((EXAMPLES / "fourbar_1d.toml").read_text()
                    .replace('method = "galerkin"', 'method = "monte-carlo"')
                    + "samples = 300\nseed = 5\n")
    assert main(["run", str(path), "--json", "-"]) == EXIT_OK
    document = json.loads(capsys.readouterr().out)
    assert (document["method"], document["samples"], document["seed"]) == ("monte-carlo", 300, 5)
    assert main(["run", str(path), "--samples", "400", "--json", "-"]) == EXIT_OK
    assert json.loads(capsys.readouterr().out)["samples"] == 400


def test_grid_flag(capsys):
    two = str(EXAMPLES / "fourbar_2d.toml")
    assert main(["run", two, "--method", "monte-carlo", "--grid", "--samples", "6",
                 "--seed", "0", "--json", "-"]) == EXIT_OK
    document = json.loads(capsys.readouterr().out)
    assert document["samples"] == 36 and document["extra"]["samples_per_variable"] == 6


@pytest.mark.parametrize("flags", [
    ["--samples", "0"], ["--samples", "many"], ["--seed", "-1"], ["--order", "x"],
    ["--method", "bogus"], ["--unknown"]])
def test_bad_flags_exit_2(flags, capsys):
    # argparse refuses what it cannot parse (SystemExit); the library refuses values.
    try:
        code = main(["run", FOURBAR, "--method", "monte-carlo", *flags])
    except SystemExit as info:
        code = info.code
    assert code == EXIT_USAGE
    assert "error" in capsys.readouterr().err


def test_bad_files_exit_2(tmp_path, capsys):
    assert main(["run", str(tmp_path / "missing.toml"), *MC]) == EXIT_USAGE
    assert "missing.toml" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[parameters\nL1 = 2\n")
    assert main(["run", str(bad), *MC]) == EXIT_USAGE
    wrong = tmp_path / "wrong.toml"
    wrong.write_text((EXAMPLES / "fourbar_1d.toml").read_text() + "samples = -4\n")
    assert main(["run", str(wrong), "--method", "monte-carlo"]) == EXIT_USAGE
    assert "analysis.samples" in capsys.readouterr().err
    assert main(["run", FOURBAR, *MC, "--json", str(tmp_path / "no" / "dir.json")]) == EXIT_USAGE


def test_assembly_failure_exit_3_names_values(tmp_path, capsys):
    target = tmp_path / "out.json"
    code = main(["run", failing_file(tmp_path), *MC, "--json", str(target)])
    assert code == EXIT_FAILED
    err = capsys.readouterr().err
    assert "samples failed" in err and "L1=" in err and "--drop-failed" in err
    assert not target.exists()  # a failed run leaves no result file


def test_drop_failed_reports_the_count(tmp_path, capsys):
    code = main(["run", failing_file(tmp_path), *MC, "--drop-failed", "--json", "-"])
    assert code == EXIT_OK
    captured = capsys.readouterr()
    document = json.loads(captured.out)
    assert document["failed"] == document["dropped"] > 0
    assert f"dropped {document['dropped']} of 2000 samples" in captured.err


def test_pce_table_and_json(capsys):
    assert main(["run", FOURBAR, "--order", "4"]) == EXIT_OK  # the file's method: galerkin
    out = capsys.readouterr().out
    assert "method galerkin: order 4" in out and "top Sobol total" in out and "L1 1.000" in out
    assert main(["run", FOURBAR, "--order", "2", "--json", "-"]) == EXIT_OK
    document = json.loads(capsys.readouterr().out)
    assert document["method"] == "galerkin" and document["order"] == 2
    assert len(document["results"]["position"]["theta2"]["coefficients"]) == 3


def test_truncation_flags(capsys):
    assert main(["run", str(EXAMPLES / "fourbar_2d.toml"), "--order", "4",
                 "--truncation", "hyperbolic", "--q", "0.5", "--json", "-"]) == EXIT_OK
    document = json.loads(capsys.readouterr().out)
    # q = 0.5 at order 4 keeps the 9 univariate terms and the (1,1) interaction: 10 of 15
    assert document["terms"] == 10
    assert main(["run", str(EXAMPLES / "fourbar_2d.toml"), "--truncation", "hyperbolic"]) \
        == EXIT_USAGE
    assert "truncation='hyperbolic' needs q (0 < q <= 1)" in capsys.readouterr().err
    assert main(["run", str(EXAMPLES / "fourbar_2d.toml"), "--truncation", "hyperbolic",
                 "--q", "1.5"]) == EXIT_USAGE
    assert "option q=1.5 of method 'galerkin': expected a number in (0, 1]" in \
        capsys.readouterr().err


def test_q_without_hyperbolic_is_refused(capsys):
    assert main(["run", str(EXAMPLES / "fourbar_2d.toml"), "--q", "0.5"]) == EXIT_USAGE
    assert "q=0.5 needs truncation='hyperbolic'" in capsys.readouterr().err


def test_ctrl_c_exits_130_without_traceback_or_file(tmp_path, capsys, monkeypatch):
    import mbuq.cli

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(mbuq.cli, "propagate", interrupted)
    target = tmp_path / "result.json"
    assert main(["run", FOURBAR, *MC, "--json", str(target)]) == 130
    captured = capsys.readouterr()
    assert "interrupted" in captured.err and "Traceback" not in captured.err
    assert list(tmp_path.iterdir()) == []


def test_flags_the_method_does_not_take_are_refused(capsys):
    # The library decides which options a method takes; the command line only passes them.
    assert main(["run", FOURBAR, "--samples", "10", "--quiet"]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "unknown option samples for method 'galerkin'" in err
    assert ("valid options: backend, draws, exceed, max_iter, order, q, quantiles, tol, truncation"
            in err)
    assert main(["run", FOURBAR, "--samples", "10", "--grid", "--quiet"]) == EXIT_USAGE
    assert "unknown options grid, samples" in capsys.readouterr().err
    assert main(["run", FOURBAR, *MC, "--order", "2", "--quiet"]) == EXIT_USAGE
    assert "unknown option order for method 'monte-carlo'" in capsys.readouterr().err


def test_one_sample_is_refused(capsys):
    assert main(["run", FOURBAR, "--method", "monte-carlo", "--samples", "1"]) == EXIT_USAGE
    assert "at least 2 samples" in capsys.readouterr().err


def test_json_path_must_be_a_regular_file_or_a_new_name(tmp_path, capsys):
    import os
    import stat

    problem = tmp_path / "fourbar.toml"
    problem.write_text(Path(FOURBAR).read_text())
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    link = tmp_path / "link.json"
    link.symlink_to(tmp_path / "elsewhere.json")
    read_only = tmp_path / "read_only.json"
    read_only.write_text("{}")
    read_only.chmod(0o444)
    refused = {fifo: "is not a regular file", link: "is a symbolic link",
               "/dev/null": "is not a regular file", problem: "is the input file",
               read_only: "is read-only", tmp_path / "no" / "r.json": "does not exist"}
    for target, reason in refused.items():
        assert main(["run", str(problem), "--json", str(target)]) == EXIT_USAGE, target
        err = capsys.readouterr().err
        assert reason in err and str(target) in err and "Traceback" not in err
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode) and link.is_symlink()
    assert problem.read_text() == Path(FOURBAR).read_text() and read_only.read_text() == "{}"
    # An existing regular file is replaced whole and keeps its mode.
    kept = tmp_path / "kept.json"
    kept.write_text("old")
    kept.chmod(0o640)
    assert main(["run", str(problem), "--json", str(kept), "--quiet"]) == EXIT_OK
    assert json.loads(kept.read_text())["method"] == "galerkin"
    assert stat.S_IMODE(kept.stat().st_mode) == 0o640


@pytest.mark.parametrize("argv, message", [
    (["demo", "--order", "-1"], "demo --order: expected a non-negative integer, got -1"),
    (["study", FOURBAR, "--samples", "1", "--orders", "1", "--no-figures"],
     "--samples: every count must be at least 2"),
    (["check", "/dev/zero"], "/dev/zero: not a regular file"),
    (["run", str(EXAMPLES)], "not a regular file"),
])
def test_refused_input_exits_2_without_traceback(argv, message, tmp_path, capsys):
    if argv[0] == "study":
        argv = argv + ["--out", str(tmp_path)]
    assert main(argv) == EXIT_USAGE
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err

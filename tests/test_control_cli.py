"""mbuq run on control problems: JSON shape, methods, figures."""

import json

import pytest

import mbuq
from conftest import EXAMPLES
from mbuq.cli import main
from mbuq.model.units import coordinate_units

SCARA = str(EXAMPLES / "scara_ctc.toml")


def run_json(capsys, *argv):
    assert main(["run", *argv, "--json", "-"]) == 0
    return json.loads(capsys.readouterr().out)


def test_run_json_has_time_and_control_levels(capsys):
    doc = run_json(capsys, SCARA)
    assert doc["method"] == "galerkin" and doc["order"] == 3 and doc["terms"] == 35
    assert len(doc["time"]) == 201 and doc["time"][-1] == 2.0
    assert doc["random_variables"] == ["a1", "a2", "m2", "mp"]
    assert list(doc["results"]) == ["position", "velocity", "error", "force"]
    for level in doc["results"].values():
        assert list(level) == ["theta1", "theta2", "d3", "theta4"]
        for quantity in level.values():
            assert len(quantity["mean"]) == len(quantity["std"]) == 201
            assert len(quantity["coefficients"]) == 201 and len(quantity["coefficients"][0]) == 35
    assert max(doc["results"]["position"]["theta1"]["std"]) == 0.0
    assert min(doc["results"]["force"]["d3"]["std"]) > 1.0  # payload ±0.5 kg under gravity
    assert doc["extra"]["controller_model"] == "plant"


def test_run_monte_carlo_and_nisp(capsys):
    doc = run_json(capsys, SCARA, "--method", "monte-carlo", "--samples", "200", "--seed", "3")
    assert doc["samples"] == 200 and doc["seed"] == 3
    assert "stderr_std" in doc["results"]["force"]["theta1"]
    doc = run_json(capsys, SCARA, "--method", "nisp", "--order", "1")
    assert doc["nodes"] == 3**4 and doc["terms"] == 5


def test_run_table_and_report(tmp_path, capsys):
    assert main(["run", str(EXAMPLES / "two_link_ctc.toml"), "--order", "2",
                 "--report", str(tmp_path / "figs")]) == 0
    captured = capsys.readouterr()
    assert "force" in captured.out and "theta2" in captured.out
    for name in ("trajectories.png", "forces.png", "tracking_error.png"):
        path = tmp_path / "figs" / name
        assert path.stat().st_size > 10_000
        assert f"wrote {path}" in captured.err


def test_run_refuses_kinematic_only_methods(capsys):
    assert main(["run", SCARA, "--method", "projected-newton"]) == 2
    assert ("unknown method 'projected-newton' for control problems; expected one of "
            "['galerkin', 'monte-carlo', 'nisp', 'regression', 'sparse']") in \
        capsys.readouterr().err


@pytest.mark.parametrize("name, unit", [("theta1", "rad"), ("d3", "m"), ("x", "m"),
                                        ("phi", "rad"), ("delta", "rad")])
def test_units_by_joint_name(name, unit):
    assert coordinate_units(names=[name])[name] == unit


def test_units_of_the_scara_joints_from_their_names_and_energies():
    problem = mbuq.load(EXAMPLES / "scara_ctc.toml")
    units = coordinate_units(problem)
    assert units == {"theta1": "rad", "theta2": "rad", "d3": "m", "theta4": "rad"}


def test_unphysical_normal_mass_is_refused_at_the_nodes(tmp_path, capsys):
    # A normal forearm mass with std 1 kg puts Gauss-Hermite nodes at negative masses,
    # where M is indefinite; integrating there would average a model that does not exist.
    text = (EXAMPLES / "two_link_ctc.toml").read_text()
    text = text.replace('m2 = { distribution = "uniform", low = 1.8, high = 2.2 }',
                        'm2 = { distribution = "normal", mean = 2.0, std = 1.0 }')
    assert "normal" in text
    path = tmp_path / "negative_mass.toml"
    path.write_text(text)
    for method in ("galerkin", "nisp"):
        assert main(["run", str(path), "--method", method, "--order", "3", "--quiet"]) == 3
        err = capsys.readouterr().err
        assert "not positive definite" in err and "m2=-" in err


@pytest.mark.slow  # in CI's `pytest -m slow` run; seconds each
def test_monte_carlo_refuses_or_drops_unphysical_masses(tmp_path, capsys):
    # m2 ~ U[-3, 5]: samples with a (too) negative forearm mass describe no robot; they are
    # refused (exit 3) at once, or left out with --drop-failed, never integrated.
    text = (EXAMPLES / "two_link_ctc.toml").read_text().replace(
        'm2 = { distribution = "uniform", low = 1.8, high = 2.2 }',
        'm2 = { distribution = "uniform", low = -3.0, high = 5.0 }')
    path = tmp_path / "negative_mass.toml"
    path.write_text(text)
    flags = ["run", str(path), "--method", "monte-carlo", "--samples", "16", "--seed", "1"]
    assert main(flags + ["--quiet"]) == 3
    err = capsys.readouterr().err
    assert "NON_PHYSICAL" in err and "not positive definite" in err and "m2=-" in err
    assert main(flags + ["--drop-failed", "--json", "-"]) == 0
    captured = capsys.readouterr()
    document = json.loads(captured.out)
    assert 0 < document["dropped"] < 16 and document["extra"]["failures"] == {
        "NON_PHYSICAL": document["dropped"]}
    assert "dropped" in captured.err

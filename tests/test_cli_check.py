"""`mbuq check FILE`."""

import json

import pytest

from conftest import EXAMPLES
from mbuq.cli import main

EXAMPLE_FILES = sorted(EXAMPLES.glob("*.toml"))


def test_check_prints_problem_dof_jacobian_and_solution(capsys):
    assert main(["check", str(EXAMPLES / "fourbar_1d.toml")]) == 0
    out = capsys.readouterr().out
    assert "Problem: Four-bar linkage" in out
    assert "L1 ~ Uniform(low=1.8, high=2.2)" in out
    assert "Degrees of freedom: 3 coordinates - 2 constraints = 1" in out
    assert "[loop_x, theta2] = -L2*sin(theta2)" in out
    assert "(Phi_q q')_q q'" in out
    # nominal theta2 against the closed form (tests/reference/fourbar.py), as printed (10 digits)
    from reference.fourbar import fourbar

    (theta2, _), _, _ = fourbar(2.0, 6.0)
    line = next(li for li in out.splitlines() if li.strip().startswith("theta2 "))
    assert abs(float(line.split()[1]) - float(theta2)) <= 1e-9
    assert "status: ok" in out


#: Examples whose check integrates a six- or seven-axis closed loop (seconds each): in
#: CI's `pytest -m slow` run.
SLOW_CHECKS = ("panda_payload_ctc", "ur5_nominal_ctc", "fivebar_ctc")


@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow)
                                  if p.stem in SLOW_CHECKS else p for p in EXAMPLE_FILES],
                         ids=lambda p: p.stem)
def test_check_every_example(path, capsys):
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "Nominal closed loop" in out if "_ctc" in path.stem else "Nominal solution" in out


def test_check_json(capsys):
    assert main(["check", "--json", str(EXAMPLES / "slider_crank.toml")]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["coordinates"] == ["theta", "phi", "x"] and len(data["time"]) == 101
    assert set(data["status"]) == {0}


@pytest.mark.parametrize(
    "content, message",
    [
        ("[coordinates]\nx = { guess = \"__import__('os').system('x')\" }\n", "is not allowed"),
        ("[coordinates]\nx = { driven = true, value = \"60 furlongs\" }\n", "unknown unit"),
        ("not toml at all = = =\n", "not valid TOML"),
    ],
)
def test_invalid_file_exits_2_with_the_message(tmp_path, capsys, content, message):
    path = tmp_path / "bad.toml"
    path.write_text(content)
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mbuq: error: ") and message in err and str(path) in err
    assert "Traceback" not in err


def test_missing_file_exits_2(tmp_path, capsys):
    assert main(["check", str(tmp_path / "none.toml")]) == 2
    assert "cannot read the problem file" in capsys.readouterr().err


def test_unassemblable_nominal_exits_3(tmp_path, capsys):
    text = (EXAMPLES / "fourbar_1d.toml").read_text().replace("L3 = 4.0", "L3 = 0.5")
    path = tmp_path / "short.toml"
    path.write_text(text)
    assert main(["check", str(path)]) == 3
    captured = capsys.readouterr()
    assert "NO_ASSEMBLY" in captured.err and "nan" in captured.out


def test_check_control_problem_prints_dynamics_and_closed_loop(capsys):
    from mbuq.cli import main as cli_main

    path = EXAMPLES / "two_link_ctc.toml"
    assert cli_main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "Equations of motion" in out and "[theta2, theta2] = l2**2*m2/3 + l2**2*mp" in out
    assert "actuated" in out and "Nominal closed loop" in out
    # e(0) from the file shows in the first row of the closed loop
    assert "0.05" in out


def test_singular_nominal_configuration_names_reason_and_values(tmp_path, capsys):
    path = tmp_path / "singular.toml"
    path.write_text("""
[parameters]
L = 2.0
[coordinates]
a = { driven = true, value = 0.3 }
b = { guess = 0.1 }
c = { guess = 0.2 }
[constraints]
c1 = "b + c - a"
c2 = "2*b + 2*c - 2*a"
""")
    assert main(["check", str(path)]) == 3
    err = capsys.readouterr().err
    assert "singular configuration" in err and "L=2" in err

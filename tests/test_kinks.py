"""Non-smooth functions whose kink lies inside the support are flagged on PCE results.

The thesis's four-bar (theta2 = 0.3206 rad at the nominal crank, std 0.026 rad over
L1 ~ U[1.8, 2.2]) with outputs built on ``abs`` and ``atan2``: a kink at
theta2 = 0.32 lies inside the support, one at theta2 = -1 does not.
"""

import json

import pytest

import mbuq
from mbuq.cli import main

FOURBAR = '''
[parameters]
L1 = {{ distribution = "uniform", low = 1.8, high = 2.2 }}
L0 = 5.0
L2 = 6.0
L3 = 4.0
{extra_parameters}
[coordinates]
theta1 = {{ driven = true, value = "{theta1}", velocity = 3.0 }}
theta2 = {{ guess = "20 deg" }}
theta3 = {{ guess = "65 deg" }}

[constraints]
x = "L1*cos(theta1) + L2*cos(theta2) - L3*cos(theta3) - L0"
y = "L1*sin(theta1) + L2*sin(theta2) - L3*sin(theta3)"

[outputs]
{outputs}
'''


def problem(outputs="", theta1="60 deg", extra_parameters="", motion=""):
    return mbuq.loads(FOURBAR.format(outputs=outputs, theta1=theta1,
                                     extra_parameters=extra_parameters) + motion,
                      source="kinks.toml")


def test_abs_with_its_kink_inside_the_support_is_flagged():
    result = mbuq.propagate(problem('gap = "abs(theta2 - 0.32)"'), "nisp", order=3)
    assert len(result.warnings) == 1
    warning = result.warnings[0]
    assert warning.startswith("output 'gap': abs(theta2 - 0.32) has its kink inside the "
                              "support of ['L1']")
    assert "PCE converges slowly there; compare with monte-carlo" in warning
    assert result.to_dict()["warnings"] == [warning]


def test_no_false_flag_when_the_argument_keeps_its_sign():
    # theta2 + 1 > 0 and 0.5 - theta2 > 0 everywhere in the support: smooth there.
    result = mbuq.propagate(problem('far = "abs(theta2 + 1)"\nnear = "abs(0.5 - theta2)"'),
                            "nisp", order=3)
    assert result.warnings == ()
    assert "warnings" not in result.to_dict()


@pytest.mark.parametrize("method", ["galerkin", "projected-newton", "regression"])
def test_every_pce_method_flags_it(method):
    options = {"seed": 1} if method == "regression" else {}
    result = mbuq.propagate(problem('gap = "abs(theta2 - 0.32)"'), method, order=2, **options)
    assert [w.split(":")[0] for w in result.warnings] == ["output 'gap'"]


def test_monte_carlo_is_not_flagged():
    result = mbuq.propagate(problem('gap = "abs(theta2 - 0.32)"'), "monte-carlo",
                            samples=200, seed=1, backend="numpy")
    assert result.warnings == ()


def test_kinks_in_parameters_and_driven_motion():
    # A parameter definition and a driven coordinate's motion with abs of a random
    # variable, the kink (L1 = 2) at the centre of the support.
    p = problem('L1b = "abs(L1 - 2)"', theta1="60 deg + 0.1*abs(L1 - 2)",
                extra_parameters='offset = "abs(L1 - 2)"')
    result = mbuq.propagate(p, "nisp", order=2)
    where = [w.split(":")[0] for w in result.warnings]
    assert where == ["output 'L1b'", "driven coordinate 'theta1'", "parameter 'offset'"]


OPEN_CHAIN = '''
[parameters]
a = { distribution = "uniform", low = 0.9, high = 1.1 }
[coordinates]
th = { driven = true, value = "t" }
[outputs]
gap = "abs(a*cos(th) - 0.95)"
[motion]
t = { start = 0.0, stop = 1.0, steps = 11 }
'''


def test_a_kink_that_leaves_the_support_over_a_motion_reports_its_times():
    # a cos(t) spans [0.9, 1.1] cos(t): the kink at 0.95 lies inside it until cos(t)
    # falls below 0.95 / 1.1 (t = 0.53 s; less at the outermost Gauss node).
    p = mbuq.loads(OPEN_CHAIN, source="open.toml")
    result = mbuq.propagate(p, "galerkin", order=2)
    assert len(result.warnings) == 1
    warning = result.warnings[0]
    assert warning.startswith("output 'gap': abs(a*cos(th) - 0.95) has its kink inside the "
                              "support of ['a'] at t=0 s (and at ")
    more = int(warning.split("(and at ")[1].split(" more")[0])
    assert 2 <= more <= 5 and "more of the 11 times)" in warning


def test_atan2_branch_cut_inside_the_support_is_flagged():
    result = mbuq.propagate(problem('cut = "atan2(theta2 - 0.32, -1)"\n'
                                    'fine = "atan2(sin(theta2), -cos(theta2))"'),
                            "nisp", order=2)
    assert len(result.warnings) == 1
    assert result.warnings[0].startswith("output 'cut': atan2(theta2 - 0.32, -1) has its "
                                         "branch cut")


def test_cli_json_and_table(tmp_path, capsys):
    path = tmp_path / "kinks.toml"
    path.write_text(FOURBAR.format(outputs='gap = "abs(theta2 - 0.32)"', theta1="60 deg",
                                   extra_parameters=""))
    assert main(["run", str(path), "--method", "nisp", "--order", "3", "--json", "-"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert len(document["warnings"]) == 1 and "output 'gap'" in document["warnings"][0]
    assert main(["run", str(path), "--method", "nisp", "--order", "3"]) == 0
    out = capsys.readouterr().out
    assert "warning: output 'gap': abs(theta2 - 0.32) has its kink" in out
    # The kink limits the accuracy, and the error estimate sees it too.
    gap = next(line for line in out.splitlines() if line.strip().startswith("gap"))
    assert gap.rstrip().endswith("!")

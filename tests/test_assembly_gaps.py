"""Assembly gaps inside the support: the PCE methods probe the support, not only the nodes.

With the crank at θ1 = 60° the four-bar closes iff |L2 − L3| ≤ |BD| ≤ L2 + L3, where
|BD|² = L1² + L0² − 2 L0 L1 cos θ1 (B the crank's end, D the rocker's pivot). With
L0 = 5, L3 = 4 and L2 = 8.34 the coupler is too long for |BD| < 4.34, i.e. for
L1 ∈ (2.2074, 2.7926): 19.5 % of L1 ~ U[1.5, 4.5], and every Gauss node of order 1
(1.84, 3.0, 4.16) and both ends of the support lie outside it.
"""

import re

import numpy as np
import pytest

from conftest import EXAMPLES
from mbuq import loads, propagate
from mbuq.cli import EXIT_FAILED, main
from mbuq.engine.probes import Probes, halton
from mbuq.errors import AssemblyError

FOURBAR = (EXAMPLES / "fourbar_1d.toml").read_text()
CRANK = 'L1 = { distribution = "uniform", low = 1.8, high = 2.2 }'
L0, L3 = 5.0, 4.0


def gap(L2, theta1=np.pi / 3):
    """The closed-form interval of L1 where |BD| < L2 − L3 (no assembly), or None."""
    # L1² − 2 L0 cos θ1 L1 + L0² − (L2 − L3)² < 0
    b, c = -2 * L0 * np.cos(theta1), L0**2 - (L2 - L3) ** 2
    disc = b * b - 4 * c
    return None if disc <= 0 else ((-b - np.sqrt(disc)) / 2, (-b + np.sqrt(disc)) / 2)


def fourbar(low=1.5, high=4.5, L2="8.34", replace=()):
    text = FOURBAR.replace(CRANK, f'L1 = {{ distribution = "uniform", low = {low}, '
                                  f'high = {high} }}').replace("L2 = 6.0 ", f"L2 = {L2} ")
    for old, new in dict(replace).items():
        text = text.replace(old, new)
    return text


def intervals(message, name):
    """``[(low, high), ...]`` of the lines ``name in (low, high) (...)`` of a message."""
    number = r"(-?[0-9.]+(?:e-?[0-9]+)?)"
    return [(float(a), float(b))
            for a, b in re.findall(rf"^  {name} in [(\[]{number}, {number}[)\]]", message,
                                   flags=re.M)]


def test_closed_form_gap_is_the_requirement():
    low, high = gap(8.34)
    assert (round(low, 4), round(high, 4)) == (2.2074, 2.7926)
    assert round((high - low) / 3.0, 3) == 0.195


def test_galerkin_order_1_refuses_an_interior_gap_with_the_region():
    problem = loads(fourbar())
    with pytest.raises(AssemblyError) as info:
        propagate(problem, "galerkin", order=1)
    message = str(info.value)
    # Every node and corner assembles: only the probes find the gap.
    assert "fails at 0 of the 3 quadrature nodes and 0 of the 2 corners" in message
    assert "cannot be assembled" in message
    low, high = gap(8.34)
    found = intervals(message, "L1")
    assert any(abs(a - low) < 1e-3 and abs(b - high) < 1e-3 for a, b in found), message
    assert "L1 in (2.208, 2.792) (19.5 % of its support)" in message


@pytest.mark.parametrize("method,options", [("projected-newton", {"order": 1}),
                                            ("nisp", {"order": 1}),
                                            ("regression", {"order": 1, "seed": 3})])
def test_every_pce_method_probes_the_support(method, options):
    with pytest.raises(AssemblyError, match=r"L1 in \(2\.208, 2\.792\)"):
        propagate(loads(fourbar()), method, **options)


def test_run_exits_3_on_an_interior_gap(tmp_path, capsys):
    path = tmp_path / "gap.toml"
    path.write_text(fourbar())
    assert main(["run", str(path), "--method", "galerkin", "--order", "1"]) == EXIT_FAILED
    err = capsys.readouterr().err
    assert "L1 in (2.208, 2.792)" in err and "Traceback" not in err


def test_a_support_just_short_of_the_gap_still_runs():
    # L1 ~ U[1.5, 2.2] ends 0.0074 m before the gap: no false refusal.
    result = propagate(loads(fourbar(high=2.2)), "galerkin", order=3)
    assert np.all(np.isfinite(result["theta2"].std)) and result["theta2"].std > 0


@pytest.mark.parametrize("path", ["fourbar_1d.toml", "fourbar_2d.toml", "slider_crank.toml",
                                  "watt_sixbar.toml"])
def test_the_examples_pass_the_probes(path):
    text = (EXAMPLES / path).read_text()
    for method in ("galerkin", "nisp"):
        propagate(loads(text), method, order=2)


def test_a_gap_over_a_motion_is_refused_with_its_first_time():
    # θ1(t) = 60° + 0.2° t on [0, 1]: the gap narrows as the crank turns on, so the union
    # over the motion is the gap at 60°, where its points fail from t = 0.
    text = fourbar(replace={
        'theta1 = { driven = true, value = "60 deg", velocity = 3.0, acceleration = -2.0 }':
            'theta1 = { driven = true, value = "60 deg + 0.2 deg*t" }',
        "[constraints]": "[motion]\nt = { start = 0.0, stop = 1.0, steps = 11 }\n\n"
                         "[constraints]"})
    with pytest.raises(AssemblyError) as info:
        propagate(loads(text), "galerkin", order=1)
    message = str(info.value)
    low, high = gap(8.34)
    found = intervals(message, "L1")
    assert any(abs(a - low) < 1e-3 and abs(b - high) < 1e-3 for a, b in found), message
    assert "L1 in (2.208, 2.792) (19.5 % of its support) at t=0 s: the mechanism cannot be " \
           "assembled" in message


OFF_AXIS = dict(L2='{ distribution = "uniform", low = 7.67, high = 8.43 }', replace={
    # guesses on the branch of a long coupler, so Newton fails only where no solution is
    'theta2 = { guess = "20 deg" }': 'theta2 = { guess = "-20 deg" }',
    'theta3 = { guess = "65 deg" }': 'theta3 = { guess = "0 deg" }'})


def test_an_off_axis_gap_is_found_by_the_space_filling_set():
    # L1 ~ U[1.5, 5.5], L2 ~ U[7.67, 8.43]: the loop fails where L2 > L3 + |BD(L1)|, a
    # region over L1 ∈ (1.57, 3.43) near the top of L2's support (4 % of the box; 5 of
    # the 128 space-filling points). The sweeps through the means (L1 = 3.5, L2 = 8.05),
    # the 4 corners and the 9 nodes (L1 = 1.95, 3.5, 5.05; L2 ≤ 8.344) all close.
    text = fourbar(low=1.5, high=5.5, **OFF_AXIS)
    with pytest.raises(AssemblyError) as info:
        propagate(loads(text), "galerkin", order=1)
    message = str(info.value)
    assert ("fails at 0 of the 9 quadrature nodes and 0 of the 4 corners of the support, "
            "0 of the 66 points of per-variable sweeps and ") in message, message
    assert " in (" not in message  # no sweep interval: the failing points themselves
    values = re.findall(r"^  L1=([0-9.]+), L2=([0-9.]+),", message, flags=re.M)
    assert len(values) == 3
    for L1, L2 in values:
        L1, L2 = float(L1), float(L2)
        assert L2 > L3 + np.sqrt(L1**2 + L0**2 - L0 * L1)  # really cannot close


def test_the_off_axis_mechanism_runs_without_the_region():
    # The same box with L2 ≤ 8.32 < L3 + min |BD| = 8.330: nothing to refuse.
    text = fourbar(low=1.5, high=5.5, **{**OFF_AXIS, "L2": '{ distribution = "uniform", '
                                         'low = 7.67, high = 8.32 }'})
    result = propagate(loads(text), "galerkin", order=2)
    assert np.all(np.isfinite(result["theta3"].std))


def test_probes_cover_the_support_and_unbounded_variables_up_to_the_nodes():
    uniform, normal = loads(fourbar(L2='{ distribution = "normal", mean = 6.0, std = 0.1 }'
                                    )).distributions
    nodes = np.array([[-0.7, -2.0], [0.7, 3.0]])  # germ space
    probes = Probes.of([uniform, normal], nodes)
    assert probes.n_sweep == 2 * 33 and probes.n_probes == 2 * 33 + 128
    np.testing.assert_allclose(probes.low, [1.5, 6.0 - 0.2])
    np.testing.assert_allclose(probes.high, [4.5, 6.0 + 0.3])
    assert list(probes.bounded) == [True, False]
    sweep = probes.points[:, probes.variable == 0]
    np.testing.assert_allclose(sweep[0, [0, -1]], [1.5, 4.5])
    np.testing.assert_allclose(sweep[1], 6.0)  # the other variable at its mean
    fill = probes.points[:, probes.variable < 0]
    assert np.all((fill >= probes.low[:, None]) & (fill <= probes.high[:, None]))
    # Fixed seed: the same set on every run; it fills the unit square evenly.
    np.testing.assert_array_equal(halton(128, 2), halton(128, 2))
    counts, _, _ = np.histogram2d(*halton(128, 2).T, bins=4, range=[[0, 1], [0, 1]])
    assert counts.min() >= 6 and counts.max() <= 10

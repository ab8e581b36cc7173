"""Every tutorial in docs/tutorials/ runs as a user runs it and writes its figure.

Each script runs in a subprocess from an unrelated working directory (the scripts find the
examples from their own location), with matplotlib's non-interactive backend and
``MBUQ_TUTORIAL_OUT`` pointing at a temporary folder; it must exit 0, write a PNG there and
print the number its text explains (its last line).
"""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

TUTORIALS = Path(__file__).resolve().parents[1] / "docs" / "tutorials"
SCRIPTS = sorted(TUTORIALS.glob("[0-9][0-9]_*.py"))


def _needs(*modules):
    missing = [m for m in modules if importlib.util.find_spec(m.split(".")[0]) is None
               or importlib.util.find_spec(m) is None]
    return pytest.mark.skipif(bool(missing), reason=f"needs {', '.join(missing)}")


#: Optional dependencies of each tutorial beyond matplotlib (the plot extra).
NEEDS = {
    "03_your_own_mechanism.py": _needs("pandas"),
    "04_monte_carlo_on_dask.py": _needs("dask.distributed"),
}


def test_the_tutorials_are_there():
    assert [p.name for p in SCRIPTS] == ["01_fourbar.py", "02_robot_tolerances.py",
                                         "03_your_own_mechanism.py",
                                         "04_monte_carlo_on_dask.py"]


@pytest.mark.parametrize("script", [pytest.param(p, id=p.stem, marks=NEEDS.get(p.name, ()))
                                    for p in SCRIPTS])
def test_tutorial_runs_and_writes_its_figure(script, tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "out"
    env = dict(os.environ, MPLBACKEND="Agg", MBUQ_TUTORIAL_OUT=str(out))
    run = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    figures = list(out.glob("*.png"))
    assert figures, f"no PNG in MBUQ_TUTORIAL_OUT; stdout:\n{run.stdout}"
    assert all(f.stat().st_size > 10_000 for f in figures)
    last = run.stdout.strip().splitlines()[-1]
    assert any(c.isdigit() for c in last), last

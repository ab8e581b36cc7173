"""Compiled Monte Carlo (numba) against the numpy path on the same samples, and its parts.

Reference: the numpy backend of the same ``monte_carlo`` call (same blocks, same
seeds, hence the same samples), itself tested against closed forms in
tests/test_uq_monte_carlo.py. Same samples must give the same statistics to
rounding: means to ~1e-12 relative, standard deviations (whose relative error is
the values' relative error times value/std) to ~1e-10. Failures must be the same
samples with the same reasons, since the compiled kernel hands every sample it
cannot settle to the numpy path.
"""


import numpy as np
import pytest

import mbuq
from conftest import EXAMPLES
from mbuq import compiled, propagate
from mbuq.errors import AssemblyError, BackendError, MissingDependencyError
from mbuq.io import loads
from mbuq.moments import RunningMoments
from reference.fourbar import failing_fourbar_text

LEVELS = ("position", "velocity", "acceleration")
needs_numba = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")


def assert_same_statistics(a, b, rtol_mean=1e-12, rtol_std=1e-10):
    assert a.samples == b.samples and a.failed == b.failed
    for level in LEVELS:
        assert set(a.results[level]) == set(b.results[level])
        for name, qa in a.results[level].items():
            qb = b.results[level][name]
            scale = np.max(np.abs(qb.mean)) + np.max(qb.std)
            np.testing.assert_allclose(qa.mean, qb.mean, rtol=rtol_mean, atol=1e-13 * scale,
                                       err_msg=f"{level} {name} mean")
            np.testing.assert_allclose(qa.std, qb.std, rtol=rtol_std,
                                       atol=1e-13 * scale, err_msg=f"{level} {name} std")
            np.testing.assert_allclose(qa.stderr_std, qb.stderr_std, rtol=1e-6,
                                       atol=1e-13 * scale, err_msg=f"{level} {name} stderr_std")


def failing_fourbar():
    return loads(failing_fourbar_text(), source="failing_fourbar.toml")


def fourbar_k3():
    """The four-bar with the coupler point's x as a third dependent coordinate (k = 3)."""
    text = (EXAMPLES / "fourbar_1d.toml").read_text()
    text = text.replace('theta3 = { guess = "65 deg" }',
                        'theta3 = { guess = "65 deg" }\nxc = { guess = 6.5 }')
    text = text.replace('[outputs]', 'coupler_x = "xc - L1*cos(theta1) - L2*cos(theta2)"\n\n'
                        '[outputs]')
    return loads(text, source="fourbar_k3.toml")


@needs_numba
@pytest.mark.parametrize("name, samples, options", [
    ("fourbar_1d", 20_000, {}),                       # k = 2, outputs
    ("fourbar_2d", 60, {"grid": True}),               # the thesis's grid design
    ("slider_crank", 400, {}),                        # over a motion (warm starts)
    ("fourbar_k3", 2000, {}),                         # k = 3: in-kernel LU
    ("scara_kinematics", 300, {}),                    # open chain over a motion
])
def test_same_samples_same_statistics(name, samples, options):
    problem = fourbar_k3() if name == "fourbar_k3" else mbuq.load(EXAMPLES / f"{name}.toml")
    fast = propagate(problem, "monte-carlo", samples=samples, seed=7, backend="numba", **options)
    slow = propagate(problem, "monte-carlo", samples=samples, seed=7, backend="numpy", **options)
    assert fast.extra["backend"] == "numba" and slow.extra["backend"] == "numpy"
    assert fast.extra["resolved_by_numpy"] == 0
    assert_same_statistics(fast, slow)


@needs_numba
def test_families_and_chunking():
    normal = 'L2 = { distribution = "normal", mean = 6.0, std = 0.05 }'
    problem = loads((EXAMPLES / "fourbar_1d.toml").read_text().replace("L2 = 6.0", normal))
    results = [propagate(problem, "monte-carlo", samples=5000, seed=3, backend=b, chunk=c)
               for b, c in (("numba", None), ("numba", 333), ("numpy", 1000))]
    for other in results[1:]:
        assert_same_statistics(other, results[0])


@needs_numba
def test_failures_are_the_numpy_paths():
    problem = failing_fourbar()
    fast = propagate(problem, "monte-carlo", samples=3000, seed=4, drop_failed=True,
                     backend="numba")
    slow = propagate(problem, "monte-carlo", samples=3000, seed=4, drop_failed=True,
                     backend="numpy")
    assert fast.failed > 0 and fast.extra["failures"] == slow.extra["failures"]
    assert fast.extra["resolved_by_numpy"] >= fast.failed
    assert_same_statistics(fast, slow)
    messages = []
    for backend in ("numba", "numpy"):
        with pytest.raises(AssemblyError) as info:
            propagate(problem, "monte-carlo", samples=3000, seed=4, chunk=1000, backend=backend)
        messages.append(str(info.value))
    assert messages[0] == messages[1]


def test_backend_selection_and_errors(monkeypatch):
    problem = mbuq.load(EXAMPLES / "fourbar_1d.toml")
    with pytest.raises(ValueError,
                       match=r"backend='fortran'.*expected one of \['auto', 'numba', 'numpy'\]"):
        propagate(problem, "monte-carlo", samples=10, seed=1, backend="fortran")
    monkeypatch.setattr(compiled, "available", lambda: False)
    with pytest.raises(MissingDependencyError, match=r"pip install 'mbuq\[fast\]'"):
        propagate(problem, "monte-carlo", samples=10, seed=1, backend="numba")
    result = propagate(problem, "monte-carlo", samples=10, seed=1)
    assert result.extra["backend"] == "numpy"
    assert result.extra["backend_note"].startswith("numba is not installed")


@needs_numba
def test_auto_falls_back_when_a_kernel_cannot_be_generated(monkeypatch):
    from mbuq.compiled import backend as compiled_backend

    def refuse(problem, steps=None):
        raise BackendError("cannot generate a compiled kernel (test)")

    monkeypatch.setattr(compiled_backend, "kernel_for", refuse)
    problem = mbuq.load(EXAMPLES / "fourbar_1d.toml")
    result = propagate(problem, "monte-carlo", samples=100, seed=1)
    assert result.extra["backend"] == "numpy" and "test" in result.extra["backend_note"]
    with pytest.raises(BackendError):
        propagate(problem, "monte-carlo", samples=100, seed=1, backend="numba")


@needs_numba
def test_generated_module_is_content_addressed(tmp_path, monkeypatch):
    from mbuq.compiled import loader
    from mbuq.compiled.codegen import generate

    monkeypatch.setenv("MBUQ_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(loader, "_MODULES", {})
    problem = mbuq.load(EXAMPLES / "fourbar_1d.toml")
    code = generate(problem)
    assert generate(mbuq.load(EXAMPLES / "fourbar_1d.toml")).digest == code.digest
    assert generate(mbuq.load(EXAMPLES / "fourbar_2d.toml")).digest != code.digest
    path = tmp_path / f"mbuq_mc_{code.digest[:32]}.py"
    path.write_text("raise SystemExit('a tampered kernel must never be imported')\n")
    module = loader.load(code)
    assert path.read_text() == code.source and module.K == 2
    assert loader.load(code) is module  # kept in memory by digest


@needs_numba
def test_no_problem_text_reaches_the_generated_code(tmp_path, monkeypatch):
    # A name that would close the module docstring and run code if pasted into the source.
    marker = tmp_path / "executed"
    name = f'x"""; open("{marker}", "w"); """'
    original = (EXAMPLES / "fourbar_1d.toml").read_text()
    first_line = original.splitlines()[0]
    assert first_line.startswith("name = ")
    text = original.replace(first_line, f"name = '{name}'", 1)
    problem = loads(text, source=f'{tmp_path}/"""evil""".toml')
    assert problem.name == name
    from mbuq.compiled.codegen import generate

    source = generate(problem).source
    assert "executed" not in source and "evil" not in source
    monkeypatch.setenv("MBUQ_CACHE_DIR", str(tmp_path / "cache"))
    result = propagate(problem, "monte-carlo", samples=1000, seed=1, backend="numba")
    assert result.extra["backend"] == "numba" and not marker.exists()


def test_kernel_cache_is_private(tmp_path, monkeypatch):
    import os

    from mbuq.compiled import loader

    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, 0o777)
    monkeypatch.setenv("MBUQ_CACHE_DIR", str(shared))
    assert loader.cache_dir() == shared and (shared.stat().st_mode & 0o777) == 0o700
    link = tmp_path / "link"
    link.symlink_to(shared)
    monkeypatch.setenv("MBUQ_CACHE_DIR", str(link))
    with pytest.raises(BackendError, match="is not a directory"):
        loader.cache_dir()
    if not (hasattr(os, "getuid") and os.getuid() == 0):
        return  # only root can plant a folder that belongs to another user
    planted = tmp_path / "planted"
    planted.mkdir()
    os.chmod(planted, 0o777)
    os.chown(planted, 65534, 65534)
    monkeypatch.setenv("MBUQ_CACHE_DIR", str(planted))
    with pytest.raises(BackendError, match="belongs to another user"):
        loader.cache_dir()
    # The fallback in the shared temporary directory is refused the same way, never used.
    monkeypatch.delenv("MBUQ_CACHE_DIR")
    (tmp_path / "file").write_text("not a folder")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "file"))
    monkeypatch.setattr(loader.tempfile, "gettempdir", lambda: str(tmp_path))
    os.rename(planted, tmp_path / f"mbuq-kernels-{os.getuid()}")
    with pytest.raises(BackendError, match="no private folder"):
        loader.cache_dir()


@needs_numba
def test_runtime_rotation_lu_and_moments():
    from mbuq.compiled import runtime

    a = np.linspace(-3.0, 3.0, 13)
    for d in (1e-12, -3e-7, 5e-5, 2e-3, -0.04, 0.1):
        s, c = zip(*(runtime.rotate(np.sin(x), np.cos(x), d) for x in a))
        np.testing.assert_allclose(s, np.sin(a + d), rtol=0, atol=4e-16)
        np.testing.assert_allclose(c, np.cos(a + d), rtol=0, atol=4e-16)

    rng = np.random.default_rng(0)
    for _ in range(20):
        m = rng.normal(size=(4, 4))
        b = rng.normal(size=4)
        lu, piv, x = m.copy(), np.zeros(4, dtype=np.int64), b.copy()
        ratio = runtime.lu_factor(lu, piv)
        runtime.lu_solve(lu, piv, x)
        np.testing.assert_allclose(x, np.linalg.solve(m, b), rtol=1e-10)
        expected = np.linalg.det(m) / np.prod(np.linalg.norm(m, axis=1))  # signed
        np.testing.assert_allclose(ratio, expected, rtol=1e-12)
    singular = np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 1.0, 1.0]])
    assert abs(runtime.lu_factor(singular, np.zeros(3, dtype=np.int64))) < 1e-15

    # Large offset, small spread: the shifted power sums must not cancel.
    values = 1e3 + rng.normal(scale=1e-3, size=(3000, 5))  # naive Σx² - n·mean² fails here
    shift, sums, counts, mom = runtime.new_state(5)
    for row in values:
        assert runtime.accumulate(row.copy(), shift, sums, counts, mom)
    assert not runtime.accumulate(np.array([1.0, np.nan, 0, 0, 0]), shift, sums, counts, mom)
    runtime.flush(shift, sums, counts, mom)
    exact = RunningMoments.of(values)
    assert counts[0] == 3000
    np.testing.assert_allclose(mom[0], exact.mean, rtol=1e-14)
    np.testing.assert_allclose(mom[1], exact.m2, rtol=1e-9)
    np.testing.assert_allclose(mom[2], exact.m3, rtol=1e-5, atol=1e-9 * exact.m2.max() ** 1.5)
    np.testing.assert_allclose(mom[3], exact.m4, rtol=1e-8)

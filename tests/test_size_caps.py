"""Sizes that cannot run (issue 12): refused at once with the estimate (exit 2), or
announced before they start when they would take more than a day; never a MemoryError
after minutes. Counting terms and nodes never lists them; Dask addresses without a
scheduler fail fast.

References: the counts are checked against the sets and grids themselves (built for
small sizes); the memory estimate against ``tracemalloc``'s peak of real runs.
"""

import selectors
import signal
import socket
import subprocess
import sys
import threading
import time
import tracemalloc
import warnings
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from itertools import product
from math import comb

import numpy as np
import pytest

import mbuq
from conftest import EXAMPLES
from mbuq.cli import EXIT_OK, EXIT_USAGE, main
from mbuq.engine import budget
from mbuq.engine.budget import BudgetError, LongRunWarning
from mbuq.engine.executors import SchedulerUnreachableError
from mbuq.engine.methods import budget_of
from mbuq.errors import BackendError
from mbuq.pce import Beta, Exponential, Gamma, Normal, Uniform
from mbuq.pce.multi_index import count_terms, multi_indices
from mbuq.pce.quadrature import smolyak_grid, smolyak_size

FOURBAR_1D = str(EXAMPLES / "fourbar_1d.toml")
FOURBAR_2D = str(EXAMPLES / "fourbar_2d.toml")
SCARA = str(EXAMPLES / "scara_kinematics.toml")
#: A memory limit for the refusals, so they do not depend on the machine.
LIMIT = "8G"


@pytest.fixture
def limited(monkeypatch):
    monkeypatch.setenv(budget.MEMORY_ENV, LIMIT)


def refused(argv, capsys, *expected, limit_s=2.0) -> str:
    """stderr of ``mbuq argv``, checking exit 2, speed, one line naming ``expected``."""
    start = time.perf_counter()
    assert main(argv) == EXIT_USAGE
    assert time.perf_counter() - start < limit_s
    err = capsys.readouterr().err
    assert err.startswith("mbuq: error: ") and "Traceback" not in err, err
    for part in expected:
        assert part in err, (part, err)
    return err


# -- counting without listing ------------------------------------------------------------
def _brute_force(n_vars, order, truncation, q):
    """The set by definition: every vector of degrees <= order, filtered, graded order."""
    rows = []
    for row in product(range(order + 1), repeat=n_vars):
        if truncation == "total" and sum(row) > order:
            continue
        if truncation == "hyperbolic" and sum(b**q for b in row) ** (1 / q) > order + 1e-10:
            continue
        rows.append(row)
    # Graded: by total degree, then reverse-lexicographic.
    return np.array(sorted(rows, key=lambda r: (sum(r), [-b for b in r])), dtype=np.int64)


@pytest.mark.parametrize("truncation, q", [("total", None), ("tensor", None),
                                           ("hyperbolic", 0.4), ("hyperbolic", 0.7)])
def test_multi_index_sets_and_counts_match_their_definition(truncation, q):
    for n_vars in range(1, 5):
        for order in range(0, 6):
            expected = _brute_force(n_vars, order, truncation, q).reshape(-1, n_vars)
            got = multi_indices(n_vars, order, truncation, q)
            np.testing.assert_array_equal(got, expected, err_msg=f"{n_vars} {order}")
            assert count_terms(n_vars, order, truncation, q) == len(expected)


def test_counts_are_instant_however_large():
    start = time.perf_counter()
    assert count_terms(4, 50) == comb(54, 4) == 316_251
    assert count_terms(301, 2) == comb(303, 2) == 45_753
    assert count_terms(1000, 30, "tensor") == 31**1000
    # A hyperbolic count stops as soon as it passes its cap.
    assert count_terms(300, 50, "hyperbolic", 0.99, cap=10**6) > 10**6
    assert time.perf_counter() - start < 0.5
    # Listing is output-sensitive: 301 variables at order 2 (45 753 rows, 301 wide).
    start = time.perf_counter()
    assert multi_indices(301, 2).shape == (45_753, 301)
    assert time.perf_counter() - start < 5.0


@pytest.mark.parametrize("distributions", [
    [Uniform(0, 1)] * 2, [Uniform(0, 1)] * 4, [Normal(0, 1)] * 3,
    [Uniform(0, 1), Normal(0, 1), Beta(2, 3), Exponential(1)], [Gamma(2, 1)] * 3,
    [Beta(2, 2), Uniform(0, 1)], [Uniform(0, 1)] * 12])
def test_smolyak_sizes_match_the_grids(distributions):
    for level in range(0, 7 if len(distributions) < 10 else 4):
        nodes, built = smolyak_size(distributions, level)
        grid = smolyak_grid(distributions, level)
        assert nodes == grid.n_nodes, (level, nodes, grid.n_nodes)
        assert built >= nodes


def test_smolyak_sizes_are_instant():
    start = time.perf_counter()
    nodes, _ = smolyak_size([Uniform(0, 1)] * 4, 51)
    assert nodes > 10**8
    assert smolyak_size([Uniform(0, 1)] * 301, 3)[0] > 3 * 10**7
    assert time.perf_counter() - start < 0.5


# -- the memory estimate ---------------------------------------------------------------
@pytest.mark.parametrize("name, method, options", [
    ("fourbar_2d", "galerkin", {"order": 10}),
    ("scara_kinematics", "nisp", {"order": 5}),
    ("scara_kinematics", "galerkin", {"order": 3}),
])
def test_the_memory_estimate_is_close_to_the_measured_peak(name, method, options):
    problem = mbuq.load(EXAMPLES / f"{name}.toml")
    mbuq.propagate(problem, method, **options)  # kernels and caches: not the run's memory
    estimate = budget_of(problem, method, **options)
    tracemalloc.start()
    try:
        mbuq.propagate(problem, method, **options)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert 0.5 * peak < estimate.bytes < 5 * peak, (estimate.describe(), peak)


def test_memory_limit_from_the_environment(monkeypatch):
    for text, value in (("4G", 4 * 1024**3), ("2e9", 2 * 10**9), ("512 MiB", 512 * 1024**2),
                        ("1024", 1024)):
        monkeypatch.setenv(budget.MEMORY_ENV, text)
        assert budget.available_memory()[0] == value
    monkeypatch.setenv(budget.MEMORY_ENV, "lots")
    with pytest.raises(BudgetError, match="MBUQ_MEMORY_LIMIT='lots': expected a positive"):
        budget.available_memory()
    monkeypatch.delenv(budget.MEMORY_ENV)
    monkeypatch.setattr(budget, "MEMORY_LIMIT", 12345)
    assert budget.available_memory()[0] == 12345
    monkeypatch.setattr(budget, "MEMORY_LIMIT", None)
    measured, where = budget.available_memory()
    assert 0 < measured and where.startswith("available")


def test_a_bad_memory_limit_is_a_usage_error(monkeypatch, capsys):
    monkeypatch.setenv(budget.MEMORY_ENV, "-3")
    refused(["run", FOURBAR_1D, "--quiet"], capsys, "MBUQ_MEMORY_LIMIT='-3'")


# -- the cases, from the command line --------------------------------------------
def test_order_50_on_the_scara_is_refused_with_the_estimate(limited, capsys):
    err = refused(["run", SCARA, "--order", "50", "--quiet"], capsys,
                  "scara_kinematics.toml", "order=50", "4 random variables", "316 251 terms",
                  "884 211 849 quadrature nodes (Smolyak level 51",
                  "design matrix and projector (nodes x terms) ~6.71 PB",
                  "> 8.59 GB MBUQ_MEMORY_LIMIT=8G", "--truncation hyperbolic")
    assert err.count("\n") == 1


def test_an_order_in_the_file_is_named_as_the_files(limited, tmp_path, capsys):
    text = (EXAMPLES / "scara_kinematics.toml").read_text().replace("order = 2", "order = 40")
    path = tmp_path / "scara40.toml"
    path.write_text(text)
    refused(["run", str(path), "--quiet"], capsys, "scara40.toml", "[analysis] order = 40")


def test_a_grid_of_1e9_values_per_variable_is_refused(limited, capsys):
    refused(["run", FOURBAR_2D, "--method", "monte-carlo", "--grid", "--samples", "1e9",
             "--quiet"], capsys, "fourbar_2d.toml", "samples=1000000000 with grid",
            "1e+18 runs", "grid values (variables x samples) ~40 GB")


def test_more_samples_than_the_index_holds_are_refused(capsys):
    refused(["run", FOURBAR_1D, "--method", "monte-carlo", "--samples", "1e19", "--quiet"],
            capsys, "samples=1e+19", "expected at most 2**62")
    refused(["run", FOURBAR_2D, "--method", "monte-carlo", "--grid", "--samples", "3e9",
             "--quiet"], capsys, "samples=3000000000 with grid", "3e+09^2 = 9e+18 combinations")


def test_sample_flags_take_exponent_notation_but_only_integers(capsys):
    assert main(["run", FOURBAR_1D, "--method", "monte-carlo", "--samples", "2e3", "--seed",
                 "1", "--quiet"]) == EXIT_OK
    for bad in ("1.5", "1e-3", "lots", "inf", "1e999"):
        with pytest.raises(SystemExit) as info:
            main(["run", FOURBAR_1D, "--method", "monte-carlo", "--samples", bad])
        assert info.value.code == EXIT_USAGE
        err = capsys.readouterr().err
        assert "--samples" in err and "expected an integer" in err, err


def test_a_study_checks_every_run_before_the_first(capsys, tmp_path):
    err = refused(["study", FOURBAR_1D, "--samples", "1e4,1e99", "--out",
                   str(tmp_path / "s"), "--no-figures"], capsys,
                  "--samples 1e+99", "fourbar_1d.toml", "expected at most 2**62")
    assert "reference:" not in err and "order" not in err.split("error:")[0]


def test_a_study_whose_reference_cannot_fit_names_it(limited, capsys, tmp_path):
    refused(["study", SCARA, "--orders", "50", "--samples", "none", "--out",
             str(tmp_path / "s"), "--no-figures"], capsys,
            "--reference exact (order 51 for --orders up to 50)", "nisp with order=51")


def _many_parameters(n: int, order: int) -> str:
    """The thesis's four-bar whose crank length is the sum of ``n`` small uniform
    parameters (``n`` random variables)."""
    lines = ["[parameters]"]
    lines += [f'p{i} = {{ distribution = "uniform", low = -0.0005, high = 0.0005 }}'
              for i in range(1, n + 1)]
    lines.append('L1 = "2 + ' + " + ".join(f"p{i}" for i in range(1, n + 1)) + '"')
    lines += ["L0 = 5.0", "L2 = 6.0", "L3 = 4.0", "[coordinates]",
              'theta1 = { driven = true, value = "60 deg" }', 'theta2 = { guess = "20 deg" }',
              'theta3 = { guess = "65 deg" }', "[constraints]",
              'x = "L1*cos(theta1) + L2*cos(theta2) - L3*cos(theta3) - L0"',
              'y = "L1*sin(theta1) + L2*sin(theta2) - L3*sin(theta3)"', "[analysis]",
              f"order = {order}"]
    return "\n".join(lines) + "\n"


def test_301_random_variables_at_order_2_are_refused(limited, tmp_path, capsys):
    # 45 753 terms on a Smolyak grid of 3.7e7 nodes: a 40 TB design matrix.
    path = tmp_path / "many.toml"
    path.write_text(_many_parameters(301, 2))
    refused(["run", str(path), "--quiet"], capsys, "many.toml", "[analysis] order = 2",
            "301 random variables", "45 753 terms", "36 543 809 quadrature nodes",
            "~40.1 TB", limit_s=5.0)
    # At order 1 the same file fits in 8 GiB (302 terms, 181 805 nodes): not refused.
    problem = mbuq.load(path)
    estimate = budget_of(problem, "galerkin", order=1)
    assert estimate.sizes[:2] == ["302 terms", "181 805 quadrature nodes (Smolyak level 2, as "
                                  "the tensor grid's 4.11e+143 would exceed 20 000)"]
    assert estimate.bytes < 8 * 1024**3


def test_a_hyperbolic_basis_far_too_large_is_refused_without_counting_it_all(limited, capsys):
    refused(["run", SCARA, "--order", "400", "--truncation", "hyperbolic", "--q", "0.99",
             "--quiet"], capsys, "more than", "terms", "truncation='hyperbolic'", "q=0.99")


# -- runs longer than a day --------------------------------------------------------------
def test_a_run_of_1e15_samples_is_announced_before_it_starts(fourbar_1d):
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("error", LongRunWarning)  # stop it where it would start
        with pytest.raises(LongRunWarning, match=r"monte-carlo of 1e\+15 samples is expected "
                           r"to take about [0-9.]+ (years|days).*s per sample measured on "
                           r"[0-9]+ samples.*asks for no confirmation"):
            mbuq.propagate(fourbar_1d, "monte-carlo", samples=10**15, seed=1, progress=False)
    assert time.perf_counter() - start < 10  # numba's first compile may be in it


def test_samples_in_analysis(tmp_path, capsys):
    text = (EXAMPLES / "fourbar_1d.toml").read_text().replace(
        'method = "galerkin"\norder = 3', 'method = "monte-carlo"\nsamples = 100000000000000000')
    assert "samples = 100000000000000000" in text
    path = tmp_path / "mc17.toml"
    path.write_text(text)
    problem = mbuq.load(path)
    with warnings.catch_warnings():
        warnings.simplefilter("error", LongRunWarning)
        with pytest.raises(LongRunWarning, match=r"1e\+17 samples"):
            mbuq.propagate(problem, progress=False)
    # Written in exponent notation (TOML reads a float), it is the same whole number...
    path.write_text(text.replace("100000000000000000", "1e17"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", LongRunWarning)
        with pytest.raises(LongRunWarning, match=r"1e\+17 samples"):
            mbuq.propagate(mbuq.load(path), progress=False)
    # ... while a fraction is refused when loaded: samples are integers.
    path.write_text(text.replace("100000000000000000", "2.5"))
    refused(["run", str(path), "--quiet"], capsys, "mc17.toml", "analysis.samples",
            "expected an integer")


def test_the_note_is_one_line_before_the_run_and_the_run_goes_on(monkeypatch, capsys):
    monkeypatch.setattr(budget, "LONG_RUN_S", 0.0)  # every run is "long"
    assert main(["run", FOURBAR_1D, "--order", "3"]) == EXIT_OK
    captured = capsys.readouterr()
    notes = [line for line in captured.err.splitlines() if line]
    assert len(notes) == 1 and notes[0].startswith("mbuq: note: galerkin with order=3 on 1 "
                                                   "random variable (L1) is expected to take")
    assert "theta2" in captured.out


@pytest.mark.slow  # in CI's `pytest -m slow` run; seconds each
def test_the_command_line_prints_the_note_at_once_and_keeps_running():
    # A real process: the note comes within seconds, then the run goes on until stopped.
    command = [sys.executable, "-m", "mbuq", "run", FOURBAR_1D, "--method", "monte-carlo",
               "--samples", "1e15", "--seed", "1", "--quiet"]
    start = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                               text=True)
    try:
        selector = selectors.DefaultSelector()
        selector.register(process.stderr, selectors.EVENT_READ)
        assert selector.select(timeout=60), "no note within 60 s"
        line = process.stderr.readline()
        elapsed = time.perf_counter() - start
        assert line.startswith("mbuq: note: monte-carlo of 1e+15 samples is expected to "
                               "take about"), line
        assert elapsed < 30  # startup, load and the numba kernel (cached: about 2 s)
        time.sleep(0.5)
        assert process.poll() is None  # it asks nothing and goes on
    finally:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
        process.stderr.close()


# -- Dask addresses without a scheduler ------------------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_closed_port_fails_at_once(capsys):
    pytest.importorskip("distributed")
    port = _free_port()
    start = time.perf_counter()
    refused(["run", FOURBAR_1D, "--method", "monte-carlo", "--samples", "1000",
             "--executor", f"dask://127.0.0.1:{port}", "--quiet"], capsys,
            f"executor 'dask://127.0.0.1:{port}': cannot reach a Dask scheduler",
            "Connection refused", limit_s=3.0)
    assert time.perf_counter() - start < 3.0


@pytest.mark.slow  # in CI's `pytest -m slow` run; seconds each
def test_a_web_server_is_not_a_scheduler(capsys):
    pytest.importorskip("distributed")

    class Quiet(BaseHTTPRequestHandler):
        def log_message(self, *args):
            pass

    server = ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
    server.daemon_threads = True
    threading.Thread(target=server.serve_forever, daemon=True).start()
    address = f"127.0.0.1:{server.server_address[1]}"
    try:
        refused(["run", FOURBAR_1D, "--method", "monte-carlo", "--samples", "1000",
                 "--executor", f"dask://{address}", "--quiet"], capsys,
                f"cannot reach a Dask scheduler at {address}", "sent nothing within 3 s",
                "a web server?", limit_s=6.0)
    finally:
        server.shutdown()
        server.server_close()


def test_the_unreachable_error_is_a_backend_and_a_value_error():
    assert issubclass(SchedulerUnreachableError, BackendError)
    assert issubclass(SchedulerUnreachableError, ValueError)
    for bad in ("dask://127.0.0.1:http", "dask://:8786", "dask://host:99999"):
        with pytest.raises(SchedulerUnreachableError, match="expected dask://HOST:PORT"):
            mbuq.propagate(mbuq.load(FOURBAR_1D), "monte-carlo", samples=100, seed=1,
                           executor=bad)


def test_a_scheduler_passes_the_probe():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  protocol="tcp://", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        address = cluster.scheduler_address.split("://")[1]
        result = mbuq.propagate(mbuq.load(FOURBAR_1D), "monte-carlo", samples=2000, seed=3,
                                executor=f"dask://{address}", progress=False)
    serial = mbuq.propagate(mbuq.load(FOURBAR_1D), "monte-carlo", samples=2000, seed=3)
    np.testing.assert_allclose(result["velocity"]["theta3"].mean,
                               serial["velocity"]["theta3"].mean, rtol=1e-12)


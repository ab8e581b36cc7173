"""Monte Carlo blocks on threads and on a Dask cluster give the serial result, each block once.

Reference: the serial in-process run of the same call. Every executor solves the same
fixed blocks (seeded by ``SeedSequence(seed).spawn(n_blocks)``) and merges them in block
order, so the results must agree to rounding (1e-12 relative; in practice bit for bit).
The cluster is a 2-worker ``LocalCluster`` on the loopback interface; the whole module
is skipped without dask.distributed.
"""


import numpy as np
import pytest

import mbuq
from conftest import EXAMPLES
from mbuq import propagate
from mbuq.engine import blocks as blocks_module
from mbuq.engine.blocks import BlockResult, Design, plan
from mbuq.engine.executors import OrderedMerge
from mbuq.errors import BackendError


def assert_identical(a, b):
    assert a.samples == b.samples and a.failed == b.failed
    for level in a.results:
        for name, qa in a.results[level].items():
            qb = b.results[level][name]
            for field in ("mean", "std", "stderr_mean", "stderr_std"):
                np.testing.assert_allclose(getattr(qa, field), getattr(qb, field), rtol=1e-12,
                                           atol=0, err_msg=f"{level} {name} {field}")


@pytest.fixture(scope="module")
def problem():
    return mbuq.load(EXAMPLES / "fourbar_1d.toml")


@pytest.fixture(scope="module")
def serial(problem):
    return propagate(problem, "monte-carlo", samples=6000, seed=21, block=1000)


# -- no Dask needed ---------------------------------------------------------------------
def test_threads_give_the_serial_result(problem, serial):
    threaded = propagate(problem, "monte-carlo", samples=6000, seed=21, block=1000, workers=3)
    assert threaded.extra["blocks"] == 6
    assert_identical(threaded, serial)


def test_block_seeds_are_spawned_children(problem):
    design = Design(problem.distributions, 10, seed=5, grid=False)
    block = plan(30, 10)[2]
    child = np.random.SeedSequence(5).spawn(3)[2]
    expected = np.random.default_rng(child.spawn(1)[0]).uniform(1.8, 2.2, 10)
    for _ in range(2):  # a retried block draws the same samples
        (drawn,) = design.draw(design.generators(block), 10)
        np.testing.assert_allclose(drawn, expected, rtol=1e-15)


def test_random_design_of_many_variables():
    # n ** N_u overflows 64 bits here; only a grid needs it.
    design = Design([mbuq.Uniform(0.0, 1.0)] * 20, 20_000, seed=1, grid=False)
    assert design.total == 20_000 and len(plan(design.total, 1000)) == 20


def test_ordered_merge_counts_each_block_once():
    merged = []
    merge = OrderedMerge(3, lambda r: merged.append(r.index))
    merge.add(BlockResult(2, 10, {}))
    merge.add(BlockResult(0, 10, {}))
    assert merged == [0]
    with pytest.raises(BackendError, match="block 0 returned twice"):
        merge.add(BlockResult(0, 10, {}))
    with pytest.raises(BackendError, match=r"blocks \[1\] never returned"):
        merge.finish()
    merge.add(BlockResult(1, 10, {}))
    assert merged == [0, 1, 2]
    merge.finish()
    with pytest.raises(BackendError, match="block 7"):
        merge.add(BlockResult(7, 10, {}))


def test_executor_validation(problem):
    for bad in ("dask:/nowhere", "ray", "dask://"):
        with pytest.raises(ValueError, match="expected .local., .dask. or .dask://HOST:PORT."):
            propagate(problem, "monte-carlo", samples=10, seed=1, executor=bad)


# -- on a cluster ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    # Threads as workers (fast to start on 2 cores), talking over loopback TCP so that a
    # second client can reach the scheduler by "dask://HOST:PORT".
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                       protocol="tcp://", host="127.0.0.1",
                                       dashboard_address=None)
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


def test_cluster_gives_the_serial_result(problem, serial, client):
    result = propagate(problem, "monte-carlo", samples=6000, seed=21, block=1000, executor=client)
    assert result.extra["executor"].startswith("dask-client:")
    assert_identical(result, serial)
    by_address = propagate(problem, "monte-carlo", samples=6000, seed=21, block=1000,
                             executor="dask://" + client.scheduler.address.split("://")[1])
    assert_identical(by_address, serial)


@pytest.mark.slow  # in CI's `pytest -m slow` run; seconds each
def test_control_monte_carlo_on_the_cluster_gives_the_serial_result(client):
    # A closed loop runs through the same blocks, seeds and executors as a kinematic chain.
    problem = mbuq.load(EXAMPLES / "two_link_ctc.toml")
    options = {"samples": 60, "seed": 3, "block": 20, "controller_model": "nominal"}
    serial = propagate(problem, "monte-carlo", **options)
    on_dask = propagate(problem, "monte-carlo", executor=client, **options)
    assert on_dask.extra["blocks"] == 3 and on_dask.extra["executor"].startswith("dask-client:")
    assert_identical(on_dask, serial)


@pytest.mark.slow  # in CI's `pytest -m slow` run; seconds each
def test_robot_monte_carlo_on_the_cluster_gives_the_serial_result(client):
    # A URDF robot's problem (its URDF read where the file is) ships to the workers too.
    problem = mbuq.load(EXAMPLES / "ur5_tolerances.toml")
    options = {"samples": 600, "seed": 5, "block": 200}
    serial = propagate(problem, "monte-carlo", **options)
    on_dask = propagate(problem, "monte-carlo", executor=client, **options)
    assert on_dask.extra["blocks"] == 3
    assert_identical(on_dask, serial)


def test_a_failed_block_is_retried_and_counted_once(problem, serial, client, tmp_path,
                                                    monkeypatch):
    calls = {}
    original = blocks_module.BlockJob.__call__

    def flaky(self, block):
        # The first attempt at block 3 dies, as a worker lost mid-task would.
        marker = tmp_path / f"block-{block.index}"
        calls[block.index] = calls.get(block.index, 0) + 1
        if block.index == 3 and not marker.exists():
            marker.touch()
            raise ConnectionResetError("worker lost (test)")
        return original(self, block)

    monkeypatch.setattr(blocks_module.BlockJob, "__call__", flaky)
    result = propagate(problem, "monte-carlo", samples=6000, seed=21, block=1000, executor=client)
    assert calls[3] == 2 and all(calls[b] == 1 for b in (0, 1, 2, 4, 5))
    assert result.samples == 6000
    assert_identical(result, serial)  # stderr depends on the count: counted once


def test_a_block_failing_every_retry_is_an_error(problem, client, monkeypatch):
    original = blocks_module.BlockJob.__call__

    def broken(self, block):
        if block.index == 1:
            raise ConnectionResetError("worker lost (test)")
        return original(self, block)

    monkeypatch.setattr(blocks_module.BlockJob, "__call__", broken)
    with pytest.raises(BackendError, match="a block failed after 2 retries"):
        propagate(problem, "monte-carlo", samples=3000, seed=21, block=1000, executor=client)


def test_cli_executor_flag(client, tmp_path):
    import json

    from mbuq.cli import main

    address = client.scheduler.address.split("://")[1]
    out = {}
    for label, flags in (("serial", []), ("dask", ["--executor", f"dask://{address}"])):
        path = tmp_path / f"{label}.json"
        assert main(["run", str(EXAMPLES / "fourbar_1d.toml"), "--method", "monte-carlo",
                     "--samples", "3000", "--seed", "4", "--quiet", "--json", str(path)]
                    + flags) == 0
        out[label] = json.loads(path.read_text())
    assert out["dask"]["extra"]["executor"] == f"dask://{address}"
    assert out["dask"]["results"] == out["serial"]["results"]


class _DiesOnce:
    """A block job whose worker process dies (``os._exit``) on its first attempt at block 1."""

    def __init__(self, job, marker):
        self.job, self.marker = job, str(marker)

    def __call__(self, block):
        import os

        if block.index == 1 and not os.path.exists(self.marker):
            open(self.marker, "w").close()
            os._exit(1)  # the worker is lost mid-task; its nanny starts a new one
        return self.job(block)


@pytest.mark.slow  # in CI's `pytest -m slow` run; seconds each
def test_a_killed_worker_process_loses_no_block(problem, serial, tmp_path):
    distributed = pytest.importorskip("distributed")
    import cloudpickle

    from mbuq.engine import model_for
    from mbuq.engine.blocks import BlockJob
    from mbuq.engine.executors import run_blocks

    cloudpickle.register_pickle_by_value(__import__(__name__))  # workers cannot import tests/
    design = Design(problem.distributions, 6000, 21, grid=False)
    job = _DiesOnce(BlockJob(model_for(problem), design, None, False, 1000), tmp_path / "died")
    merged = []
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        run_blocks(job, plan(6000, 1000), OrderedMerge(6, merged.append), executor=client)
    assert (tmp_path / "died").exists()
    assert [r.index for r in merged] == list(range(6))
    assert sum(r.count for r in merged) == 6000
    total = merged[0].moments["velocity"]
    for r in merged[1:]:
        total = total.merge(r.moments["velocity"])
    np.testing.assert_allclose(total.mean[:, 0], [serial["velocity", n].mean
                                            for n in ("theta2", "theta3", "Cx", "Cy")],
                               rtol=1e-12)


def test_a_plan_is_lazy():
    # 1e15 samples: 3.8e9 blocks, none made before it is reached.
    blocks = plan(10**15, 2**18)
    assert len(blocks) == -(-10**15 // 2**18) == 3_814_697_266
    last = blocks[-1]
    assert (last.index, last.stop) == (len(blocks) - 1, 10**15) and last.size == 10**15 % 2**18
    assert [b.index for b in blocks[2:4]] == [2, 3] and blocks[1].start == 2**18
    with pytest.raises(IndexError):
        blocks[len(blocks)]


@pytest.mark.slow  # waits out the connection deadline (8 s): CI runs it (pytest -m slow)
def test_an_address_without_a_scheduler_fails_fast(problem):
    # Something that answers but is not a Dask scheduler (a web server) and, for the
    # run's whole time, a deadline instead of a hang.
    pytest.importorskip("distributed")
    import threading
    import time
    from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

    class Quiet(BaseHTTPRequestHandler):
        def log_message(self, *args):
            pass

    server = ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
    server.daemon_threads = True  # a handler waiting on Dask's handshake must not block exit
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        start = time.perf_counter()
        with pytest.raises(BackendError, match="cannot reach a Dask scheduler"):
            propagate(problem, "monte-carlo", samples=100, seed=1,
                      executor=f"dask://127.0.0.1:{server.server_address[1]}")
        assert time.perf_counter() - start < 12
    finally:
        server.shutdown()
        server.server_close()

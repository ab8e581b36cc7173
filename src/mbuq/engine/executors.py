"""Where Monte Carlo blocks run: in this process (serially or on threads) or on Dask.

Every executor returns the blocks' results to one place, :class:`OrderedMerge`,
which hands them on strictly in block order and checks that each block arrives
exactly once: a result for a block seen before, or a missing block at the end,
is an error, never a silent double count or gap. Dask retries a block whose
worker was lost (the scheduler reschedules it) or whose task raised
(``retries``); what reaches the merge is one result per block.

Executors, by name:

``None``, ``"local"``
    In-process: serially with ``workers=1`` (the default), else a thread pool of
    ``workers`` threads (the compiled kernels and numpy release the GIL).
``"dask"``
    A ``dask.distributed.LocalCluster`` of ``workers`` processes (default: one per
    CPU), one thread each, on the loopback interface; closed afterwards.
``"dask://HOST:PORT"``
    An existing ``dask.distributed`` scheduler (its workers need mbuq installed,
    and numba for the compiled backend). :func:`check_executor` probes the address
    before anything is compiled: nothing listening fails at once, something that is not
    a scheduler (a web server) within :data:`PROBE_TIMEOUT` s, both as
    :class:`SchedulerUnreachableError` (a ``ValueError``: ``mbuq run`` exits 2).

A ``dask.distributed.Client`` object may be passed instead of a name.
"""

from __future__ import annotations

import itertools
import os
import socket
import threading
import uuid
from collections import deque
from concurrent.futures import ThreadPoolExecutor

from ..errors import BackendError, MissingDependencyError

__all__ = ["OrderedMerge", "run_blocks", "RETRIES", "executor_name", "check_executor",
           "SchedulerUnreachableError", "CONNECT_TIMEOUT", "PROBE_TIMEOUT"]

#: Dask retries of a block whose task raised (a lost worker is rescheduled regardless).
RETRIES = 2
#: Seconds to reach an existing scheduler before giving up (the whole run then fails
#: within 10 s, the import of dask.distributed included).
CONNECT_TIMEOUT = 8
#: Seconds for an address to accept a TCP connection, and then to send the greeting a
#: Dask scheduler sends first (:func:`check_executor`), before anything is compiled.
PROBE_TIMEOUT = 3


class SchedulerUnreachableError(BackendError, ValueError):
    """A ``dask://HOST:PORT`` where no Dask scheduler answers: nothing listens there, the
    host cannot be reached, or what answers is something else (a web server). A bad
    address (a ``ValueError``: ``mbuq run`` exits 2), and a :class:`BackendError`."""


def _host_port(executor: str) -> tuple[str, int]:
    address = executor[len("dask://"):]
    host, _, port = address.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise SchedulerUnreachableError(f"executor {executor!r}: expected dask://HOST:PORT "
                                        "with a port number (e.g. dask://127.0.0.1:8786)")
    return host, int(port)


def check_executor(executor) -> None:
    """Fail fast on a ``dask://HOST:PORT`` where no Dask scheduler answers.

    One TCP connection, no Dask import: refused or unreachable within
    :data:`PROBE_TIMEOUT` seconds is an error at once; so is a server that accepts it but
    does not send, within :data:`PROBE_TIMEOUT`, the framed handshake a Dask scheduler
    sends first (a web server waits for a request and sends nothing). The probe closes
    before the handshake completes (the scheduler logs that at INFO level). Anything
    else — other executors, a ``Client`` — passes unchecked.

    Raises
    ------
    SchedulerUnreachableError
    """
    if not (isinstance(executor, str) and executor.startswith("dask://")):
        return
    host, port = _host_port(executor)
    where = f"{host}:{port}"
    try:
        connection = socket.create_connection((host, port), timeout=PROBE_TIMEOUT)
    except OSError as exc:
        why = "timed out" if isinstance(exc, TimeoutError) else \
            (exc.strerror or type(exc).__name__)
        raise SchedulerUnreachableError(
            f"executor {executor!r}: cannot reach a Dask scheduler at {where} (connecting: "
            f"{why}); expected a running scheduler there (dask scheduler --port {port})") \
            from None
    greeting = b""
    with connection:
        connection.settimeout(PROBE_TIMEOUT)
        try:
            while len(greeting) < 8:
                chunk = connection.recv(8 - len(greeting))
                if not chunk:
                    break
                greeting += chunk
        except OSError:
            pass
    # Dask's TCP frames start with their byte count, a little-endian uint64; text
    # protocols that speak first (SSH, SMTP, FTP) start with ASCII, a huge number.
    if len(greeting) < 8 or int.from_bytes(greeting, "little") >= 2**32:
        said = "sent nothing" if not greeting else f"sent {greeting!r}"
        raise SchedulerUnreachableError(
            f"executor {executor!r}: cannot reach a Dask scheduler at {where}: something "
            f"accepts connections there but {said} within {PROBE_TIMEOUT} s, where a "
            "scheduler sends its handshake at once (a web server?); expected the address "
            "of a Dask scheduler (port 8786 by default, not its dashboard's 8787)")


class OrderedMerge:
    """Accept block results in any order; pass them to ``consume`` in block order, once each.

    Parameters
    ----------
    n_blocks : int
    consume : callable
        Called with each :class:`~mbuq.engine.blocks.BlockResult`, block 0 first.
    """

    def __init__(self, n_blocks: int, consume):
        self.n_blocks, self.consume = n_blocks, consume
        self.pending: dict = {}  # arrived out of order; bounded by the executors' window
        self.next = 0  # every block before it was merged

    def add(self, result) -> None:
        index = result.index
        if not 0 <= index < self.n_blocks:
            raise BackendError(f"Monte Carlo: result for block {index}, but the run has "
                               f"blocks 0..{self.n_blocks - 1}")
        if index < self.next or index in self.pending:
            raise BackendError(f"Monte Carlo: block {index} returned twice; refusing to count "
                               "its samples again")
        self.pending[index] = result
        while self.next in self.pending:
            self.consume(self.pending.pop(self.next))
            self.next += 1

    def finish(self) -> None:
        """Raise unless every block was merged."""
        if self.next != self.n_blocks:
            missing = [b for b in range(self.next, min(self.n_blocks, self.next + 1000))
                       if b not in self.pending][:10]
            count = self.n_blocks - self.next - len(self.pending)
            raise BackendError(f"Monte Carlo: blocks {missing} never returned "
                               f"({count} of {self.n_blocks}); no statistics reported")


def executor_name(executor) -> str:
    """A short description of ``executor`` for the result's ``extra``."""
    if executor is None or executor == "local":
        return "local"
    if isinstance(executor, str):
        return executor
    return f"dask-client:{getattr(executor, 'scheduler', None) and executor.scheduler.address}"


def _local(job, blocks, workers: int, merge: OrderedMerge) -> None:
    if workers == 1:
        for block in blocks:
            merge.add(job(block))
        return
    with ThreadPoolExecutor(max_workers=workers) as pool:
        queue = deque()
        try:
            for block in blocks:
                queue.append(pool.submit(job, block))
                while len(queue) > 2 * workers:  # bounded: results merge as they come
                    merge.add(queue.popleft().result())
            while queue:
                merge.add(queue.popleft().result())
        finally:
            for future in queue:
                future.cancel()


def _dask_client(executor, workers):
    """``(client, cluster_or_None, owned)`` for a name or a Client."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:
        raise MissingDependencyError(
            "the Dask executor needs dask.distributed: pip install 'mbuq[dask]'") from exc
    if not isinstance(executor, str):
        return executor, None, False
    if executor == "dask":
        n = workers or os.cpu_count() or 1
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None)
        return Client(cluster), cluster, True
    address = executor[len("dask://"):]
    # Connect from a daemon thread with a deadline of our own: a server that accepts the
    # connection but never completes Dask's handshake (e.g. a web server) would otherwise
    # hold the call past the client's own timeout.
    outcome: dict = {}

    def connect():
        try:
            outcome["client"] = Client(f"tcp://{address}", timeout=CONNECT_TIMEOUT)
        except Exception as exc:  # refused, timed out, or not a scheduler
            outcome["error"] = exc

    thread = threading.Thread(target=connect, name="mbuq-dask-connect", daemon=True)
    thread.start()
    thread.join(CONNECT_TIMEOUT)
    if "client" in outcome:
        return outcome["client"], None, True
    error = outcome.get("error")
    why = f"{type(error).__name__}: {error}" if error is not None else "no answer"
    raise SchedulerUnreachableError(f"executor {executor!r}: cannot reach a Dask scheduler at "
                                    f"{address} within {CONNECT_TIMEOUT} s ({why})") from error


def _dask(job, blocks, executor, workers, merge: OrderedMerge) -> None:
    client, cluster, owned = _dask_client(executor, workers)
    from dask.distributed import as_completed

    token = uuid.uuid4().hex[:12]
    remaining = iter(blocks)
    in_flight: set = set()
    try:
        # A bounded window of blocks in flight: the plan may hold billions of blocks.
        window = max(8, 4 * len(client.scheduler_info().get("workers", {}) or [0]))
        pool = as_completed()

        def submit(block):
            future = client.submit(job, block, key=f"mbuq-mc-{token}-{block.index}",
                                   retries=RETRIES, pure=False)
            in_flight.add(future)
            pool.add(future)

        for block in itertools.islice(remaining, window):
            submit(block)
        for future in pool:
            in_flight.discard(future)
            try:
                result = future.result()
            except Exception as exc:
                raise BackendError(f"Monte Carlo on Dask: a block failed after {RETRIES} "
                                   f"retries ({type(exc).__name__}: {exc})") from exc
            merge.add(result)
            future.release()
            block = next(remaining, None)
            if block is not None:
                submit(block)
    finally:
        if in_flight:
            client.cancel(list(in_flight))
        if owned:
            client.close()
            if cluster is not None:
                cluster.close()


def run_blocks(job, blocks, merge: OrderedMerge, *, executor=None, workers: int = 1) -> None:
    """Run ``job`` on every block with the chosen executor, results through ``merge``."""
    if executor is None or executor == "local":
        _local(job, blocks, workers, merge)
    elif isinstance(executor, str) and (executor == "dask" or executor.startswith("dask://")):
        _dask(job, blocks, executor, workers, merge)
    elif isinstance(executor, str):
        raise ValueError(f"executor {executor!r}: expected 'local', 'dask' or "
                         "'dask://HOST:PORT'")
    else:
        _dask(job, blocks, executor, workers, merge)
    merge.finish()

"""The one way pusupu runs many independent jobs: serially, on a Dask LocalCluster, or on
an existing Dask scheduler (``pusupu compare``, ``python -m pusupu_experiments.tuning``).

A job is a picklable spec handed to a top-level function (``fn(job)``); the function's
result must be picklable too. :func:`run_jobs` returns the results in job order whatever
order the workers finish in, so the three ways give the same list. Every run here is
deterministic given its spec (seeds are part of the spec), and a worker executes the same
code on the same float64 values as this process does, so the numbers are bitwise equal
(``src/pusupu_experiments/test/test_cluster.py`` checks it).

* ``workers=0``: serially in this process, no Dask (what a debugger or a monkeypatch sees).
* ``workers=N >= 1``: a ``distributed.LocalCluster`` of N worker processes with one thread
  each (the plant kernels hold the GIL), created and closed here; at most
  :func:`max_workers` (4 per CPU this process may use: more only queue for the cores).
  Its scheduler, workers, nannies and dashboard listen on :data:`LISTEN_HOST` only
  (127.0.0.1), so nothing of it is reachable from another machine; a cluster that spans
  machines is started by the user and given as ``scheduler``.
* ``scheduler="tcp://host:port"``: the workers of an existing cluster; it is not closed.
  Plain TCP only (pusupu sets up no TLS credentials; ``tls://``, ``ucx://`` are refused);
  an address that does not complete Dask's handshake within :data:`SCHEDULER_TIMEOUT_S`
  (nothing listening, or a server that accepts and never answers) is an InputError.

A tqdm progress bar on stderr counts finished tasks (``distributed.as_completed``). A job
that raises is reported as :class:`JobFailed`, naming the job, where it ran and the
exception; the other futures are cancelled. Any exception in this process while waiting
(Ctrl-C's ``KeyboardInterrupt``, a ``StopRequested`` of a signal handler) cancels the
futures, closes the client and the cluster we made, and propagates; ``on_result`` has by
then seen every result that had arrived.
"""

from __future__ import annotations

import asyncio
import logging
import os
import sys
from collections.abc import Callable, Sequence

from tqdm import tqdm

from pusupu_common.validation import InputError, integer

#: how long a ``--scheduler`` address may take to answer before it is refused [s]
SCHEDULER_TIMEOUT_S = 10.0
#: local worker processes per CPU this process may use, at most (--jobs)
WORKERS_PER_CPU = 4
#: the only interface a LocalCluster made here listens on
LISTEN_HOST = "127.0.0.1"


class JobFailed(RuntimeError):
    """A job raised (on a worker or in this process): names the job and the cause."""

    def __init__(self, index: int, label: str, where: str, cause: BaseException):
        self.index, self.label, self.where, self.cause = index, label, where, cause
        super().__init__(f"job {index + 1} ({label}) failed {where}: {type(cause).__name__}: {cause}")


def max_workers() -> int:
    """The most local worker processes ``--jobs`` takes: WORKERS_PER_CPU per CPU this
    process may run on (its affinity mask, else the machine's count)."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count() or 1
    return WORKERS_PER_CPU * max(1, cpus)


def check_workers(option: str, workers, where: str | None = None) -> int:
    """``--jobs``: the number of local worker processes, 0 (serial, no Dask) to
    :func:`max_workers`."""
    return integer(option, workers, 0, max_workers(), where)


_SCHEDULER_ALLOWED = ("tcp://HOST:PORT of a running Dask scheduler, e.g. tcp://127.0.0.1:8786 (plain TCP: "
                      "tls://, ucx://, ws:// and inproc:// are not taken)")


def scheduler_address(address) -> str:
    """``--scheduler`` as ``tcp://HOST:PORT`` (a bare HOST:PORT is TCP); an InputError
    naming it for another scheme, no host or a port outside 1..65535."""
    from distributed.comm.addressing import parse_address, parse_host_port  # lazy: distributed costs ~1.5 s at import (2 cores, load 8); serial runs never need it
    if not isinstance(address, str) or not address.strip():
        raise InputError("--scheduler", address, _SCHEDULER_ALLOWED)
    try:
        scheme, loc = parse_address(address.strip())
        host, port = parse_host_port(loc)
    except (ValueError, TypeError):
        raise InputError("--scheduler", address, _SCHEDULER_ALLOWED) from None
    if scheme != "tcp" or not host or not 1 <= port <= 65535:
        raise InputError("--scheduler", address, _SCHEDULER_ALLOWED)
    return f"tcp://{loc}"


def _handshake(address: str) -> None:
    # distributed's connect() bounds the TCP connect by its timeout but then waits for the
    # peer's handshake without one: a server that accepts and never answers held the
    # Client for minutes. The whole exchange here is bounded.
    from distributed.comm import connect as comm_connect  # lazy: distributed costs ~1.5 s at import (2 cores, load 8); serial runs never need it

    async def exchange():
        comm = await asyncio.wait_for(comm_connect(address, timeout=SCHEDULER_TIMEOUT_S), SCHEDULER_TIMEOUT_S)
        await comm.close()
    asyncio.run(exchange())


def connect(address: str):
    """A ``distributed.Client`` of the running scheduler at ``address``; an
    :class:`InputError` naming the address when it is no plain TCP address or does not
    complete the handshake within ``SCHEDULER_TIMEOUT_S``."""
    from distributed import Client  # lazy: distributed costs ~1.5 s at import (2 cores, load 8); serial runs never need it
    address = scheduler_address(address)
    try:
        _handshake(address)
        return Client(address, timeout=f"{SCHEDULER_TIMEOUT_S:g}s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError("--scheduler", address, f"{_SCHEDULER_ALLOWED}, answering within "
                         f"{SCHEDULER_TIMEOUT_S:g} s (it gave {type(exc).__name__}: {str(exc) or 'no answer'})") from None


def check_scheduler(address: str) -> None:
    """Refuse an unreachable ``--scheduler`` before anything is written (connects, closes)."""
    connect(address).close()


def _progress_bar(total: int, desc: str, enabled: bool):
    return tqdm(total=total, desc=desc, unit="task", file=sys.stderr, disable=not enabled, dynamic_ncols=True)


def run_jobs(fn: Callable, jobs: Sequence, *, workers: int = 1, scheduler: str | None = None,
             progress: bool = False, desc: str = "tasks", label: Callable[[object], str] = repr,
             on_result: Callable[[int, object], None] | None = None) -> list:
    """``[fn(job) for job in jobs]``, in job order, run as the module docstring says.

    ``workers``: local worker processes (0: serial in this process); ignored when
    ``scheduler`` (an address such as ``tcp://127.0.0.1:8786``) is given. ``label(job)``
    names a job in a failure. ``on_result(index, result)`` is called in this process as
    each result arrives (completion order). Raises :class:`JobFailed` when a job raised,
    :class:`~pusupu_common.validation.InputError` when the scheduler does not answer
    within ``SCHEDULER_TIMEOUT_S``."""
    jobs = list(jobs)
    results: list = [None] * len(jobs)

    def store(i, value):
        results[i] = value
        if on_result is not None:
            on_result(i, value)

    if scheduler is None and check_workers("workers", workers, "run_jobs") == 0:
        with _progress_bar(len(jobs), desc, progress) as bar:
            for i, job in enumerate(jobs):
                store(i, fn(job))      # an exception of fn is the caller's, unwrapped, as in a loop
                bar.update(1)
        return results
    with _client(workers, scheduler) as (client, where):
        futures = [client.submit(fn, job, pure=False) for job in jobs]
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            from distributed import as_completed  # lazy: distributed costs ~1.5 s at import (2 cores, load 8); serial runs never need it
            with _progress_bar(len(jobs), desc, progress) as bar:
                for future in as_completed(futures):
                    i = index[future.key]
                    if future.status != "finished":
                        exc = future.exception()
                        raise JobFailed(i, label(jobs[i]), where, exc)
                    store(i, future.result())
                    bar.update(1)
        except BaseException:
            client.cancel(futures)
            raise
    return results


class _client:
    """Client (and the LocalCluster it owns, if any) as a context manager: closed on exit."""

    def __init__(self, workers: int, scheduler: str | None):
        self.workers, self.scheduler = workers, scheduler
        self.cluster = self.client = None

    def __enter__(self):
        from distributed import Client, LocalCluster  # lazy: distributed costs ~1.5 s at import (2 cores, load 8); serial runs never need it
        if self.scheduler is not None:
            self.client = connect(self.scheduler)
            return self.client, f"on the cluster at {self.scheduler}"
        # every listener on LISTEN_HOST; the dashboard's HTTP server on a free port of it, so
        # two clusters on one machine do not collide
        self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                    host=LISTEN_HOST, dashboard_address=f"{LISTEN_HOST}:0",
                                    silence_logs=logging.ERROR)
        try:
            self.client = Client(self.cluster)
        except BaseException:
            self.cluster.close()
            raise
        return self.client, f"on the local Dask cluster ({self.workers} worker processes)"

    def __exit__(self, *exc):
        try:
            if self.client is not None:
                self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()
        return False

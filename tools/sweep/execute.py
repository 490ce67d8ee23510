"""Running a sweep's indices on workers: a local process pool, or a Dask cluster.

Every task is one index (:func:`canrig.tools.sweep.runner.run_index`: its drawn rig, every law);
results come back as they finish, in any order, and are put back in index order by the caller.
``cluster=None``: :class:`concurrent.futures.ProcessPoolExecutor` with *workers* processes (fork;
the workers ignore SIGINT, the parent handles Ctrl-C). ``cluster="local"``: a
``distributed.LocalCluster`` of *workers* single-threaded worker processes bound to 127.0.0.1,
started and stopped here. ``cluster="tcp://HOST:PORT"``: the scheduler of a running cluster
(its workers need canrig installed: they import :mod:`canrig.tools.sweep.runner`).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import signal
from collections.abc import Callable, Generator, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

from canrig.runtime.errors import CanrigError
from canrig.tools.sweep.runner import run_index

__all__ = ["ClusterError", "results"]

Rows = list[dict[str, Any]]


class ClusterError(CanrigError):
    """Dask is not installed, or the cluster cannot be reached."""

    exit_code = 2


def _ignore_sigint() -> None:  # pragma: no cover - runs in the worker processes
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _warm(i: int) -> int:  # pragma: no cover - runs in the worker processes
    return i


def results(
    base: dict[str, Any],
    laws: tuple[str, ...],
    seed: int,
    indices: list[int],
    *,
    workers: int = 2,
    cluster: str | None = None,
    on_start: Callable[[str], None] | None = None,
    cluster_timeout_s: float = 10.0,
) -> Generator[Rows, None, None]:
    """Yield each index's rows as it finishes. Closing the generator (or Ctrl-C while iterating)
    cancels what has not started and stops the workers this function started.

    :param cluster_timeout_s: how long to keep trying to reach a remote *cluster*'s scheduler (s).
    :raises ClusterError: without Dask for a *cluster*, or when it cannot be reached.
    """
    if cluster is None:
        yield from _local(base, laws, seed, indices, workers, on_start)
    else:
        yield from _dask(base, laws, seed, indices, workers, cluster, on_start, cluster_timeout_s)


def _local(
    base: dict[str, Any],
    laws: tuple[str, ...],
    seed: int,
    indices: list[int],
    workers: int,
    on_start: Callable[[str], None] | None,
) -> Iterator[Rows]:
    ctx = multiprocessing.get_context("fork")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_ignore_sigint)
    for warm in [pool.submit(_warm, i) for i in range(workers)]:  # start every worker before the clock does
        warm.result()
    if on_start:
        on_start(f"local process pool, {workers} worker(s)")
    pending: set[Future[Rows]] = set()
    todo = iter(indices)
    try:
        # keep 2 tasks per worker in flight: Ctrl-C then has little to cancel
        for i in todo:
            pending.add(pool.submit(run_index, base, laws, seed, i))
            if len(pending) >= 2 * workers:
                break
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                yield f.result()
                nxt = next(todo, None)
                if nxt is not None:
                    pending.add(pool.submit(run_index, base, laws, seed, nxt))
    finally:
        for f in pending:
            f.cancel()
        pool.shutdown(wait=True, cancel_futures=True)


def _dask(
    base: dict[str, Any],
    laws: tuple[str, ...],
    seed: int,
    indices: list[int],
    workers: int,
    cluster: str,
    on_start: Callable[[str], None] | None,
    timeout_s: float,
) -> Iterator[Rows]:
    try:
        import dask  # noqa: F401 - presence check with a clear message
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ClusterError("--cluster needs Dask: pip install 'canrig[sweep]' (dask[distributed])") from None
    local = None
    with contextlib.ExitStack() as stack:
        if cluster == "local":
            import logging

            local = stack.enter_context(
                LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
            )
            client = stack.enter_context(Client(local))
        else:
            try:
                client = stack.enter_context(Client(cluster, timeout=f"{timeout_s}s"))
            except (OSError, TimeoutError) as exc:
                raise ClusterError(
                    f"--cluster {cluster}: cannot reach the scheduler (--cluster-timeout {timeout_s:g} s): {exc}"
                ) from None
        if on_start:
            n = len(client.scheduler_info().get("workers", {}))
            on_start(f"Dask {'LocalCluster' if local else cluster}, {n} worker(s)")
        futures = client.map(
            run_index, [base] * len(indices), [laws] * len(indices), [seed] * len(indices), indices, pure=False
        )
        try:
            for f in as_completed(futures):
                yield f.result()
        finally:
            client.cancel(futures)

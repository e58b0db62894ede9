"""Outer folds on a dask.distributed cluster, through joblib's dask backend.

The LOSO runner sends its folds through joblib without naming a backend; inside
`scheduler_context` joblib hands them to a dask.distributed client instead of local
processes. Each fold is fitted from the same estimator parameters and seeds either way, so
the results are the same as a local run (timings aside).

    cttm evaluate DATASET --scheduler tcp://HOST:8786   # an existing scheduler
    cttm evaluate DATASET --scheduler local            # a LocalCluster on 127.0.0.1

Under `--scheduler` a fold's fit is split further where the estimator offers independent
parts (`start_fit` pieces, e.g. CTTM's per-τ SVM searches): the fold's task sends them out as
tasks of their own from its worker (`run_pieces`) and completes the fit with their results.

dask is an optional dependency (`pip install 'cttm[dask]'`), imported only here.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Sequence
from typing import Any

from cttm._parallel import single_thread_blas
from cttm.exceptions import ConfigError, OptionalDependencyError

__all__ = ["run_pieces", "scheduler_context"]


def _run_piece(piece: Any) -> Any:
    with single_thread_blas():  # one thread per task, as the fold itself runs
        return piece.run()


def _current_worker() -> Any:
    """The dask worker running this code, or None (not on a worker, or no dask)."""
    try:
        from dask.distributed import get_worker
    except ImportError:  # pragma: no cover - depends on the environment
        return None
    try:
        return get_worker()
    except ValueError:
        return None


def run_pieces(pieces: Sequence[Any]) -> list[Any]:
    """The results of a fit's pieces (`FitPiece`), in their order.

    On a dask worker (a fold sent out under `scheduler_context`), each piece becomes a
    task of its own on the same cluster: the fold's task leaves its worker slot while it
    waits (`worker_client`), so the pieces can run there and on every other worker.
    Anywhere else, or for a single piece, they run here in turn. A piece is a pure
    function of its arguments, so where it runs does not change its result.
    """
    pieces = list(pieces)
    if len(pieces) <= 1 or _current_worker() is None:
        return [piece.run() for piece in pieces]
    from dask.distributed import worker_client

    with worker_client() as client:
        futures = client.map(_run_piece, client.scatter(pieces), pure=False)
        return client.gather(futures)


def _client(scheduler: str, n_workers: int | None, timeout_s: float) -> tuple[Any, Any]:
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise OptionalDependencyError(
            "--scheduler needs dask.distributed: pip install 'cttm[dask]'.") from exc
    if scheduler == "local":
        workers = n_workers if n_workers is not None else (os.cpu_count() or 1)
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None)
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout=timeout_s), None
    except (OSError, TimeoutError, ValueError) as exc:
        raise ConfigError(f"Cannot reach the dask scheduler {scheduler!r} given to "
                          f"--scheduler: {exc}") from exc


@contextlib.contextmanager
def scheduler_context(scheduler: str | None, *, n_workers: int | None = None,
                      timeout_s: float = 30.0) -> Iterator[Any]:
    """Run joblib work (the outer folds) on a dask cluster while the context is open.

    Parameters
    ----------
    scheduler : str or None
        None: no change (local joblib workers). 'local': start a LocalCluster of
        `n_workers` single-threaded worker processes on 127.0.0.1 (default: one per core)
        and close it on exit. Anything else: the address of a running dask scheduler,
        e.g. 'tcp://10.0.0.5:8786'.
    timeout_s : float
        How long to try to reach a scheduler address before a ConfigError.

    Yields
    ------
    The dask Client, or None without a scheduler.
    """
    if scheduler is None:
        yield None
        return
    if not isinstance(scheduler, str) or not scheduler.strip():
        raise ConfigError(f"--scheduler must be 'local' or a scheduler address. Got "
                          f"{scheduler!r}.")
    from joblib import parallel_config

    client, cluster = _client(scheduler.strip(), n_workers, timeout_s)
    try:
        with parallel_config(backend="dask"):
            yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()

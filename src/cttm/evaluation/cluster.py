"""Outer folds on a dask.distributed cluster, through joblib's dask backend.

The LOSO runner sends its folds through joblib without naming a backend; inside
`scheduler_context` joblib hands them to a dask.distributed client instead of local
processes. Each fold is fitted from the same estimator parameters and seeds either way, so
the results are the same as a local run (timings aside).

    cttm evaluate DATASET --scheduler tcp://HOST:8786   # an existing scheduler
    cttm evaluate DATASET --scheduler local            # a LocalCluster on 127.0.0.1

dask is an optional dependency (`pip install 'cttm[dask]'`), imported only here.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from typing import Any

from cttm.exceptions import ConfigError, OptionalDependencyError

__all__ = ["scheduler_context"]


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

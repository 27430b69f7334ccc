"""Dask runner of :func:`stimuli.library_transitions`.

``address`` is a ``dask.distributed`` scheduler address (``tcp://10.0.0.5:8786``, as printed
by ``dask scheduler``; any deployment ``distributed`` supports: SSH, Kubernetes, HPC job
queues) or ``"local:N"`` for a :class:`distributed.LocalCluster` of N worker processes with one
thread each on this machine (scheduler on 127.0.0.1, random port, no dashboard).

The library features and the work plan are scattered to every worker once; each task is one
chunk (:func:`stimuli.library_search.chunk_minima`) and returns only its kept minima,
so the rows are identical to the single-process run. The workers need the same version of
this package installed (``pip install transition-study`` or the project's ``make install``).
"""

from __future__ import annotations

import logging
import uuid
from collections.abc import Callable
from typing import Any

from stimuli.errors import SearchError
from stimuli.library_features import LibraryFeatures
from stimuli.library_search import Plan, chunk_minima

log = logging.getLogger(__name__)

LOCAL_PREFIX = "local:"


def local_workers(address: str) -> int | None:
    """N of ``"local:N"`` (N >= 1), or None for a scheduler address."""
    if not address.startswith(LOCAL_PREFIX):
        return None
    text = address[len(LOCAL_PREFIX) :]
    if not text.isdigit() or int(text) < 1:
        raise SearchError(f"dask address {address!r}: expected local:N with N >= 1 workers")
    return int(text)


def _task(
    lib: LibraryFeatures, plan: Plan, k: int, top_k: int, threshold: float
) -> tuple[Any, ...]:
    return chunk_minima(lib, plan, k, top_k, threshold)


def run_dask(
    address: str,
    lib: LibraryFeatures,
    plan: Plan,
    top_k: int,
    threshold: float,
    done: Callable[[int], None],
) -> list[tuple[Any, ...]]:
    """Every chunk's minima computed on Dask; ``done(chunk)`` as each arrives."""
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as exc:  # pragma: no cover - distributed is a dependency
        raise SearchError(
            "dask needs the 'distributed' package: pip install 'dask[distributed]'"
        ) from exc
    n_local = local_workers(address)
    cluster: Any = None
    try:
        if n_local is not None:
            cluster = LocalCluster(
                n_workers=n_local,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                silence_logs=logging.WARNING,
            )
            client = Client(cluster)
        else:
            try:
                client = Client(address, timeout="30s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise SearchError(f"cannot reach the Dask scheduler at {address!r}: {exc}") from exc
    except BaseException:
        if cluster is not None:
            cluster.close()
        raise
    results: list[tuple[Any, ...]] = [()] * len(plan.chunks)
    futures: list[Any] = []
    try:
        lib_f, plan_f = client.scatter([lib, plan], broadcast=True)
        run = uuid.uuid4().hex
        futures = [
            client.submit(_task, lib_f, plan_f, k, top_k, threshold, key=f"transitions-{run}-{k}")
            for k in range(len(plan.chunks))
        ]
        index = {f.key: k for k, f in enumerate(futures)}
        for fut in as_completed(futures):
            k = index[fut.key]
            results[k] = fut.result()
            done(k)
    except BaseException:
        if futures:
            client.cancel(futures)
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return results

"""Monte-Carlo studies on a Dask cluster (``a4wd1 montecarlo ... --dask ADDRESS|local``).

The study (:class:`~a4wd1_codegen.studies.montecarlo.Study`: the scenario, the sampled plants, the seeds)
is sent once to every worker; each task is a batch of runs through the generated C and returns
the batch's rows. A run depends on its index only, so the rows are the same as on threads or
processes of one machine, whatever the cluster.

On a real cluster: start a scheduler (``dask scheduler``, it listens on ``tcp://HOST:8786``),
install this package (the same version: the workers check the generated code's hash) and a C
compiler on every worker machine, start workers there (``dask worker tcp://HOST:8786
--nthreads 1 --nworkers N``: one thread per process, the C releases the GIL but the Python
around it does not), then run ``a4wd1 montecarlo ... --dask tcp://HOST:8786``. Each worker
compiles the generated C into its own cache on its first task.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Callable

import numpy as np

from ..errors import InputError, StaleArtifactError

#: how long to wait for a scheduler to answer, and for its first worker [s]
CONNECT_TIMEOUT = 20.0


def batches(runs: int, workers: int) -> list[range]:
    """Contiguous batches of runs: about 32 per worker, so that the last ones leave no core idle
    for long and the progress moves; each at least one run."""
    size = max(1, -(-runs // (32 * workers)))
    return [range(a, min(a + size, runs)) for a in range(0, runs, size)]


def _run_batch(study, start: int, stop: int) -> dict[str, np.ndarray]:
    """One task: the rows of runs ``start .. stop - 1`` (in the worker's process)."""
    return study.run(range(start, stop))


def _client(address: str, workers: int):
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise InputError("--dask needs dask.distributed: pip install 'a4wd1-codegen[dask]'") from None
    if address == "local":
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=logging.ERROR)
        return Client(cluster), cluster
    if not re.fullmatch(r"(tcp|tls)://[\w.\-\[\]:]+:\d+|[\w.\-]+:\d+", address):
        raise InputError(f"--dask {address!r}: expected 'local' or a scheduler address such as tcp://host:8786")
    try:
        return Client(address, timeout=CONNECT_TIMEOUT), None
    except (OSError, TimeoutError) as exc:
        raise InputError(f"cannot reach the Dask scheduler at {address} ({exc.__class__.__name__}); "
                         "is `dask scheduler` running there?") from None


def run_on_dask(study, address: str, workers: int, collect: Callable[[range, dict], None]) -> tuple[int, str]:
    """Run every batch of ``study`` on the cluster at ``address`` (``"local"``: a LocalCluster of
    ``workers`` processes, closed afterwards); ``collect(batch, rows)`` as each batch returns.
    Returns the number of worker threads and where the study ran."""
    from distributed import as_completed


    client, cluster = _client(address, workers)
    try:
        try:
            client.wait_for_workers(1, timeout=CONNECT_TIMEOUT)
        except TimeoutError:
            raise InputError(f"the Dask scheduler at {address} has no workers (waited {CONNECT_TIMEOUT:g} s)") from None
        n = max(1, sum(client.nthreads().values()))
        [shared] = client.scatter([study], broadcast=True)
        parts = batches(study.runs, n)
        futures = {client.submit(_run_batch, shared, b.start, b.stop, pure=False): b for b in parts}
        for fut in as_completed(futures):
            if fut.status == "error":
                exc = fut.exception()
                if isinstance(exc, (InputError, StaleArtifactError)):
                    raise type(exc)(f"on a Dask worker: {exc}") from None
                raise StaleArtifactError(f"a Dask task failed: {exc.__class__.__name__}: {exc}") from None
            collect(futures[fut], fut.result())
        where = "a local Dask cluster" if cluster is not None else f"Dask at {address}"
        return n, f"{where} ({n} worker thread{'s' if n > 1 else ''})"
    finally:
        client.close()
        if cluster is not None:
            cluster.close()

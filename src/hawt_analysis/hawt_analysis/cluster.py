"""A campaign's jobs on a Dask distributed cluster: ``hawt evaluate CAMPAIGN --scheduler ADDRESS``.

:func:`run_on_cluster` connects to the scheduler (:func:`connect`: a :class:`ClusterError` naming
the address if it does not answer within :data:`CONNECT_TIMEOUT_S`), submits every job as its own
task (:func:`run_job_task`, key :func:`job_key`: deterministic, unique per job) and yields
``(job index, result)`` as tasks complete. The scheduler re-runs on another worker the tasks of a
worker it loses; a task that raised (not a user error) is re-run :data:`RETRIES` times. Imported
only with ``--scheduler``: nothing else imports dask. The workers import the project, so they run
from the same virtualenv (``.venv/bin/dask worker``; docs/cluster.md).
"""

from __future__ import annotations

import asyncio
import hashlib
import json
from collections.abc import Iterator
from typing import Any

from distributed import Client, KilledWorker, as_completed
from distributed.client import FutureCancelledError
from hawt_common.errors import HawtError

from hawt_analysis.campaign_job import run_job

CONNECT_TIMEOUT_S = 10.0  # how long the scheduler has to answer
RETRIES = 2  # re-runs of a task that raised an error other than a user error (HawtError)


class ClusterError(HawtError, ConnectionError):
    """The Dask scheduler cannot be reached, was lost, or a job lost too many workers."""


def job_key(job: dict[str, Any]) -> str:
    """The task key of ``job``: its scenario, variant, seed and a hash of its content."""
    text = json.dumps(job, sort_keys=True, default=repr)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    return f"hawt-job-{job['scenario']}-{job['variant']}-seed{job['seed']}-{digest}"


def run_job_task(job: dict[str, Any]) -> tuple[bool, Any]:
    """The task of one job: ``(True, run_job(job))``, or ``(False, error)`` for a user error
    (returned, not raised: the same job would raise it again, so it is not retried)."""
    try:
        return True, run_job(job)
    except HawtError as exc:
        return False, exc


def _probe(address: str, timeout: float) -> None:
    """Ask the scheduler for its identity (a plain RPC: a failure leaves no client behind)."""
    from distributed.core import rpc

    async def identity() -> None:
        async with rpc(address, timeout=timeout) as scheduler:
            await asyncio.wait_for(scheduler.identity(), timeout)

    asyncio.run(identity())


def connect(address: str, timeout: float | None = None) -> Client:
    """A client of the scheduler at ``address``; :class:`ClusterError` if it does not answer."""
    t = CONNECT_TIMEOUT_S if timeout is None else timeout
    try:
        _probe(address, t)
    except OSError as exc:  # refused, unreachable (retried until the timeout), no answer
        reason = str(exc) or f"no answer within {t:g} s"
    except Exception as exc:  # not an address, not a Dask scheduler
        reason = f"{type(exc).__name__}: {exc} (expected tcp://HOST:PORT of a Dask scheduler)"
    else:
        return Client(address, timeout=t, set_as_default=False)
    raise ClusterError(f"cannot reach the Dask scheduler at {address!r}: {reason}")


def run_on_cluster(address: str, jobs: list[dict[str, Any]]) -> Iterator[tuple[int, Any]]:
    """Run ``jobs`` on the cluster of ``address``: ``(index in jobs, run_job(job))`` as each
    completes; a job's user error is raised as it is (as in a local run)."""
    with connect(address) as client:
        futures = [
            client.submit(run_job_task, job, key=job_key(job), retries=RETRIES) for job in jobs
        ]
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in as_completed(futures, loop=client.loop):
            job = jobs[index[fut.key]]
            try:
                ok, value = fut.result()
            except KilledWorker:
                raise ClusterError(
                    f"job {job['scenario']}/{job['variant']}/seed {job['seed']}: the workers "
                    "running it died too often (distributed.scheduler.allowed-failures)"
                ) from None
            except FutureCancelledError:
                raise ClusterError(f"lost the Dask scheduler at {address!r}") from None
            if not ok:
                raise value
            yield index[fut.key], value

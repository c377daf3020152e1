"""A sweep's points on a Dask cluster (``sweep --cluster``): the executor of :mod:`orchestrator.study.sweep`.

``--cluster local:N`` starts a :class:`dask.distributed.LocalCluster` of ``N`` worker processes
(one thread each, no dashboard) for the time of the sweep; ``--cluster tcp://HOST:8786`` (any
address a Dask client takes) connects to a running scheduler, whose workers may be on any hosts
(``dask scheduler`` / ``dask worker tcp://HOST:8786``, dask-jobqueue on Slurm/PBS,
dask-kubernetes). Either way the sweep gets a :class:`concurrent.futures.Executor`
(``Client.get_executor``), the same interface as its local process pool, so the points, the
critical-delay search, the progress bar and the resumable store do not know where they run.

Every worker must be able to import this project (the same version) and build or find the plant
FMUs; the rows come back to the client, which writes the store. Dask (``dask[distributed]``) is
an optional dependency: the extra ``cluster`` (``pip install 'swarm-emulator[cluster]'``).
"""

from __future__ import annotations

import contextlib
import logging
import re
from collections.abc import Iterator
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any

CONNECT_TIMEOUT_S = 10.0
"""Seconds to reach a scheduler (and to see its first worker) before giving up."""
LOCAL_START_TIMEOUT_S = 120.0
"""Seconds the workers of ``local:N`` may take to start (each imports Dask; slow on a loaded host)."""
_LOCAL = re.compile(r"^local:(\d+)$")
_ADDRESS = re.compile(r"^([a-z][a-z0-9+.-]*://)?[^\s/:]+:\d+$")


class ClusterError(RuntimeError):
    """A cluster that cannot be used; the message names the address and says why (one line)."""


@dataclass(frozen=True)
class ClusterSpec:
    """Where to run: ``local`` workers of a LocalCluster, or a scheduler's ``address``."""

    address: str | None = None
    local: int = 0

    def describe(self) -> str:
        return f"local:{self.local}" if self.address is None else self.address


def parse(text: str) -> ClusterSpec:
    """``local:N`` or a scheduler address (``tcp://HOST:PORT``, ``tls://...``, ``HOST:PORT``)."""
    text = text.strip()
    local = _LOCAL.match(text)
    if local:
        n = int(local.group(1))
        if n < 1:
            raise ClusterError(f"--cluster {text}: a local cluster needs at least one worker")
        return ClusterSpec(local=n)
    if not _ADDRESS.match(text):
        raise ClusterError(f"--cluster {text!r}: give local:N or a scheduler address such as tcp://HOST:8786")
    return ClusterSpec(address=text)


@dataclass
class Cluster:
    """An open cluster: its executor and how many tasks it runs at a time (its worker threads)."""

    spec: ClusterSpec
    executor: Executor
    workers: int
    client: Any  # distributed.Client

    def describe(self) -> str:
        return f"Dask cluster {self.spec.describe()} ({self.workers} worker threads)"


def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise ClusterError(
            "--cluster needs Dask: pip install 'swarm-emulator[cluster]' (or dask[distributed])"
        ) from None
    return distributed


def _threads(client: Any) -> int:
    workers = client.scheduler_info().get("workers", {})
    return sum(int(w.get("nthreads", 1)) for w in workers.values())


@contextlib.contextmanager
def open_cluster(spec: ClusterSpec, timeout: float = CONNECT_TIMEOUT_S) -> Iterator[Cluster]:
    """Connect to (or start) the cluster of ``spec``; close the client (and a local cluster) after."""
    distributed = _distributed()
    with contextlib.ExitStack() as stack:
        if spec.address is None:
            try:
                local = distributed.LocalCluster(
                    n_workers=spec.local,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                    timeout=LOCAL_START_TIMEOUT_S,
                )
            except Exception as exc:  # distributed raises RuntimeError("Nanny failed to start."), OSError, ...
                raise ClusterError(f"--cluster {spec.describe()}: the local workers did not start: {exc}") from None
            stack.enter_context(local)
            address = local.scheduler_address
        else:
            address = spec.address
        try:
            client = distributed.Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            reason = str(exc).split("\n")[0]
            raise ClusterError(
                f"--cluster {spec.describe()}: no Dask scheduler answered within {timeout:g} s ({reason})"
            ) from None
        stack.enter_context(client)
        try:
            client.wait_for_workers(1, timeout=timeout)
        except (OSError, TimeoutError):
            raise ClusterError(
                f"--cluster {spec.describe()}: the scheduler has no worker after {timeout:g} s "
                f"(start some with `dask worker {address}`)"
            ) from None
        executor = client.get_executor(pure=False)  # a re-run point is run again, not taken from memory
        yield Cluster(spec, executor, max(1, _threads(client)), client)

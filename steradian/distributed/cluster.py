"""A connection to a Dask cluster: the executor steradian's sweeps and passes run on.

Public API
----------
- :func:`connect` ``(spec, variant) -> Cluster``: connect a ``distributed.Client`` to the scheduler of
  ``spec`` (:func:`steradian.distributed.address.scheduler_spec`), or start a local cluster of
  single-threaded worker processes for ``local:N``; register :class:`SteradianSetup` so that every
  worker (and every worker that joins later) holds ``variant`` with steradian's plugins and one
  Dr.Jit thread per worker thread; check that the workers run the client's Mitsuba, Dr.Jit and
  steradian versions (the same answer needs the same code). An unreachable scheduler, or workers
  of other versions: :class:`ClusterError`, one line (exit 2).
- :class:`Cluster`: ``executor`` (a ``concurrent.futures.Executor``, Dask's ``ClientExecutor``, for
  ``compare.sweep.run_cells`` or any ``submit``/``map`` caller); ``ship(blobs)`` (content-addressed
  file bytes, sent once); ``header()`` (scheduler address, workers, threads, tasks rerun: what an
  output records); ``retried_tasks()``; ``health()``/``failure(exc)`` (is the cluster lost, and how
  to say it in one line); ``cancel(futures)``; a context manager that cancels every task it
  submitted on the cluster when the block ends by an exception (Ctrl-C included) and closes.

Faults: a worker that dies mid-task (SIGKILL, a lost machine) has its tasks rerun on the others by
the scheduler (Dask reruns a task up to ``distributed.scheduler.allowed-failures`` times, 3 by
default); :meth:`Cluster.retried_tasks` counts this client's tasks that the scheduler's event log
lists as processing on, or computed and held by, a removed worker. Shipped files are tasks whose
bytes the scheduler holds, so they are recomputed if the worker holding them dies (scattered data
would be lost with it).

Only this module (and what it is imported by) imports Dask; the local default never does.
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import time
import warnings
import weakref

import distributed
from distributed.cfexecutor import ClientExecutor

from ..errors import SteradianError
from .address import SchedulerSpec

__all__ = ["WORKER_CONFIG", "WORKER_GRACE_SECONDS", "Cluster", "ClusterError", "SteradianSetup", "connect"]

#: How long a run waits with no worker at all before it ends (workers may be restarting or queued).
WORKER_GRACE_SECONDS = 60.0
_BLOB_PREFIX = "steradian-file-"


class ClusterError(SteradianError):
    """The cluster cannot be used (unreachable scheduler, mismatched workers, lost while running)."""


class SteradianSetup(distributed.WorkerPlugin):
    """Once per worker process: the Mitsuba variant, steradian's plugins, one Dr.Jit thread per worker
    thread (:func:`steradian.distributed.worker.ensure_worker`)."""

    name = "steradian-setup"

    def __init__(self, variant: str):
        self.variant = variant

    def setup(self, worker) -> None:
        from .worker import ensure_worker

        ensure_worker(self.variant, threads=worker.state.nthreads)


def _worker_versions() -> dict:
    from ..backend import versions

    return versions()


def _blob(data: bytes) -> bytes:
    return data


class _TrackingExecutor(ClientExecutor):
    """Dask's ``ClientExecutor`` that remembers the keys it submitted (for the retry count) and its
    unfinished futures (for cancelling them on the cluster)."""

    def __init__(self, client):
        super().__init__(client)
        self.keys: set[str] = set()
        self.live: weakref.WeakSet = weakref.WeakSet()

    def submit(self, fn, *args, **kwargs):
        if self._shutdown:
            raise RuntimeError("cannot schedule new futures after shutdown")
        future = self._client.submit(fn, *args, **{**self._kwargs, **kwargs})
        self.keys.add(str(future.key))
        self.live.add(future)
        self._futures.add(future)
        return self._wrap_future(future)

    def map(self, fn, *iterables, **kwargs):
        kwargs.pop("chunksize", None)
        futures = [self.submit(fn, *args) for args in zip(*iterables)]
        return (f.result() for f in futures)


class Cluster:
    """A connected Dask client and what steradian needs from it (see the module's docstring)."""

    def __init__(self, client, spec: SchedulerSpec, local=None):
        self.client, self.spec, self._local = client, spec, local
        self.executor = _TrackingExecutor(client)
        self._shipped: dict[str, distributed.Future] = {}
        self._t0 = time.time()
        self._no_workers_since: float | None = None
        self.worker_grace = WORKER_GRACE_SECONDS
        self._header: dict | None = None

    @property
    def address(self) -> str:
        return self.client.scheduler.address

    def workers(self) -> dict[str, int]:
        """Worker address -> its threads."""
        info = self.client.scheduler_info(n_workers=-1)
        return {a: int(w.get("nthreads", 1)) for a, w in info.get("workers", {}).items()}

    def header(self) -> dict:
        """What an output records of the run's cluster; once the scheduler is lost, what it last said
        (the workers then, the reruns counted then)."""
        try:
            workers = self.workers()
            where = self.address if self._local is None else f"local:{len(workers)} ({self.address})"
            self._header = {"scheduler": where,
                            "workers": len(workers), "worker_threads": sum(workers.values()),
                            "retried_tasks": self.retried_tasks()}
        except Exception:  # the scheduler's connection is gone: its last answer stands
            if self._header is None:
                raise
        return dict(self._header)

    def ship(self, blobs: dict[str, bytes]) -> dict[str, distributed.Future]:
        """Each file's bytes as a task keyed by its SHA-256 (sent once per cluster connection; a worker
        fetches it once and every task there shares it)."""
        with warnings.catch_warnings():  # a large mesh in a task's arguments is the point here
            warnings.filterwarnings("ignore", message=".*[Ll]arge (graph|object).*")
            for sha, data in blobs.items():
                if sha not in self._shipped:
                    self._shipped[sha] = self.client.submit(_blob, data, key=_BLOB_PREFIX + sha, pure=False)
        return {sha: self._shipped[sha] for sha in blobs}

    def retried_tasks(self) -> int:
        """This client's tasks that a removed worker was running or held (the scheduler reran them)."""
        rerun = set()
        for stamp, event in self.client.get_events("all"):
            if stamp >= self._t0 and isinstance(event, dict) and event.get("action") == "remove-worker":
                rerun |= {str(k) for k in event.get("processing-tasks", ())}
                rerun |= {str(k) for k in event.get("lost-computed-tasks", ())}
        return len(rerun & self.executor.keys)

    def health(self) -> str | None:
        """None while the cluster can run tasks; else one line saying what was lost."""
        try:
            count = len(self.workers())
        except Exception as e:  # the scheduler's connection is gone
            return f"{self.spec.source}: lost the Dask scheduler ({_reason(e)})"
        if count:
            self._no_workers_since = None
            return None
        now = time.monotonic()
        self._no_workers_since = self._no_workers_since or now
        if now - self._no_workers_since >= self.worker_grace:
            return f"{self.spec.source}: no Dask worker left for {self.worker_grace:g} s (all were lost or none joined)"
        return None

    def failure(self, exc: BaseException) -> str | None:
        """One line when ``exc`` means the cluster failed (not the task's own error), else None."""
        if isinstance(exc, distributed.KilledWorker):
            return f"{self.spec.source}: workers kept dying while running a task ({_reason(exc)})"
        if isinstance(exc, (cf.CancelledError, distributed.client.FutureCancelledError)):
            # Dask cancels a client's futures when its scheduler connection is gone for good
            return self.health() or f"{self.spec.source}: lost the Dask scheduler (the connection closed)"
        if isinstance(exc, (OSError, TimeoutError)):
            return self.health() or f"{self.spec.source}: lost the Dask scheduler ({_reason(exc)})"
        return None

    def cancel(self, futures=()) -> None:
        """Cancel ``futures`` and every unfinished task this client submitted, on the cluster."""
        for f in futures:
            f.cancel()
        live = [f for f in self.executor.live if not f.done()]
        if live:
            try:
                self.client.cancel(live)
            except Exception:  # the scheduler is gone: nothing is left to cancel
                pass

    def close(self) -> None:
        for closing in (self.client, self._local):
            if closing is not None:
                try:
                    closing.close()
                except Exception:  # closing a lost connection: nothing to release
                    pass

    def __enter__(self) -> Cluster:
        return self

    def __exit__(self, kind, exc, tb) -> None:
        if exc is not None:
            self.cancel()
        self.close()


def _reason(e: BaseException) -> str:
    text = " ".join(str(e).split()) or type(e).__name__
    return text if len(text) <= 200 else text[:197] + "..."


#: Dask settings of the workers ``local:N`` starts: without the nanny's MALLOC_TRIM_THRESHOLD_=65536
#: (glibc returning freed memory to the system from 64 KiB on) and without the worker's statistical
#: profiler (a stack sample every 10 ms). Whether they speed the atlas's cells is NOT established:
#: benchmarks/bench_dask_worker.py, a warm pool process and a warm worker alternating, measured
#: Dask/pool medians of 1.05 (defaults) and 1.00 (these) with overlapping repetitions
#: (docs/distributed.md). Kept as the lighter worker.
WORKER_CONFIG = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                 "distributed.worker.profile.enabled": False}


def connect(spec: SchedulerSpec, variant: str, timeout: float | None = None,
            worker_config: dict | None = None) -> Cluster:
    """Connect to ``spec``'s scheduler (or start ``local:N``), set every worker up for ``variant`` and
    check its versions; raise :class:`ClusterError` in one line. ``timeout``: seconds to wait for the
    scheduler, default Dask's ``distributed.comm.timeouts.connect`` (30 s; the environment's
    ``DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT`` sets it). ``worker_config``: the Dask settings the
    workers of ``local:N`` start with (default :data:`WORKER_CONFIG`; ``{}``: Dask's own)."""
    if timeout is None:
        import dask.config
        from dask.utils import parse_timedelta

        timeout = parse_timedelta(dask.config.get("distributed.comm.timeouts.connect"), default="seconds")
    for name in ("distributed", "distributed.client", "distributed.comm", "distributed.deploy"):
        logging.getLogger(name).setLevel(logging.CRITICAL)  # the one-line messages are steradian's
    local = None
    try:
        if spec.local_workers is not None:
            import dask.config

            # host 127.0.0.1: a local cluster listens on this machine only; ":0": its HTTP endpoint on a free port.
            # WORKER_CONFIG: without Dask's malloc trim threshold and profiler (docs/distributed.md, measured).
            with dask.config.set(WORKER_CONFIG if worker_config is None else worker_config):
                local = distributed.LocalCluster(n_workers=spec.local_workers, threads_per_worker=1, processes=True,
                                                 host="127.0.0.1", dashboard_address=":0",
                                                 silence_logs=logging.CRITICAL)
            client = distributed.Client(local, timeout=timeout)
        else:
            client = distributed.Client(spec.address, timeout=timeout)
    except (OSError, TimeoutError) as e:
        if local is not None:
            local.close()
        raise ClusterError(f"{spec.source}: no Dask scheduler answered within {timeout:g} s ({_reason(e)})") from None
    cluster = Cluster(client, spec, local)
    try:
        client.register_plugin(SteradianSetup(variant))
        _check_versions(cluster)
        cluster.header()  # recorded: what an output says if the scheduler is lost later
    except BaseException:
        cluster.close()
        raise
    return cluster


def _check_versions(cluster: Cluster) -> None:
    """Every worker runs the client's Mitsuba, Dr.Jit and steradian (another version is another answer)."""
    mine = _worker_versions()
    for address, theirs in cluster.client.run(_worker_versions).items():
        diff = [f"{k} {theirs.get(k)} (here {v})" for k, v in mine.items() if theirs.get(k) != v]
        if diff:
            raise ClusterError(f"{cluster.spec.source}: worker {address} runs {', '.join(diff)}; install the same "
                               "versions on every worker")

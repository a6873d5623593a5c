"""``steradian cluster [--scheduler ADDRESS]``: the Dask cluster a ``--scheduler`` run would use; and
the ``--scheduler`` option every sweeping command shares.

For the commands: :func:`add_scheduler_arg` adds ``--scheduler`` to a parser; :func:`open_cluster`
``(args, variant)`` is a context manager giving None (no scheduler named: the local run, nothing of
Dask imported) or a connected :class:`steradian.distributed.cluster.Cluster` whose ``executor``
the command hands to its sweep and whose ``header()`` it records; leaving the block by an
exception (Ctrl-C included) cancels the run's tasks on the cluster. :func:`cluster_line` is the
line a command prints about it.
"""

from __future__ import annotations

import contextlib

__all__ = ["add_scheduler_arg", "cluster_line", "open_cluster", "register", "run_cluster"]


def add_scheduler_arg(p) -> None:
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the tasks on the Dask scheduler at ADDRESS (tcp://HOST:8786), or on local:N (a local "
                        "cluster of N single-threaded worker processes); default: Dask's DASK_SCHEDULER_ADDRESS if "
                        "set, else this machine as usual (docs/distributed.md)")


@contextlib.contextmanager
def open_cluster(args, variant: str):
    """None for a local run, else the connected cluster (closed, and its tasks cancelled on an
    exception, when the block ends)."""
    from ..distributed import scheduler_spec

    spec = scheduler_spec(getattr(args, "scheduler", None))
    if spec is None:
        yield None
        return
    from ..distributed.cluster import connect

    with connect(spec, variant) as cluster:
        yield cluster


def cluster_line(header: dict) -> str:
    """``ran on SCHEDULER: N workers (T threads), K tasks rerun after lost workers``."""
    return (f"ran on {header['scheduler']}: {header['workers']} workers ({header['worker_threads']} threads), "
            f"{header['retried_tasks']} tasks rerun after lost workers")


def register(sub) -> None:
    p = sub.add_parser("cluster", help="show the Dask cluster that --scheduler would run on",
                       description="Connect to the Dask scheduler (--scheduler or DASK_SCHEDULER_ADDRESS), set its "
                                   "workers up as a --scheduler run does, and list them with their threads and "
                                   "versions; exit 2 in one line when it cannot be used.")
    add_scheduler_arg(p)
    p.add_argument("--variant", default=None, help="the Mitsuba variant the workers are set up for (default llvm_ad_rgb)")
    p.set_defaults(func=run_cluster)


def run_cluster(args) -> int:
    from .. import backend
    from ..distributed import scheduler_spec
    from ..errors import SteradianError

    if scheduler_spec(args.scheduler) is None:
        raise SteradianError("--scheduler: no scheduler named (and DASK_SCHEDULER_ADDRESS is not set); "
                             "give tcp://HOST:PORT or local:N")
    variant = args.variant or backend.DEFAULT_VARIANT
    with open_cluster(args, variant) as cluster:
        workers = cluster.workers()
        versions = cluster.client.run(_versions)
        for address, threads in sorted(workers.items()):
            v = versions.get(address, {})
            print(f"{address}: {threads} thread(s), {', '.join(f'{k} {x}' for k, x in v.items())}")
        print(cluster_line(cluster.header()) + f"; workers set up for {variant}")
    return 0


def _versions() -> dict:
    from ..backend import versions

    return versions()

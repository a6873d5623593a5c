"""Running steradian's cells and passes on a Dask cluster (``--scheduler``).

Modules, in the order data flows:

- :mod:`~steradian.distributed.address`: ``--scheduler ADDRESS`` / ``local:N`` /
  ``DASK_SCHEDULER_ADDRESS``, or none: then everything runs locally and nothing of Dask is imported.
- :mod:`~steradian.distributed.cluster`: the connection (a ``distributed.Client``), its
  ``concurrent.futures`` executor, the per-worker set-up, fault counting and cancelling. The one
  module that imports Dask.
- :mod:`~steradian.distributed.shipping`: a scene and every file it reads, as content-addressed
  bytes that a worker writes into its own scratch folder.
- :mod:`~steradian.distributed.worker`: what a worker process does once (variant, threads) and
  keeps (its scratch folder, its loaded scenes).
- :mod:`~steradian.distributed.passes`: a render's passes as pure tasks and the combiner that merges
  them as they arrive (the same mean and standard error layers as the local run).

This package's root imports only :mod:`~steradian.distributed.address`.
"""

from .address import ENV, SchedulerSpec, scheduler_spec

__all__ = ["ENV", "SchedulerSpec", "scheduler_spec"]

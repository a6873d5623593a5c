"""Which scheduler a command runs on: ``--scheduler``, Dask's ``DASK_SCHEDULER_ADDRESS``, or none.

Public API
----------
- :func:`scheduler_spec` ``(text, environ) -> SchedulerSpec | None``: parse ``--scheduler ADDRESS``
  (``tcp://HOST:PORT``, ``tls://``, ``ws://``, ``wss://``, or ``HOST:PORT``), ``local:N`` (a local
  cluster of N single-threaded worker processes) or, when ``text`` is None, the environment's
  ``DASK_SCHEDULER_ADDRESS``. None: run locally as always; nothing of Dask is imported.
- :class:`SchedulerSpec`: what was asked (an address, or a local worker count) and where it came
  from (the option or the environment), for one-line messages.
- :data:`ENV`, :data:`MAX_LOCAL_WORKERS`.

This module imports nothing of Dask: it decides whether Dask is needed at all.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass

from ..errors import SteradianError

__all__ = ["ENV", "MAX_LOCAL_WORKERS", "SchedulerSpec", "scheduler_spec"]

#: Dask's own variable for the scheduler a client connects to.
ENV = "DASK_SCHEDULER_ADDRESS"
#: Workers of ``local:N``: each is a process with its own Mitsuba (about 0.4 s and 200 MB to start).
MAX_LOCAL_WORKERS = 256
_ADDRESS = re.compile(r"(?:(tcp|tls|ws|wss)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})/?")
_LOCAL = re.compile(r"local:(\d{1,4})")


@dataclass(frozen=True)
class SchedulerSpec:
    """``address`` (with its scheme) of a running scheduler, or ``local_workers`` for a local cluster;
    ``source`` names where it came from: ``--scheduler X`` or ``DASK_SCHEDULER_ADDRESS=X``."""

    address: str | None
    local_workers: int | None
    source: str


def scheduler_spec(text: str | None, environ: dict[str, str] | None = None) -> SchedulerSpec | None:
    """The scheduler asked for, or None (run locally). Raise :class:`SteradianError` (one line naming
    the option or variable and the allowed forms) for anything else."""
    environ = os.environ if environ is None else environ
    if text is None:
        text = environ.get(ENV, "").strip()
        source = f"{ENV}={text}"
        if not text:
            return None
    else:
        source = f"--scheduler {text}"
    m = _LOCAL.fullmatch(text)
    if m:
        n = int(m.group(1))
        if not 1 <= n <= MAX_LOCAL_WORKERS:
            raise SteradianError(f"{source}: local:N needs 1 <= N <= {MAX_LOCAL_WORKERS} worker processes")
        return SchedulerSpec(None, n, source)
    m = _ADDRESS.fullmatch(text)
    if not m or not 1 <= int(m.group(3)) <= 65535:
        raise SteradianError(f"{source}: expected a Dask scheduler address (tcp://HOST:PORT, tls://, ws://, "
                             "wss://, or HOST:PORT with 1 <= PORT <= 65535) or local:N")
    return SchedulerSpec(f"{m.group(1) or 'tcp'}://{m.group(2)}:{int(m.group(3))}", None, source)

"""What runs inside a worker process: its set-up, its scratch folder, its loaded scenes.

Public API
----------
- :func:`ensure_worker` ``(variant, threads=None)``: this process renders in ``variant`` with
  steradian's plugins registered, and Dr.Jit's LLVM pool has ``threads`` threads (default: one per
  thread of the Dask worker, else 1; N single-threaded workers then use N cores, not N x cores). Idempotent and cheap after the first
  call, so every task calls it (a worker that joined late, or whose set-up ran for another variant,
  is set right before it renders).
- :func:`scratch_folder`: where shipped scenes are written: ``steradian-scenes`` in a Dask worker's
  ``--local-directory``; elsewhere a private temporary folder of this process.
- :func:`loaded_scene` ``(bundle, blobs, params, variant, sampler=None)``: the bundle's scene (with
  another sampler where ``render --sampler-type`` swaps it), materialised and loaded once per process
  (the last few are kept): a worker renders many passes of one load, as the
  local run does.

Nothing here imports Dask: a task may run in any ``concurrent.futures`` executor.
"""

from __future__ import annotations

import sys
import tempfile
from collections import OrderedDict
from pathlib import Path

from .shipping import SceneBundle, materialise

__all__ = ["SCENES_KEPT", "ensure_worker", "loaded_scene", "scratch_folder"]

#: Loaded scenes kept per worker process (each holds its meshes and textures in memory).
SCENES_KEPT = 2
_set_up: tuple[str, int] | None = None
_private_scratch: Path | None = None
_scenes: OrderedDict = OrderedDict()


def ensure_worker(variant: str, threads: int | None = None) -> None:
    """Select ``variant`` (with steradian's plugins) and ``threads`` Dr.Jit threads, once."""
    global _set_up
    threads = _worker_threads() if threads is None else int(threads)
    mi = sys.modules.get("mitsuba")
    # Another task on this worker (a validation case in its planned variant) may have switched the
    # variant since: a scene loaded in one variant cannot be rendered in another.
    if _set_up == (variant, threads) and mi is not None and mi.variant() == variant:
        return
    # Importing this module imported the package root, which adds steradian's plugins to what
    # set_variant registers (a core module does not import the root itself).
    from .. import backend

    backend.set_variant(variant)
    if variant.startswith("llvm_"):
        import drjit as dr

        dr.set_thread_count(max(1, int(threads)))
    _set_up = (variant, threads)


def _dask_worker():
    if "distributed" not in sys.modules:  # only a Dask worker (or a Dask client) has imported it
        return None
    from distributed import get_worker

    try:
        return get_worker()
    except ValueError:  # not inside a Dask worker
        return None


def _worker_threads() -> int:
    worker = _dask_worker()
    return int(getattr(worker.state, "nthreads", 1)) if worker is not None else 1


def scratch_folder() -> Path:
    """The folder shipped scenes are materialised in (see the module's docstring)."""
    global _private_scratch
    worker = _dask_worker()
    if worker is not None:
        return Path(worker.local_directory) / "steradian-scenes"
    if _private_scratch is None:  # mkdtemp: this process's own folder (0700), never a shared guessable name
        _private_scratch = Path(tempfile.mkdtemp(prefix="steradian-scenes-"))
    return _private_scratch


def loaded_scene(bundle: SceneBundle, blobs: dict[str, bytes], params: tuple[tuple[str, str], ...], variant: str,
                 sampler: str | None = None):
    """The scene of ``bundle`` with the ``-D`` ``params``, loaded in ``variant`` (cached per process);
    ``sampler``: its first sensor's sampler swapped for that one, as ``render --sampler-type`` does
    (:func:`steradian.samplers.load_with_sampler`)."""
    from .. import model, samplers
    from ..render import load_scene

    key = (bundle.bundle_id, params, variant, sampler)
    if key in _scenes:
        _scenes.move_to_end(key)
        return _scenes[key]
    path = materialise(bundle, blobs, scratch_folder())
    scene = load_scene(path, dict(params))  # the scene check runs again here, on the worker's copy
    if sampler is not None:
        scene = model.quiet_load(lambda: samplers.load_with_sampler(path, dict(params), sampler))
    _scenes[key] = scene
    while len(_scenes) > SCENES_KEPT:
        _scenes.popitem(last=False)
    return scene

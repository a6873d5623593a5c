"""Rendering the scene gallery: each scene small, through :mod:`steradian.render`.

The previews use ``--exposure auto`` (:func:`steradian.preview.auto_exposure`), so a dim scene
such as the Warn spot is visible. Scenes without a camera (the probe scenes of the validation
suite, shared parts included by others) are listed with the reason they have no picture.

Each scene is a cell of the one sweep runner (:func:`steradian.compare.sweep.run_cells`): a
:class:`SceneCell` (the scene file, size, spp, seed) rendered by :func:`render_entry` into a
:class:`~steradian.compare.gallery.cases.GalleryEntry` (plain data), in this process by default, or on
worker processes or any executor.

Public API: :func:`render_gallery`, :class:`SceneCell`, :func:`render_entry`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from steradian.errors import SteradianError

from .cases import MAX_SIZE, MAX_SPP, GalleryEntry, bundled_scenes, scene_defaults, scene_description, small_params

__all__ = ["SceneCell", "render_entry", "render_gallery"]


@dataclass(frozen=True)
class SceneCell:
    """One scene of the gallery: its file, its name below scenes/, and the size, spp and seed."""

    path: Path
    relative: str
    size: int
    spp: int
    seed: int


def render_entry(cell: SceneCell) -> GalleryEntry:
    """The cell function: the scene rendered small (in the active variant), or the note why not."""
    import time

    from steradian import preview, render, scenecheck

    path, relative, size, spp, seed = cell.path, cell.relative, cell.size, cell.spp, cell.seed

    if path.stat().st_size > scenecheck.MAX_FILE_BYTES:
        raise SteradianError(f"{path}: larger than {scenecheck.MAX_FILE_BYTES} bytes")
    text = path.read_text(errors="replace")
    entry = GalleryEntry(relative, scene_description(text), f"steradian render scenes/{relative} --exposure auto")
    defaults = scene_defaults(text)
    params = small_params(defaults, size, spp)
    t0 = time.perf_counter()
    try:
        scene = render.load_scene(path, params)
    except SteradianError as e:
        undefined = "undefined parameter" in str(e)  # a part whose $parameters the including scene sets
        entry.note = "a part that other scenes include" if undefined else f"not rendered: {e}"
        return entry
    if not scene.sensors():
        entry.note = "no camera: measured by probes from its emitters and shapes, or a part other scenes include"
        return entry
    if "spp" not in params:
        entry.note = "rendered with the scene's own sample count"
    scene, chunk = _thumbnail_sampler(scene, path, params)
    result, _ = render.render_layers(scene, ["radiance"], spp if "spp" in params else
                                     scene.sensors()[0].sampler().sample_count(), 1, seed, progress=False,
                                     chunk=chunk)
    entry.image = preview.to_srgb8(result.mean, "auto")
    entry.seconds = time.perf_counter() - t0
    return entry


def _thumbnail_sampler(scene, path, params):
    """The scene with the thumbnail's sampler and its launch split: a thumbnail is one pass (a picture, no
    error bar), so it takes ``auto``'s choice for one pass (:func:`steradian.samplers.choose_sampler`:
    multijitter where the scene names independent in a JIT variant, else the scene's own)."""
    import functools

    from steradian import samplers

    from ..study_render import current_variant

    picked = samplers.choose_sampler(scene, samplers.AUTO, scalar=current_variant().startswith("scalar"), passes=1)
    if picked.replace:
        scene = samplers.load_with_sampler(path, params, picked.name)
    return scene, (functools.partial(samplers.launch_counts, picked.name)
                   if picked.name in ("multijitter", "stratified") else None)


def render_gallery(scenes: list[Path] | None = None, size: int = 96, spp: int = 64, seed: int = 0,
                   on_scene: Callable[[GalleryEntry], None] | None = None, workers: int | None = None,
                   executor=None) -> list[GalleryEntry]:
    """Render ``scenes`` (default: every bundled scene) small; the variant must be set. ``on_scene`` is
    called as each scene finishes; the scenes render in this process one after another (the default), on
    ``workers`` spawned processes or on ``executor`` (:func:`steradian.compare.sweep.executor_for`)."""
    from steradian.paths import scenes_dir

    from .. import sweep
    from ..study_render import current_variant

    if not 1 <= size <= MAX_SIZE:
        raise SteradianError(f"--size {size}: must be in [1, {MAX_SIZE}] pixels")
    if not 1 <= spp <= MAX_SPP:
        raise SteradianError(f"--spp {spp}: must be in [1, {MAX_SPP}]")
    root = scenes_dir()
    cells = [SceneCell(path, path.relative_to(root).as_posix() if path.is_relative_to(root) else path.name,
                       size, spp, seed) for path in (bundled_scenes() if scenes is None else scenes)]
    finished = None if on_scene is None else (lambda done, total, entry: on_scene(entry))
    with sweep.executor_for(current_variant(), workers, executor) as ex:
        return sweep.run_cells(cells, render_entry, executor=ex, progress=finished)

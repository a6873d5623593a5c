"""The renders of the spectral composition study, through the core.

For each light, the bundled ColorChecker scene is loaded twice: in ``llvm_ad_spectral`` as written
(spectral reflectances and irradiance), and in ``llvm_ad_rgb``, where Mitsuba's loader replaces
every ``<spectrum>`` by its linear sRGB value (reflectances: their colour under D65, clipped to
[0, 1]; the emitter: its XYZ), which is what a user modelling in RGB writes. Each load renders
``passes`` independent passes (their spread is the standard error), a timed set of warm renders
(the fastest kept: time per render, spectral against RGB on the same machine in the same run) and
one render per spp of the ladder (the colour error against time chart).

Public API: :func:`render_light` ``(scene_path, variant, illuminant, budget, seed, patches)`` and
:func:`run_study`; both return plain data (lists of floats) for :mod:`.judge`.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from steradian import backend, render
from steradian.compare import study_render
from steradian.render import pass_seed

from .cases import Budget, Patch

__all__ = ["VARIANTS", "patch_means", "render_light", "run_study"]

VARIANTS = {"spectral": "llvm_ad_spectral", "rgb": "llvm_ad_rgb"}


def patch_means(image: np.ndarray, patches: list[Patch]) -> list[list[float]]:
    """(24, 3) mean film R, G, B over each patch's read box (float64 sums of the float32 pixels)."""
    img = np.asarray(image, np.float64)[..., :3]
    return [img[p.rows[0]:p.rows[1], p.cols[0]:p.cols[1]].reshape(-1, 3).mean(axis=0).tolist() for p in patches]


def _quiet_load(path: Path, params: dict):
    """The scene in the current variant; Mitsuba's RGB loader warns once for the clipped cyan patch (the
    report states the clipping itself)."""
    from steradian.model import quiet_load

    return quiet_load(lambda: render.load_scene(path, params))


def render_light(scene_path: Path, variant: str, illuminant: str, budget: Budget, seed: int,
                 patches: list[Patch]) -> dict:
    """One light in one variant: ``passes`` (K, 24, 3) patch means, the timing, the ladder."""
    backend.set_variant(variant)
    scene = _quiet_load(scene_path, {"illuminant": illuminant})
    t0 = time.perf_counter()
    _, first, wall, kernel, cpu = study_render.timed_render(scene, budget.spp, pass_seed(seed, 10_000),
                                                            repeats=budget.repeats)
    passes = [patch_means(study_render.render_image(scene, budget.spp, pass_seed(seed, k)), patches)
              for k in range(budget.passes)]
    ladder = []
    for i, spp in enumerate(budget.ladder):
        t = time.perf_counter()
        img = study_render.render_image(scene, spp, pass_seed(seed, 20_000 + i))
        ladder.append({"spp": spp, "seconds": time.perf_counter() - t, "patches": patch_means(img, patches)})
    return {"variant": variant, "spp": budget.spp, "passes": passes, "first_seconds": first, "seconds": wall,
            "kernel_seconds": kernel, "cpu_seconds": cpu, "ladder": ladder,
            "total_seconds": time.perf_counter() - t0}


def run_study(scene_path: Path, budget: Budget, seed: int, illuminants: tuple[str, ...],
              patches: list[Patch], progress=None) -> dict:
    """{illuminant: {"spectral": render_light(...), "rgb": ...}}; ``progress(text)`` after each render."""
    out: dict = {}
    for name in illuminants:
        out[name] = {}
        for kind, variant in VARIANTS.items():
            out[name][kind] = render_light(scene_path, variant, name, budget, seed, patches)
            if progress is not None:
                progress(f"{name} {kind}: {out[name][kind]['seconds'] * 1e3:.1f} ms per {budget.spp}-spp render")
    return out

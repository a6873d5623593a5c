"""The shading study: flat, Gouraud and Phong shading measured against a reference.

``steradian shading [SCENE ...] [-o DIR]`` renders every study scene and
tessellation with the three shading methods and a reference, and writes a
report (``DIR/index.html``, ``DIR/report.md``, ``DIR/images/``) plus the
renders as radiometric EXR files (``DIR/exr/``).

Methods (what each renders; all are direct lighting only)
--------------------------------------------------------
- ``flat``: the mesh loaded with ``face_normals=true``, Mitsuba's ``direct``
  integrator: lighting per pixel with one normal per face (position and
  view direction still vary per pixel).
- ``facet``: a rasterizer's flat shading, one value per
  face: steradian's ``gouraud`` integrator with ``interpolation=constant``,
  lighting once at each face's centroid with the face normal, copied to the
  whole face.
- ``phong``: the mesh with its vertex normals, ``direct``: lighting per pixel
  with the normal interpolated across the face (Phong 1975 [Phong1975]).
- ``gouraud``: the mesh with its vertex normals, steradian's ``gouraud``
  integrator: lighting at the three vertices, interpolated (Gouraud 1971
  [Gouraud1971]).
- reference: for the spheres, the analytic sphere (``type="sphere"``) with
  per-pixel lighting at high spp; for the planar scenes, per-pixel lighting
  on the plane itself (exact there: its normal is constant).

Measures (radiance in W m^-2 sr^-1; all over the pixels where the pixel
centre and its 8 neighbours hit the object in both images, so that the
polygonal silhouette of a coarse mesh does not count as a shading error)
------------------------------------------------------------------------
- relative RMS error ``sqrt(mean (I - R)^2) / sqrt(mean R^2)`` over all
  channels (:func:`relative_rms`);
- highlight peak ratio: the largest luminance in ``I`` over the largest in
  ``R`` (:func:`peak_ratio`; luminance Y = 0.2126 R + 0.7152 G + 0.0722 B,
  ITU-R BT.709 [BT709]);
- the triangulation difference: the relative RMS difference of the two
  diagonal splits of the quad, per method;
- time per frame: warm renders (the first, which includes JIT compilation,
  is reported apart), each the fastest of 3 frames: the JIT kernels'
  execution time (``dr.kernel_history``), the process CPU time (user +
  system, ``getrusage``: counts the work, not the waiting on a shared
  machine) and the wall time (``dr.eval``/``dr.sync_thread``).

The ambient-term fit (:func:`ambient_fit`): the classic ambient term
``k_a I_a`` as a stand-in for interreflection. For the closed room
``scenes/shading/room.xml`` the indirect light is path-traced (full minus
direct, each from independent passes), and the constant ``I_a`` (one per
channel) minimizing ``sum (L_ind - k_a I_a)^2`` with ``k_a`` the diffuse
reflectance at the pixel (least squares: ``I_a = sum k_a L_ind / sum k_a^2``)
is reported with its residual map and statistics, next to the integrating
sphere estimate ``E_ind = Phi rho / (A (1 - rho))``, ``I_a ~ E_ind / pi``
(Goebel 1967 [Goebel1967]; exact only for a sphere).

The study is the package :mod:`steradian.compare.shading`: this module decides what is rendered and
measured (Mitsuba is reached through :mod:`steradian.render` and :mod:`steradian.compare.study_render`),
over the cases and results of :mod:`~steradian.compare.shading.cases`;
:mod:`~steradian.compare.shading.judge` holds the statistics and conclusions and
:mod:`~steradian.compare.shading.report` the tables and figures.

The renders are cells of the one sweep runner (:func:`steradian.compare.sweep.run_cells`): a
:class:`ReferenceCell`, the :class:`RoomCell` and a :class:`MethodCell` per case and method, each a pure
function of its fields rendered by :func:`render_cell` into arrays and numbers; this process measures
them against their references, logs and writes them, so they run alike in this process (the default),
in worker processes or on any executor.

Public API: :func:`load`, :func:`render_case`, :func:`render_reference`, :func:`room_study`,
:func:`run_study`, the cells (:class:`ReferenceCell`, :class:`RoomCell`, :class:`MethodCell`),
:func:`render_cell` and :class:`Rendered`.

References (docs/references.md)
-------------------------------
- [Phong1975] B. T. Phong, "Illumination for computer generated pictures",
  CACM 18(6), 1975.
- [Gouraud1971] H. Gouraud, "Continuous shading of curved surfaces", IEEE
  Transactions on Computers C-20(6), 1971.
- [BT709] Recommendation ITU-R BT.709-6, item 3.3 (luminance weights).
- [Goebel1967] D. G. Goebel, "Generalized integrating-sphere theory", Applied
  Optics 6(1), 1967.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .cases import (GROUPS, METHOD_INTEGRATORS, METHOD_PARAMS, METHODS, Case, Result, ShadingError, custom_case,
                    default_cases, reference_key)
from .judge import ambient_fit, ambient_integrating_sphere, erode, peak_ratio, relative_rms

__all__ = ["MethodCell", "ReferenceCell", "Rendered", "RoomCell", "load", "render_case", "render_cell",
           "render_reference", "room_study", "run_study"]

# --- rendering (through the core: steradian.render, and steradian.compare.study_render) ----------

def load(scene_path: Path, params: dict):
    from steradian import render

    return render.load_scene(scene_path, {k: str(v) for k, v in params.items()})


def _check_normals(scene, case: Case, method: str) -> None:
    from steradian.meshes import mesh_problems

    if method in ("gouraud", "phong"):
        problems = mesh_problems(scene)
        if problems:
            raise ShadingError(f"{case.scene.name} ({case.label}), {method} shading: " + "; ".join(problems))


def render_reference(case: Case, res: int, spp: int, passes: int, seed: int, defines: dict):
    """(mean image, stderr or None, mask of the object) for ``case``'s reference."""
    from steradian import render
    from ..study_render import coverage_mask

    path, params = case.reference
    scene = load(path, {**params, "res": res, **defines})
    result = render.render_passes(render.mitsuba_render_fn(scene), spp, passes, seed, progress=False,
                                  desc="reference")
    return result.mean, result.stderr, coverage_mask(scene)


def render_case(case: Case, method: str, res: int, spp: int, seed: int, defines: dict) -> tuple:
    """(image, first-frame s, wall s, kernel s, CPU s per warm frame, coverage mask) of ``case`` with ``method``."""
    from ..study_render import coverage_mask, load_integrator, timed_render

    params = dict(METHOD_PARAMS[method], res=res, spp=spp)
    if case.mesh is not None:
        params["mesh"] = case.mesh
    scene = load(case.scene, {**params, **defines})
    _check_normals(scene, case, method)
    integrator = load_integrator(METHOD_INTEGRATORS[method]) if method in METHOD_INTEGRATORS else None
    img, first, frame, kernel, cpu = timed_render(scene, spp, seed, integrator=integrator)
    return img, first, frame, kernel, cpu, coverage_mask(scene)


# --- the ambient term ---------------------------------------------------------------------------

def room_study(res: int, spp: int, passes: int, seed: int, defines: dict) -> dict:
    """Path-traced indirect light of the room and its best constant ambient term."""
    from steradian import paths, render
    from ..study_render import render_albedo

    room = paths.scene("shading/room.xml")
    passes = max(2, passes)
    out = {}
    for name, depth, n in (("full", 64, spp), ("direct", 2, max(passes, spp // 16))):
        scene = load(room, {"res": res, "spp": n, "max_depth": depth, **defines})
        r = render.render_passes(render.mitsuba_render_fn(scene), n, passes, seed + (depth << 8),
                                 progress=False, desc=f"room {name}")
        out[name], out[name + "_stderr"] = r.mean, r.stderr
        out[name + "_seconds"] = r.seconds
    scene = load(room, {"res": res, "spp": 16, **defines})
    out["albedo"] = render_albedo(scene, 16, seed)
    out["indirect"] = out["full"] - out["direct"]
    out["indirect_stderr"] = np.sqrt(out["full_stderr"] ** 2 + out["direct_stderr"] ** 2)
    out["fit"] = ambient_fit(out["indirect"], out["albedo"])
    out["sphere_estimate"] = ambient_integrating_sphere()
    return out


# --- the cells: a reference, the room, one method on one case (each a pure function of its fields) ---

@dataclass(frozen=True)
class ReferenceCell:
    """``case``'s reference (shared by the cases of one ``reference_key``)."""

    case: Case
    res: int
    spp: int
    passes: int
    seed: int
    defines: dict

    def render(self) -> tuple:
        return render_reference(self.case, self.res, self.spp, self.passes, self.seed, self.defines)


@dataclass(frozen=True)
class RoomCell:
    """The room's indirect light and its ambient fit (:func:`room_study`)."""

    res: int
    spp: int
    passes: int
    seed: int
    defines: dict

    def render(self) -> dict:
        return room_study(self.res, self.spp, self.passes, self.seed, self.defines)


@dataclass(frozen=True)
class MethodCell:
    """``case`` rendered with one shading ``method`` (:func:`render_case`)."""

    case: Case
    method: str
    res: int
    spp: int
    seed: int
    defines: dict

    def render(self) -> Rendered:
        return Rendered(self.case.name, self.method,
                        *render_case(self.case, self.method, self.res, self.spp, self.seed, self.defines))


class Rendered(NamedTuple):
    """What a :class:`MethodCell` returns: which case and method, the image (W m^-2 sr^-1), the seconds of
    the first frame and of a warm one (wall, kernels, CPU) and the object's coverage mask."""

    case: str
    method: str
    image: np.ndarray
    first: float
    frame: float
    kernel: float
    cpu: float
    mask: np.ndarray


def render_cell(cell) -> tuple | dict | Rendered:
    """The cell function of the study's sweep: what the cell renders, as arrays and numbers."""
    return cell.render()


# --- the whole study ----------------------------------------------------------------------------

@dataclass
class _Run:
    """The settings of one study run, where it writes, and the executor its cells run on."""

    out_dir: Path
    res: int
    spp: int
    ref_spp: int
    passes: int
    seed: int
    defines: dict
    log: object
    executor: object = None


def _first_renders(run: _Run, cases: list[Case], room: RoomCell | None) -> tuple[dict, dict | None]:
    """The references (one per ``reference_key``) and the room, as one sweep; each reference written as EXR."""
    from steradian import exr, render

    from .. import sweep

    firsts = {}
    for case in cases:
        firsts.setdefault(reference_key(case), case)
    cells = [ReferenceCell(c, run.res, run.ref_spp, run.passes, run.seed, run.defines) for c in firsts.values()]
    out = sweep.run_cells(cells + ([room] if room is not None else []), render_cell, executor=run.executor)
    refs = dict(zip(firsts, out))
    for key, case in firsts.items():
        mean, stderr, _ = refs[key]
        exr.write(run.out_dir / "exr" / f"reference_{case.name}.exr",
                  {"radiance": mean, **({"radiance_stderr": stderr} if stderr is not None else {})},
                  header={**render.provenance(case.reference[0]), "spp": run.ref_spp, "passes": run.passes})
    return refs, (out[-1] if room is not None else None)


def _study_cases(run: _Run, cases: list[Case], refs: dict) -> list[Result]:
    """Every method on every case as one sweep, each render measured against its reference, logged and
    written as EXR as it returns; the results in case and method order."""
    from .. import sweep

    cells = [MethodCell(case, method, run.res, run.spp, run.seed, run.defines) for case in cases for method in METHODS]
    waiting: dict = {}  # (case, method) -> the indices of its cells not yet returned (identical cells: equal renders)
    for i, cell in enumerate(cells):
        waiting.setdefault((cell.case.name, cell.method), deque()).append(i)
    results: list = [None] * len(cells)

    def finished(done: int, total: int, rendered: Rendered) -> None:
        i = waiting[(rendered.case, rendered.method)].popleft()
        results[i] = _measured(run, cells[i].case, rendered, refs[reference_key(cells[i].case)])

    sweep.run_cells(cells, render_cell, executor=run.executor, progress=finished)
    return results


def _measured(run: _Run, case: Case, rendered: Rendered, reference: tuple) -> Result:
    """One method's render against its reference: the result, its line in the log, its EXR."""
    from steradian import exr, render

    ref, _, ref_mask = reference
    m = erode(rendered.mask & ref_mask)
    r = Result(case, rendered.method, rendered.image, relative_rms(rendered.image, ref, m),
               peak_ratio(rendered.image, ref, m), rendered.first, rendered.frame, rendered.kernel, rendered.cpu)
    exr.write(run.out_dir / "exr" / f"{case.name}_{r.method}.exr", {"radiance": r.image},
              header={**render.provenance(case.scene), "spp": run.spp, "method": r.method,
                      "mesh": case.mesh or "", "render_seconds": r.frame_s})
    run.log(f"{case.name:16s} {r.method:8s} error {r.error:.4f}  peak {r.peak:.3f}  {1e3 * r.frame_s:7.1f} ms/frame "
            f"({1e3 * r.kernel_s:6.1f} ms in kernels, {1e3 * r.cpu_s:6.1f} ms CPU)")
    return r


def _study_room(run: _Run, room: dict) -> dict:
    from steradian import exr, paths, render

    for name in ("full", "direct", "indirect", "albedo"):
        exr.write(run.out_dir / "exr" / f"room_{name}.exr", {"radiance" if name != "albedo" else "albedo": room[name]},
                  header=render.provenance(paths.scene("shading/room.xml")))
    run.log(f"room: I_a = {np.round(room['fit']['I_a'], 4)}  relative RMS residual {room['fit']['relative_rms']:.3f}")
    return room


def run_study(out_dir: Path, groups=GROUPS, custom: list[Path] = (), res: int = 128, spp: int = 16,
              ref_spp: int = 256, passes: int = 4, seed: int = 0, levels: int | None = None,
              defines: dict | None = None, room_res: int = 96, room_spp: int = 1024,
              variant: str | None = None, log=print, workers: int | None = None, executor=None) -> dict:
    """Render every case with every method, compare, and write the report in ``out_dir``.

    The renders are cells of :func:`steradian.compare.sweep.run_cells`: the references and the room,
    then each method on each case; in this process one after another (the default), on ``workers``
    spawned processes, or on ``executor`` (:func:`steradian.compare.sweep.executor_for`)."""
    from steradian import backend

    from .. import sweep
    from ..study_render import current_variant

    from .. import charts  # the Agg backend, before anything draws
    from .report import build_report

    defines = dict(defines or {})
    for k in ("res", "spp", "mesh", "integrator", "face_normals"):
        if k in defines:
            raise ShadingError(f"-D {k}=...: the study sets ${k} itself (use --res/--spp)")
    backend.set_variant(variant or backend.DEFAULT_VARIANT)
    run = _Run(Path(out_dir), res, spp, ref_spp, passes, seed, defines, log)
    (run.out_dir / "exr").mkdir(parents=True, exist_ok=True)
    cases = default_cases([g for g in groups if g != "room"], levels) + [custom_case(p) for p in custom]
    room_cell = RoomCell(room_res, room_spp, passes, seed, defines) if "room" in groups else None
    t_start = time.perf_counter()
    if cases:
        log("columns: case, method, error = relative RMS error against the reference, peak = peak luminance "
            "over the reference's, warm time per frame (kernel and CPU time of that frame)")
    with sweep.executor_for(current_variant(), workers, executor) as run.executor:
        refs, room = _first_renders(run, cases, room_cell)
        results = _study_cases(run, cases, refs)
    if room is not None:
        _study_room(run, room)
    total = time.perf_counter() - t_start

    report = build_report(results, refs, cases, room, dict(res=res, spp=spp, ref_spp=ref_spp, passes=passes,
                                                           seed=seed, room_res=room_res, room_spp=room_spp,
                                                           seconds=total, variant=current_variant()))
    html, md = report.write(run.out_dir)
    charts.plt.close("all")
    return {"results": results, "room": room, "html": html, "markdown": md, "seconds": total}

"""The shading study's cases and results: what is rendered with which method, and what comes back.

Pure data, shared by the study's run, judge and report.

Public API: :data:`METHODS`, :data:`METHOD_PARAMS`, :data:`METHOD_INTEGRATORS`, :data:`GROUPS`,
:func:`default_cases`, :func:`custom_case`, :func:`reference_key`, :class:`Case`, :class:`Result`,
:class:`ShadingError`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from steradian.errors import SteradianError
from steradian.paths import PortableScenes

__all__ = ["GROUPS", "METHODS", "METHOD_INTEGRATORS", "METHOD_PARAMS", "Case", "Result", "ShadingError", "custom_case",
           "default_cases", "reference_key"]

class ShadingError(SteradianError):
    """The shading study cannot run as asked."""


METHODS = ("flat", "facet", "gouraud", "phong")
#: Scene parameters (XML ``$name``) that select each shading method.
METHOD_PARAMS = {
    "flat": {"integrator": "direct", "face_normals": "true"},
    "facet": {"integrator": "direct", "face_normals": "true"},  # integrator replaced, below
    "gouraud": {"integrator": "gouraud", "face_normals": "false"},
    "phong": {"integrator": "direct", "face_normals": "false"},
}
#: Integrators given to ``mi.render`` in place of the scene's (XML cannot pass them a string).
METHOD_INTEGRATORS = {"facet": {"type": "gouraud", "interpolation": "constant"}}
GROUPS = ("uvsphere", "icosphere", "quad", "bigtriangle", "room")


# --- cases ------------------------------------------------------------------------------------

@dataclass
class Case(PortableScenes):
    """One scene and mesh, rendered with every method and compared with ``reference``."""

    name: str
    group: str
    scene: Path
    mesh: str | None  # $mesh, relative to the scene file
    triangles: int
    reference: tuple[Path, dict] = field(default=None)  # (scene file, params)
    label: str = ""


def _triangles(ply: Path) -> int:
    with open(ply, "rb") as f:
        for line in f:
            if line.startswith(b"element face"):
                return int(line.split()[2])
            if line.startswith(b"end_header"):
                break
    raise ShadingError(f"{ply}: no 'element face' in the PLY header")


def default_cases(groups=GROUPS, levels: int | None = None) -> list[Case]:
    """The study's cases; ``levels`` keeps only the coarsest N tessellations of each sphere."""
    from steradian import paths

    here = paths.scene("shading")
    ref_sphere = (here / "sphere_reference.xml", {})
    cases: list[Case] = []
    # The meshes make_meshes.py wrote (the script itself is not part of a wheel).
    for group, label in (("uvsphere", "UV sphere {}"), ("icosphere", "icosphere level {}")):
        if group not in groups:
            continue
        meshes = sorted(((_triangles(f), f) for f in (here / "meshes").glob(f"{group}_*.ply")))[:levels]
        for tris, f in meshes:
            tag = f.stem.split("_", 1)[1]
            cases.append(Case(f.stem, group, here / "sphere.xml", f"meshes/{f.name}", tris, ref_sphere,
                              label.format(tag)))
    if "quad" in groups:
        for d in ("02", "13"):
            mesh = f"meshes/quad_diag{d}.ply"
            cases.append(Case(f"quad_diag{d}", "quad", here / "quad.xml", mesh, 2,
                              (here / "quad.xml", {"mesh": mesh, "integrator": "direct"}),
                              f"quad split v{d[0]}-v{d[1]}"))
    if "bigtriangle" in groups:
        mesh = "meshes/bigtriangle.ply"
        cases.append(Case("bigtriangle", "bigtriangle", here / "bigtriangle.xml", mesh, 1,
                          (here / "bigtriangle.xml", {"mesh": mesh, "integrator": "direct"}),
                          "one large triangle"))
    return cases


def custom_case(path: Path) -> Case:
    """A user scene with ``$integrator`` and ``$face_normals`` parameters; reference = its Phong shading."""
    if not path.is_file():
        raise ShadingError(f"{path}: scene file does not exist (or name one of: {', '.join(GROUPS)})")
    text = path.read_text(errors="replace")
    missing = [p for p in ("$integrator", "$face_normals") if p not in text]
    if missing:
        raise ShadingError(f"{path}: a shading scene needs the parameters {', '.join(missing)} "
                           "(see scenes/shading/sphere.xml)")
    return Case(path.stem, "custom", path, None, 0, (path, {"integrator": "direct"}), path.stem)


@dataclass
class Result:
    case: Case
    method: str
    image: np.ndarray
    error: float
    peak: float
    first_s: float
    frame_s: float
    kernel_s: float
    cpu_s: float


def reference_key(case: Case) -> tuple:
    """Cases with the same reference scene and params share one reference render."""
    return str(case.reference[0]), tuple(sorted(case.reference[1].items()))

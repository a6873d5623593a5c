"""Exports of a measured intensity table (``measure intensity -o L.ies / L.ldt``) that keep what the
source file said.

Public API
----------
- :func:`export_nodes`: the node angles to measure an export on (the source file's own where the
  measured luminaire is one ``photometric`` emitter with equidistant angles, else round
  equidistant ones) and that source's :class:`~steradian.luminaires.files.Photometry`.
- :func:`table_of`: a measured :class:`~steradian.farfield.IntensityMap` as a C-gamma table
  ``(c, gamma, candela, stderr)`` in degrees and cd.
- :func:`export_text`: the IES or EULUMDAT text and its notes: the source's keywords (IES) or text
  fields (EULUMDAT), its dimensions and wattage carried over, steradian's measurement keywords
  (``[_...]``), the EULUMDAT symmetry indicator the table has within its error, and the one-line
  warning of a coarse table (its own integral off the emitter's flux by more than 0.5 %).
"""

from __future__ import annotations

import numpy as np

from .datasheet import coarse_note, export_angles, source_photometry, table_flux, table_symmetry, zonal_flux
from .files import c_gamma_nodes, format_ies, format_ldt

__all__ = ["export_nodes", "export_text", "figures_json", "table_of", "STERADIAN_KEYS", "SYMMETRY_FLOAT32"]

#: The keywords steradian writes (LM-63 user keywords start with an underscore [LM63]).
STERADIAN_KEYS = ("_STERADIAN", "_FLUX", "_UNITS", "_SAMPLING", "_ANGLES", "_WARNING", "_CLUSTER")

#: An exact (delta light) measurement: float32 directions and interpolation, relative to the peak. Measured
#: round trips differ from the source by <= 6.8e-7 of the peak (docs/luminaires.md); this allows 15 times that.
SYMMETRY_FLOAT32 = 1e-5

#: The horizontal angles an IES file stores for each EULUMDAT symmetry indicator [LM63]: 0 alone
#: (rotational), 0..90 (both planes), 0..180 (the C0-C180 plane), 90..270 (the C90-C270 plane), 0..360.
_IES_LATERAL = {1: lambda c: c == 0.0, 4: lambda c: c <= 90.0, 2: lambda c: c <= 180.0,
                3: lambda c: (c >= 90.0) & (c <= 270.0), 0: lambda c: np.ones(len(c), bool)}

#: EULUMDAT text fields from IES keywords [LM63] [EULUMDAT].
_LDT_FROM_KEYWORD = {"company": "MANUFAC", "name": "LUMINAIRE", "number": "LUMCAT", "date": "DATE",
                     "lamp": "LAMP", "colour": "_COLOUR"}


def export_nodes(scene, emitter, in_scene: bool, resolution, own_angles: bool = True):
    """``(gamma, c, why, source)``: the export's node angles (degrees) and the source photometry
    (None where the measured luminaire is not one photometric emitter by itself); ``own_angles``
    False: from ``resolution`` even where the source has its own."""
    from ..selection import select_emitters

    source = source_photometry(select_emitters(scene, emitter), in_scene)
    gamma, c, why = export_angles(resolution, source if own_angles else None)
    return gamma, c, why, source


def table_of(m):
    """``(c, gamma, candela, stderr)`` of a C-gamma intensity map in degrees and cd (channel mean):
    its own nodes, or for a pixel-centre map :func:`~steradian.luminaires.files.c_gamma_nodes`
    (stderr None then)."""
    value = np.asarray(m.value, np.float64).mean(axis=-1)
    if getattr(m, "nodes", False):
        err = np.asarray(m.stderr, np.float64).mean(axis=-1)
        deg = [np.round(np.degrees(a), 9) for a in (m.phi, m.theta)]  # the node angles given in degrees
        return deg[0], deg[1], value.T.copy(), err.T.copy()
    c, gamma, table = c_gamma_nodes(value)
    return c, gamma, table, None


def _keywords(source, ours: dict) -> list[tuple[str, str]]:
    """The source's keywords (not steradian's own) followed by steradian's."""
    kept = [(k, v) for k, v in (source.metadata.get("keywords", []) if source is not None else [])
            if k not in ours and k not in STERADIAN_KEYS]
    return kept + list(ours.items())


def _cluster_keyword(cluster: dict) -> str:
    """``[_CLUSTER]``: where a ``--scheduler`` measurement ran (the output header's ``cluster`` field)."""
    return (f"{cluster['scheduler']}: {cluster['workers']} Dask workers ({cluster['worker_threads']} threads), "
            f"{cluster['retried_tasks']} tasks rerun after lost workers")


#: Characters of a EULUMDAT text line [EULUMDAT] (files._ldt_text cuts at it).
_LDT_WIDTH = 78


def _ldt_date(ours: dict, cluster: dict | None) -> str:
    """EULUMDAT's date/user line: ``[_SAMPLING]`` and, where it fits in the line whole, where the
    measurement ran (the scheduler and the workers; else the workers alone)."""
    line = ours.get("_SAMPLING", "")
    if cluster:
        workers = f"{cluster['workers']} Dask workers"
        for part in (f"{workers} at {cluster['scheduler']}", workers):
            if len(f"{line}; {part}") <= _LDT_WIDTH:
                return f"{line}; {part}"
    return line


def _ldt_texts(source, ours: dict, name: str, cluster: dict | None = None) -> dict:
    kw = dict(source.metadata.get("keywords", [])) if source is not None else {}
    texts = {field: kw[key] for field, key in _LDT_FROM_KEYWORD.items() if kw.get(key)}
    test = f"; source test {kw['TEST']}" if kw.get("TEST") else ""
    texts.update({"report": "steradian measure intensity; cd at K_m = 683 lm/W" + test,
                  "name": texts.get("name", name), "file": name, "date": _ldt_date(ours, cluster)})
    return texts


def export_text(suffix: str, m, name: str, keywords: dict, source=None, reference_lm=None,
                reference_what: str = "the emitter's flux()", cluster: dict | None = None) -> tuple[str, list[str]]:
    """The file text (``.ies`` or ``.ldt``) of the node map ``m`` and its notes (the coarse warning).

    ``keywords``: steradian's own (``_FLUX``...); ``source``: the measured luminaire's file
    (:func:`export_nodes`), whose keywords, dimensions and wattage are carried over;
    ``reference_lm``: an independent flux to check the table's own integral against; ``cluster``
    (``--scheduler``: the output header's ``cluster`` field): recorded as ``[_CLUSTER]``, and on
    EULUMDAT's date/user line beside ``[_SAMPLING]``."""
    c, gamma, table, err = table_of(m)
    table = np.clip(table, 0.0, None)
    flux = table_flux(c, gamma, table)
    notes = [n for n in [coarse_note(flux, reference_lm, reference_what)] if n]
    ours = {**keywords, "_FLUX": f"{flux:.9g} lm (the integral of this table, bilinear in C and cos gamma)"}
    if notes:
        ours["_WARNING"] = notes[0]
    if cluster is not None:
        ours["_CLUSTER"] = _cluster_keyword(cluster)
    meta = source.metadata if source is not None else {}
    dims, watts = meta.get("dimensions_m"), meta.get("input_watts")
    lamp = source.lamp_lumens if source is not None and source.lamp_lumens else None  # relative photometry
    isym = table_symmetry(c, table, SYMMETRY_FLOAT32 * table.max() if m.exact else 0.0,
                          None if m.exact or err is None else err)
    if suffix.lower() == ".ldt":
        if not flux > 0:
            raise ValueError("the measured table emits no light: EULUMDAT stores cd per 1000 lm")
        down = float(zonal_flux(c, gamma, table, [0.0, 90.0, 180.0])[0])
        text = format_ldt(c, gamma, table, flux, 100.0 * down / flux, _ldt_texts(source, ours, name, cluster), isym,
                          dims, watts, lamp)
        return text, notes
    c360, t360 = np.append(c, 360.0), np.vstack([table, table[:1]])
    keep = _IES_LATERAL[isym](c360)  # the horizontal angles LM-63 stores for that symmetry [LM63]
    n, per_lamp = (meta.get("lamps") or (1, lamp)) if lamp else (1, None)
    return format_ies(c360[keep], gamma, t360[keep], per_lamp, _keywords(source, ours), dims, watts, n), notes


def figures_json(m, source=None, angles: str = "") -> dict:
    """``measure intensity --json``: the datasheet figures of the map ``m``
    (:func:`~steradian.luminaires.datasheet.datasheet_figures`) with what they were measured on."""
    from .datasheet import datasheet_figures

    c, gamma, table, _ = table_of(m)
    lamp = source.lamp_lumens if source is not None else None
    kw = dict(source.metadata.get("keywords", [])) if source is not None else {}
    return {**datasheet_figures(c, gamma, np.clip(table, 0.0, None), lamp),
            "luminaire": {k.lower(): kw[k] for k in ("LUMINAIRE", "MANUFAC", "LUMCAT") if kw.get(k)},
            "lamp_lumens": lamp, "angles": angles or ("table nodes" if m.nodes else "pixel centres"),
            "units": m.units, "exact": bool(m.exact), "spp": int(m.spp), "passes": int(m.passes),
            "emitters": list(m.emitters), "distance_m": float(m.distance), "notes": list(m.notes)}

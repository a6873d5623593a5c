"""The model a command uses: the plan (:mod:`steradian.planning`) applied to ``render`` and
``measure`` (``--variant auto``, ``--depth auto``), with the user's explicit choices winning.

Public API
----------
- :func:`xml_sources` ``(checked) -> XmlSources``: where in the parsed XML spectral data or a
  colour may come from (None: nowhere), so that a load that could find nothing is not made.
- :func:`load_in_variant` ``(load, asked, sources) -> (scene, Decision, warnings)``: the variant
  chosen *before* the scene is loaded in it: a spectral load finds spectral data, an RGB load finds
  colours, each made only where the XML has a source of what it looks for, and the load in the
  chosen variant is one of those where it can be. A scene the XML shows grey is loaded once, in
  mono; a coloured one once, in RGB; one with spectral data once, in spectral, and a second time in
  RGB where the colour check (``colour_tolerance``) finds RGB within tolerance. An explicit variant
  is loaded as asked; the inspection loads it needs say what it loses.
- :func:`render_depth` ``(plan, integrator, asked) -> (max_depth | None, Decision, warnings)``:
  the path depth; :func:`path_integrator` builds the scene's ``path`` integrator at that depth.
- :func:`measure_depth` ``(plan, asked) -> (interreflections, Decision, warnings)``.
- :class:`ModelChoice`: the decisions and warnings, as an output's header field ``model``.

Each warning says what an explicit choice below the plan loses and its estimated size: the
channels' spread for a colour rendered in mono, the spread of a spectrum rendered in RGB, and the
albedo bound rho_max^k / (1 - rho_max) on the light that paths beyond k reflections carry
(:func:`steradian.planning.depth_for`).
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass, field
from typing import Callable

from .errors import SceneError, SteradianError
from .planning import Decision, Plan

__all__ = ["AUTO", "MONO_AS_RGB", "ModelChoice", "as_rgb", "expand_mono", "SPECTRAL", "RGB", "MONO", "ModelError",
           "UNKNOWN_SOURCES", "XmlSources", "load_in_variant", "measure_depth", "path_integrator", "quiet_load", "render_depth",
           "xml_sources"]

AUTO = "auto"
SPECTRAL, RGB, MONO = "llvm_ad_spectral", "llvm_ad_rgb", "llvm_ad_mono"


#: What the R, G, B channels of an output mean when the plan chose mono (a grey scene).
MONO_AS_RGB = ("R, G and B are copies of the one channel of llvm_ad_mono, which the plan chose because the scene is "
               "grey: the full model's three channels are equal")


def as_rgb(array):
    """A one-channel array (channels last) as three equal channels: a grey scene's answer in the
    layout of the RGB model (the plan chose mono; :data:`MONO_AS_RGB`)."""
    import numpy as np

    a = np.asarray(array)
    return np.repeat(a, 3, axis=-1) if a.ndim and a.shape[-1] == 1 else a


def expand_mono(measurement) -> None:
    """:func:`as_rgb` on a :class:`~steradian.measurement.Measurement`'s value and stderr, in place."""
    measurement.value = as_rgb(measurement.value)
    measurement.stderr = as_rgb(measurement.stderr)
    measurement.channels = ["R", "G", "B"]
    if getattr(measurement, "plugin_flux", None) is not None:  # a flux's closed form from the emitter plugins
        measurement.plugin_flux = as_rgb(measurement.plugin_flux)


class ModelError(SteradianError):
    """An explicit model option the scene cannot take (``--depth`` on an integrator without one)."""


@dataclass
class ModelChoice:
    """What was chosen and why (``source``: "auto", the plan; or the option or scene that fixed it)."""

    decisions: list[dict] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def add(self, decision: Decision, source: str) -> None:
        self.decisions.append({**asdict(decision), "source": source})

    def header(self) -> dict:
        return {"decisions": list(self.decisions), "warnings": list(self.warnings)}

    def lines(self) -> list[str]:
        """``model: variant llvm_ad_mono (auto: why)`` per decision, as the commands print them."""
        return [f"model: {d['topic']} {d['choice']} ({d['source']}: {d['why']})" for d in self.decisions]


def quiet_load(load: Callable[[], object]):
    """``load()`` with Mitsuba's log at Error: in a mono variant the plan chose, the film warns on every
    load that it writes luminance; the model line says why mono instead."""
    import mitsuba as mi

    logger = mi.logger()
    level = logger.log_level()
    logger.set_log_level(mi.LogLevel.Error)
    try:
        return load()
    finally:
        logger.set_log_level(level)


def _kind(variant: str) -> str:
    """spectral, rgb or mono: what a variant keeps (polarized and scalar twins alike)."""
    return next((k for k in ("spectral", "rgb", "mono") if f"_{k}" in variant), "rgb")


# --- what the parsed XML says about spectral data and colour -------------------------------------
# planning.spectral_data and planning.coloured_element read a loaded scene; the XML tells where they
# could find something. Mitsuba's own defaults are invisible in the XML, so a plugin type counts as a
# source unless it is listed here: these types, with every parameter left at its default, carry no
# spectral data (spectral load) and no colour (RGB load) (tests/test_model_loads.py loads each one).
# Sensors, films, samplers, filters, integrators and shapes are not read by either rule.
_PLAIN_TYPES = {
    "bsdf": {"diffuse", "conductor", "roughconductor", "dielectric", "roughdielectric", "thindielectric", "plastic",
             "roughplastic", "pplastic", "principled", "principledthin", "null", "twosided", "mask", "blendbsdf",
             "bumpmap", "phong", "blinn", "cooktorrance"},
    "emitter": {"point", "spot", "area", "constant", "directional", "directionalarea", "warnspot", "attenuatedpoint",
                "photometric"},
    "texture": {"checkerboard"},
    "medium": {"homogeneous"},
    "phase": {"isotropic", "hg"},
    "volume": {"constvolume"},
}
_RGB_SPLIT = re.compile(r"[\s,]+")


@dataclass(frozen=True)
class XmlSources:
    """Where spectral data and a colour may come from in a scene's XML ("file line N: what"); None:
    nowhere, so the load that looks for it would find nothing."""

    spectral: str | None
    colour: str | None


#: What to assume without the XML: any load may find something (every inspection load is made).
UNKNOWN_SOURCES = XmlSources("the XML was not read", "the XML was not read")


def _grey_rgb(value: str) -> bool:
    """An ``<rgb value>`` that is one number or three equal numbers (anything else may be a colour)."""
    parts = [t for t in _RGB_SPLIT.split(value.strip()) if t]
    try:
        numbers = [float(t) for t in parts]
    except ValueError:
        return False
    return len(numbers) in (1, 3) and all(x == numbers[0] for x in numbers)


def _element_sources(e) -> tuple[str | None, str | None]:
    """(spectral, colour) sources of one parsed element (:class:`steradian.scenecheck.XmlElement`)."""
    what = f"{e.where}: <{e.tag}" + (f" type={e.attrs['type']!r}" if "type" in e.attrs else "") + ">"
    if e.tag == "spectrum":  # sampled, blackbody or file spectra; a uniform one is tinted by D65 on an emitter
        return what, what
    if e.tag == "string" and e.attrs.get("name") == "material" and e.attrs.get("value", "").lower() != "none":
        return what, what  # a measured conductor: spectral eta, k (RGB: their colour)
    if e.tag == "rgb" and not _grey_rgb(e.attrs.get("value", "")):
        return None, what
    if e.tag in _PLAIN_TYPES and e.attrs.get("type") not in _PLAIN_TYPES[e.tag]:
        return what, what  # a type whose defaults are not known here (files, tables, other plugins)
    return None, None


def xml_sources(checked) -> XmlSources:
    """The first element of ``checked`` (a :class:`steradian.scenecheck.CheckedScene`) that may carry
    spectral data, and the first that may carry a colour."""
    spectral = colour = None
    for e in checked.elements:
        s, c = _element_sources(e)
        spectral, colour = spectral or s, colour or c
        if spectral and colour:
            break
    return XmlSources(spectral, colour)


def load_in_variant(load: Callable[[str], object], asked: str,
                    sources: XmlSources = UNKNOWN_SOURCES,
                    colour_tolerance: float | None = None) -> tuple[object, Decision, list[str]]:
    """``load(variant) -> scene`` selects ``variant`` and loads the scene in it (raising
    :class:`~steradian.errors.SceneError`). Returns the scene loaded in the chosen variant (the
    active one on return), the variant decision and the warnings of an explicit choice.

    ``asked`` is :data:`AUTO` or a variant name. The loads: spectral (spectral data), then RGB
    (colours) unless spectral data decided, then the chosen variant unless it is one of those; an
    explicit spectral variant needs no inspection. ``sources`` (:func:`xml_sources`): an inspection
    load is made only where the XML has a source of what it looks for (a load with none would find
    nothing: the decision is the same). ``colour_tolerance`` (``plan``, ``render``, ``measure``): with spectral
    data, the variant follows the colour error RGB would make (:func:`steradian.planning.colour_check`:
    colour-science is imported only there, so a scene without spectral data never imports it)."""
    from . import planning

    if asked != AUTO and _kind(asked) == "spectral":
        return load(asked), Decision("variant", asked, "asked for (--variant): keeps the spectral data"), []
    spectral, note, loaded = None, None, {}
    if sources.spectral is not None:
        try:
            loaded[SPECTRAL] = load(SPECTRAL)
            spectral = planning.spectral_data(loaded[SPECTRAL])
        except SceneError as e:
            note = f"spectral data not checked: the scene does not load in {SPECTRAL} ({e})"
    coloured = None
    if spectral is None and sources.colour is not None and not (asked != AUTO and _kind(asked) == "rgb"):
        loaded[RGB] = load(RGB)
        coloured = planning.coloured_element(loaded[RGB])
    colour = None
    if spectral is not None and colour_tolerance is not None:
        colour = (planning.colour_check(loaded[SPECTRAL]), colour_tolerance)
    planned = planning.variant_decision(spectral, coloured, note, colour)
    if asked == AUTO:
        # The chosen load is the last one made (spectral data stops after the spectral load, a colour
        # after the RGB load), so its variant is the active one.
        scene = loaded[planned.choice] if planned.choice in loaded else load(planned.choice)
        return scene, planned, []
    warnings = _variant_warnings(asked, spectral, coloured, planned.choice)
    return load(asked), Decision("variant", asked, "asked for (--variant); the plan: "
                                 f"{planned.choice} ({planned.why})", planned.element), warnings


def _variant_warnings(asked: str, spectral, coloured, planned: str = SPECTRAL) -> list[str]:
    kind = _kind(asked)
    if spectral is not None and kind == "rgb" and planned == RGB:
        return []  # the colour check found RGB within --colour-tolerance (the plan's own choice)
    if spectral is not None and kind in ("rgb", "mono"):
        return [f"--variant {asked} loses the scene's spectral data: {spectral[1]} [{spectral[0]}]; "
                f"{'RGB keeps three channels of it' if kind == 'rgb' else 'mono keeps one channel of it'}; "
                f"the plan asks for {planned}"]
    if coloured is not None and kind == "mono":
        return [f"--variant {asked} renders one channel of a coloured scene: {coloured[1]} [{coloured[0]}]; "
                f"the colour is lost; the plan asks for {RGB}"]
    return []


def _left_out(rho: float, reflections: int) -> str:
    """The albedo bound on the light beyond ``reflections`` reflections, in words."""
    if reflections < 0:
        return "nothing (unbounded depth)"
    if rho <= 0:
        return "nothing (no surface reflects)"
    if rho >= 1:
        return f"an amount no finite bound limits (rho_max = {rho:.4g} >= 1)"
    bound = rho**reflections / (1 - rho)
    loose = " (a loose bound: it exceeds the once-reflected light itself)" if bound >= 1 else ""
    return (f"up to {bound:.2g} of the largest once-reflected radiance (rho_max^k / (1 - rho_max), "
            f"rho_max = {rho:.4g}, k = {reflections}){loose}")


def _planned_max_depth(plan: Plan) -> int:
    """The path's max_depth the plan asks for: 2 for direct light (camera hit + one reflection), k + 1
    for k reflections, -1 (unbounded) when no depth bounds the light left out."""
    integrator = plan.decision("integrator").choice
    if integrator == "direct":
        return 2
    depth = next((d for d in plan.decisions if d.topic == "depth"), None)
    return int(depth.choice.split()[-1]) if depth is not None else -1


_MAX_DEPTH = re.compile(r"max_depth = (-?\d+)")
_RR_DEPTH = re.compile(r"rr_depth = (-?\d+)")


def _integrator_depth(integrator) -> int | None:
    """A path integrator's max_depth (-1: unbounded; Mitsuba prints it as 2^32 - 1), None without one."""
    m = _MAX_DEPTH.search(str(integrator))
    if m is None:
        return None
    value = int(m.group(1))
    return -1 if value in (-1, 2**32 - 1) else value


def _shortfall(plan: Plan, max_depth: int, planned: int, source: str) -> list[str]:
    if max_depth == -1 or (planned != -1 and max_depth >= planned):
        return []
    return [f"{source} keeps {max_depth - 1} reflection(s); the plan asks for max_depth {planned}: the longer paths "
            f"carry {_left_out(plan.rho_max, max_depth - 1)}"]


def render_depth(plan: Plan, integrator, asked: str | int) -> tuple[int | None, Decision, list[str]]:
    """The max_depth to render with (None: the scene's integrator as it is).

    ``asked`` :data:`AUTO`: the plan's depth replaces an unbounded depth of the scene's ``path``
    integrator (a finite max_depth in the scene is its author's choice and wins, with a warning when
    it is below the plan); other integrators are kept. An integer: that max_depth (``path`` only)."""
    from .render import integrator_name

    planned = _planned_max_depth(plan)
    if integrator is None:  # no <integrator>: Mitsuba's default is path; it is built here at the planned depth
        depth = planned if asked == AUTO else int(asked)
        if depth < -1 or depth == 0:
            raise ModelError(f"--depth {asked}: allowed: -1 (unbounded) or a max_depth >= 1")
        why = ("the scene names no <integrator>: Mitsuba's default, path, at "
               + ("the plan's depth" if asked == AUTO else "the asked depth (--depth)"))
        return depth, Decision("depth", f"max_depth {depth}", why), []
    name = integrator_name(integrator)
    current = _integrator_depth(integrator)
    if asked != AUTO:
        if int(asked) < -1 or int(asked) == 0:  # Mitsuba's max_depth 0 renders nothing, not even the lights
            raise ModelError(f"--depth {asked}: allowed: -1 (unbounded) or a max_depth >= 1 (1: only the "
                             "emitters seen directly, 2: direct light)")
        if name != "PathIntegrator":
            raise ModelError(f"--depth {asked}: applies to the path integrator; the scene's is {name}")
        asked = int(asked)
        why = f"asked for (--depth); the plan: max_depth {planned}"
        return asked, Decision("depth", f"max_depth {asked}", why), _shortfall(plan, asked, planned, f"--depth {asked}")
    if name != "PathIntegrator" or current is None:
        why = f"the scene's {name} is kept (auto depth applies to the path integrator)"
        warn = []
        if name == "DirectIntegrator" and planned != 2:
            warn = [f"the scene's direct integrator keeps 1 reflection; the plan asks for max_depth {planned}: the "
                    f"longer paths carry {_left_out(plan.rho_max, 1)}"]
        return None, Decision("depth", name, why), warn
    if current != -1:
        why = f"the scene's max_depth {current} is kept (the scene sets it); the plan: max_depth {planned}"
        return None, Decision("depth", f"max_depth {current}", why), _shortfall(plan, current, planned,
                                                                             f"the scene's max_depth {current}")
    d = plan.decision("integrator") if planned in (2, -1) else plan.decision("depth")
    return (None if planned == -1 else planned), Decision("depth", f"max_depth {planned}", d.why, d.element), []


def path_integrator(integrator, max_depth: int):
    """The scene's ``path`` integrator at ``max_depth``: its rr_depth and hide_emitters kept."""
    import mitsuba as mi

    if integrator is None:  # the scene has none: Mitsuba's default path integrator's settings
        return mi.load_dict({"type": "path", "max_depth": int(max_depth)})
    rr = _RR_DEPTH.search(str(integrator))
    spec = {"type": "path", "max_depth": int(max_depth), "hide_emitters": bool(integrator.hide_emitters)}
    if rr is not None:
        spec["rr_depth"] = int(rr.group(1))
    return mi.load_dict(spec)


def measure_depth(plan: Plan, asked: str | int) -> tuple[int, Decision, list[str]]:
    """Interreflections for a measurement: the plan's (``asked`` :data:`AUTO`, capped at the
    estimator's largest) or the asked count, with a warning when it is below the plan."""
    planned_choice = plan.decision("interreflections")
    planned = int(planned_choice.choice.split()[0])
    if asked == AUTO:
        return planned, Decision("interreflections", str(planned), planned_choice.why, planned_choice.element), []
    asked = int(asked)
    why = f"asked for; the plan: {planned}"
    warn = []
    if asked < planned:
        warn = [f"{asked} interreflection(s) where the plan asks for {planned}: the light reflected more often "
                f"carries {_left_out(plan.rho_max, asked)}"]
    return asked, Decision("interreflections", str(asked), why), warn

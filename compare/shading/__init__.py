"""The shading study (``steradian shading``): flat, Gouraud and Phong shading measured against a reference.

- :mod:`~steradian.compare.shading.cases`: the cases (scenes, tessellations, methods) and results;
- :mod:`~steradian.compare.shading.run`: what is rendered and measured, and the whole study run;
- :mod:`~steradian.compare.shading.judge`: image metrics, the ambient-term fit and the conclusions;
- :mod:`~steradian.compare.shading.report`: the report's tables and figures.

docs/shading.md describes the study; this package re-exports the parts' public names.
"""

from __future__ import annotations

from .cases import (GROUPS, METHOD_INTEGRATORS, METHOD_PARAMS, METHODS, Case, Result, ShadingError, custom_case,
                    default_cases, reference_key)
from .judge import (LUMA, ROOM_INTENSITY, ROOM_WALLS, ambient_fit, ambient_integrating_sphere, erode, luminance,
                    peak_ratio, relative_rms)
from .run import load, render_case, render_reference, room_study, run_study

__all__ = ["GROUPS", "LUMA", "METHODS", "METHOD_INTEGRATORS", "METHOD_PARAMS", "ROOM_INTENSITY", "ROOM_WALLS",
           "Case", "Result", "ShadingError", "ambient_fit", "ambient_integrating_sphere", "custom_case",
           "default_cases", "erode", "load", "luminance", "peak_ratio", "relative_rms", "render_case",
           "reference_key", "render_reference", "room_study", "run_study"]

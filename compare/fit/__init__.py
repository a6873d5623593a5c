"""The fitting study (``steradian fit``, ``steradian plan --materials``; docs/fitting.md): which of
the classic models reproduces a material, and what its parameters become.

- :mod:`~steradian.compare.fit.cases`: what is fitted (pure data): the synthetic references, the
  Phong/Blinn exponent against Beckmann/GGX alpha grid, the plastics, the coverage trials;
- :mod:`~steradian.compare.fit.run`: finds the reference BSDF in a scene, evaluates it and fits it
  through :mod:`steradian.brdf_fit` (BRDF space) and :mod:`steradian.image_fit` (image space);
- :mod:`~steradian.compare.fit.judge`: plain numbers in, verdicts out: suffices, the simplest
  model, interval coverage;
- :mod:`~steradian.compare.fit.report`: the fit's page (loss curves, lobes in the incidence plane,
  the XML fragments).

This package re-exports the parts' public names.
"""

from __future__ import annotations

from .cases import (COVERAGE, LOBE_INCIDENCES, MAPPING_ALPHAS, MAPPING_DISTRIBUTIONS, MAPPING_INCIDENCES,
                    MODEL_ORDER, PLASTICS, SYNTHETIC, walter_exponent)
from .judge import coverage, simplest, suffices
from .report import fit_page, image_fit_page, lobe_figure, loss_figure, residual_z
from .run import (FIT_VARIANT, coverage_trials, find_bsdf, fit_in_image, fit_json, fit_reference, load_reference,
                  lobes, mapping_rows, plastic_rows, plugin_dict, read_reference_image, scene_model)

__all__ = ["COVERAGE", "FIT_VARIANT", "LOBE_INCIDENCES", "MAPPING_ALPHAS", "MAPPING_DISTRIBUTIONS",
           "MAPPING_INCIDENCES", "MODEL_ORDER", "PLASTICS", "SYNTHETIC", "coverage", "coverage_trials", "find_bsdf",
           "fit_in_image", "fit_json", "fit_page", "fit_reference", "image_fit_page", "load_reference",
           "lobe_figure", "lobes", "loss_figure", "mapping_rows", "plastic_rows", "plugin_dict",
           "read_reference_image", "residual_z", "scene_model", "simplest", "suffices", "walter_exponent"]

"""What the fitting study fits (pure data, no Mitsuba).

- :data:`MODEL_ORDER`: the candidate models as listed by default (the last tie-break of
  "simplest").
- :data:`SYNTHETIC`: references with known parameters, each with the model that must recover it.
- :data:`MAPPING_*`: the grid of docs/fitting.md's exponent-against-alpha table; :func:`walter_exponent`
  is the published mapping it is compared with.
- :data:`PLASTICS`: Mitsuba's plastics fitted by the three models.
- :data:`COVERAGE`: the repeated noisy synthetic fits that check the stated uncertainties.
- :data:`LOBE_INCIDENCES`: the incidence angles the report draws lobes at.
"""

from __future__ import annotations

__all__ = ["COVERAGE", "LOBE_INCIDENCES", "MAPPING_ALPHAS", "MAPPING_DISTRIBUTIONS", "MAPPING_INCIDENCES",
           "MODEL_ORDER", "PLASTICS", "SYNTHETIC", "walter_exponent"]

MODEL_ORDER = ("phong", "blinn", "cooktorrance")

#: name -> (reference plugin dictionary, the model that must recover it, its true parameters)
SYNTHETIC = {
    "phong": ({"type": "phong", "exponent": 40.0, "diffuse_reflectance": 0.3, "specular_reflectance": 0.6},
              "phong", {"exponent": 40.0, "diffuse_reflectance": 0.3, "specular_reflectance": 0.6}),
    "ggx": ({"type": "roughconductor", "distribution": "ggx", "alpha": 0.2}, "cooktorrance", {"alpha": 0.2}),
}

MAPPING_ALPHAS = (0.05, 0.1, 0.2, 0.4, 0.8)
MAPPING_INCIDENCES = (0.0, 30.0, 60.0, 80.0)
MAPPING_DISTRIBUTIONS = ("beckmann", "ggx")


def walter_exponent(alpha: float) -> float:
    """The Phong-distribution exponent matching Beckmann roughness alpha, n = 2/alpha^2 - 2
    (Walter, Marschner, Li, Torrance 2007, "Microfacet models for refraction through rough
    surfaces", sec. 5.2: alpha = sqrt(2 / (n + 2)))."""
    return 2.0 / alpha**2 - 2.0


PLASTICS = {
    "roughplastic alpha=0.1": {"type": "roughplastic", "distribution": "ggx", "alpha": 0.1,
                               "diffuse_reflectance": 0.5},
    "roughplastic alpha=0.3": {"type": "roughplastic", "distribution": "beckmann", "alpha": 0.3,
                               "diffuse_reflectance": 0.5},
    "plastic": {"type": "plastic", "diffuse_reflectance": 0.5},
}

#: Noisy synthetic trials: the phong reference of SYNTHETIC plus independent normal noise of
#: ``sigma`` (relative to the reference's weighted norm) on each weighted residual; ``trials`` seeds;
#: intervals value +- z stderr (z = 1.96: 95 % two-sided); ``shrink`` the negative control's factor.
COVERAGE = {"reference": "phong", "sigma": 0.02, "trials": 40, "z": 1.96, "level": 0.95, "shrink": 3.0,
            "p_fail": 1e-3}

LOBE_INCIDENCES = (0.0, 30.0, 60.0, 80.0)

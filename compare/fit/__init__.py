"""The fitting study (``steradian fit``, docs/fitting.md): which of the classic models reproduces a
material, and what its parameters become.

- :mod:`.cases`: what is fitted (pure data): the synthetic references, the Phong/Blinn exponent
  against Beckmann/GGX alpha grid, the plastics, the coverage trials.
- :mod:`.run`: finds the reference BSDF in a scene, evaluates it and the fits through Mitsuba
  (:mod:`steradian.brdf_fit` holds the quadrature and the solver).
- :mod:`.judge`: plain numbers in, verdicts out: suffices, the simplest model, interval coverage.
- :mod:`.report`: the fit's page (loss curves, lobes in the incidence plane, the XML fragment).
"""

__all__ = ["cases", "judge", "report", "run"]

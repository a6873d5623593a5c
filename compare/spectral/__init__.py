"""The spectral composition study (``steradian spectral``): colour under real illuminants, rendered in
spectral and in RGB, against the exact colorimetry (:mod:`steradian.colorimetry`).

Parts, data flowing one way: :mod:`.cases` (what is measured: the scene, the lights, the patches, the
budgets; pure data), :mod:`.run` (renders through the core), :mod:`.judge` (plain numbers in, colour
errors and verdicts out), :mod:`.report` (the page, the figures, ``results.json``). Judge and report
import no Mitsuba and no run module (tests/test_architecture.py).
"""

__all__: list[str] = []

"""The validation suite (``steradian validate``): one import for its parts.

- :mod:`~steradian.compare.validation.cases`: the case files (schema, loading, selection), with
  :mod:`~steradian.compare.validation.expression`, the language of their ``analytic``/``expected`` fields;
- :mod:`~steradian.compare.validation.measure`: what each ``measure`` renders or probes (run side);
- :mod:`~steradian.compare.validation.run`: the suite run and the convergence and speed-accuracy studies;
- :mod:`~steradian.compare.validation.judge`: results and their judging (Sidak), from plain data;
- :mod:`~steradian.compare.validation.report`: ``index.html``, ``report.md`` and ``results.json``.

docs/validation.md describes the case files, the measures and the verdict.
"""

from __future__ import annotations

from .cases import (MEASURES, MODES, Case, ValidationError, case_dir, evaluate, expected_values, load_cases,
                    pixel_analytic, replace_check, select)
from .judge import CheckResult, SuiteResult, judge
from .measure import MEASURERS, CaseMeasurement, box_nodes, measure, pixel_solid_angles, skip_reason
from .report import HEADERS, results_json, summary_rows, write_outputs
from .run import convergence_study, run_case, run_suite, speed_accuracy_study

__all__ = ["HEADERS", "MEASURERS", "MEASURES", "MODES", "Case", "CaseMeasurement", "CheckResult", "SuiteResult",
           "ValidationError", "box_nodes", "case_dir", "convergence_study", "evaluate", "expected_values",
           "judge", "load_cases", "measure", "pixel_analytic", "pixel_solid_angles", "replace_check",
           "results_json", "run_case", "run_suite", "select", "skip_reason", "speed_accuracy_study",
           "summary_rows", "write_outputs"]

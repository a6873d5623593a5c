"""steradian.compare: analytic expectations, statistical verdicts and reports.

Downstream of rendering. Each study is a package (``validation``, ``shading``, ``gallery``) of
``cases`` (what is measured), ``run`` (renders through the core: :mod:`steradian.render`, and
:mod:`steradian.compare.study_render`, the one module here that calls Mitsuba), ``judge`` (plain
data in, verdicts out) and ``report`` (pages and figures); the shared modules are the closed forms,
statistics, charts and the page writer (docs/architecture.md).
"""

__all__: list[str] = []  # the modules are imported by name (steradian.compare.validation, ...)

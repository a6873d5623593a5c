"""steradian.compare: analytic expectations, statistical verdicts and reports.

Downstream of rendering. Each study is a package (``validation``, ``shading``, ``gallery``,
``stability``) of ``cases`` (what is measured; the atlas calls it ``grid``), ``run`` (renders through
the core: :mod:`steradian.render`, and :mod:`steradian.compare.study_render`; the atlas's measuring
modules call Mitsuba themselves, in sweep workers), ``judge`` (plain data in, verdicts out) and
``report`` (pages and figures), and neither judge nor report ever calls Mitsuba; the shared modules
are the closed forms, statistics, charts, the page writer and the sweep runner (docs/architecture.md).
"""

__all__: list[str] = []  # the modules are imported by name (steradian.compare.validation, ...)

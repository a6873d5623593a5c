"""steradian.compare: analytic expectations, statistical verdicts and reports.

Downstream of rendering: modules here read EXR files and numbers and render
through the core (steradian.render, steradian.study_render); a study's measuring
modules (the stability atlas's run) call Mitsuba in sweep workers, its judging
and reporting modules never do.
"""

__all__: list[str] = []  # the modules are imported by name (steradian.compare.validation, ...)

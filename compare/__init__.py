"""steradian.compare: analytic expectations, statistical verdicts and reports.

Downstream of rendering: modules here read EXR files and numbers, never
rendering internals.
"""

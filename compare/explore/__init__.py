"""``steradian explore``: the models and shading methods live in a browser, computed by the real plugins.

- :mod:`.api`: the numbers behind each panel (lobe, albedo, pdf, sphere renders, shading, lights), as
  plain JSON-ready dicts, computed through Mitsuba and steradian's plugins (never a second implementation).
- :mod:`.server`: the local web server (Starlette on uvicorn): routes, the Host check, cancellation of
  stale work, and the static page (``static/``: HTML, JavaScript, CSS, all served from this package).

docs/explore.md describes the page, the API and the choice of libraries.
"""

__all__: list[str] = []

"""The web server of ``steradian explore``: Starlette routes on uvicorn, loopback only.

- Routes: ``/`` (the page), ``/static/<name>`` (its script and style sheet, from this package:
  a fixed list, never a path from the request), ``/api/models``, ``/api/lobe``, ``/api/sphere``,
  ``/api/scene``, ``/api/shading``, ``/api/lights`` (JSON; docs/explore.md lists the parameters).
- Host check: Starlette's ``TrustedHostMiddleware`` refuses (HTTP 400) a request whose Host header
  is not ``127.0.0.1`` (with any port): a web page of another origin that rebinds its DNS name to
  127.0.0.1 sends its own name as Host, so it cannot read the API (DNS rebinding).
- One user, one process: Mitsuba runs on one worker thread, one request at a time. Each request
  takes a ticket for its panel (route, model, slot); a request whose ticket is no longer the
  panel's newest when its turn comes is answered 204 (no content) without any work, and a progressive render
  stops between passes once a newer request for its panel has arrived. A slider dragged across its
  range therefore costs the render in progress plus the last one, not one render per position.
- Errors: bad parameters give HTTP 400 ``{"error": "<one line>"}`` (the plugin's own message where
  the plugin refuses them); anything else HTTP 500 with one line, never a traceback page.
"""

from __future__ import annotations

import asyncio
import json
import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from starlette.applications import Starlette
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.requests import Request
from starlette.responses import JSONResponse, Response
from starlette.routing import Route

from steradian.errors import SteradianError

from . import api

__all__ = ["HOST", "ROUTES", "STATIC_FILES", "Explorer", "Tickets", "create_app", "load_atlas"]

HOST = "127.0.0.1"
#: The page's files (package data in static/) and their media types: nothing else is served.
STATIC_FILES = {"index.html": "text/html; charset=utf-8", "explore.js": "text/javascript; charset=utf-8",
                "explore.css": "text/css; charset=utf-8"}
MAX_ATLAS_BYTES = 64 << 20


class Tickets:
    """The newest request per panel: a request is stale once a newer one for its panel has come."""

    def __init__(self):
        self.newest: dict[str, int] = {}

    def take(self, panel: str) -> int:
        self.newest[panel] = self.newest.get(panel, 0) + 1
        return self.newest[panel]

    def stale(self, panel: str, ticket: int) -> bool:
        return self.newest.get(panel) != ticket


def load_atlas(path) -> list[dict]:
    """The BSDF cells of a stability atlas's results.json (``steradian stability -o DIR``)."""
    from steradian.inputfiles import require_regular_file

    path = Path(path)
    require_regular_file(path, "--atlas")
    if path.stat().st_size > MAX_ATLAS_BYTES:
        raise SteradianError(f"--atlas {path}: larger than {MAX_ATLAS_BYTES >> 20} MiB; not a results.json")
    with open(path, "rb") as f:
        data = f.read(MAX_ATLAS_BYTES + 1)
    try:
        cells = json.loads(data.decode("utf-8"))["cells"]
    except (ValueError, KeyError, TypeError):
        raise SteradianError(f"--atlas {path}: not a stability results.json (no 'cells' list)") from None
    return [c for c in cells if isinstance(c, dict) and c.get("kind") == "bsdf"]


#: Plugin parameters the page does not show, at the values it renders with (the plugins' defaults;
#: roughconductor: api.bsdf_dict sets material=none).
UNSHOWN_DEFAULTS = {"masking": "smith", "energy_compensation": False, "material": "none", "sample_visible": True}


def atlas_verdict(cells: list[dict], model: str, params: dict, theta_i: float) -> dict | None:
    """The atlas's chi-square verdict for the cell of this model, sharpness and incidence, if it has one.

    The atlas measures the lobe alone (its own reflectances), so the match is on the plugin, the
    swept parameter, the incidence angle and the non-reflectance parameters."""
    from steradian.compare.stability.tolerances import CHI2_LEVEL  # the atlas's level (1 %)

    for c in cells:
        x_name, cp = c.get("x_name"), c.get("params") or {}
        if c.get("plugin") != model or c.get("pdf_x") is not None or x_name not in params:
            continue
        cell = {**{p.name: p.default for p in api.MODELS.get(model, ())}, **cp}  # the page's defaults filled in
        ours = {**UNSHOWN_DEFAULTS, **params}
        keys = (set(cell) | set(ours)) - {x_name}
        same = all(cell.get(k, UNSHOWN_DEFAULTS.get(k)) == ours.get(k) for k in keys if not k.endswith("_reflectance"))
        if same and math.isclose(float(c.get("x", math.nan)), float(params[x_name]), rel_tol=1e-9) \
                and math.isclose(float(c.get("theta", math.nan)), theta_i, abs_tol=1e-9):
            return {"chi2_p": c.get("chi2_p"), "level": CHI2_LEVEL, "passes": "chi2" not in (c.get("flags") or []),
                    "cell": {"method": c.get("method"), x_name: c.get("x"), "theta": c.get("theta")}}
    return None


@dataclass
class Explorer:
    """What the server holds: the variant, the optional scene and atlas, the progressive renders."""

    variant: str
    scene_path: Path | None = None
    atlas: list = field(default_factory=list)
    spheres: api.SphereRenderer = field(default_factory=api.SphereRenderer)
    shading_cache: dict = field(default_factory=dict)
    tickets: Tickets = field(default_factory=Tickets)
    executor: ThreadPoolExecutor = field(default_factory=lambda: ThreadPoolExecutor(1, "steradian-explore"))
    lock: asyncio.Lock = field(default_factory=asyncio.Lock)  # one request's work at a time
    scene: object = None

    def start(self) -> None:
        """Set the variant on the worker thread (Mitsuba's calls all run there) and load the scene."""
        def init():
            from steradian import backend  # the plugins registered themselves when `steradian` was imported

            backend.set_variant(self.variant)
            if self.scene_path is not None:
                self.scene = api.load_user_scene(self.scene_path)
        self.executor.submit(init).result()


def _query(request: Request) -> dict:
    return dict(request.query_params)


async def _run(ex: Explorer, panel: str, work) -> Response:
    """``work(cancelled)`` on the worker thread unless a newer request for ``panel`` has come."""
    ticket = ex.tickets.take(panel)
    async with ex.lock:
        if ex.tickets.stale(panel, ticket):
            return Response(status_code=204)  # superseded: no work, nothing to draw
        try:
            loop = asyncio.get_running_loop()
            result = await loop.run_in_executor(ex.executor, work, lambda: ex.tickets.stale(panel, ticket))
        except SteradianError as e:
            return JSONResponse({"error": str(e)}, status_code=400)
    return JSONResponse(result)


def _bad(e: SteradianError) -> Response:
    return JSONResponse({"error": str(e)}, status_code=400)


async def _page(request):
    return _static("index.html")


async def _static_file(request):
    name = request.path_params["name"]
    return _static(name) if name in STATIC_FILES and name != "index.html" else Response("not found", 404)


async def _models(request):
    ex = request.app.state.explorer
    return JSONResponse({"models": {m: [vars(p) for p in ps] for m, ps in api.MODELS.items()},
                         "lights": list(api.LIGHTS), "segments": list(api.SEGMENTS),
                         "scene": str(ex.scene_path.name) if ex.scene_path else None,
                         "atlas_cells": len(ex.atlas), "variant": ex.variant})


async def _lobe(request):
    ex = request.app.state.explorer
    q = _query(request)
    try:
        model = q.get("model", "phong")
        params = api.model_params(model, q, own=("theta_i", "seed"))
        theta_i = api.query_float(q, "theta_i", 45.0, 0.0, 90.0)
        seed = int(api.query_float(q, "seed", 0, 0, 2 ** 31 - 1))
    except SteradianError as e:
        return _bad(e)

    def work(cancelled):
        out = api.lobe(model, params, theta_i, seed)
        out["atlas"] = atlas_verdict(ex.atlas, model, params, theta_i) if ex.atlas else None
        return out
    return await _run(ex, f"lobe:{model}", work)


async def _sphere(request):
    ex = request.app.state.explorer
    q = _query(request)
    own = ("slot", "light", "light_x", "light_y", "passes", "exposure")
    try:
        model = q.get("model", "phong")
        params = api.model_params(model, q, own=own)
        light, slot = q.get("light", "point"), q.get("slot", "a")
        x, y = (api.query_float(q, k, d, -1.0, 1.0) for k, d in (("light_x", 0.4), ("light_y", 0.5)))
        passes = int(api.query_float(q, "passes", 2, 2, api.MAX_PASSES))
        exposure = api.query_float(q, "exposure", 0.0, -20.0, 20.0)
    except SteradianError as e:
        return _bad(e)
    return await _run(ex, f"sphere:{slot}", lambda cancelled: ex.spheres.render(
        slot, model, params, light, x, y, passes, exposure, cancelled))


async def _scene(request):
    ex = request.app.state.explorer
    q = _query(request)
    if ex.scene is None:
        return _bad(SteradianError("no scene: start with `steradian explore SCENE.xml`"))
    try:
        passes = int(api.query_float(q, "passes", 2, 2, api.MAX_PASSES))
        exposure = api.query_float(q, "exposure", 0.0, -20.0, 20.0)
    except SteradianError as e:
        return _bad(e)
    return await _run(ex, "scene", lambda cancelled: ex.spheres.render(
        "scene", "", {}, "", 0.0, 0.0, passes, exposure, cancelled, scene=ex.scene))


async def _shading(request):
    ex = request.app.state.explorer
    q = _query(request)
    try:
        segments = int(api.query_float(q, "segments", 16, 1, 1024))
    except SteradianError as e:
        return _bad(e)
    return await _run(ex, "shading", lambda cancelled: api.shading(segments, cache=ex.shading_cache))


async def _lights(request):
    ex = request.app.state.explorer
    q = _query(request)
    try:
        kind = q.get("light", "warnspot")
        exponent = api.query_float(q, "exponent", 10.0, -math.inf, math.inf)
        cutoff = api.query_float(q, "cutoff_angle", 40.0, -math.inf, math.inf)
    except SteradianError as e:
        return _bad(e)
    return await _run(ex, "lights", lambda cancelled: api.lights(kind, exponent, cutoff,
                                                                 q.get("attenuation", "0,0,1")))


ROUTES = [Route("/", _page), Route("/static/{name}", _static_file), Route("/api/models", _models),
          Route("/api/lobe", _lobe), Route("/api/sphere", _sphere), Route("/api/scene", _scene),
          Route("/api/shading", _shading), Route("/api/lights", _lights)]


def _static(name: str) -> Response:
    data = resources.files(__package__).joinpath("static", name).read_bytes()
    return Response(data, media_type=STATIC_FILES[name], headers={"Cache-Control": "no-store"})


async def _server_error(request, exc) -> Response:
    return JSONResponse({"error": f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}"}, status_code=500)


def create_app(ex: Explorer) -> Starlette:
    """The ASGI application over ``ex`` (started: :meth:`Explorer.start`)."""
    app = Starlette(routes=ROUTES, exception_handlers={Exception: _server_error},
                    middleware=[Middleware(TrustedHostMiddleware, allowed_hosts=[HOST])])
    app.state.explorer = ex
    return app

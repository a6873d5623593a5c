"""``steradian explore``: its JSON API against the plugins themselves, and its page in a real browser.

One server per test process: ``python -m steradian explore --no-browser`` on a free port (the
command as a user starts it), stopped with SIGINT (Ctrl-C) at the end, which must exit 0.

The browser tests drive the page in the system's headless Chromium through Playwright
(``executable_path``: Playwright's own browser download is not used). They fail, not skip, when
the browser is missing: ``make setup`` installs it (``make chromium``). Screenshots of each panel
go to ``$STERADIAN_SCREENSHOTS`` when set (docs/img/explore/ is made that way, docs/explore.md).

Tolerances: the API's lobe and the test's own ``BSDF.eval`` run the same float32 kernel in two
processes, so they agree to float32 rounding (8 eps relative to the lobe's peak, for a different
evaluation order); the albedo is a Monte Carlo mean compared with the closed form within 4.4
standard errors (two-sided normal quantile at 1e-5) plus the quadrature's stated error.
"""

from __future__ import annotations

import http.client
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import urllib.parse
import urllib.request
from pathlib import Path

import numpy as np
import pytest

F32_EPS = float(np.finfo(np.float32).eps)
Z_BOUND = 4.4  # two-sided normal quantile at 1e-5
BROWSER = shutil.which("chromium-headless-shell") or shutil.which("chromium")
WINDOW = {"width": 1280, "height": 900}


@pytest.fixture(scope="module")
def server():
    """(base URL, process) of a running explorer; stopped with SIGINT afterwards (exit 0 checked)."""
    proc = subprocess.Popen([sys.executable, "-m", "steradian", "explore", "--no-browser"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    m = re.search(r"(http://127\.0\.0\.1:\d+/)", line)
    assert m, f"no URL printed: {line!r} {proc.stderr.read() if proc.poll() is not None else ''}"
    yield m.group(1).rstrip("/"), proc
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0 and "stopped" in err and "Traceback" not in err, err


def get(base: str, path: str, **params) -> tuple[int, dict | None]:
    url = f"{base}{path}?{urllib.parse.urlencode(params)}"
    try:
        with urllib.request.urlopen(url, timeout=120) as r:
            body = r.read()
            return r.status, json.loads(body) if body else None
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


PHONG = dict(model="phong", exponent=30, specular_reflectance=0.7, diffuse_reflectance=0.1, theta_i=45)


def _plugin_eval(model: str, params: dict, theta_i: float, theta_o: np.ndarray) -> np.ndarray:
    """f cos theta_o from Mitsuba directly, in this process: the test's independent computation."""
    import drjit as dr

    import steradian

    mi = steradian.set_variant("llvm_ad_rgb")
    d = {"type": model, **{k: ({"type": "rgb", "value": v} if k.endswith("_reflectance") else v)
                           for k, v in params.items()}}
    bsdf = mi.load_dict(d)
    n = len(theta_o)
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    t = math.radians(theta_i)
    si.wi = mi.Vector3f(math.sin(t), 0.0, math.cos(t))
    si.sh_frame = mi.Frame3f(mi.Normal3f(0.0, 0.0, 1.0))
    to = np.radians(theta_o).astype(np.float32)
    wo = mi.Vector3f(mi.Float(np.sin(to)), mi.Float(np.zeros(n, np.float32)), mi.Float(np.cos(to)))
    return np.asarray(bsdf.eval(mi.BSDFContext(), si, wo), np.float64).mean(axis=0)


@pytest.mark.parametrize("model,params", [
    ("phong", dict(exponent=30.0, specular_reflectance=0.7, diffuse_reflectance=0.1)),
    ("cooktorrance", dict(alpha=0.3, distribution="beckmann", fresnel="schlick", diffuse_reflectance=0.2,
                          specular_reflectance=0.5)),
])
def test_api_lobe_equals_the_plugins_eval(server, model, params):
    status, r = get(server[0], "/api/lobe", model=model, theta_i=30, **params)
    assert status == 200
    theta_o, value = np.array(r["theta_o"]), np.array(r["value"])
    assert len(theta_o) >= 90 and theta_o.min() == -90 and theta_o.max() == 90
    mine = _plugin_eval(model, params, 30.0, theta_o)
    tol = 8 * F32_EPS * mine.max()
    assert np.max(np.abs(value - mine)) <= tol
    # control: the same check on the lobe of another sharpness fails
    other = dict(params, **({"exponent": 35.0} if model == "phong" else {"alpha": 0.33}))
    assert np.max(np.abs(value - _plugin_eval(model, other, 30.0, theta_o))) > 100 * tol


def test_api_albedo_agrees_with_the_closed_form_within_its_standard_error(server):
    from steradian.compare import analytic

    status, r = get(server[0], "/api/lobe", **PHONG)
    assert status == 200 and r["albedo_stderr"] > 0
    cos_i = math.cos(math.radians(45))
    exact = analytic.albedo_phong(cos_i, 0.7, 30.0, 0.1)  # quadrature, error far below the MC error
    bound = Z_BOUND * r["albedo_stderr"]
    assert abs(r["albedo"] - exact) <= bound
    assert abs(r["albedo"] - analytic.albedo_phong(cos_i, 0.68, 30.0, 0.1)) > bound  # control: rho_s 0.68


def test_out_of_range_parameters_get_400_with_the_plugins_own_message(server):
    import steradian

    mi = steradian.set_variant("llvm_ad_rgb")
    with pytest.raises(Exception) as exc:
        mi.load_dict({"type": "phong", "exponent": -1.0})
    plugin_line = str(exc.value).strip().splitlines()[-1].removeprefix("ValueError: ")
    status, r = get(server[0], "/api/lobe", **dict(PHONG, exponent=-1))
    assert status == 400 and r["error"] == plugin_line
    for bad in (dict(PHONG, exponent="x"), dict(PHONG, exponnt=3), dict(PHONG, theta_i=95)):
        status, r = get(server[0], "/api/lobe", **bad)
        assert status == 400 and "\n" not in r["error"] and "Traceback" not in r["error"], r
    status, r = get(server[0], "/api/sphere", model="cooktorrance", distribution="foo")
    assert status == 400 and r["error"].startswith("cooktorrance: unknown distribution 'foo'")


def _raw(base: str, path: str, host: str) -> int:
    u = urllib.parse.urlparse(base)
    c = http.client.HTTPConnection(u.hostname, u.port, timeout=30)
    c.putrequest("GET", path, skip_host=True)
    c.putheader("Host", host)
    c.endheaders()
    status = c.getresponse().status
    c.close()
    return status


def test_host_header_must_be_the_loopback_address_it_serves(server):
    port = urllib.parse.urlparse(server[0]).port
    assert _raw(server[0], "/api/models", f"127.0.0.1:{port}") == 200  # control: the right Host passes
    for host in (f"evil.example:{port}", "evil.example", f"localhost:{port}", f"127.0.0.1.evil.example:{port}"):
        assert _raw(server[0], "/api/models", host) == 400, host


def test_only_the_pages_own_files_are_served(server):
    for path in ("/static/explore.js", "/static/explore.css", "/"):
        assert _raw(server[0], path, "127.0.0.1") == 200
    for path in ("/static/api.py", "/static/..%2fserver.py", "/static/%2e%2e/api.py", "/static/index.html.bak"):
        assert _raw(server[0], path, "127.0.0.1") == 404, path


def test_a_new_request_drops_and_cancels_stale_work(server):
    base = server[0]
    get(base, "/api/sphere", model="blinn", slot="t", passes=2)  # warm-up: compile the kernels
    results = [None] * 20

    def call(i):
        results[i] = get(base, "/api/sphere", model="blinn", slot="t", exponent=5 + i, passes=16)

    threads = [threading.Thread(target=call, args=(i,)) for i in range(20)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    done = [r for r in results if r[0] == 200]
    assert all(r[0] in (200, 204) for r in results)
    assert 1 <= len(done) <= 5, f"{len(done)} of 20 slider positions rendered"  # not 20 queued renders


def test_a_progressive_render_stops_between_passes_once_stale(mi_rgb):
    """The refinement loop asks ``cancelled`` after each pass (the server's ticket check): it stops
    there, never below the two passes a standard error needs. Control: never cancelled, it renders all."""
    from steradian.compare.explore import api

    params = api.model_params("phong", {})
    asked = []

    def cancelled():
        asked.append(1)
        return len(asked) >= 3

    r = api.SphereRenderer().render("a", "phong", params, "point", 0.4, 0.5, 32, cancelled=cancelled)
    assert r["passes"] == 4 and not r["complete"]
    assert api.SphereRenderer().render("a", "phong", params, "point", 0.4, 0.5, 8)["passes"] == 8


def test_lights_panel_plugin_matches_the_closed_form(server):
    status, r = get(server[0], "/api/lights", light="warnspot", exponent=10, cutoff_angle=40, attenuation="0,0,1")
    assert status == 200 and r["exact"]
    tol = 16 * F32_EPS  # float32 positions, cos^s and the division: a few ulps of the peak
    assert r["max_abs_diff_over_peak"] <= tol
    status, r2 = get(server[0], "/api/lights", light="attenuatedpoint", attenuation="1,0.5,1")
    assert status == 200 and r2["nonphysical"] and r2["max_abs_diff_over_peak"] <= tol
    # control: the closed form of another exponent differs from the plugin far beyond the tolerance
    from steradian.compare import analytic

    x = np.abs(np.array(r["x"]))
    wrong = analytic.irradiance_warnspot(1.0, 12.0, math.radians(40), r["height"], x)
    assert np.max(np.abs(np.array(r["measured"]) - wrong)) / max(r["measured"]) > 1e3 * tol


def test_shading_panel_reports_the_studys_measures(server):
    status, r = get(server[0], "/api/shading", segments=16)
    assert status == 200 and set(r["methods"]) == {"flat", "gouraud", "phong"}
    m = r["methods"]
    # Phong shading keeps the highlight that Gouraud shading of a coarse mesh loses (the study's finding)
    assert abs(m["phong"]["peak_ratio"] - 1) < abs(m["gouraud"]["peak_ratio"] - 1)
    assert get(server[0], "/api/shading", segments=7)[0] == 400


# --- in the browser ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def browser():
    if BROWSER is None:
        pytest.fail("no headless Chromium (chromium-headless-shell): `make setup` installs it "
                    "(`make chromium`, apt as root)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=BROWSER, headless=True)
        yield b
        b.close()


class _Watch:
    """Console errors, page errors and every request that is not to 127.0.0.1 (those are aborted)."""

    def __init__(self, page):
        self.errors, self.outside = [], []
        page.on("console", lambda m: m.type == "error" and self.errors.append(m.text))
        page.on("pageerror", lambda e: self.errors.append(str(e)))
        page.route("**/*", self._route)

    def _route(self, route):
        url = urllib.parse.urlparse(route.request.url)
        if url.scheme in ("data", "blob") or url.hostname == "127.0.0.1":
            route.continue_()
        else:
            self.outside.append(route.request.url)
            route.abort()


def _open(browser, base):
    page = browser.new_page(viewport=WINDOW)
    watch = _Watch(page)
    page.goto(base + "/")
    page.wait_for_function("document.querySelector('#albedo').textContent !== '–'", timeout=60_000)
    page.wait_for_function("document.querySelectorAll('#shading-pictures canvas').length >= 7", timeout=60_000)
    page.wait_for_function("document.querySelector('#lights-diff').textContent !== '–'", timeout=60_000)
    return page, watch


def _shots(page) -> None:
    where = os.environ.get("STERADIAN_SCREENSHOTS")
    if not where:
        return
    Path(where).mkdir(parents=True, exist_ok=True)
    page.wait_for_function("Number(document.querySelector('#sphere-b').dataset.passes) >= 16", timeout=60_000)
    for panel in ("model-form", "lobe", "sphere", "shading", "lights"):
        page.locator(f"#{panel}").screenshot(path=str(Path(where) / f"{panel.removesuffix('-form')}.png"))
    page.screenshot(path=str(Path(where) / "page.png"), full_page=True)


def test_page_loads_locally_without_errors_and_fits_1280_px(server, browser):
    page, watch = _open(browser, server[0])
    layout = page.evaluate("""() => {
        const W = document.documentElement.clientWidth, wide = [];
        for (const el of document.body.querySelectorAll('*')) {
            const r = el.getBoundingClientRect();
            if (r.right > W + 0.5) wide.push(el.tagName + '#' + el.id);
        }
        return {W, page: document.documentElement.scrollWidth, wide};
    }""")
    assert layout["W"] <= 1280 and layout["page"] <= layout["W"] and layout["wide"] == [], layout
    assert watch.errors == [] and watch.outside == []
    _shots(page)
    page.close()


def test_the_watch_sees_a_console_error_and_a_request_to_another_host(browser):
    # negative control: without it, a watch that never fires would pass every page
    page = browser.new_page()
    watch = _Watch(page)
    page.set_content("<img src='http://192.0.2.1/x.png'><script>console.error('boom')</script>")
    page.wait_for_timeout(500)
    assert "boom" in watch.errors and watch.outside == ["http://192.0.2.1/x.png"]
    page.close()


def test_choosing_a_model_shows_its_sliders(server, browser):
    page, _ = _open(browser, server[0])
    form = page.locator("#model-form")
    assert form.locator("input[name=exponent]:visible").count() == 1
    assert form.locator("input[name=alpha]:visible").count() == 0
    page.select_option("select[name=model]", "cooktorrance")
    assert form.locator("input[name=alpha]:visible").count() == 1
    assert form.locator("select[name=distribution]:visible").count() == 1
    assert form.locator("input[name=exponent]:visible").count() == 0
    page.close()


def test_a_slider_changes_the_picture_and_the_albedo_readout_is_the_apis(server, browser):
    page, _ = _open(browser, server[0])
    before = page.evaluate("[document.querySelector('#sphere-a').toDataURL(), "
                           "document.querySelector('#albedo').textContent]")
    page.locator("#model-form input[name=exponent]:visible").fill("200")
    # seconds on an idle machine; 30 s where others share it
    page.wait_for_function("(b) => document.querySelector('#sphere-a').toDataURL() !== b[0] && "
                           "document.querySelector('#albedo').textContent !== b[1]", arg=before, timeout=30_000)
    # asked only now: the API serves one user, so this request would supersede the page's own
    q = dict(model="phong", exponent=200, specular_reflectance=0.7, diffuse_reflectance=0.1, normalized="true",
             theta_i=45)
    status, r = get(server[0], "/api/lobe", **q)
    assert status == 200
    assert page.text_content("#albedo") == page.evaluate("(a) => a.toPrecision(5)", r["albedo"])
    page.close()


# --- a user's scene and the atlas (in this process) ---------------------------------------------------

def test_a_scene_naming_a_file_outside_its_folder_is_refused_before_any_port_opens(tmp_path, capsys):
    from steradian import commands as cli

    (tmp_path / "inner").mkdir()
    (tmp_path / "secret.ply").write_bytes(b"ply\n")
    bad = tmp_path / "inner" / "scene.xml"
    bad.write_text('<scene version="3.0.0"><default name="m" value="../secret.ply"/>'
                   '<shape type="ply"><string name="filename" value="$m"/></shape></scene>')
    assert cli.main(["explore", str(bad), "--no-browser"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "outside the scene's folder" in err and "../secret.ply" in err
    # control: the same scene with its mesh inside its folder passes the check
    from steradian.compare.explore import api

    (tmp_path / "inner" / "mesh.ply").write_bytes(b"ply\n")
    good = tmp_path / "inner" / "good.xml"
    good.write_text(bad.read_text().replace("../secret.ply", "mesh.ply"))
    api.check_scene_files(good)


def test_the_scene_panel_renders_the_scene_progressively(mi_rgb):
    from steradian.compare.explore import api
    from steradian.paths import scene

    s = api.load_user_scene(scene("validation/enclosure_cube.xml"))
    r = api.SphereRenderer()
    quick = r.render("scene", "", {}, "", 0.0, 0.0, 2, scene=s)
    more = r.render("scene", "", {}, "", 0.0, 0.0, 8, scene=s)
    assert quick["passes"] == 2 and more["passes"] == 8 and quick["rel_stderr"] > 0
    # the standard error falls as 1/sqrt(passes): 2x from 2 to 8 passes, within the estimates' own spread
    assert 1.2 < quick["rel_stderr"] / more["rel_stderr"] < 3.5


def test_atlas_verdict_matches_its_cell_only():
    from steradian.compare.explore.server import atlas_verdict

    cells = [{"kind": "bsdf", "plugin": "phong", "x_name": "exponent", "x": 100.0, "theta": 45.0, "pdf_x": None,
              "params": {"diffuse_reflectance": 0.0, "specular_reflectance": 1.0}, "chi2_p": 0.4, "flags": [],
              "method": "phong"},
             {"kind": "bsdf", "plugin": "phong", "x_name": "exponent", "x": 100.0, "theta": 45.0, "pdf_x": None,
              "params": {"normalized": False}, "chi2_p": 1e-9, "flags": ["chi2"],
              "method": "phong normalized=false"}]
    mine = {"exponent": 100.0, "diffuse_reflectance": 0.1, "specular_reflectance": 0.7, "normalized": True}
    v = atlas_verdict(cells, "phong", mine, 45.0)
    assert v["passes"] and v["chi2_p"] == 0.4 and v["cell"]["method"] == "phong"
    assert not atlas_verdict(cells, "phong", dict(mine, normalized=False), 45.0)["passes"]
    assert atlas_verdict(cells, "phong", mine, 44.0) is None and atlas_verdict(cells, "blinn", mine, 45.0) is None

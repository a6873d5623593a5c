"""Every HTML report opened in a real (headless) browser at a 1280 px window.

Needs a headless Chromium (``chromium-headless-shell`` or ``chromium``;
``make setup`` installs it on Debian as root) and fails, not skips, without
one. For each report (compare, validate --quick on a
few cases, a small shading study, a small gallery, a three-cell stability atlas, the spectral study on two lights) a script injected into a
copy of the page records, after the load event, every element whose box
reaches past the viewport's right edge or that scrolls sideways, and every
image that did not load; Chromium's ``--dump-dom`` returns that record. A
screenshot of each page is saved beside the reports (set
``STERADIAN_SCREENSHOTS=DIR`` to keep them, e.g. for docs/img/). Negative
controls: a page with a table wider than the window and a broken image must
be reported as such.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from steradian import commands as cli
from steradian.paths import scene

WINDOW = (1280, 900)
BROWSERS = ("chromium-headless-shell", "chromium", "chromium-browser")
BROWSER = next((shutil.which(b) for b in BROWSERS if shutil.which(b)), None)


@pytest.fixture(autouse=True)
def _browser_installed():
    """Fail, not skip, without a browser: `make setup` installs one where it can (a skip here would
    mean the reports are never checked on a machine that lacks it)."""
    if BROWSER is None:
        pytest.fail("no headless Chromium (chromium-headless-shell or chromium) installed; `make setup` "
                    "(`make chromium`) installs it on Debian as root")

#: Injected before </body>: what overflows the window and which images failed, as JSON in <pre id=layout-check>.
CHECK_SCRIPT = """<script>
window.addEventListener("load", () => {
  const W = document.documentElement.clientWidth;
  const out = {viewport: W, page: document.documentElement.scrollWidth, wide: [], broken: []};
  for (const el of document.body.querySelectorAll("*")) {
    const r = el.getBoundingClientRect();
    const scrolls = el.scrollWidth > el.clientWidth + 1 && getComputedStyle(el).overflowX !== "visible";
    if (r.right > W + 0.5 || scrolls)
      out.wide.push(el.tagName + " right=" + Math.round(r.right) + " " + (el.textContent || "").slice(0, 50));
  }
  for (const img of document.images)
    if (!(img.complete && img.naturalWidth > 0)) out.broken.push(img.alt || img.src.slice(0, 40));
  const pre = document.createElement("pre");
  pre.id = "layout-check";
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""


def _chromium(*args: str, timeout: float = 60) -> str:
    cmd = [BROWSER, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
           f"--window-size={WINDOW[0]},{WINDOW[1]}", "--virtual-time-budget=10000", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False).stdout


def layout_check(page: Path) -> dict:
    """The injected script's record for ``page`` (see the module docstring)."""
    probe = page.with_name(page.stem + ".layout-check.html")
    probe.write_text(page.read_text(encoding="utf-8").replace("</body>", CHECK_SCRIPT + "</body>"), encoding="utf-8")
    dom = _chromium("--dump-dom", probe.as_uri())
    probe.unlink()
    m = re.search(r'<pre id="layout-check">(.*?)</pre>', dom, re.S)
    assert m, f"the browser returned no layout record for {page}: {dom[:300]!r}"
    return json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&").replace("&lt;", "<")
                      .replace("&gt;", ">"))


def screenshot(page: Path, name: str, height: int = 1600) -> Path:
    """A PNG of the page's top ``height`` px at the window's width (kept in STERADIAN_SCREENSHOTS if set)."""
    where = Path(os.environ.get("STERADIAN_SCREENSHOTS") or page.parent)
    where.mkdir(parents=True, exist_ok=True)
    png = where / f"{name}.png"
    _chromium(f"--window-size={WINDOW[0]},{height}", f"--screenshot={png}", page.as_uri())
    return png


@pytest.fixture(scope="module")
def reports(tmp_path_factory) -> dict[str, Path]:
    """The four kinds of report, each small (validate without its studies: their charts are fixed-size images)."""
    d = tmp_path_factory.mktemp("reports")
    enclosure = str(scene("validation/enclosure_cube.xml"))
    for name, seed in (("a", "1"), ("b", "2")):
        assert cli.main(["render", enclosure, "-D", "res=24", "--spp", "64", "--passes", "4", "--seed", seed,
                         "-o", str(d / f"{name}.exr"), "--no-progress", "--no-preview"]) == 0
    assert cli.main(["compare", str(d / "a.exr"), str(d / "b.exr"), "-o", str(d / "compare")]) == 0
    assert cli.main(["validate", "--quick", "--cases", "point_plane,solid_angle_sphere,lambertian_disk",
                     "-o", str(d / "validate"), "--no-progress", "--no-studies"]) == 0
    assert cli.main(["shading", "icosphere", "quad", "--levels", "1", "--res", "16", "--spp", "4",
                     "--reference-spp", "16", "-o", str(d / "shading")]) == 0
    assert cli.main(["gallery", "--scenes", "demo/glass,lights/warnspot,validation/point_plane", "--size", "24",
                     "--spp", "4", "-o", str(d / "gallery"), "--no-progress"]) == 0
    _stability_report(d / "stability")
    assert cli.main(["spectral", "--quick", "--illuminants", "FL11,D65", "-o", str(d / "spectral"),
                     "--no-progress"]) == 0
    return {k: d / k / "index.html" for k in KINDS}


KINDS = ("compare", "validate", "shading", "gallery", "stability", "spectral")


def _stability_report(directory: Path) -> None:
    """The atlas's page from three cells (one BSDF, two point lights): its findings table has long texts
    in fixed column shares (compare/stability/report.py TABLE_WIDTHS), the layout this checks."""
    import steradian
    from steradian.compare import stability as st

    steradian.set_variant("llvm_ad_rgb")
    point = (("attenuation", (0.0, 0.0, 1.0)), ("plugin", "point"), ("position", (0.0, 0.0, 0.0)))
    cells = [st.BsdfCell("phong normalized=false", "phong", (("diffuse_reflectance", 0.0), ("normalized", False),
                         ("specular_reflectance", 1.0)), "exponent", 1.0, 0.0, seed=7, **st.SAMPLES["quick"]),
             *(st.LightCell("point (Mitsuba)", "point", r, params=point, samples=16) for r in (1.0, 1e-20))]
    results = [st.run_cell(c) for c in cells]
    bounds = st.judge(results)
    meta = {"command": "test", "mode": "test", "variant": "llvm_ad_rgb", "seed": 7, "seconds": 1.0,
            "machine": st.machine(), "date": "today", "versions": {}}
    st.write_outputs(results, directory, meta, bounds)


@pytest.mark.parametrize("kind", KINDS)
def test_report_fits_a_1280_px_window_and_every_image_loads(reports, kind):
    record = layout_check(reports[kind])
    assert record["viewport"] <= WINDOW[0]
    assert record["wide"] == [], f"{kind}: elements wider than the {record['viewport']} px window: {record['wide']}"
    assert record["page"] <= record["viewport"], record
    assert record["broken"] == [], f"{kind}: images that did not load: {record['broken']}"
    png = screenshot(reports[kind], f"report-{kind}")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_check_sees_a_page_too_wide_and_a_broken_image(tmp_path):
    # Negative control: without it, a check that never fires would pass every report.
    page = tmp_path / "bad.html"
    page.write_text("<!DOCTYPE html><html><body><table><tr><td style='white-space:nowrap'>" + "wide " * 600
                    + "</td></tr></table><img alt='missing' src='data:image/png;base64,AAAA'></body></html>")
    record = layout_check(page)
    assert any(w.startswith("TABLE") for w in record["wide"]) and record["page"] > record["viewport"]
    assert record["broken"] == ["missing"]

"""``steradian stability`` (compare/stability/): a tiny sweep of known-good and known-bad cells.

Each check says why it can fail: the known-bad cells are negative controls for the
energy and chi-square checks (an un-normalized lobe that must gain energy, a pdf of
the wrong exponent that chi-square must reject). Monte Carlo verdicts use the Sidak
bound of :func:`steradian.compare.stability.judge` (z from the standard error of the
mean sample weight); float32 tolerances are those of the cells (documented there).
"""

from __future__ import annotations

import functools
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from steradian.compare import stability as st
from steradian.compare.stability import arrays, harness, warp
from steradian.compare.stability import bsdf as bsdf_measure
from steradian.compare.stability import tolerances
from steradian.compare.stability.findings import figure as findings_figure
from steradian.compare.stability.judge import bsdf_flags

LOBE = (("diffuse_reflectance", 0.0), ("specular_reflectance", 1.0))
QUICK = st.SAMPLES["quick"]


def bsdf_cell(method, plugin, params, x_name, x, theta, **kw):
    return st.BsdfCell(method, plugin, tuple(sorted(params)), x_name, x, theta, seed=7, **{**QUICK, **kw})


@pytest.fixture(scope="module")
def judged():
    import steradian
    steradian.set_variant("llvm_ad_rgb")
    cells = {
        "good": bsdf_cell("phong", "phong", LOBE, "exponent", 10.0, 45.0),
        "classic": bsdf_cell("phong normalized=false", "phong", LOBE + (("normalized", False),), "exponent", 1.0, 0.0),
        "blinn_smith": bsdf_cell("cooktorrance blinn/smith/conductor", "cooktorrance",
                                 (("distribution", "blinn"), ("masking", "smith")), "alpha", 0.5, 89.9),
        "wrong_pdf": st.control_cells(seed=7)[0],
        "spot": st.LightCell("warnspot", "warnspot", 10.0, 91.0, seed=3, samples=200_000),
        "point": st.LightCell("point (Mitsuba)", "point", 1e-20, params=(("attenuation", (0.0, 0.0, 1.0)),
                              ("plugin", "point"), ("position", (0.0, 0.0, 0.0))), samples=64),
    }
    results = {k: st.run_cell(c) for k, c in cells.items()}
    bounds = st.judge(list(results.values()))
    return cells, results, bounds


def test_known_good_cell_passes(judged):
    _, r, _ = judged
    good = r["good"]
    assert good["flags"] == [], good
    # Lafortune & Willems' lobe at 45 deg: the quadrature and the sample weights agree.
    assert abs(good["albedo_mc"] - good["albedo_quad"]) <= 4 * good["albedo_se"]


def test_classic_phong_gains_energy_and_is_labelled(judged):
    # rho_s cos^n with n = 1: albedo 2 pi / 3 = 2.09 at normal incidence (the closed form).
    _, r, bounds = judged
    c = r["classic"]
    assert "energy gain" in c["flags"] and c["labelled"]
    assert abs(c["albedo_mc"] - 2.0943951) <= bounds["z_bound"] * c["albedo_se"] + 1e-5


def test_blinn_distribution_with_smith_masking_gains_energy_and_is_labelled(judged):
    _, r, _ = judged
    c = r["blinn_smith"]
    assert "energy gain" in c["flags"]
    assert "gains energy" in c["labelled"]


def test_wrong_pdf_fails_chi_square(judged):
    _, r, _ = judged
    assert "chi2" in r["wrong_pdf"]["flags"]
    assert r["good"]["chi2_p"] >= st.CHI2_LEVEL  # the same harness passes the right pdf


def test_warnspot_beyond_90_degrees_matches_the_clamped_closed_form(judged):
    _, r, _ = judged
    spot = r["spot"]
    assert abs(spot["flux_closed"] - st.warn_flux(10.0, 90.0)) < 1e-15  # max(cos, 0): as theta_c = 90
    for key in ("flux", "flux_eval", "flux_lt"):
        assert abs(spot[key + "_rel_err"]) <= spot[key + "_tol"], key


def test_point_light_overflow_is_right_not_a_bad_value(judged):
    # 1/r^2 at r = 1e-20 m is 1e40, beyond float32's 3.4e38: +inf is the right float32 answer there
    # (Mitsuba's point returns it); counted as overflow, not as a bad value
    _, r, _ = judged
    assert r["point"]["overflow"] == 64 and r["point"]["inf"] == 0 and r["point"]["flags"] == []


def test_cells_are_pure_functions_of_their_parameters(judged):
    cells, r, _ = judged
    again = st.run_cell(cells["good"])
    for key in ("chi2_p", "albedo_mc", "albedo_quad", "reciprocity_err"):
        assert again[key] == r["good"][key], key


def test_outputs_are_strict_json_and_html_without_nan(judged, tmp_path):
    _, r, bounds = judged
    meta = {"command": "test", "mode": "test", "variant": "llvm_ad_rgb", "seed": 7, "seconds": 1.0,
            "machine": st.machine(), "date": "today", "versions": {}}
    results = list(r.values())
    results[0] = {**results[0], "albedo_quad": float("nan")}  # a non-finite figure must become null
    out = st.write_outputs(results, tmp_path, meta, bounds)

    def refuse(name):
        raise ValueError(f"non-JSON constant {name}")
    doc = json.loads(out["json"].read_text(), parse_constant=refuse)
    assert doc["cells"][0]["albedo_quad"] is None
    assert doc["table"]["headers"] == st.TABLE_HEADERS and doc["table"]["rows"]
    text = out["html"].read_text()
    assert "<img src='data:image/png;base64," in text  # self-contained
    assert not re.search(r"\bnan\b|\binf(inity)?\b", text, re.IGNORECASE)
    assert (tmp_path / "stability.md").is_file()


def test_sweep_runs_cells_in_worker_processes():
    cells = [st.LightCell("point (Mitsuba)", "point", r, params=(("attenuation", (0.0, 0.0, 1.0)),
                          ("plugin", "point"), ("position", (0.0, 0.0, 0.0))), samples=16) for r in (1.0, 0.0)]
    res = st.run_sweep(cells, "llvm_ad_rgb", workers=2)
    assert [x["x"] for x in res] == [1.0, 0.0]
    assert res[0]["rel_err"] <= res[0]["rel_tol"] and res[1]["overflow"] == 16 and res[1]["wrong"] == 0


@pytest.mark.parametrize("args,word", [(["--seed", "-1"], "--seed"), (["--workers", "0"], "--workers"),
                                       (["--variant", "nope"], "--variant"), (["--variant", "scalar_rgb"], "--variant"),
                                       (["--variant", "llvm_ad_spectral"], "--variant"), (["-o", "FILE"], "-o")])
def test_bad_option_is_one_line_and_writes_nothing(tmp_path, capsys, args, word):
    from steradian.commands import main
    (tmp_path / "FILE").write_text("x")
    args = [str(tmp_path / "FILE") if a == "FILE" else a for a in args]
    out = ["-o", str(tmp_path / "out")] if "-o" not in args else []
    assert main(["stability", *args, *out]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0] and err[0].startswith("steradian: error:")
    assert not (tmp_path / "out").exists() and (tmp_path / "FILE").read_text() == "x"


# --- each symptom is detected (a cell that shows it, and one that does not) -----------------------

def point_cell(plugin, r, pos=(0.0, 0.0, 0.0), samples=256):
    return st.LightCell(f"{plugin} test", "point", r, params=(("attenuation", (0.0, 0.0, 1.0)), ("plugin", plugin),
                                                              ("position", pos)), seed=11, samples=samples)


def judged_cells(cells):
    results = [st.run_cell(c) for c in cells]
    st.judge(results)
    return results


def test_weight_bias_is_detected(mi_rgb):
    """Mitsuba's Beckmann visible-normal sampler at 89.9 deg: mean weight 0.951 against the quadrature
    0.954 (docs/stability.md); GGX at the same cell is the control."""
    beck, ggx = judged_cells([bsdf_cell("roughconductor beckmann (Mitsuba)", "roughconductor",
                                        (("distribution", d), ("material", "none")), "alpha", 0.01, 89.9)
                              for d in ("beckmann", "ggx")])
    assert st.Symptom.WEIGHT_BIAS in beck["flags"], beck["consistency_z"]
    assert st.Symptom.WEIGHT_BIAS not in ggx["flags"], ggx["consistency_z"]


def test_pdf_integral_and_pdf_below_the_horizon_are_detected(judged):
    """Mitsuba's roughplastic returns pdf() > 0 below the horizon (1/(4 pi) at alpha 1, normal incidence),
    so its pdf integrates to 1.4; the known-good Phong cell is the control."""
    (plastic,) = judged_cells([bsdf_cell("roughplastic ggx (Mitsuba)", "roughplastic", (("distribution", "ggx"),),
                                         "alpha", 1.0, 0.0)])
    assert {"pdf integral > 1", "pdf > 0 below the horizon"} <= set(plastic["flags"])
    assert abs(plastic["pdf_below"] - 0.5) < 0.01  # half the sphere at 1/(4 pi): 0.5, the quadrature's error
    _, r, _ = judged
    assert r["good"]["pdf_below"] == 0 and r["good"]["pdf_integral"] <= st.PDF_INTEGRAL_MAX


def test_reciprocity_check_detects_an_asymmetric_bsdf(mi_rgb):
    """The cells' reciprocity figure on a stand-in BSDF f = (1 + k wi.z) / pi: k = 0.5 is not reciprocal
    (error 0.5 / 1.5 of the peak at most), k = 0 (Lambert) is, to float32."""
    import drjit as dr


    mi = mi_rgb

    class StandIn:
        def __init__(self, k):
            self.k = k

        def eval(self, ctx, si, wo):
            return mi.Color3f((1.0 + self.k * si.wi.z) / math.pi * dr.maximum(wo.z, 0.0))

    wi = arrays.direction(30.0)
    sampled = np.random.default_rng(1).normal(size=(64, 3))
    sampled[:, 2] = np.abs(sampled[:, 2])
    sampled /= np.linalg.norm(sampled, axis=1, keepdims=True)
    err, tol, _ = bsdf_measure.reciprocity(mi, dr, StandIn(0.5), wi, sampled, 3, 1.0)
    assert err > 0.1 and err > tol
    err0, tol0, _ = bsdf_measure.reciprocity(mi, dr, StandIn(0.0), wi, sampled, 3, 1.0)
    assert err0 <= tol0


def test_judge_flags_each_symptom():
    """The flags from figures (no rendering): each bad figure is flagged; the same cell with good
    figures is not (the control)."""
    good_bsdf = {"kind": "bsdf", "chi2_p": 0.5, "chi2_harness_fail": False, "pdf_integral": 0.99, "pdf_below": 0.0,
                 "sample_pdf_zero": 0, "albedo_mc": 0.9, "albedo_se": 0.001, "albedo_quad": 0.9, "quad_err": 1e-6,
                 "reciprocity_err": 0.0, "reciprocity_tol": 1e-5, "nan": 0, "inf": 0, "neg": 0}
    good_area = {"kind": "light", "light": "area", "hits": 5000, "bias_z": 0.1, "firefly_ratio": 1.2,
                 "nan": 0, "inf": 0, "neg": 0}
    good_spot = {"kind": "light", "light": "warnspot", "chi2_p": 0.7, "chi2_harness_fail": False, "outside_cone": 0,
                 **{k + suffix: v for k in ("flux", "flux_eval", "flux_lt") for suffix, v in (("_rel_err", 0.0),
                                                                                          ("_tol", 1e-6))},
                 "nan": 0, "inf": 0, "neg": 0}
    cases = [(good_bsdf, {"nan": 1}, st.Symptom.BAD_VALUES),
             (good_bsdf, {"sample_pdf_zero": 3}, "samples where pdf() = 0"),
             # a Warn spot whose p is fine but a ray fell in a cell of expected frequency 0
             (good_spot, {"chi2_harness_fail": True}, "chi2"),
             (good_bsdf, {"albedo_mc": None}, "albedo not finite"), (good_bsdf, {"albedo_mc": 1.5}, "energy gain"),
             (good_area, {"bias_z": 50.0}, "biased"), (good_area, {"hits": 0}, "no light found")]
    for base, bad, flag in cases:
        results = [dict(base), {**base, **bad}]
        st.judge(results)
        assert results[0]["flags"] == [] and flag in results[1]["flags"], (flag, results)


def test_compensated_cells_are_judged_by_their_sample_standard_error():
    """Energy compensation's weights are bounded (its lobe is sampled in proportion to
    (1 - E(mu_o)) mu_o; tests/test_cooktorrance.py::test_compensated_weights_are_bounded), so its
    cells are judged as every other: a mean weight 3 % high with a standard error of 1e-3 is an
    energy gain and disagrees with a quadrature reading 1, even where the largest weight was 1e4
    (the heavy-tailed path that judged such cells by the quadrature and a variance bound is gone);
    the same cell within its standard error passes (the control)."""
    base = {"kind": "bsdf", "chi2_p": 0.5, "chi2_harness_fail": False, "pdf_integral": 0.99, "pdf_below": 0.0,
            "sample_pdf_zero": 0, "albedo_mc": 1.03, "albedo_se": 0.001, "albedo_max": 1e4, "albedo_samples": 1 << 18,
            "albedo_quad": 1.0, "quad_err": 1e-6, "reciprocity_err": 0.0, "reciprocity_tol": 1e-5,
            "nan": 0, "inf": 0, "neg": 0, "x_name": "alpha", "x": 1e-4, "theta": 89.9,
            "params": {"distribution": "ggx", "energy_compensation": True}}
    within = {**base, "albedo_mc": 1.002}
    results = [base, within]
    st.judge(results)
    assert "energy gain" in base["flags"] and st.Symptom.WEIGHT_BIAS in base["flags"], base
    assert within["flags"] == [], within
    assert "albedo_se_bound" not in base and "albedo 1.03 +- 0.001" in findings_figure([base], "energy gain")


def test_the_page_says_when_other_work_shared_the_machine():
    import os
    cores = os.cpu_count() or 1
    idle = st.load_note((0.5, 0.5, 0.5), (cores, cores, cores - 0.5), 900.0)  # the sweep's own workers
    busy = st.load_note((0.5, 0.5, 0.5), (cores + 3.0, cores + 3.0, cores + 2.5), 900.0)
    assert "load average" in idle and "shared" not in idle
    assert "shared with other work" in busy and f"{cores + 2.5:.1f} over the last 15 minutes" in busy
    # a 4-minute run on an idle machine after busy ones: the 5-minute figure, not the 15-minute one
    short = st.load_note((1.4, 3.0, 4.6), (cores, cores, cores + 2.6), 271.0)
    assert "over the last 5 minutes" in short and "shared" not in short


def test_point_light_near_the_light_is_right_or_inf(mi_rgb):
    """attenuatedpoint is right (or +inf past float32) down to r = 0, with no zeros; a wrong value is
    flagged (the control: the same cell's figures with 3 receivers wrong, or 1 % off)."""
    ours = judged_cells([point_cell("attenuatedpoint", r) for r in (1e-10, 1e-18, 1e-25, 0.0)])
    assert all(r["flags"] == [] and r["zero"] == 0 for r in ours), [(r["x"], r["flags"]) for r in ours]
    assert ours[2]["overflow"] == 256  # 1/r^2 = 1e50: +inf, right
    for bad in ({"wrong": 3}, {"rel_err": 0.01}):
        results = [{**ours[0], **bad}]
        st.judge(results)
        assert "1/r^2 error" in results[0]["flags"], bad


def test_float32_positions_are_flagged(mi_rgb):
    """The light at (1, 2, 3): at 1e-3 m the float32 receiver positions move E r^2 / I by about 1e-4 of
    the nominal r (the light is right for the rounded positions); at 1 m not (the control)."""
    near, far = judged_cells([point_cell("attenuatedpoint", r, pos=(1.0, 2.0, 3.0)) for r in (1e-3, 1.0)])
    assert near["flags"] == [st.Symptom.FLOAT32_POSITIONS] and near["position_err"] > tolerances.POSITION_TOLERANCE
    assert far["flags"] == []


def test_point_light_far_side_is_right_subnormal_or_flagged(mi_rgb):
    """Beyond 9.2e18 m 1/r^2 is below float32's smallest normal number: attenuatedpoint returns its float32
    rounding (subnormal at 1e20 and 1e22 m, 0 at 1e25 m, where 1e-50 rounds to 0), flagged as underflow
    (measure irradiance refuses there); Mitsuba's point returns 0 from 2e19 m, where float32 holds 1e-40
    (its r^2 overflows): a 1/r^2 error. The control: 1e18 m is right and not flagged; a subnormal value
    off by more than a few ulps of 2^-149 is wrong (the negative control). Run as the atlas runs them, in a
    spawned worker with one Dr.Jit thread: in a process with Dr.Jit's thread pool, subnormal results may be
    flushed to 0 (attenuatedpoint then read 0 at 1e20 m too; measure irradiance refuses there either way)."""
    cells = [point_cell("attenuatedpoint", r) for r in (1e18, 1e20, 1e22, 1e25)]
    cells.append(st.LightCell("point (Mitsuba), light at origin", "point", 1e20,
                              params=point_cell("point", 1e20).params, seed=11, samples=256))
    *ours, mitsuba = st.run_sweep(cells, workers=1)
    st.judge([*ours, mitsuba])
    assert ours[0]["flags"] == [] and ours[0]["subnormal"] == 0
    for r in ours[1:]:
        assert r["flags"] == [st.Symptom.FLOAT32_UNDERFLOW] and r["wrong"] == 0 and r["zero"] == 0, (r["x"], r["flags"])
        assert r["subnormal"] == r["receivers"]
    assert ours[3]["value_median"] == 0.0 and ours[1]["value_median"] > 0.0
    assert "1/r^2 error" in mitsuba["flags"] and mitsuba["zero"] == mitsuba["receivers"]
    rows = [row for row in st.findings([mitsuba, *ours]) if row[0].startswith("point")]
    assert "value 0 from r = 1e+20 m on" in rows[0][3] and "MAX_DISTANCE" in rows[0][4], rows
    results = [{**ours[1], "subnormal": 0, "wrong": 3}]  # the same cell with 3 receivers wrong
    st.judge(results)
    assert "1/r^2 error" in results[0]["flags"]


def test_bsdf_sampling_misses_a_small_area_light(mi_rgb):
    """A 1 mm disk at 1 m: sampling the diffuse receiver's BSDF finds it in none of 65536 samples; sampling
    the emitter is unbiased (the control)."""
    bsdf, emitter = judged_cells([st.LightCell(f"disk, {t}", "area", 1e-3, params=(("technique", t),), seed=5)
                                  for t in ("bsdf", "emitter")])
    assert "no light found" in bsdf["flags"] and bsdf["hits"] == 0
    assert emitter["flags"] == [] and emitter["hits"] > 0


def lobe_cell(tech, radius, lobe=0):
    label, bsdf = st.SHARP_LOBES[lobe]
    return st.LightCell(f"sharp lobe, {tech} sampling: {label}", "lobe", radius,
                        params=(("bsdf", bsdf), ("technique", tech)), seed=13)


def test_sharp_lobe_under_a_small_light_needs_emitter_samples_and_mis_holds(mi_rgb):
    """Phong at exponent 1000 (lobe about 0.03 rad wide) seen at 45 deg, a disk in the mirror direction at
    1 m, Mitsuba's direct integrator, 4096 pixels x 16 spp. Under a 1 mm disk BSDF sampling alone finds the
    light in 25 of 65536 samples at this seed: fireflies (a pixel 164 times the mean, over the 10 flagged); emitter
    sampling and MIS are unbiased against the quadrature of eval over the disk with no fireflies (the
    control). Under a 0.1 m disk, wider than the lobe, BSDF sampling wins: its relative variance per sample
    is under a tenth of emitter sampling's (0.008 against 1.5 measured), and MIS stays unbiased. The
    negative control: a reference 1 % off is flagged as biased (the MIS standard error is 2e-6 relative)."""
    cells = [lobe_cell(t, r) for r in (1e-3, 0.1) for t in ("emitter", "bsdf", "mis")]
    small, big = judged_cells(cells[:3]), judged_cells(cells[3:])
    em, bsdf, mis = small
    assert "fireflies" in bsdf["flags"] and bsdf["hits"] < st.MIN_HITS, bsdf["flags"]
    assert em["flags"] == [] and mis["flags"] == [], (em["flags"], mis["flags"])
    assert em["rel_variance"] < 1e-3 * bsdf["rel_variance"]
    em, bsdf, mis = big
    assert all(r["flags"] == [] for r in big), [r["flags"] for r in big]
    assert bsdf["rel_variance"] < 0.1 * em["rel_variance"], (bsdf["rel_variance"], em["rel_variance"])
    rows = st.findings(small + big)
    (row,) = [r for r in rows if r[2] == "fireflies"]
    assert row[0].startswith("sharp lobe, bsdf") and "test_sharp_lobe_under_a_small_light" in row[4], row
    assert any(r[0].startswith("sharp lobe, mis") and r[2].startswith("none") for r in rows), rows
    off = [{**small[2], "exact": 1.01 * small[2]["exact"],
            "bias_z": (small[2]["mean"] - 1.01 * small[2]["exact"]) / small[2]["stderr"]}]
    st.judge(off)
    assert "biased" in off[0]["flags"]


def test_measurements_sample_small_area_lights(mi_rgb):
    """steradian's probes (and the irradiance maps: the same steradian.estimators.irradiance_at) never
    rely on BSDF sampling for area lights: under a 1 mm disk at 1 m, where BSDF sampling finds nothing
    (test above), both light_sampling modes agree with pi L R^2 / (R^2 + h^2) (Howell's view factor):
    the default exactly (float32), the MIS estimator with emitter sampling within 4 standard errors."""
    from steradian import probes
    from steradian.compare import analytic

    mi = mi_rgb
    radius = 1e-3
    radiance = (radius ** 2 + 1.0) / (math.pi * radius ** 2)  # 1 W m^-2 on the axis at 1 m
    T = mi.ScalarTransform4f
    scene = mi.load_dict({"type": "scene", "lamp": {
        "type": "disk", "to_world": T().translate([0.0, 0.0, 1.0]) @ T().rotate([1.0, 0.0, 0.0], 180.0)
        @ T().scale([radius, radius, 1.0]), "emitter": {"type": "area", "radiance": {"type": "rgb", "value": radiance}}}})
    exact = float(analytic.irradiance_disk(radiance, radius, 1.0))
    p, n = np.array([[0.0, 0.0, 0.0]]), np.array([[0.0, 0.0, 1.0]])
    default = probes.irradiance_probes(scene, p, n, spp=16, passes=2)
    assert abs(default.value[0, 0] / exact - 1.0) < 1e-4, default.value
    mis = probes.irradiance_probes(scene, p, n, spp=4096, passes=8, light_sampling="area", seed=2)
    assert abs(mis.value[0, 0] - exact) <= 4 * mis.stderr[0, 0] + 1e-4 * exact, (mis.value, mis.stderr)
    assert mis.stderr[0, 0] < 0.05 * exact  # found the light (BSDF sampling alone reads 0)


def test_grazing_chi2_failure_is_split_into_harness_and_sampler(mi_rgb):
    """A grazing cell that fails chi-square is re-tested with an exact lobe of its shape (von Mises-Fisher
    half vectors, its own pdf) on its grid: Cook-Torrance Beckmann at alpha 1e-4, 89.9 deg fails and so
    does the exact lobe on both grids (the harness: reflected at 89.9 deg the lobe is 2 cos(theta_i) alpha
    = 3.5e-7 rad wide across the plane of incidence, 6 float32 ulps); Mitsuba's roughplastic at alpha
    0.1, 85 deg fails where the exact lobe passes, on fresh samples and with the pdf integrated on finer
    nodes (the sampler: its pdf is not its samples' density, as below the horizon). A cell that passes
    is not re-tested."""
    narrow, plastic, soft = judged_cells([
        bsdf_cell("cooktorrance beckmann/smith/conductor", "cooktorrance",
                  (("distribution", "beckmann"), ("masking", "smith")), "alpha", 1e-4, 89.9),
        bsdf_cell("roughplastic ggx (Mitsuba)", "roughplastic", (("distribution", "ggx"),), "alpha", 0.1, 85.0),
        bsdf_cell("phong", "phong", LOBE, "exponent", 100.0, 89.9)])
    assert "chi2" in narrow["flags"] and narrow["chi2_cause"] == "harness" and not narrow["control_ok"]
    assert not narrow["control_fine_ok"]
    assert "chi2" in plastic["flags"] and plastic["chi2_cause"] == "sampler" and plastic["control_ok"]
    assert not plastic["integrated_ok"]  # a real mismatch is not explained away by a finer integration
    # at 89.9 deg its pdf's mass below the horizon lies in a band 1.7e-3 deep, which the finer rules
    # integrate to a mass that 1e6 samples do not resolve (p 0.36 with 160 x 160 nodes at seed 0 of the
    # quick grid): the harness's pdf below the horizon (no sample can go there) keeps it a sampler finding
    (grazing,) = judged_cells([bsdf_cell("roughplastic ggx (Mitsuba)", "roughplastic", (("distribution", "ggx"),),
                                         "alpha", 0.1, 89.9)])
    assert grazing["chi2_cause"] == "sampler" and grazing["chi2_pdf_below"] > 0, grazing
    assert "chi2" not in soft["flags"] and "chi2_cause" not in soft
    rows = st.findings([narrow, plastic])
    assert {r[2] for r in rows} >= {st.CHI2_CAUSES["harness"], st.CHI2_CAUSES["sampler"]}


def _cause_of(cell, grid=None, pdf_x=None):
    """harness.chi2_cause of ``cell`` (on ``grid``, default the cell's; its samples
    judged against the pdf of exponent ``pdf_x`` if given: a wrong pdf, the negative control)."""
    import drjit as dr
    import mitsuba as mi

    bsdf = mi.load_dict(cell.bsdf_dict())
    pdf_bsdf = mi.load_dict(cell.bsdf_dict(pdf_x)) if pdf_x is not None else bsdf
    grid = grid or warp.bsdf_grid(cell.theta, cell.n_eff())
    return harness.chi2_cause(mi, dr, bsdf, pdf_bsdf, arrays.direction(cell.theta), grid, cell)


def test_a_step_in_the_pdf_is_the_harness_integration_not_the_sampler(mi_rgb):
    """Phong at exponent 0 is the uniform hemisphere about the mirror direction: its pdf steps on the great
    circle perpendicular to it, which at 89.9 deg no row of the grid follows, and the harness's 10 x 10
    trapezoid nodes per cell miss part of the step. An exact sampler with the same step (Mitsuba's
    warp.square_to_uniform_hemisphere about the mirror direction, pdf 1/(2 pi)) fails the harness there
    too and passes with 80 x 80 and 160 x 160 nodes; Phong's fresh run fails, the same samples pass with
    both: "harness integration". Negative control: the same samples against the pdf of exponent 0.3 (a
    wrong pdf) still fail with 80 x 80 nodes ("sampler")."""
    import drjit as dr
    import mitsuba as mi

    theta = 89.9
    wi = arrays.direction(theta)
    frame = mi.Frame3f(mi.Vector3f(-wi[0], -wi[1], wi[2]))

    def sample_func(s):
        wo = frame.to_world(mi.warp.square_to_uniform_hemisphere(mi.Point2f(s[1], s[2])))
        return dr.select(wo.z > 0, wo, mi.Vector3f(0.0, 0.0, 1.0)), dr.select(wo.z > 0, 1.0, 0.0)

    def pdf_func(wo):
        return dr.select((wo.z > 0) & (frame.cos_theta(frame.to_local(wo)) > 0), 1.0 / (2.0 * math.pi), 0.0)

    grid = warp.bsdf_grid(theta, 1.0)
    coarse, *fine = (harness.run_chi2(grid, sample_func, pdf_func, 2_000_000, 3, ires=i)
                     for i in (harness.CHI2_IRES, *harness.CHI2_IRES_FINE))
    assert not coarse["chi2_ok"] and all(f["chi2_ok"] for f in fine), (coarse, fine)
    cell = bsdf_cell("phong", "phong", LOBE, "exponent", 0.0, theta, chi2_samples=1_000_000)
    phong = _cause_of(cell)
    assert phong["control_ok"] and not phong["retest_ok"] and phong["integrated_ok"], phong
    assert phong["chi2_cause"] == "harness integration"
    wrong = _cause_of(cell, pdf_x=0.3)
    assert wrong["control_ok"] and not wrong["integrated_ok"] and wrong["chi2_cause"] == "sampler", wrong
    row = st.findings([{**st.run_cell(cell), **phong, "flags": ["chi2"]}])[0]
    assert row[2] == st.CHI2_CAUSES["harness integration"] and row[4].startswith("none needed"), row


def _full_cell(method, alpha, theta):
    (cell,) = [c for c in st.bsdf_cells("full") if c.method == method and c.x == alpha and c.theta == theta]
    return cell


@functools.lru_cache(maxsize=None)
def _wrong_beckmann_pdf_at_85():
    """The negative control of the two tests below: Beckmann at alpha 1e-4 and 85 deg (full grid), its
    samples judged against the pdf of alpha 1.2e-4 (20 % wider), where the harness resolves the lobe."""
    return _cause_of(_full_cell("cooktorrance beckmann/smith/schlick", 1e-4, 85.0), pdf_x=1.2e-4)


def test_a_marginal_harness_is_judged_by_several_control_runs(mi_rgb):
    """Beckmann at alpha 1e-4 and 89 deg (full grid): float32 wi and wo move a pdf node's half vector by up
    to eps32 / (2 cos theta_i) = 3.4e-6 rad, 1/30 of the lobe's width alpha, and the float32 pdf is off by
    5 % rms over the lobe (9 % at most; float64 arithmetic on the float32-rounded wi, wo gives the same
    error). The exact lobe fails there at 17 of 20 seeds (1e6 samples, 1 %), Mitsuba's roughconductor 12
    of 20, whose samples and pdf the cell's are (the same p: G1 = 1 at a = 1 / (alpha tan theta_i) = 175,
    and F enters neither). The cell was judged by one control run, which passed by chance (p 0.32) and
    read "sampler"; :func:`harness.exact_controls` runs three: "harness". Negative control: the wrong pdf at 85
    deg passes the controls (the exact lobe fails 1 of 100 seeds there) and reads "sampler"."""
    import drjit as dr
    import mitsuba as mi

    cell = _full_cell("cooktorrance beckmann/smith/dielectric", 1e-4, 89.0)
    grid = warp.bsdf_grid(89.0, cell.n_eff())
    one = harness.exact_control(mi, dr, 89.0, cell.n_eff(), grid, cell.chi2_samples, cell.seed + 7, half_vector=True)
    assert one["chi2_ok"], one  # the one run the cell was judged by: a chance pass
    ps = [harness.bsdf_chi2(mi, dr, b, b, arrays.direction(89.0), grid, cell)["chi2_p"] for b in
          (mi.load_dict(cell.bsdf_dict()), mi.load_dict({"type": "roughconductor", "distribution": "beckmann",
                                                         "alpha": 1e-4}))]
    assert ps[0] == ps[1] and ps[0] < 0.01, ps  # the baseline fails as the plugin, on the same samples
    cause = _cause_of(cell)
    assert not cause["control_ok"] and not cause["control_fine_ok"] and cause["chi2_cause"] == "harness", cause
    wrong = _wrong_beckmann_pdf_at_85()
    assert wrong["control_ok"] and wrong["chi2_cause"] == "sampler", wrong


def test_a_chi2_failure_repeated_by_chance_is_not_reproduced_by_a_second_fresh_run(mi_rgb):
    """Beckmann at alpha 1e-4 and 85 deg (full grid): p 0.0081, its fresh run p 0.0033, the chance of a
    correct sampler at 1e-4 per cell, a few of the full grid's hundreds of re-tested cells (there Mitsuba's
    roughconductor, with the same samples and pdf, fails 2 of 100 seeds at 1 %, the exact lobe 1 of 100).
    The second fresh run (three times the samples) passes: "not reproduced". Negative control: against the
    pdf of alpha 1.2e-4 both fresh runs fail ("sampler")."""
    cause = _cause_of(_full_cell("cooktorrance beckmann/smith/schlick", 1e-4, 85.0))
    assert cause["control_ok"] and cause["retest_p"] < 0.01 <= cause["retest2_p"], cause
    assert cause["chi2_cause"] == "chance"
    wrong = _wrong_beckmann_pdf_at_85()
    assert wrong["retest_p"] < 0.01 and wrong["retest2_p"] < 0.01 and wrong["chi2_cause"] == "sampler", wrong


def test_a_chi2_failure_of_the_grid_resolution_passes_on_the_finer_grid(mi_rgb):
    """Phong at exponent 3e4 and 45 deg judged on the grid of exponent 1 (cells 170 times too wide for the
    lobe): the exact lobe fails there (p = 0.003), on the grid twice as fine it and the BSDF pass:
    "harness resolution". Negative control: the same samples against the pdf of exponent 3.9e4 (30 %
    off) fail on the finer grid too ("sampler")."""

    cell = bsdf_cell("phong", "phong", LOBE, "exponent", 3e4, 45.0)
    coarse = warp.bsdf_grid(45.0, 1.0)
    phong = _cause_of(cell, coarse)
    assert not phong["control_ok"] and phong["control_fine_ok"] and phong["fine_ok"], phong
    assert phong["chi2_cause"] == "harness resolution"
    wrong = _cause_of(cell, coarse, pdf_x=3.9e4)
    assert wrong["chi2_cause"] == "sampler" and not wrong["fine_ok"], wrong
    row = st.findings([{**st.run_cell(cell), **phong, "flags": ["chi2"]}])[0]
    assert row[2] == st.CHI2_CAUSES["harness resolution"] and row[4].startswith("none needed"), row


def test_a_direction_just_above_the_horizon_stays_in_the_rows_above_it(mi_rgb):
    """The horizon is a row boundary of the grid: a sampled direction with z = 1e-9 to 3e-8 (its float32
    u = 1 - cos rounds to 1) maps to the last row above it, not the first below, where the pdf integrates
    to 0 and the harness rejected the sample ("samples in a cell with expected frequency 0": before,
    most grazing chi-square failures of the atlas, Phong at exponent 1e4 and 89.9 deg among them, which
    now passes). Control: a direction below the horizon still maps below it."""
    import drjit as dr
    import mitsuba as mi

    grid = warp.bsdf_grid(89.9, 1e4)
    z = np.array([1e-9, 7e-9, 2e-8, 3e-8, 1e-7, -1e-8, -1e-3], np.float32)
    xy = np.sqrt(1.0 - z.astype(np.float64) ** 2)
    w = mi.Vector3f(mi.Float(-xy.astype(np.float32)), mi.Float(np.zeros_like(z)), mi.Float(z))
    y = np.asarray(warp.GridDomain(grid).map_backward(w).y)
    assert np.all(y[z > 0] < grid.y_split) and np.all(y[z < 0] >= grid.y_split), y
    (phong,) = judged_cells([bsdf_cell("phong", "phong", LOBE, "exponent", 1e4, 89.9)])
    assert "chi2" not in phong["flags"] and not phong["chi2_harness_fail"], phong


def test_the_exact_lobe_keeps_float32_precision(mi_rgb):
    """The exact lobe forms 1 - cos itself: at kappa 1e5 and 45 deg (and 1e4 at 89.9 deg) it passes the
    harness, where Mitsuba's warp.square_to_von_mises_fisher (a float32 cosine) fails it with p = 0 and
    would read every failure there as the harness's. Both shapes: about the mirror direction and of
    half vectors."""
    import drjit as dr
    import mitsuba as mi

    for theta, kappa in ((45.0, 1e5), (89.9, 1e4)):
        grid = warp.bsdf_grid(theta, kappa)
        for half in (False, True):
            assert harness.exact_control(mi, dr, theta, kappa, grid, 500_000, 3, half_vector=half)["chi2_ok"]
        t = math.radians(theta)
        frame = mi.Frame3f(mi.Vector3f(-math.sin(t), 0.0, math.cos(t)))

        def sample_func(s):
            wo = frame.to_world(mi.warp.square_to_von_mises_fisher(mi.Point2f(s[1], s[2]), kappa))
            return dr.select(wo.z > 0, wo, mi.Vector3f(0.0, 0.0, 1.0)), dr.select(wo.z > 0, 1.0, 0.0)

        def pdf_func(wo):
            return dr.select(wo.z > 0, mi.warp.square_to_von_mises_fisher_pdf(frame.to_local(wo), kappa), 0.0)

        mitsuba_lobe = harness.run_chi2(grid, sample_func, pdf_func, 500_000, 3)
        assert not mitsuba_lobe["chi2_ok"] and mitsuba_lobe["chi2_p"] < 1e-6, mitsuba_lobe


def test_a_chi2_false_alarm_is_not_reproduced(mi_rgb):
    """The per-cell 1 % level rejects about 1 correct cell in 100: a failing cell whose fresh run (other
    samples, twice as many) passes reads "not reproduced". The uniform cone of 1 deg at seed 0 of the
    quick grid is one (p = 0.0072; p >= 0.7 at seeds 1 to 3); a wrong pdf repeats (the control)."""
    (spot,) = judged_cells([st.light_cells("quick", 0)[2]])
    assert (spot["x"], spot["y"]) == (0.0, 1.0) and "chi2" in spot["flags"] and spot["chi2_cause"] == "chance"
    assert st.findings([spot])[0][2] == st.CHI2_CAUSES["chance"]
    import drjit as dr
    import mitsuba as mi

    grid = warp.bsdf_grid(45.0, 100.0)
    wrong = [harness.exact_control(mi, dr, 45.0, k, grid, 200_000, seed) for k, seed in ((100.0, 1), (100.0, 2))]
    assert all(w["chi2_ok"] for w in wrong)  # the exact lobe passes at 45 deg on two seeds (no false alarm)
    # a BSDF cell of the full grid: Cook-Torrance Phong-D at alpha 0.003 and 30 deg, p = 2e-4 (fresh runs
    # p 0.47, 0.72, 0.64 at seeds +1 to +3); the exact lobe (kappa 2.2e5) passes, so it is re-run and not
    # reproduced. With Mitsuba's float32 von Mises-Fisher warp the control failed (p = 0) and the cell
    # read "harness"
    (full,) = [c for c in st.bsdf_cells("full") if c.method == "cooktorrance blinn/smith/conductor"
               and c.x == 0.003 and c.theta == 30.0]
    (ct,) = judged_cells([full])
    assert "chi2" in ct["flags"] and ct["control_ok"] and ct["chi2_cause"] == "chance", ct


# --- the table: every row names its handling and a test that exists -----------------------------

def _test_exists(ref: str) -> bool:
    path, _, name = ref.partition("::")
    text = (Path(__file__).parent.parent / path).read_text(encoding="utf-8")
    return not name or re.search(rf"^def {re.escape(name.split('[')[0])}\b", text, re.MULTILINE) is not None


def test_every_action_and_detection_names_a_test_that_exists():
    texts = list(st.ACTIONS.values()) + list(st.DETECTED_BY.values()) + [f[-1] for f in st.FIXED_REGIMES]
    refs = [ref for text in texts for ref in re.findall(r"tests/[\w/]+\.py(?:::\w+)?", text)]
    assert all(re.search(r"tests/[\w/]+\.py", v) for v in texts)
    missing = [ref for ref in refs if not _test_exists(ref)]
    assert refs and not missing, missing
    assert not _test_exists("tests/test_stability.py::test_that_does_not_exist")  # the check can fail


def test_every_handling_of_the_knowledge_tables_names_tests_that_exist():
    """The knowledge tables as data: every test a handling, a detection or a known fix names exists,
    and each handling's text ends with its tests in parentheses (what the findings print)."""
    from steradian.compare.stability import knowledge

    ids = knowledge.named_tests()
    assert len(ids) >= 20 and all(_test_exists(t) for t in ids), [t for t in ids if not _test_exists(t)]
    for k in knowledge.KNOWN:
        named = ", ".join(k.handling.tests + tuple("control " + c for c in k.handling.controls))
        assert k.handling.tests and k.handling.text().endswith(f" ({named})"), k
    assert knowledge.known_action("phong", st.Symptom.CHI2_CHANCE, "grazing").startswith("none needed")
    assert knowledge.known_action("phong", st.Symptom.RECIPROCITY, "") is None  # the control: no row, no handling


#: The parts of the atlas that judge and report: they must not need Mitsuba or the measuring modules.
JUDGING = ("judge", "knowledge", "findings", "figures", "report", "doc", "symptoms", "tolerances", "text", "grid",
           "lights.base")
MEASURING = ("run", "bsdf", "harness", "warp", "arrays")


def _forbidden_imports(module: str, source: str, top_level_only: bool) -> list[str]:
    """Mitsuba, Dr.Jit or a measuring module of the atlas imported by ``module`` (a name under
    steradian.compare.stability), anywhere in its body or only at its top level."""
    import ast

    package = "steradian.compare.stability" + ("." + module.rpartition(".")[0] if "." in module else "")
    tree = ast.parse(source)
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    found = []
    for node in nodes:
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package
            for _ in range(node.level - 1):
                base = base.rpartition(".")[0]
            mod = (f"{base}.{node.module}" if node.module else base) if node.level else node.module
            names = [mod] + [f"{mod}.{a.name}" for a in node.names]
        else:
            continue
        for name in names:
            if name.split(".")[0] in ("mitsuba", "drjit") or any(
                    name == f"steradian.compare.stability.{m}" for m in MEASURING):
                found.append(f"{module} imports {name}")
    return found


def test_judging_and_reporting_modules_import_no_mitsuba_and_no_measuring_module():
    """judge, knowledge, findings, figures, report and doc (and the data they use) import neither
    Mitsuba nor Dr.Jit nor a measuring module, anywhere in their bodies; a light kind imports them
    only inside its measure (not at its top level), so importing the judge in a fresh process loads
    neither Mitsuba nor Dr.Jit. Negative controls: a judge importing the harness inside a function,
    and a light kind importing Mitsuba at its top level, are caught."""
    import subprocess
    import sys

    root = Path(__file__).resolve().parent.parent / "compare" / "stability"
    bad = []
    for m in JUDGING:
        bad += _forbidden_imports(m, (root / (m.replace(".", "/") + ".py")).read_text(), top_level_only=False)
    for path in sorted((root / "lights").glob("*.py")):
        bad += _forbidden_imports("lights." + path.stem, path.read_text(), top_level_only=True)
    assert bad == []
    assert _forbidden_imports("judge", "def f():\n    from .harness import run_chi2\n", False) == [
        "judge imports steradian.compare.stability.harness"]
    assert _forbidden_imports("lights.x", "import mitsuba as mi\n", True) == ["lights.x imports mitsuba"]
    code = ("import sys; import steradian.compare.stability.judge, steradian.compare.stability.doc; "
            "print(sorted(m for m in ('mitsuba', 'drjit', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out


def test_every_row_of_a_sweep_names_what_steradian_does_and_a_test(judged):
    _, r, _ = judged
    rows = st.findings(list(r.values()))
    assert rows and all(re.search(r"\(.*tests/test_\w+\.py", row[4]) for row in rows), rows


def test_a_fixed_regime_is_one_row_and_a_cell_it_left_keeps_its_own():
    """Phong at exponent 1e5 below grazing: cells without the cleared symptoms make one "fixed" row
    (with how many of the regime's cells they are); a cell still failing chi-square there is reported
    on its own with the default handling, not as fixed (the control)."""
    def cell(theta, flags=()):
        return {"kind": "bsdf", "method": "phong", "x_name": "exponent", "x": 1e5, "theta": theta, "chi2_p": 0.4,
                "pdf_integral": 1.0, "consistency_z": 0.5, "reciprocity_err": 0.0, "flags": list(flags),
                "albedo_mc": 0.9, "albedo_se": 1e-3}
    results = [cell(0.0), cell(45.0), cell(80.0, ["chi2"]), cell(89.9, ["chi2"])]
    rows = st.verified_rows(results)
    fixed = [r for r in rows if r[0] == "phong"]
    assert len(fixed) == 1 and fixed[0][4].startswith("fixed") and "(2 of 3 cells)" in fixed[0][1], rows
    left = [r for r in st.findings(results) if r[2] == "chi2" and "80 deg" in r[1]]
    assert left and not left[0][4].startswith("fixed"), left


# --- the generated part of docs/stability.md -----------------------------------------------------

def _furnace(method, alpha, theta, albedo, flags=()):
    return {"kind": "bsdf", "method": method, "x": alpha, "theta": theta, "albedo_mc": albedo, "albedo_se": 0.001,
            "albedo_quad": albedo, "albedo_samples": 1 << 17, "flags": list(flags)}


def test_known_fixes_are_generated_from_the_cells():
    results = [_furnace(st.UNCOMPENSATED, 1.0, 0.0, 0.306), _furnace(st.COMPENSATED, 1.0, 0.0, 1.0003),
               _furnace(st.UNCOMPENSATED, 1e-3, 0.0, 0.9999), _furnace(st.COMPENSATED, 1e-3, 0.0, 0.9999),
               _furnace(st.UNCOMPENSATED, 0.003, 89.0, 0.95),
               _furnace(st.COMPENSATED, 0.003, 89.0, 1.053, flags=["energy gain"])]
    rows = {row[1]: row for row in st.known_fixes(results, 4.4, "steradian stability --quick")}
    assert rows["alpha 1"][2].startswith("energy loss") and rows["alpha 1"][4].startswith("fix: energy_compensation")
    assert "0.3060 -> 1.0003" in rows["alpha 1"][3] and "`steradian stability --quick`" in rows["alpha 1"][3]
    assert rows["alpha 0.001"][2].startswith("none")  # the control: no loss, nothing claimed
    assert rows["alpha 0.003"][4].startswith("over-correction at 89 deg") and "not yet handled" in rows["alpha 0.003"][4]
    small = [_furnace(st.UNCOMPENSATED, 0.2, 0.0, 0.95), _furnace(st.COMPENSATED, 0.2, 0.0, 1.001, flags=["energy gain"])]
    row = st.known_fixes(small, 4.4, "cmd")[0]  # a gain within the tables' accuracy says so
    assert "within the 0.002 the tables are built to" in row[4], row


def test_doc_update_keeps_the_hand_written_parts(tmp_path, judged):
    _, r, bounds = judged
    meta = {"command": "steradian stability --quick", "mode": "quick", "variant": "llvm_ad_rgb", "seed": 0,
            "seconds": 60.0, "machine": "a test machine, 2 cores", "date": "2026-12-16 09:00 UTC",
            "versions": {"mitsuba": "3.9.1"}}
    page = tmp_path / "stability.md"
    page.write_text(f"# Atlas\n\nby hand above\n\n{st.DOC_BEGIN}\nold table\n{st.DOC_END}\n\nby hand below\n")
    st.update_doc(page, st.doc_block(list(r.values()), meta, bounds))
    text = page.read_text()
    assert "by hand above" in text and "by hand below" in text and "old table" not in text
    assert "`steradian stability --quick` on a test machine, 2 cores, 2026-12-16 09:00 UTC" in text
    assert "| method | regime |" in text
    st.update_doc(page, st.doc_block(list(r.values()), meta, bounds))  # again: the same page
    assert page.read_text() == text
    (tmp_path / "plain.md").write_text("no marks\n")  # the control: a page without the marks is refused
    with pytest.raises(st.StabilityError, match="needs the lines"):
        st.update_doc(tmp_path / "plain.md", "x")
    assert (tmp_path / "plain.md").read_text() == "no marks\n"


def test_doc_without_marks_is_refused_before_the_sweep(tmp_path, capsys):
    from steradian.commands import main
    (tmp_path / "page.md").write_text("no marks\n")
    assert main(["stability", "--quick", "--doc", str(tmp_path / "page.md"), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--doc" in err[0] and not (tmp_path / "out").exists()


def test_chi2_failures_below_grazing_are_re_tested_too(mi_rgb):
    """A chi-square failure at any incidence gets its cause: Mitsuba's roughplastic at alpha 0.1 and
    normal incidence fails where the exact lobe of its width passes, and fails again on fresh samples
    (its pdf puts mass below the horizon). Control: a passing cell at 45 deg is not re-tested."""
    plastic, soft = judged_cells([
        bsdf_cell("roughplastic ggx (Mitsuba)", "roughplastic", (("distribution", "ggx"),), "alpha", 0.1, 0.0),
        bsdf_cell("phong", "phong", LOBE, "exponent", 100.0, 45.0)])
    assert "chi2" in plastic["flags"] and plastic["chi2_cause"] == "sampler" and plastic["control_ok"]
    assert "chi2" not in soft["flags"] and "chi2_cause" not in soft
    assert st.findings([plastic])[0][2] == st.CHI2_CAUSES["sampler"]


FULL_GRID_BOUND = 4.83  # the full grid's Sidak bound (7248 comparisons, docs/stability.md)


def test_quadrature_averages_the_float32_rounding_of_its_nodes_out(mi_rgb):
    """A mirror (F = 1) of alpha 1e-4 at 85 deg reflects 1: Smith's G1 is 1 for wi and every wo of the
    lobe (a = 1/(alpha tan theta) = 875 >= 1.6) and no part of the lobe reaches the horizon. One rule
    at float32 directions reads 0.99975, 12 times its error estimate (the rule with half the panels
    reads 0.99976: the same rounding), since the rounding of the nodes (eps32/2 per component) moves
    their half vectors by 1 % of the lobe's width; its eval in float64 at the float64 nodes reads
    1.00000000. The cell's 16 copies of the rule turned about the normal read 1 within their error,
    and the atlas's check passes, while the same cell with a mean weight 2.5e-4 low (the size of the
    former discrepancy) fails: the negative control."""
    import drjit as dr


    mi = mi_rgb
    cell = bsdf_cell("cooktorrance blinn/smith/conductor", "cooktorrance", (("distribution", "blinn"),), "alpha",
                     1e-4, 85.0)
    b, wi, grid = mi.load_dict(cell.bsdf_dict()), arrays.direction(85.0), warp.bsdf_grid(85.0, cell.n_eff())
    one, half = (bsdf_measure.quadrature(mi, dr, b, wi, grid, p)[0] for p in (warp.QUAD_PANELS, warp.QUAD_PANELS // 2))
    assert abs(one - 1.0) > FULL_GRID_BOUND * max(abs(one - half), tolerances.QUAD_FLOOR), (one, half)
    assert bsdf_measure.quadrature_rotations(85.0, cell.n_eff()) == bsdf_measure.QUAD_ROTATIONS
    r = st.run_cell(cell)
    flags = bsdf_flags(r, FULL_GRID_BOUND)
    err = r["albedo_quad_err"]
    assert abs(r["albedo_quad"] - 1.0) <= FULL_GRID_BOUND * err and err < 5e-5, r
    assert st.Symptom.WEIGHT_BIAS not in flags, r
    biased = {**r, "albedo_mc": r["albedo_mc"] - 2.5e-4}
    assert st.Symptom.WEIGHT_BIAS in bsdf_flags(biased, FULL_GRID_BOUND), biased


@pytest.mark.parametrize("alpha, single", [(1e-4, 0.9963), (3e-4, 1.0027), (1e-3, 1.0014)])
def test_compensated_furnace_at_89_9_deg_is_the_quadratures_float32_noise(mi_rgb, alpha, single):
    """energy_compensation=true (GGX, Smith, F = 1) at 89.9 deg: one rule at float32 directions read
    0.9963, 1.0027 and 1.0014 (the atlas before; tests/test_bsdf_precision.py's furnace quadrature is
    the same rule), beyond the tables' 2e-3 at the first two. The float32 rounding of its nodes moves
    their half vectors by 0.5 to 0.05 of the lobe's width there (float32_node_shift): the copies of
    the rule turned about the normal scatter by 1.1e-3 to 1.7e-3 each (measured), and their mean reads
    1 within the tables' accuracy (measured 1.0002, 1.0005, 0.9999), so the tables are right there and
    the former figures were the quadrature's. The single rule is within 4.83 of the copies' spreads
    of their mean (the control: the spread is the single rule's error)."""
    import drjit as dr


    mi = mi_rgb
    (cell,) = [c for c in st.bsdf_cells("full") if c.method == st.COMPENSATED and c.x == alpha and c.theta == 89.9]
    b, wi, grid = mi.load_dict(cell.bsdf_dict()), arrays.direction(89.9), warp.bsdf_grid(89.9, cell.n_eff())
    copies = bsdf_measure.quadrature_rotations(89.9, cell.n_eff())
    q, _, _, _, f32 = bsdf_measure.quadrature(mi, dr, b, wi, grid, warp.QUAD_PANELS, copies)
    one = bsdf_measure.quadrature(mi, dr, b, wi, grid, warp.QUAD_PANELS)[0]
    assert one == pytest.approx(single, abs=5e-5)
    assert copies == bsdf_measure.QUAD_ROTATIONS and abs(q - 1.0) <= tolerances.COMPENSATION_ACCURACY, (q, f32)
    assert abs(one - q) <= FULL_GRID_BOUND * f32 * math.sqrt(copies), (one, q, f32)


def test_known_fixes_claim_is_checked_on_every_cell():
    """The known-fixes row says energy_compensation=true reads 1 only where every compensated cell
    does, within the tables' accuracy plus the quadrature's error: a cell 3.7e-3 short with an error
    of 1e-4 is reported as short (not handled), the same cell with the error 1e-3 it may carry is
    within them (and says so, not "inside the 0.002"), a cell 2e-4 short reads as within."""
    def row(short_by, err):
        results = [_furnace(st.UNCOMPENSATED, 1e-4, 89.9, 0.99), _furnace(st.UNCOMPENSATED, 1e-4, 0.0, 1.0),
                   {**_furnace(st.COMPENSATED, 1e-4, 89.9, 1.0 - short_by), "albedo_quad_err": err},
                   {**_furnace(st.COMPENSATED, 1e-4, 0.0, 1.0), "albedo_quad_err": 1e-6}]
        return st.known_fixes(results, 4.4, "cmd")[0][4]
    assert "falls short of 1" in row(3.7e-3, 1e-4) and "not yet handled" in row(3.7e-3, 1e-4)
    wide = row(3.7e-3, 1e-3)
    assert wide.startswith("fix: energy_compensation=true reads 1 within 0.004") and "together" in wide, wide
    close = row(2e-4, 3e-4)
    assert close.startswith("fix: energy_compensation=true reads 1 within 0.0002") and "inside the 0.002" in close


def test_float32_half_vector_cells_are_a_regime_apart():
    """A microfacet cell where float32 directions move the half vector by 3 % of the lobe's half-width
    or more (alpha 1e-4 at 89 deg: 4.8 %; at 85 deg 1 %) is grouped apart, and a "sampler" finding
    there names the float32 limit, for steradian's model and Mitsuba's roughconductor alike. Controls:
    the same finding at 85 deg keeps "none (reported here only)", and a roughplastic cell in the regime
    keeps the baseline's handling (its pdf below the horizon is a finding of its own)."""
    n_eff = 2.0 / 1e-4 ** 2
    shift = tolerances.float32_node_shift
    assert shift(89.0, n_eff) >= tolerances.F32_HALF_VECTOR_SHIFT > shift(85.0, n_eff)

    def cell(method, theta):
        return {"kind": "bsdf", "method": method, "x_name": "alpha", "x": 1e-4, "theta": theta, "n_eff": n_eff,
                "chi2_p": 1e-9, "chi2_cause": "sampler", "retest_p": 1e-10, "control_p": 0.3, "pdf_integral": 1.0,
                "consistency_z": 0.5, "reciprocity_err": 0.0, "flags": ["chi2"], "albedo_mc": 0.9, "albedo_se": 1e-3}
    results = [cell("cooktorrance beckmann/smith/schlick", 89.0), cell("cooktorrance beckmann/smith/schlick", 85.0),
               cell("roughconductor beckmann (Mitsuba)", 89.0), cell("roughplastic beckmann (Mitsuba)", 89.0)]
    rows = {(r[0], r[1].split("incidence ")[1].split(" ")[0]): r[4] for r in st.findings(results)}
    assert rows[("cooktorrance beckmann/smith/schlick", "89")].startswith("none: the harness cannot judge"), rows
    assert rows[("roughconductor beckmann (Mitsuba)", "89")].startswith("none: the harness cannot judge"), rows
    assert rows[("cooktorrance beckmann/smith/schlick", "85")].startswith("none (reported here only"), rows
    assert rows[("roughplastic beckmann (Mitsuba)", "89")].startswith("baseline"), rows

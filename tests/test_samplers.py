"""The per-pass sampler of `render` (steradian/samplers.py) and the heavy-tail flag of its error bars
(steradian/reliability.py).

Statistical tolerances: the image mean's z uses the standard error over passes of both renders (its
bound 4: a false failure about 1 in 16000 under normality); the coverage of |z| < 2 among the
pixels called reliable is a binomial proportion over n pixels, allowed 4 of its standard errors
sqrt(p (1 - p) / n) below Student t's p (pixels are independent: each has its own samples).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from steradian import exr, render, reliability, samplers
from steradian.commands import main
from steradian.errors import SteradianError

ROOT = Path(__file__).resolve().parents[1]
AREA = ROOT / "scenes" / "lights" / "area.xml"  # direct light from an area source: soft shadows
GLOSSY = Path(__file__).parent / "data" / "glossy_interreflection.xml"  # glossy interreflection, max_depth 3
KINDS = ("independent", "stratified", "multijitter", "orthogonal", "ldsampler")
SPP_PER_PASS, PASSES = samplers.AUTO_MIN_PASS_SPP, 8  # the calibration test: 8 passes of 4 launches of 7^2


@pytest.fixture(scope="module")
def mi():
    import steradian

    m = steradian.set_variant("llvm_ad_rgb")
    return m


def test_count_rules_are_mitsubas(mi):
    """mitsuba_count is what Mitsuba 3.9.1's samplers run; a wrong rule (a square for multijitter) fails."""
    level = mi.logger().log_level()
    mi.set_log_level(mi.LogLevel.Error)
    try:
        for kind in KINDS:
            s = mi.load_dict({"type": kind, "sample_count": 4})
            for n in range(1, 200):
                s.set_sample_count(n)
                assert samplers.mitsuba_count(kind, n) == s.sample_count(), (kind, n)
    finally:
        mi.set_log_level(level)
    assert samplers.mitsuba_count("multijitter", 17) == 20 != (17 ** 0.5 // 1 + 1) ** 2


@pytest.mark.parametrize("kind", ["multijitter", "stratified"])
def test_launches_keep_the_spp_asked(kind):
    for spp in (1, 5, 17, 63, 64, 250, 1000):
        for lanes in (None, 16, 153600):
            counts = samplers.launch_counts(kind, spp, lanes)
            assert sum(counts) == spp
            assert all(samplers.mitsuba_count(kind, c) == c for c in counts)
            if lanes:
                assert all(c * lanes <= render.LAUNCH_SAMPLES or c == 1 for c in counts)


def test_render_and_measure_share_one_sampler_option():
    """--sampler-type has one definition (commands.options.add_sampler_option over SAMPLER_TYPES): render
    and measure irradiance parse the same choices and default; the probes validate against the same tuple."""
    from steradian import probes
    from steradian.commands import build_parser

    def option(argv):
        ns = build_parser(argv[0]).parse_args(argv)
        return ns.sampler_type

    assert option(["render", "s.xml"]) == option(["measure", "irradiance", "s.xml", "--points", "p.csv"]) == "auto"
    for kind in samplers.SAMPLER_TYPES:
        assert option(["render", "s.xml", "--sampler-type", kind]) == kind
        assert option(["measure", "irradiance", "s.xml", "--points", "p.csv", "--sampler-type", kind]) == kind
    assert probes.SAMPLERS is samplers.SAMPLER_TYPES


def test_rounding_samplers_refuse_counts_they_would_change():
    assert samplers.launch_counts("ldsampler", 64, None) == [64]
    with pytest.raises(SteradianError, match="ldsampler.*64 samples per pixel where 32"):
        samplers.launch_counts("ldsampler", 32, None)
    with pytest.raises(SteradianError, match="orthogonal.*7 samples per pixel"):
        samplers.launch_counts("orthogonal", 7, None)


def test_orthogonal_launches_are_prime_squares_summing_to_the_spp():
    """A pass of orthogonal is split into launches of 4, 9, 25 or 49 spp (prime squares up to
    ORTHOGONAL_LAUNCH, and up to the launch's sample limit), summing to the spp asked; the counts that
    cannot be split are exactly those no sum of 4, 9, 25, 49 makes (enumerated here by brute force)."""
    sums = {4 * a + 9 * b + 25 * c + 49 * d for a in range(30) for b in range(14) for c in range(6) for d in range(3)}
    for spp in range(1, 120):
        if spp not in sums:
            with pytest.raises(SteradianError, match="orthogonal"):
                samplers.launch_counts("orthogonal", spp, None)
            continue
        counts = samplers.launch_counts("orthogonal", spp, None)
        assert sum(counts) == spp and set(counts) <= {4, 9, 25, 49}, (spp, counts)
    assert samplers.launch_counts("orthogonal", 392, 240 * 160) == [49] * 8  # make render's passes
    big = samplers.launch_counts("orthogonal", 98, 480 * 320)  # 2^21 / 153600: at most 13 spp per launch
    assert sum(big) == 98 and set(big) <= {4, 9}
    assert samplers.orthogonal_fits(392, 8, 240 * 160) and not samplers.orthogonal_fits(14, 2, 240 * 160)


def test_render_records_the_sampler_and_the_reliability_layer(tmp_path, capsys):
    out = tmp_path / "a.exr"
    assert main(["render", str(AREA), "-D", "res=8", "--spp", "32", "--passes", "4", "--sampler-type",
                 "multijitter", "-o", str(out), "--no-progress", "--no-preview"]) == 0
    f = exr.read(out)
    sampler = [d for d in f.header["model"]["decisions"] if d["topic"] == "sampler"]
    assert sampler == [{**sampler[0], "choice": "multijitter", "source": "--sampler-type"}]
    assert f.header["spp"] == 32 and f.header["passes"] == 4
    flag = f["radiance_stderr_reliable"].data
    assert set(np.unique(flag)) <= {0.0, 1.0}
    assert f.header["stderr_reliable"]["unreliable_share"] == pytest.approx(1 - flag.mean())
    assert "heavy-tail check" in capsys.readouterr().err


def _passes(scene, kind, spp, passes, seed, same_seed=False):
    """The pass images (K, H, W, C) of ``scene`` rendered with ``kind`` per pass."""
    fn = render.mitsuba_render_fn(scene)
    w, h = render.film_pixels(scene.sensors()[0])
    images = []

    class Keep:
        def add(self, image):
            images.append(np.asarray(image, np.float64))

    one = (lambda s, n: fn(seed, n)) if same_seed else fn  # the negative control: every pass the same seed
    render.render_passes(one, spp, passes, seed, progress=False, lanes=w * h,
                         chunk=functools.partial(samplers.launch_counts, kind), tails=Keep())
    return np.stack(images)


def _calibration(path, params):
    """The auto sampler's render (16 passes) and a converged independent reference of ``path``."""
    scene = render.load_scene(path, params)
    kind = samplers.choose_sampler(scene, "auto", scalar=False, passes=PASSES, spp=PASSES * SPP_PER_PASS)
    if kind.replace:
        scene = samplers.load_with_sampler(path, params, kind.name)
    ref = _passes(render.load_scene(path, params), "independent", 65536, 16, seed=99991)  # 21x the spp of auto's render
    return scene, kind.name, (ref.mean(0), ref.std(0, ddof=1) / 4, ref.mean(axis=(1, 2, 3)).std(ddof=1) / 4)


def _judge(P, reference):
    """(image-mean z, coverage of |z| < 2 among the reliable lit pixels, their count, Student t's coverage)."""
    ref, ref_se, ref_img_se = reference
    k = P.shape[0]
    m, se = P.mean(0), P.std(0, ddof=1) / np.sqrt(k)
    img = P.mean(axis=(1, 2, 3))  # the pass images' means: K independent replicates
    z_img = (img.mean() - ref.mean()) / np.hypot(img.std(ddof=1) / np.sqrt(k), ref_img_se)
    tails = reliability.TailStatistics(3)
    for image in P:
        tails.add(image)
    ok = (tails.reliable()[..., 0] > 0)[..., None] & (ref > 1e-4)
    z = (m - ref) / np.sqrt(se ** 2 + ref_se ** 2 + 1e-30)
    return z_img, float(np.mean(np.abs(z[ok]) < 2)), int(ok.sum()), 2 * stats.t.cdf(2, k - 1) - 1


@pytest.mark.parametrize("path", [AREA, GLOSSY], ids=["soft_shadows", "glossy_interreflection"])
def test_auto_is_unbiased_and_its_reliable_error_bars_cover(mi, path):
    """auto with error bars (8 passes of 392 spp, the fewest spp per pass for which it takes orthogonal: 8
    launches of a 7 x 7 orthogonal array each) against a converged independent reference."""
    params = {"res": "24"}
    scene, kind, reference = _calibration(path, params)
    assert kind == "orthogonal"
    z_img, cover, n, expected = _judge(_passes(scene, kind, PASSES * SPP_PER_PASS, PASSES, seed=7), reference)
    assert abs(z_img) < 4, z_img
    assert n > 50
    assert cover > expected - 4 * np.sqrt(expected * (1 - expected) / n), (cover, n, expected)
    # The negative control: one seed for every pass, so the passes are copies and their spread is 0.
    _, cover_bad, n_bad, _ = _judge(_passes(scene, kind, PASSES * SPP_PER_PASS, PASSES, seed=7, same_seed=True),
                                    reference)
    assert cover_bad < expected - 4 * np.sqrt(expected * (1 - expected) / max(n_bad, 1)), cover_bad


def test_auto_for_one_pass_is_multijitter_and_unbiased(mi, tmp_path):
    """One pass (a picture, no error layer): auto takes multijitter; with error bars (2 passes or more)
    orthogonal where every pass has at least AUTO_MIN_PASS_SPP spp and a launch holds 49 spp of the film,
    else (and in a scalar variant, and with the spp not known yet: --target-error) independent. 16
    one-pass renders with their own seeds are 16 replicates: their image
    mean is within 4 standard errors of the converged reference (as in the calibration test above);
    negative control: a reference 2 % too dark is rejected."""
    params = {"res": "24"}
    scene = render.load_scene(AREA, params)
    assert (samplers.choose_sampler(scene, "auto", scalar=False, passes=1).name,
            samplers.choose_sampler(scene, "auto", scalar=False, passes=1).replace) == ("multijitter", True)
    assert samplers.choose_sampler(scene, "auto", scalar=False, passes=2).name == "independent"  # spp not known
    with_bars = samplers.choose_sampler(scene, "auto", scalar=False, passes=8, spp=8 * samplers.AUTO_MIN_PASS_SPP)
    assert (with_bars.name, with_bars.replace) == ("orthogonal", True)
    fewer = samplers.choose_sampler(scene, "auto", scalar=False, passes=8, spp=8 * samplers.AUTO_MIN_PASS_SPP - 1)
    assert fewer.name == "independent"
    large = render.load_scene(AREA, {"res": "256"})  # 65536 pixels: a launch of 2^21 samples holds 32 spp
    assert samplers.choose_sampler(large, "auto", scalar=False, passes=8, spp=8 * 392).name == "independent"
    assert samplers.choose_sampler(scene, "auto", scalar=True, passes=1).name == "independent"
    assert samplers.choose_sampler(scene, "auto", scalar=True, passes=8, spp=8 * 392).name == "independent"
    out = tmp_path / "a.exr"
    assert main(["render", str(AREA), "-D", "res=8", "--spp", "16", "-o", str(out), "--no-progress",
                 "--no-preview"]) == 0
    decision = [d for d in exr.read(out).header["model"]["decisions"] if d["topic"] == "sampler"][0]
    assert (decision["choice"], decision["source"]) == ("multijitter", "auto")
    assert main(["render", str(AREA), "-D", "res=8", "--spp", "784", "--passes", "2", "-o", str(out),
                 "--no-progress", "--no-preview"]) == 0
    decision = [d for d in exr.read(out).header["model"]["decisions"] if d["topic"] == "sampler"][0]
    assert (decision["choice"], decision["source"]) == ("orthogonal", "auto") and "error bars" in decision["why"]
    _, _, reference = _calibration(AREA, params)
    P = _passes(samplers.load_with_sampler(AREA, params, "multijitter"), "multijitter", 256, 16, seed=7)
    z_img = _judge(P, reference)[0]
    assert abs(z_img) < 4, z_img
    ref, ref_se, ref_img_se = reference
    assert abs(_judge(P, (0.98 * ref, ref_se, ref_img_se))[0]) > 4


def test_tail_check_false_alarm_rate_on_normal_passes_is_its_level():
    """Normal passes (16 per pixel, 256 x 256 pixels): Grubbs' test is exact for them, so a pixel is an
    outlier with probability ALPHA, and the missed-spike spread adds almost nothing (a spike of normal
    passes is about s / 5, 1/25 of that per neighbour against half its s / 4). The flagged share is a
    binomial proportion: allowed 4 of its standard errors either side of ALPHA. Negative control: a
    check that spread every outlier to its 5 x 5 neighbours (the former flag) flags about 25 ALPHA."""
    rng = np.random.default_rng(11)
    k, h, w = 16, 256, 256
    tails = reliability.TailStatistics(3)
    for _ in range(k):
        tails.add(rng.normal(1.0, 0.1, (h, w, 3)))
    flagged = 1 - tails.reliable()[..., 0].mean()
    p, n = reliability.ALPHA, h * w
    bound = 4 * np.sqrt(p * (1 - p) / n)
    assert abs(flagged - p) < bound, (flagged, p, bound)
    spread_all = 1 - reliability.reliable_mask(tails.outliers()).mean()
    assert abs(spread_all - p) > bound, spread_all


def test_tail_check_flags_a_spike_where_it_is_large_against_the_error_bars():
    """One pass with a spike (a rare path caught): its pixel and the 5 x 5 neighbours whose error bars are
    small against it are flagged; where the neighbours are as noisy as the spike, only the pixel is."""
    rng = np.random.default_rng(5)
    k, h, w = 16, 64, 64
    passes = rng.normal(1.0, 0.1, (k, h, w, 3))
    passes[3, 30, 40] += 20.0  # a rare path caught by one pass: 3.75 on the channel sum's mean (s / sqrt(K) 0.043)
    passes[:, 5:15, 5:15] = rng.normal(1.0, 10.0, (k, 10, 10, 3))  # a noisy patch ...
    passes[3, 10, 10] += 200.0  # ... with a spike (35 s) that is small against its neighbours' error bars
    tails = reliability.TailStatistics(3)
    for p in passes:
        tails.add(p)
    flag = tails.reliable()[..., 0]
    r = reliability.RADIUS
    assert np.all(flag[30 - r:31 + r, 40 - r:41 + r] == 0)
    assert flag[10, 10] == 0 and flag[8:13, 8:13].sum() >= 20  # its neighbours' error bars cover it
    few = reliability.TailStatistics(3)
    for p in passes[:3]:
        few.add(p)
    assert few.reliable() is None  # too few passes for the test


def test_compare_leaves_unreliable_pixels_out_of_the_z_test():
    from steradian.compare import compare

    b = np.ones((8, 8, 3))
    a = b.copy()
    a[2, 2] += 1.0  # far outside its error bar
    se = np.full_like(a, 0.01)
    flags = np.ones((8, 8, 1))
    assert not compare.compare_arrays(a, b, se, se, dof=15).consistent
    flags[2, 2] = 0
    comp = compare.compare_arrays(a, b, se, se, dof=15, reliable=flags)
    assert comp.consistent and comp.z_summary["unreliable_pixels"] == 1


SENSOR_XML = """<scene version="3.0.0">
    <sensor type="perspective"><float name="fov" value="40"/>{sampler}
        <film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/></film></sensor>
    <emitter type="constant"/>
</scene>"""


@pytest.mark.parametrize("sampler", ["", '<sampler type="independent"><integer name="sample_count" value="4"/></sampler>'])
def test_load_with_sampler_swaps_or_adds_the_sensors_sampler(mi, tmp_path, sampler):
    path = tmp_path / "s.xml"
    path.write_text(SENSOR_XML.format(sampler=sampler))
    assert samplers.scene_sampler(render.load_scene(path)) == "independent"
    for kind in ("multijitter", "ldsampler", "orthogonal", "stratified"):
        assert samplers.scene_sampler(samplers.load_with_sampler(path, {}, kind)) == kind


def test_load_with_sampler_finds_the_scenes_files_from_another_folder(mi, tmp_path, monkeypatch):
    """The scene's relative file names (an include, a mesh) resolve against its folder, as in
    render.load_scene, whatever the working folder; the resolver is left as it was. Control: the
    scene loaded from a copy without its mesh fails."""
    sphere = ROOT / "scenes" / "shading" / "sphere.xml"
    monkeypatch.chdir(tmp_path)
    before = [str(mi.file_resolver()[i]) for i in range(len(mi.file_resolver()))]
    scene = samplers.load_with_sampler(sphere, {"res": "8"}, "multijitter")
    assert samplers.scene_sampler(scene) == "multijitter" and len(scene.shapes()) >= 1
    assert [str(mi.file_resolver()[i]) for i in range(len(mi.file_resolver()))] == before
    import shutil

    shutil.copytree(sphere.parent, tmp_path / "copy", ignore=shutil.ignore_patterns("*.ply"))
    with pytest.raises(SteradianError, match="uvsphere_16x8.ply"):
        samplers.load_with_sampler(tmp_path / "copy" / "sphere.xml", {"res": "8"}, "multijitter")


def test_auto_keeps_a_sampler_the_scene_names(mi, tmp_path):
    path = tmp_path / "s.xml"
    path.write_text(SENSOR_XML.format(sampler='<sampler type="orthogonal"/>'))
    choice = samplers.choose_sampler(render.load_scene(path), "auto", scalar=False)
    assert (choice.name, choice.replace) == ("orthogonal", False)
    assert samplers.choose_sampler(render.load_scene(path), "multijitter", scalar=False).replace


def test_render_refuses_a_count_the_sampler_would_round(tmp_path, capsys):
    out = tmp_path / "a.exr"
    assert main(["render", str(AREA), "-D", "res=8", "--spp", "64", "--passes", "8", "--sampler-type", "ldsampler",
                 "-o", str(out), "--no-progress"]) == 2
    assert "ldsampler" in capsys.readouterr().err and not out.exists()

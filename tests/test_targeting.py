"""``--target-error``: the two-stage design (:mod:`steradian.targeting`) meets the target, its
error bar covers the truth as often as it should, it spends fewer samples where the scene is
easier, and it says when a cap stopped it. Negative controls: stopping when the running error
first drops below the target, and a halved error bar, both fail the coverage check."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from steradian import exr, render, targeting
from steradian.commands import main

DISK = Path(__file__).resolve().parents[1] / "scenes" / "validation" / "lambertian_disk.xml"
#: The patch's radiance L = rho E / pi with E = pi L_s R^2 / (R^2 + h^2) (rho 0.5, L_s 5, R 0.5, h 1.5):
#: 0.5 * 5 * 0.25 / 2.5 = 0.25 W m^-2 sr^-1. The 1 cm patch's pixel averages E over |r| <= 7 mm, where
#: E falls by about 2 r^2 / (R^2 + h^2) <= 4e-5 relative: far below the 1e-2 target.
TRUTH = 0.25
REPS = 40
TARGET = 0.01
#: Coverage of +-2 standard errors when the error bar is s / sqrt(K) over K final passes: Student t.
COVERAGE = 2 * stats.t.cdf(2, targeting.FINAL_PASSES - 1) - 1  # 0.9457 for K = 32
#: The fewest hits accepted: P(Binomial(40, 0.9457) <= 33) = 0.0053, the false-failure probability.
MIN_HITS = 34


@pytest.fixture
def mono_disk():
    """The disk-lit patch as one pixel in llvm_ad_mono (the plan's variant for it); RGB restored after."""
    import steradian

    steradian.set_variant("llvm_ad_mono")
    try:
        scene = render.load_scene(DISK, {"res": "1"})
        yield render.mitsuba_render_fn(scene)
    finally:
        steradian.set_variant("llvm_ad_rgb")


def _measure(render_one):
    def measure(spp, passes, seed):
        r = render.render_passes(render_one, spp, passes, seed, progress=False, lanes=1)
        return r, r.mean, r.stderr, r.seconds, True
    return measure


def _optional_stopping(render_one, seed: int, spp_per_pass: int = 8, limit: int = 4096):
    """The biased design: one pass at a time, stop as soon as the running relative standard error
    (over >= 2 passes) is <= TARGET."""
    acc = render.Accumulator()
    for k in range(limit):
        acc.add(render_one(render.pass_seed(seed, k), spp_per_pass))
        if acc.n >= 2:
            mean, se = acc.result()
            if se.ravel()[0] <= TARGET * abs(mean.ravel()[0]):
                break
    return float(mean.ravel()[0]), float(se.ravel()[0])


def test_coverage_of_the_error_bar_and_its_negative_controls(mono_disk):
    """40 independent two-stage runs: |estimate - truth| <= 2 sigma in at least 34 (binomial bound
    above), and the reported error meets the target in all but at most 5 (a miss has probability
    P(F(31, 31) > 1.96) = 0.033 per run, targeting.SAFETY; P(6 or more of 40) = 0.0015). Negative
    controls on the same check: a halved sigma, and the optional-stopping design."""
    measure = _measure(mono_disk)
    runs = [targeting.run_to_target(measure, TARGET, 1000 + rep, 32) for rep in range(REPS)]
    est = np.array([float(t.result.mean.ravel()[0]) for t in runs])
    sigma = np.array([float(t.result.stderr.ravel()[0]) for t in runs])
    assert np.all(sigma > 0) and all(t.pilot_spp == 32 and t.passes == targeting.FINAL_PASSES for t in runs)
    hits = int(np.sum(np.abs(est - TRUTH) <= 2 * sigma))
    assert hits >= MIN_HITS, (hits, COVERAGE)
    assert sum(not t.met for t in runs) <= 5
    assert np.allclose([t.achieved for t in runs], sigma / np.abs(est), rtol=1e-6)
    assert int(np.sum(np.abs(est - TRUTH) <= sigma)) < MIN_HITS  # wrong sigma (halved): fails
    stopped = [_optional_stopping(mono_disk, 5000 + rep) for rep in range(REPS)]
    biased_hits = sum(abs(m - TRUTH) <= 2 * s for m, s in stopped)
    assert biased_hits < MIN_HITS, biased_hits  # optional stopping: its error bar is too small too often


def test_the_final_run_is_a_fresh_fixed_size_run(mono_disk):
    """The result is bit for bit a plain run of the final spp and passes from the user's seed: the
    pilot (other seeds) is not mixed into it. Negative control: the pilot's own run differs."""
    measure = _measure(mono_disk)
    t = targeting.run_to_target(measure, TARGET, 7, 32)
    plain = render.render_passes(mono_disk, t.spp, t.passes, 7, progress=False, lanes=1)
    assert np.array_equal(t.result.mean, plain.mean) and np.array_equal(t.result.stderr, plain.stderr)
    pilot = render.render_passes(mono_disk, t.pilot_spp, targeting.PILOT_PASSES, targeting.pilot_seed(7),
                                 progress=False, lanes=1)
    assert targeting.relative_error(pilot.mean, pilot.stderr) == t.pilot_error
    assert not np.array_equal(pilot.mean, plain.mean)


def _render_to_target(tmp_path, name, *extra):
    out = tmp_path / f"{name}.exr"
    rc = main(["render", str(DISK), "-o", str(out), "--no-progress", "--no-preview", "-D", "res=2",
               "--target-error", "0.05", *extra])
    return rc, exr.read(out) if out.exists() else None


def test_easy_and_hard_scene_meet_the_target_the_hard_one_costs_more(tmp_path):
    """Easy: the direct integrator's MIS (1 emitter + 1 BSDF sample); hard: BSDF samples only
    (es=0), which hit the small disk rarely. Both report an error <= E = 0.05 and an image mean
    within 4 of their standard errors of the truth; the hard scene spends more samples."""
    spent = {}
    for name, es in (("easy", "1"), ("hard", "0")):
        rc, f = _render_to_target(tmp_path, name, "-D", f"es={es}", "--strict")
        t = f.header["target"]
        assert rc == 0 and t["target_met"] and t["achieved_error"] <= 0.05 and t["capped_by"] is None
        assert t["pilot"]["reused"] is False and f.header["passes"] == targeting.FINAL_PASSES
        data, se = f["radiance"].data.astype(np.float64), f["radiance_stderr"].data.astype(np.float64)
        assert abs(data.mean() - TRUTH) <= 4 * math.sqrt((se[..., 0] ** 2).sum()) / se[..., 0].size
        spent[name] = t["final_spp"]
    assert spent["easy"] < spent["hard"], spent


def test_a_cap_says_so_and_fails_only_with_strict(tmp_path, capsys):
    rc, f = _render_to_target(tmp_path, "capped", "-D", "es=0", "--max-spp", "64")
    out = capsys.readouterr().out
    t = f.header["target"]
    assert rc == 0 and not t["target_met"] and t["capped_by"] == "--max-spp 64" and t["final_spp"] == 64
    assert t["planned_spp"] > 64 and "capped by --max-spp 64" in out and "TARGET NOT MET" in out
    rc, f = _render_to_target(tmp_path, "strict", "-D", "es=0", "--max-spp", "64", "--strict")
    assert rc == 1 and f is not None  # written, and the exit status says the target was missed


def test_relative_error_definition():
    assert targeting.relative_error(np.array([2.0, 4.0]), np.array([0.3, 0.4])) == pytest.approx(
        math.sqrt((0.09 + 0.16) / 2) / 3)
    assert targeting.relative_error(np.zeros(3), np.zeros(3)) == 0.0
    assert targeting.relative_error(np.ones(3), None) == math.inf
    with pytest.raises(targeting.TargetError, match=r"--target-error 1e-06: allowed range 1e-05 <= E < 1"):
        targeting.check_target(1e-6)

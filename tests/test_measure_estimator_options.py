"""``steradian measure irradiance --light-sampling / --sampler-type``: the irradiance estimator's options
on the command line (steradian.probes.irradiance_probes), their help, their effect and their refusals."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from steradian.area_sampling import LIGHT_SAMPLING
from steradian.compare import stats
from steradian.probes import SAMPLERS


# A Lambertian disk light (R = 0.5 m, L = 2, facing down from h = 1 m) and no occluder.
R, H, L = 0.5, 1.0, 2.0
DISK = f"""<scene version="3.0.0">
  <shape type="disk" id="lamp">
    <transform name="to_world"><rotate x="1" angle="180"/><scale value="{R}"/><translate z="{H}"/></transform>
    <emitter type="area"><rgb name="radiance" value="{L}"/></emitter>
  </shape>
</scene>
"""
#: E on the disk's axis (Howell's catalogue, element to coaxial parallel disk), W m^-2.
EXPECTED = math.pi * L * R ** 2 / (R ** 2 + H ** 2)
#: float32: a few ulp of the closed form's 64-node rim sum (as in tests/test_measure.py).
F32_RTOL = 8 * np.finfo(np.float32).eps


@pytest.fixture
def files(tmp_path):
    (tmp_path / "disk.xml").write_text(DISK)
    (tmp_path / "p.csv").write_text("x,y,z,nx,ny,nz\n0,0,0,0,0,1\n")
    return tmp_path


def _run(args, capsys):
    from steradian import commands as cli

    rc = cli.main(args)
    return rc, capsys.readouterr()


def _read(path):
    header, rows = {}, []
    for line in path.read_text().splitlines():
        if line.startswith("# steradian:"):
            key, value = line[len("# steradian:"):].split(" ", 1)
            header[key] = json.loads(value)
        else:
            rows.append(line.split(","))
    return header, dict(zip(rows[0], rows[1]))


def test_help_names_the_choices_and_the_defaults(capsys):
    from steradian import commands as cli

    with pytest.raises(SystemExit):
        cli.main(["measure", "irradiance", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for name in LIGHT_SAMPLING + SAMPLERS:
        assert name in text
    assert "control_variate (default" in text and "auto (default" in text


@pytest.mark.parametrize("option, bad", [("--light-sampling", "importance"), ("--sampler-type", "sobol")])
def test_a_bad_value_is_one_line_naming_the_option_and_the_choices(files, capsys, option, bad):
    from steradian import commands as cli

    with pytest.raises(SystemExit) as stop:  # argparse: before anything is loaded
        cli.main(["measure", "irradiance", str(files / "disk.xml"), "--points", str(files / "p.csv"),
                  option, bad, "-o", str(files / "o.csv")])
    assert stop.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and option in lines[0] and bad in lines[0] and "choose from" in lines[0]
    assert not (files / "o.csv").exists()


def test_a_sampler_that_does_not_fit_the_passes_is_one_line(mi_rgb, files, capsys):
    # 4 passes of 6 samples: ldsampler keeps only powers of four (a control: stratified splits each pass
    # into launches of counts it keeps, 4 + 1 + 1, and runs).
    rc, cap = _run(["measure", "irradiance", str(files / "disk.xml"), "--points", str(files / "p.csv"),
                    "--spp", "24", "--passes", "4", "--sampler-type", "ldsampler", "-o", str(files / "o.csv")],
                   capsys)
    lines = cap.err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and "ldsampler" in lines[0] and "would run 16 for 6" in lines[0]
    assert not (files / "o.csv").exists()
    rc, _ = _run(["measure", "irradiance", str(files / "disk.xml"), "--points", str(files / "p.csv"),
                  "--spp", "24", "--passes", "4", "--sampler-type", "stratified", "-o", str(files / "o.csv"),
                  "--no-progress"], capsys)
    assert rc == 0 and "sampler: stratified" in _read(files / "o.csv")[0]["method"]


def test_target_error_pilot_and_final_run_the_same_sampler(mi_rgb, files):
    """--target-error on points (steradian.targeting.run_to_target): auto is multijitter for the pilot's
    passes (16 spp) and the final run's (any count, split into launches it keeps), so the pilot's error
    bounds the final one: pilot error x sqrt(pilot spp / final spp) is what 1 / sqrt(n) convergence
    gives, and a stratified sampler converges at least that fast (here, on an unoccluded disk light,
    much faster). Tolerance: each error is a standard error over 32 passes, whose relative noise is
    1 / sqrt(2 x 31) = 0.127; the log of their ratio has sd 0.18, allowed 4 of them (x exp(0.72)).
    The final error then holds its design, target / SAFETY, within the same bound.
    Negative control: a pilot on multijitter and a final run on independent (as when auto resolved per
    pass count) misses the prediction by multijitter's variance gain."""
    from steradian import probes, render, targeting

    scene = render.load_scene(files / "disk.xml")
    P, N = np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]])

    def measure(sampler_for):
        def once(n, passes, seed):
            m = probes.irradiance_probes(scene, P, N, spp=n, passes=passes, seed=seed, light_sampling="area",
                                         sampler_type=sampler_for(len(once.methods)))
            once.methods.append(m.method)
            return m, m.value, m.stderr, m.seconds, True
        once.methods = []
        return once

    bound = math.exp(4 * math.sqrt(2 / (2 * (targeting.PILOT_PASSES - 1))))
    target = 5e-4
    same = measure(lambda call: "auto")
    t = targeting.run_to_target(same, target, seed=5, pilot_spp=512)  # 16 spp per pilot pass
    assert len({m.split("sampler: ")[1] for m in same.methods}) == 1 and "multijitter" in same.methods[-1]
    predicted = t.pilot_error * math.sqrt(t.pilot_spp / t.spp)
    assert t.achieved / predicted < bound, (t.achieved, predicted)
    assert t.achieved < target / targeting.SAFETY * bound, (t.achieved, target)
    mixed = measure(lambda call: "multijitter" if call == 0 else "independent")  # call 0: the pilot
    t_bad = targeting.run_to_target(mixed, target, seed=5, pilot_spp=512)
    assert t_bad.achieved / (t_bad.pilot_error * math.sqrt(t_bad.pilot_spp / t_bad.spp)) > bound
    assert t_bad.achieved > target


def test_the_options_reach_the_estimator(mi_rgb, files, capsys):
    out = files / "o.csv"
    args = ["measure", "irradiance", str(files / "disk.xml"), "--points", str(files / "p.csv"), "-o", str(out),
            "--no-progress", "--spp", "4096", "--passes", "16", "--seed", "3"]
    # Default: the control variate. The disk is the scene's one shape and cannot shade itself, so the
    # closed form is exact (float32) and its zero spread stands, as the notes say.
    assert _run(args, capsys)[0] == 0
    header, row = _read(out)
    assert "control variate" in header["method"] and float(row["irradiance_stderr.R"]) == 0.0
    assert any("nothing in the scene can block the light" in t for t in header["notes"])
    assert float(row["irradiance.R"]) == pytest.approx(EXPECTED, rel=float(F32_RTOL))
    # Mitsuba's area sampling: Monte Carlo, judged by a z-test against the same closed form.
    # Student t with 15 dof (16 passes), two-sided 1 %: 2.95.
    bound = stats.z_bound(1, 0.01, dof=15)
    # auto: 256 samples per pass fill multijitter's 16 x 16 grid.
    for light_sampling, sampler, label, resolved in (("area", "independent", "area sampling", "independent"),
                                                     ("solid_angle", "auto", "solid-angle sampling", "multijitter")):
        assert _run(args + ["--light-sampling", light_sampling, "--sampler-type", sampler], capsys)[0] == 0
        header, row = _read(out)
        value, err = float(row["irradiance.R"]), float(row["irradiance_stderr.R"])
        assert header["method"].startswith(label) and f"sampler: {resolved} per pass" in header["method"]
        assert 0 < err < 0.01 * EXPECTED and abs(value - EXPECTED) < bound * err
        # Negative control: the small-source (point) approximation pi L R^2 / h^2, 25 % high, is rejected.
        assert abs(value - math.pi * L * R ** 2 / H ** 2) > bound * err

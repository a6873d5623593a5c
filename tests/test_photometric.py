"""The ``photometric`` emitter (plugins/photometric.py): exact flux of the
interpolated table, a normalised density sampled as it is evaluated, ray
weights equal to the flux, the cos^s closed form within the interpolation
error, and inverse-square irradiance under it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from steradian.luminaire_files import format_ies
from steradian.photometry import K_M


def cos_power_file(tmp_path, s, step_deg, i0=1.0, name="cos.ies"):
    """A rotationally symmetric IES table of I0 cos^s(gamma) W/sr (in cd: x 683), gamma 0..90."""
    g = np.linspace(0.0, 90.0, int(round(90 / step_deg)) + 1)
    cd = K_M * i0 * np.cos(np.radians(g)) ** s
    cd[-1] = 0.0  # cos(90 deg) in float64 is 6e-17, not 0
    path = tmp_path / name
    path.write_text(format_ies([0.0], g, cd[None, :], lumens=None))
    return path


def asymmetric_file(tmp_path, name="asym.ies"):
    """A table with no symmetry on C = 0..360, gamma 0..180 (cd)."""
    c = np.arange(0.0, 361.0, 30.0)
    g = np.arange(0.0, 181.0, 15.0)
    cc, gg = np.radians(c)[:, None], np.radians(g)[None, :]
    cd = 500.0 * (1.2 + np.cos(cc) * np.sin(cc) + 0.5 * np.cos(cc)) * np.cos(gg / 2) ** 4
    cd[-1] = cd[0]
    path = tmp_path / name
    path.write_text(format_ies(c, g, cd, lumens=1000.0))
    return path


def load(mi, path, **extra):
    return mi.load_dict({"type": "photometric", "filename": str(path), **extra})


def trapezoid_flux(s, step_deg, i0=1.0):
    """2 pi x the trapezoid rule in mu = cos(gamma) of I0 mu^s on the table's nodes (float64)."""
    g = np.radians(np.linspace(0.0, 90.0, int(round(90 / step_deg)) + 1))
    mu = np.cos(g)[::-1]
    mu[0] = 0.0
    f = i0 * mu ** s
    return 2 * math.pi * float(np.sum(np.diff(mu) * (f[1:] + f[:-1]) / 2))


def test_flux_is_exact_for_the_interpolant_and_the_closed_form_within_its_error(mi_rgb, tmp_path):
    s, i0 = 4.0, 2.0
    closed = 2 * math.pi * i0 / (s + 1)  # integral of I0 cos^s over the hemisphere
    errors = []
    for step in (10.0, 5.0, 2.5):
        e = load(mi_rgb, cos_power_file(tmp_path, s, step, i0, f"cos{step}.ies"))
        phi = e.flux()[0]
        # exact for the bilinear-in-cos(gamma) table: the trapezoid rule in mu; the file stores
        # 9 significant digits (rel 5e-10 per value), hence 1e-8, far below the errors checked next
        assert phi == pytest.approx(trapezoid_flux(s, step, i0), rel=1e-8)
        # trapezoid error bound: |err| <= 2 pi sum h^3/12 max|f''| <= 2 pi h_max^2/12 * I0 s(s-1) (f'' max at mu=1)
        h_max = float(np.max(np.abs(np.diff(np.cos(np.radians(np.arange(0, 90.0 + step, step)))))))
        bound = 2 * math.pi * h_max ** 2 / 12 * i0 * s * (s - 1)
        err = phi - closed
        assert 0 < err <= bound, (step, err, bound)  # f convex: the trapezoid rule overestimates
        errors.append(err)
    # second order: halving the step divides the error by about 4
    assert 3.5 < errors[0] / errors[1] < 4.5 and 3.5 < errors[1] / errors[2] < 4.5, errors
    # negative control: the bound rejects the closed form of a wrong exponent
    assert abs(phi - 2 * math.pi * i0 / (s + 2)) > bound


def test_scale_and_flux_normalisation(mi_rgb, tmp_path):
    path = asymmetric_file(tmp_path)
    base = load(mi_rgb, path).flux()[0]
    assert load(mi_rgb, path, scale=2.5).flux()[0] == pytest.approx(2.5 * base, rel=1e-12)
    e = load(mi_rgb, path, flux=7.0)
    assert e.flux()[0] == pytest.approx(7.0, rel=1e-12)
    d = np.array([[0.3, 0.2, 0.9]]) / np.linalg.norm([0.3, 0.2, 0.9])
    assert e.intensity_local(d)[0] == pytest.approx(load(mi_rgb, path).intensity_local(d)[0] * 7.0 / base, rel=1e-5)
    with pytest.raises(RuntimeError, match="scale or flux, not both"):
        load(mi_rgb, path, flux=1.0, scale=2.0)
    with pytest.raises(RuntimeError, match="scale = -1 is out of range"):
        load(mi_rgb, path, scale=-1.0)


def sub_cells(e, k=2):
    """Nodes of a k-fold refinement of the emitter's (C, mu) table."""
    def refine(x):
        return np.concatenate([np.linspace(a, b, k + 1)[:-1] for a, b in zip(x[:-1], x[1:])] + [x[-1:]])
    return refine(e._c_np), refine(e._mu_np)


def cell_integrals(e, c, mu):
    """Integral of I over each (C, mu) cell of the grid: area x I at the cell's centre (exact for a
    bilinear function on a cell inside one table cell: the midpoint rule integrates it exactly)."""
    cm, mm = (c[1:] + c[:-1]) / 2, (mu[1:] + mu[:-1]) / 2
    C, M = np.meshgrid(cm, mm, indexing="ij")
    s = np.sqrt(1 - M ** 2)
    dirs = np.stack([s * np.cos(C), s * np.sin(C), M], axis=-1).reshape(-1, 3)
    vals = e.intensity_local(dirs).reshape(C.shape)
    return vals * np.diff(c)[:, None] * np.diff(mu)[None, :]


def test_density_integrates_to_one(mi_rgb, tmp_path):
    e = load(mi_rgb, asymmetric_file(tmp_path))
    c, mu = sub_cells(e, 3)
    total = cell_integrals(e, c, mu).sum() / e.flux()[0]
    # exact quadrature; only the float32 evaluation of I (rel ~1e-7 per value) separates it from 1
    assert total == pytest.approx(1.0, abs=1e-5)


def histogram(e, dirs, c, mu):
    C = np.mod(np.arctan2(dirs[:, 1], dirs[:, 0]), 2 * np.pi)
    h, _, _ = np.histogram2d(C, np.clip(dirs[:, 2], -1, 1), bins=[c, mu])
    return h


def chi2_p(observed, expected):
    keep = expected > 5  # Pearson's chi-square needs expected counts of about 5 or more
    o, x = observed[keep], expected[keep]
    x = x * o.sum() / x.sum()
    return stats.chisquare(o, x).pvalue


def test_sample_ray_follows_the_intensity_and_weighs_the_flux(mi_rgb, tmp_path):
    e = load(mi_rgb, asymmetric_file(tmp_path))
    n = 400_000
    rng = np.random.default_rng(1)
    u = rng.random((n, 3)).astype(np.float32)
    ray, w = e.sample_ray(0.0, 0.5, mi_rgb.Point2f(u[:, 0], u[:, 1]), mi_rgb.Point2f(u[:, 1], u[:, 2]))
    w = np.asarray(w)
    # every ray carries Phi (float32 rounding of the stored flux)
    np.testing.assert_allclose(w, e.flux()[0], rtol=1e-6)
    dirs = np.stack([np.asarray(ray.d.x), np.asarray(ray.d.y), np.asarray(ray.d.z)], axis=1)
    c, mu = sub_cells(e, 2)
    observed = histogram(e, dirs, c, mu).ravel()
    expected = cell_integrals(e, c, mu).ravel() / e.flux()[0] * n
    # p-value of Pearson's chi-square; a correct sampler falls below 1e-3 once in 1000 runs (fixed seed)
    assert chi2_p(observed, expected) > 1e-3
    # negative control: a density flat inside each table cell (right cell masses, wrong shape) is rejected
    cc, mc = e._c_np, e._mu_np
    coarse = cell_integrals(e, *sub_cells(e, 2)).reshape(len(cc) - 1, 2, len(mc) - 1, 2).sum(axis=(1, 3))
    flat = np.repeat(np.repeat(coarse / 4, 2, axis=0), 2, axis=1).ravel() / e.flux()[0] * n
    assert chi2_p(observed, flat) < 1e-6


def test_sample_ray_uses_the_cell_sample_and_the_direction_sample(mi_rgb, tmp_path):
    # the ray direction depends on both 2D samples as documented (spatial_sample.x picks the cell)
    e = load(mi_rgb, asymmetric_file(tmp_path))
    r1, _ = e.sample_ray(0.0, 0.5, [0.3, 0.9], [0.2, 0.7])
    r2, _ = e.sample_ray(0.0, 0.5, [0.8, 0.9], [0.2, 0.7])
    r3, _ = e.sample_ray(0.0, 0.5, [0.3, 0.9], [0.6, 0.1])
    d = [np.asarray(r.d).ravel() for r in (r1, r2, r3)]
    assert not np.allclose(d[0], d[1]) and not np.allclose(d[0], d[2])


def test_interpolant_is_continuous_and_nonnegative(mi_rgb, tmp_path):
    e = load(mi_rgb, asymmetric_file(tmp_path))
    rng = np.random.default_rng(2)
    d = rng.normal(size=(20000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    vals = e.intensity_local(d)
    assert vals.min() >= 0
    # across C = 0/360 and at a node: values on both sides agree within the table's slope x the offset
    eps = 1e-3
    for c0, g0 in ((0.0, 40.0), (math.radians(30), math.radians(45))):
        g0 = math.radians(g0) if g0 > 3 else g0
        pts = [(c0 + sc * eps, g0 + sg * eps) for sc in (-1, 1) for sg in (-1, 1)]
        dirs = np.array([[math.sin(g) * math.cos(c), math.sin(g) * math.sin(c), math.cos(g)] for c, g in pts])
        v = e.intensity_local(dirs)
        assert np.ptp(v) < 1e-2 * v.max()  # table slope ~ 500 cd/rad / 683 x 2e-3 rad ~ 1.5e-3 W/sr


def test_probe_irradiance_is_the_inverse_square_law(mi_rgb, tmp_path):
    from steradian.probes import irradiance_probes

    s, h = 3.0, 2.0
    path = cos_power_file(tmp_path, s, 5.0, i0=5.0)
    scene = mi_rgb.load_dict({
        "type": "scene",
        "light": {"type": "photometric", "filename": str(path),
                  "to_world": mi_rgb.ScalarTransform4f().look_at([0, 0, h], [0, 0, 0], [0, 1, 0])},
    })
    # table nodes at gamma = 0, 30, 45, 60 degrees: there the interpolant is the closed form
    gam = np.radians([0.0, 30.0, 45.0, 60.0])
    x = h * np.tan(gam)
    pos = np.stack([x, 0 * x, 0 * x], axis=1)
    pos[2] = [0.0, x[2], 0.0]  # one probe along +y: rotational symmetry
    nrm = np.tile([0.0, 0.0, 1.0], (4, 1))
    m = irradiance_probes(scene, pos, nrm, spp=1, passes=1)
    d2 = h ** 2 + x ** 2
    expected = 5.0 * np.cos(gam) ** s * np.cos(gam) / d2  # E = I(gamma) cos(gamma) / d^2
    # delta light, one exact sample: float32 rounding only (rel ~1e-6); a 1e-4 tolerance fails a 1 % error
    np.testing.assert_allclose(np.asarray(m.value)[:, 0], expected, rtol=1e-4)
    assert not np.allclose(np.asarray(m.value)[:, 0], expected * 1.01, rtol=1e-4)
    lux = irradiance_probes(scene, pos, nrm, spp=1, passes=1, photometric=True)
    # photometric read-out: back to the file's candela x cos / d^2 (683 lm/W both ways)
    np.testing.assert_allclose(np.asarray(lux.value)[:, 0], K_M * expected, rtol=1e-4)


def test_lookat_aims_the_nadir_and_c0_is_local_x(mi_rgb, tmp_path):
    path = asymmetric_file(tmp_path)
    e = load(mi_rgb, path)
    frame = mi_rgb.load_dict({"type": "photometric", "filename": str(path),
                              "to_world": mi_rgb.ScalarTransform4f().look_at([0, 0, 3], [0, 0, 0], [0, 1, 0])})
    from steradian.probes import irradiance_probes
    scene = mi_rgb.load_dict({"type": "scene", "light": frame})
    m = irradiance_probes(scene, [[0.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]], spp=1, passes=1)
    # straight below: I(gamma = 0) / 3^2
    assert np.asarray(m.value)[0, 0] == pytest.approx(e.intensity_local([[0, 0, 1.0]])[0] / 9.0, rel=1e-5)
    # the C0 and C180 planes differ in this table, so the +x/-x asymmetry is visible
    d = math.sqrt(0.5)
    i_c0, i_c180 = e.intensity_local([[d, 0, d], [-d, 0, d]])
    assert i_c0 > 1.3 * i_c180


@pytest.mark.parametrize("text, words", [
    ("IESNA:LM-63-2002\nnot a keyword\nTILT=NONE\n", "line 2: "),
    ("IESNA:LM-63-2002\nTILT=NONE\n1 -1 1 2 1 1 2 0 0 0\n1 1 0\n0 90\n0\n5\n", "truncated"),
    ("IESNA:LM-63-2002\nTILT=NONE\n1 -1 1 2 1 1 2 0 0 0\n1 1 0\n0 90\n0\n5 -1\n", "line 7: intensity -1 is negative"),
    ("IESNA:LM-63-2002\nTILT=NONE\n1 -1 1 2 1 1 2 0 0 0\n1 1 0\n0 90\n0\n5 1 3\n", "inconsistent angle counts"),
    ("IESNA:LM-63-2002\nTILT=NONE\n1 -1 1 5000 1 1 2 0 0 0\n", "line 3: number of vertical angles = 5000"),
    ("IESNA:LM-63-2002\nTILT=NONE\n1 -1 1 2 1 1 2 0 0 0\n1 1 0\n0 90\n0\n0 0\n", "emits no light"),
])
def test_malformed_files_give_one_line_naming_file_and_line(mi_rgb, tmp_path, text, words):
    path = tmp_path / "bad.ies"
    path.write_text(text)
    with pytest.raises(RuntimeError) as e:
        load(mi_rgb, path)
    msg = str(e.value)
    assert "photometric: " in msg and str(path) in msg and words in msg, msg


def test_validation_case_passes_and_a_one_percent_error_fails(mi_rgb):
    from steradian.compare import validation

    case = {c.name: c for c in validation.load_cases()}["photometric_cos"]
    m = len(case.checks)
    res, _ = validation.run_case(case, "quick")
    assert all(r.verdict.passed for r in validation.judge(res, {case.name: case.tolerance}, m=m))
    # negative control: the luminaire 1 % too bright fails every lit check
    res, _ = validation.run_case(case, "quick", render_params={"I0": case.params["I0"] * 1.01})
    assert not any(r.verdict.passed for r in validation.judge(res, {case.name: case.tolerance}, m=m))


def test_desk_lamp_scene_has_its_ids_and_the_inverse_square_illuminance(mi_rgb):
    from steradian.paths import scenes_dir
    from steradian.probes import irradiance_probes

    scene = mi_rgb.load_file(str(scenes_dir() / "luminaires" / "desk_lamp.xml"))
    ids = {e.id() for e in scene.emitters()} | {s.id() for s in scene.shapes()} | {scene.sensors()[0].id()}
    assert {"lamp", "desk", "floor", "camera"} <= ids
    lux = irradiance_probes(scene, [[0.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]], spp=1, passes=1, photometric=True)
    # 400 cd at nadir (the file's first value), h = 0.5 m: E = 400 / 0.25 = 1600 lx (float32 rounding only)
    assert float(np.asarray(lux.value)[0, 0]) == pytest.approx(1600.0, rel=1e-5)


def test_measure_intensity_exports_ies_and_the_round_trip_reproduces_table_and_flux(mi_rgb, tmp_path, capsys):
    from steradian.commands import main
    from steradian.paths import scenes_dir

    src = scenes_dir() / "luminaires" / "desk_lamp.ies"
    out = tmp_path / "lamp.ies"
    assert main(["measure", "intensity", str(scenes_dir() / "luminaires" / "desk_lamp.xml"), "--emitter", "lamp",
                 "--resolution", "45x90", "--no-progress", "-o", str(out)]) == 0
    text = out.read_text()
    assert "[_FLUX]" in text and "683 lm/W" in text
    a, b = load(mi_rgb, src), load(mi_rgb, out)
    # at the measured pixel centres the exported table is the original interpolant (delta light: exact,
    # float32 rounding of the measurement and of the directions, rel ~1e-6)
    g = np.radians((np.arange(45) + 0.5) * 4.0)
    c = np.radians((np.arange(90) + 0.5) * 4.0)
    G, C = np.meshgrid(g, c, indexing="ij")
    d = np.stack([np.sin(G) * np.cos(C), np.sin(G) * np.sin(C), np.cos(G)], -1).reshape(-1, 3)
    ia, ib = a.intensity_local(d), b.intensity_local(d)
    assert np.abs(ia - ib).max() <= 1e-5 * ia.max()
    # flux: the new table re-interpolates between 4 degree nodes, an O(h^2) difference; measured 9.0e-4
    # at this grid (2.6e-4 at 2 degrees), so 3e-3; a 1 % error in the export would fail it
    assert b.flux()[0] == pytest.approx(a.flux()[0], rel=3e-3)
    stated = float(text.split("[_FLUX]")[1].split()[0])
    assert stated == pytest.approx(a.flux()[0] * K_M, rel=3e-3)


def _bilinear_c_cos_gamma(phot, c_deg, gamma_deg):
    """The table interpolated bilinearly in (C, cos gamma), as docs/luminaires.md specifies (numpy)."""
    c, g, t = phot.c_angles, phot.gamma_angles, phot.candela
    i = np.clip(np.searchsorted(c, c_deg, side="right") - 1, 0, len(c) - 2)
    j = np.clip(np.searchsorted(g, gamma_deg, side="right") - 1, 0, len(g) - 2)
    wc = (c_deg - c[i]) / (c[i + 1] - c[i])
    mu, mu0, mu1 = np.cos(np.radians(gamma_deg)), np.cos(np.radians(g[j])), np.cos(np.radians(g[j + 1]))
    wg = (mu0 - mu) / (mu0 - mu1)
    val = ((1 - wc) * (1 - wg) * t[i, j] + wc * (1 - wg) * t[i + 1, j] + (1 - wc) * wg * t[i, j + 1]
           + wc * wg * t[i + 1, j + 1])
    return np.where(gamma_deg <= g[-1], val, 0.0)


def _street_lux(phot, points, mirror_c=False):
    """E = sum over both lamps of I(C, gamma) cos(incidence) / d^2 (lx), in each lamp's frame (look_at, up +y:
    local x = world -x, local y = world +y, local z = world -z)."""
    E = np.zeros(len(points))
    for x in (-15.0, 15.0):
        d = points - np.array([x, 0.5, 8.0])
        r = np.linalg.norm(d, axis=1)
        lx, ly, lz = -d[:, 0], d[:, 1], -d[:, 2]
        C = np.degrees(np.arctan2(-ly if mirror_c else ly, lx)) % 360.0
        gamma = np.degrees(np.arccos(np.clip(lz / r, -1, 1)))
        E += _bilinear_c_cos_gamma(phot, C, gamma) * (8.0 / r) / r ** 2
    return E


def test_street_light_scene_field_statistics_against_the_file(mi_rgb, tmp_path):
    from steradian.illuminance_grid import measure_grid, plane_from_shape
    from steradian.luminaire_files import read_photometry
    from steradian.paths import scenes_dir

    folder = scenes_dir() / "luminaires"
    scene = mi_rgb.load_file(str(folder / "street_light.xml"))
    ids = {e.id() for e in scene.emitters()} | {s.id() for s in scene.shapes()} | {scene.sensors()[0].id()}
    assert {"lamp_west", "lamp_east", "road", "ground", "camera"} <= ids
    # Each luminaire emits the file's stated 10000 lm (the flux of the interpolant, float32 evaluation).
    for e in scene.emitters():
        assert float(np.asarray(e.flux())[0]) * K_M == pytest.approx(10000.0, rel=1e-5)
    plane = plane_from_shape(scene, "road", (10, 6))
    assert plane.size == pytest.approx((30.0, 7.0), rel=1e-6)
    g = measure_grid(scene, plane, photometric=True)
    phot = read_photometry(folder / "street_light.ies")
    want = _street_lux(phot, plane.points()[0])
    assert g.probes.exact and np.allclose(g.field.ravel(), want, rtol=1e-4)  # float32 directions near 88 deg
    assert g.stats.u0 == pytest.approx(want.min() / want.mean(), rel=1e-4)
    # Negative control: the C90 side turned to the pavement (C -> -C) lights the road less evenly.
    wrong = _street_lux(phot, plane.points()[0], mirror_c=True)
    assert abs(wrong.mean() / want.mean() - 1) > 0.05


def test_measure_intensity_exports_ldt_and_the_round_trip_reproduces_table_and_flux(mi_rgb, tmp_path):
    from steradian.commands import main
    from steradian.luminaire_files import read_photometry
    from steradian.paths import scenes_dir

    scene = str(scenes_dir() / "luminaires" / "desk_lamp.xml")
    src = scenes_dir() / "luminaires" / "desk_lamp.ies"
    for suffix in ("ldt", "ies"):
        assert main(["measure", "intensity", scene, "--emitter", "lamp", "--resolution", "45x90", "--no-progress",
                     "--no-diagram", "-o", str(tmp_path / f"lamp.{suffix}")]) == 0
    ldt, ies = read_photometry(tmp_path / "lamp.ldt"), read_photometry(tmp_path / "lamp.ies")
    assert ldt.format == "EULUMDAT" and ldt.symmetry == "none"
    # the same measured nodes in both formats: cd/klm x flux / 1000 undoes the division (9 significant digits)
    assert np.array_equal(ldt.gamma_angles, ies.gamma_angles)
    assert np.abs(ldt.candela - ies.candela).max() <= 1e-7 * ies.candela.max()
    a, b = load(mi_rgb, src), load(mi_rgb, tmp_path / "lamp.ldt")
    g = np.radians((np.arange(45) + 0.5) * 4.0)
    c = np.radians((np.arange(90) + 0.5) * 4.0)
    G, C = np.meshgrid(g, c, indexing="ij")
    d = np.stack([np.sin(G) * np.cos(C), np.sin(G) * np.sin(C), np.cos(G)], -1).reshape(-1, 3)
    ia, ib = a.intensity_local(d), b.intensity_local(d)
    assert np.abs(ia - ib).max() <= 1e-5 * ia.max()  # as the .ies round trip: float32 measurement
    assert b.flux()[0] == pytest.approx(a.flux()[0], rel=3e-3)  # re-interpolation between 4 degree nodes
    # the stated lamp flux is the measured one; the downward fraction (line 22) its share below gamma = 90
    assert ldt.lamp_lumens == pytest.approx(a.flux()[0] * K_M, rel=3e-3)
    lines = (tmp_path / "lamp.ldt").read_text().splitlines()
    assert 50 < float(lines[21]) < 100 and "683 lm/W" in lines[7]
    # Negative control: the table read with the lamp flux left out (cd/klm as cd) is far from the original.
    assert np.abs(ldt.candela * 1000.0 / ldt.lamp_lumens - ies.candela).max() > 0.01 * ies.candela.max()


def test_ldt_export_refuses_a_dark_map(tmp_path):
    from steradian.luminaire_files import format_ldt

    with pytest.raises(ValueError, match="must be positive"):
        format_ldt([0.0], [0.0, 90.0], [[0.0, 0.0]], 0.0, 0.0)

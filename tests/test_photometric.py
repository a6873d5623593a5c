"""The ``photometric`` emitter (plugins/photometric.py): exact flux of the
interpolated table, a normalised density sampled as it is evaluated, ray
weights equal to the flux, the cos^s closed form within the interpolation
error, and inverse-square irradiance under it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from steradian.luminaires.files import format_ies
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
    return refine(e.m_c_np), refine(e.m_mu_np)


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
    cc, mc = e.m_c_np, e.m_mu_np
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
    # no --resolution: the file's own equidistant angles (15 x 5 degrees) are the export's nodes
    assert main(["measure", "intensity", str(scenes_dir() / "luminaires" / "desk_lamp.xml"), "--emitter", "lamp",
                 "--no-progress", "-o", str(out)]) == 0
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
    # flux: exported at the file's own nodes (15 x 5 degrees), the same interpolant: float32 rounding only
    assert b.flux()[0] == pytest.approx(a.flux()[0], rel=1e-5)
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
    from steradian.luminaires.grid import measure_grid, plane_from_shape
    from steradian.luminaires.files import read_photometry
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
    from steradian.luminaires.files import read_photometry
    from steradian.paths import scenes_dir

    scene = str(scenes_dir() / "luminaires" / "desk_lamp.xml")
    src = scenes_dir() / "luminaires" / "desk_lamp.ies"
    for suffix in ("ldt", "ies"):
        assert main(["measure", "intensity", scene, "--emitter", "lamp", "--no-progress",
                     "--no-diagram", "-o", str(tmp_path / f"lamp.{suffix}")]) == 0
    ldt, ies = read_photometry(tmp_path / "lamp.ldt"), read_photometry(tmp_path / "lamp.ies")
    # the desk lamp is symmetric about the C0-C180 plane: the measured table is too (float32), so Isym 2
    assert ldt.format == "EULUMDAT" and ldt.symmetry == "C0-C180 plane"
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
    # measured at the file's own nodes (15 x 5 degrees): the same interpolant, float32 rounding only
    assert b.flux()[0] == pytest.approx(a.flux()[0], rel=1e-5)
    # the stated lamp flux is the measured one; the downward fraction (line 22) its share below gamma = 90
    assert ldt.lamp_lumens == pytest.approx(a.flux()[0] * K_M, rel=1e-5)
    lines = (tmp_path / "lamp.ldt").read_text().splitlines()
    assert 50 < float(lines[21]) < 100 and "683 lm/W" in lines[7]
    # Negative control: the table read with the lamp flux left out (cd/klm as cd) is far from the original.
    assert np.abs(ldt.candela * 1000.0 / ldt.lamp_lumens - ies.candela).max() > 0.01 * ies.candela.max()


def test_ldt_export_refuses_a_dark_map(tmp_path):
    from steradian.luminaires.files import format_ldt

    with pytest.raises(ValueError, match="must be positive"):
        format_ldt([0.0], [0.0, 90.0], [[0.0, 0.0]], 0.0, 0.0)


# --- IES photometric type B -------------------------------------------------------------------

def type_b_text(h, v, candela, ptype=2):
    """An LM-63-2002 file of photometric type ``ptype`` (2: B); ``candela`` (len(h), len(v)) in cd,
    one run of vertical angles per horizontal angle [LM63]. Line 4: the photometric type, line 6: the
    vertical angles, line 7: the horizontal angles."""
    num = lambda a: " ".join(f"{x:.9g}" for x in np.ravel(a))  # noqa: E731
    rows = "\n".join(num(r) for r in np.asarray(candela).reshape(len(h), len(v)))
    return (f"IESNA:LM-63-2002\n[TEST] type B\nTILT=NONE\n1 -1 1 {len(v)} {len(h)} {ptype} 2 0 0 0\n1 1 0\n"
            f"{num(v)}\n{num(h)}\n{rows}\n")


def type_b_angles(d):
    """(H, V) in radians of local unit directions, nadir +z and C0 +x (docs/luminaires.md):
    d(H, V) = (cos H sin V, -sin H, cos H cos V); V outside -90..90 where z < 0."""
    return np.arcsin(np.clip(-d[:, 1], -1, 1)), np.arctan2(d[:, 0], d[:, 2])


def lobe_b(d, i0, h_sign=1.0, v_sign=1.0):
    """Closed form of the test web, W/sr: I0 max(sin H, 0) (V + 90)/180 for z >= 0, else 0. It is
    bilinear in (V, sin H) with a node at H = 0, so the emitter's interpolant is exact."""
    h, v = type_b_angles(d)
    val = i0 * np.maximum(h_sign * np.sin(h), 0.0) * (v_sign * v + math.pi / 2) / math.pi
    return np.where(d[:, 2] >= 0, val, 0.0)


H_B = np.array([-90.0, -60.0, -30.0, 0.0, 20.0, 45.0, 70.0, 90.0])
V_B = np.array([-90.0, -50.0, -10.0, 0.0, 30.0, 60.0, 90.0])


def lobe_b_file(tmp_path, i0, name="flood.ies"):
    hh, vv = np.radians(H_B)[:, None], np.radians(V_B)[None, :]
    cd = K_M * i0 * np.maximum(np.sin(hh), 0.0) * (vv + math.pi / 2) / math.pi
    cd[np.abs(cd) < 1e-9] = 0.0
    path = tmp_path / name
    path.write_text(type_b_text(H_B, V_B, cd))
    return path


def unit_dirs(n, seed):
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_type_b_intensity_and_flux_match_the_closed_form_and_pin_the_axes(mi_rgb, tmp_path):
    i0 = 3.0
    e = load(mi_rgb, lobe_b_file(tmp_path, i0))
    d = unit_dirs(20000, 3)
    got = e.intensity_local(d)
    # the interpolant is the closed form: float32 evaluation only (rel ~1e-6 of I0)
    tol = 1e-5 * i0
    np.testing.assert_allclose(got, lobe_b(d, i0), rtol=0, atol=tol)
    # light only towards -y (H > 0) and in front (z > 0, V within -90..90)
    assert got[d[:, 1] > 1e-3].max() == 0.0 and got[d[:, 2] < -1e-3].max() == 0.0 and got.min() >= 0.0
    # negative controls: the wrong sign of H, of V, or the pole taken as +x, fail the same check
    for wrong in (lobe_b(d, i0, h_sign=-1.0), lobe_b(d, i0, v_sign=-1.0), lobe_b(d[:, [1, 0, 2]], i0)):
        assert np.abs(got - wrong).max() > 100 * tol
    # flux: I0 int_{-pi/2}^{pi/2} (V + pi/2)/pi dV int_0^{pi/2} sin H cos H dH = I0 (pi/2)(1/2) W,
    # exact for the interpolant (the 9-digit file values: rel 5e-10)
    assert e.flux()[0] == pytest.approx(i0 * math.pi / 4, rel=1e-7)
    assert abs(e.flux()[0] - i0 * math.pi / 2) > 0.1  # the full-sphere (wrong V range) integral


def test_type_b_sampling_follows_the_web_and_weighs_the_flux(mi_rgb, tmp_path):
    e = load(mi_rgb, lobe_b_file(tmp_path, 2.0))
    n = 200_000
    u = np.random.default_rng(4).random((n, 3)).astype(np.float32)
    ray, w = e.sample_ray(0.0, 0.5, mi_rgb.Point2f(u[:, 0], u[:, 1]), mi_rgb.Point2f(u[:, 1], u[:, 2]))
    np.testing.assert_allclose(np.asarray(w), e.flux()[0], rtol=1e-6)
    d = np.stack([np.asarray(ray.d.x), np.asarray(ray.d.y), np.asarray(ray.d.z)], axis=1)
    assert (d[:, 1] <= 1e-6).all() and (d[:, 2] >= -1e-6).all()  # no ray where the web is dark
    # density I/Phi: P(x > 0) = int_0^{pi/2} (V + pi/2) dV / int_{-pi/2}^{pi/2} (V + pi/2) dV = 3/4;
    # E[-y] = E[sin H] = (1/3)/(1/2) = 2/3 with variance 1/2 - 4/9 = 1/18. Tolerance 5 standard errors.
    p = float(np.mean(d[:, 0] > 0))
    assert abs(p - 0.75) < 5 * math.sqrt(0.75 * 0.25 / n)
    assert abs(float(np.mean(-d[:, 1])) - 2 / 3) < 5 * math.sqrt(1 / 18 / n)
    # negative control: the mirrored V (P = 1/4) is far outside that tolerance
    assert abs(p - 0.25) > 50 * math.sqrt(0.75 * 0.25 / n)
    # sampled and evaluated densities agree: the mean of I(d)/Phi over samples is int I^2/Phi^2 dOmega
    # (same interpolant both ways; checked against a uniform-sphere estimate of that integral)
    ref = unit_dirs(400_000, 5)
    i_ref = e.intensity_local(ref) / e.flux()[0]
    expect = 4 * math.pi * float(np.mean(i_ref ** 2))
    se = 4 * math.pi * float(np.std(i_ref ** 2)) / math.sqrt(len(ref))
    got = float(np.mean(e.intensity_local(d) / e.flux()[0]))
    se_got = float(np.std(e.intensity_local(d) / e.flux()[0])) / math.sqrt(n)
    assert abs(got - expect) < 5 * math.hypot(se, se_got)


def test_type_b_lateral_symmetry_mirrors_h(mi_rgb, tmp_path):
    i0 = 1.5
    h = np.array([0.0, 30.0, 60.0, 90.0])
    hh, vv = np.radians(h)[:, None], np.radians(V_B)[None, :]
    cd = K_M * i0 * np.sin(hh) * (vv + math.pi / 2) / math.pi
    cd[np.abs(cd) < 1e-9] = 0.0
    path = tmp_path / "sym.ies"
    path.write_text(type_b_text(h, V_B, cd))
    e = load(mi_rgb, path)
    d = unit_dirs(10000, 6)
    expected = lobe_b(d, i0) + lobe_b(d, i0, h_sign=-1.0)  # I0 |sin H| (V + 90)/180
    np.testing.assert_allclose(e.intensity_local(d), expected, rtol=0, atol=1e-5 * i0)
    assert e.flux()[0] == pytest.approx(i0 * math.pi / 2, rel=1e-7)
    assert e.m_photometry.symmetry == "H0 plane (lateral)"


def test_type_b_through_a_scene_with_lookat(mi_rgb, tmp_path):
    from steradian.probes import irradiance_probes

    i0, r = 3.0, 2.0
    path = lobe_b_file(tmp_path, i0)
    e = load(mi_rgb, path)
    # aimed straight down from z = r, up = +y: local +z is world -z, local +x is world -x (look_at),
    # local -y (the web's pole H = 90) is world +y
    to_world = mi_rgb.ScalarTransform4f().look_at([0, 0, r], [0, 0, 0], [0, 1, 0])
    scene = mi_rgb.load_dict({"type": "scene", "light": {"type": "photometric", "filename": str(path),
                                                          "to_world": to_world}})
    local = np.array([[0.3, -0.6, 0.7], [-0.5, -0.2, 0.8], [0.1, -0.9, 0.2]])
    local /= np.linalg.norm(local, axis=1, keepdims=True)
    world = local * np.array([-1.0, 1.0, -1.0])  # look_at: local (x, y, z) -> world (-x, y, -z)
    pos = np.array([0.0, 0.0, r]) + r * world
    m = irradiance_probes(scene, pos, -world, spp=1, passes=1)
    # facing the light at distance r: E = I(d) / r^2 (float32 rounding; a 1e-4 tolerance fails a 1 % error)
    np.testing.assert_allclose(np.asarray(m.value)[:, 0], lobe_b(local, i0) / r ** 2, rtol=1e-4)
    np.testing.assert_allclose(e.intensity_local(local), lobe_b(local, i0), rtol=1e-5)
    assert not np.allclose(np.asarray(m.value)[:, 0], lobe_b(local, i0, v_sign=-1.0) / r ** 2, rtol=1e-2)


@pytest.mark.parametrize("h, v, words", [
    ([-100.0, 0.0, 90.0], [-90.0, 0.0, 90.0], "line 7: horizontal angle -100 is out of range; allowed: -90..90"),
    ([10.0, 45.0, 90.0], [-90.0, 0.0, 90.0], "line 7: type B horizontal angles start at 10"),
    ([-90.0, 0.0, 80.0], [-90.0, 0.0, 90.0], "line 7: type B horizontal angles end at 80"),
    ([-90.0, 0.0, 90.0], [0.0, 45.0, 90.0], "line 6: type B vertical angles 0..90 are not supported"),
    ([-90.0, 0.0, 90.0], [-90.0, 0.0, 120.0], "line 6: vertical angle 120 is out of range; allowed: -90..90"),
])
def test_bad_type_b_files_give_one_line_naming_file_and_line(mi_rgb, tmp_path, h, v, words):
    from steradian.luminaires.files import LuminaireFileError, read_photometry

    path = tmp_path / "bad_b.ies"
    path.write_text(type_b_text(h, v, np.ones((len(h), len(v)))))
    with pytest.raises(LuminaireFileError) as e:
        read_photometry(path)
    msg = str(e.value)
    assert msg.startswith(f"{path}: ") and words in msg and "\n" not in msg, msg
    with pytest.raises(RuntimeError, match="photometric: filename: .*" + words.split(":")[0]):
        load(mi_rgb, path)  # the emitter passes the same line on


def test_type_a_is_refused_naming_file_and_line(mi_rgb, tmp_path):
    path = tmp_path / "type_a.ies"
    path.write_text(type_b_text([-90.0, 0.0, 90.0], [-90.0, 0.0, 90.0], np.ones((3, 3)), ptype=3))
    with pytest.raises(RuntimeError, match=r"line 4: photometric type A \(3\) is not supported"):
        load(mi_rgb, path)


@pytest.mark.parametrize("variant", ["mi_rgb", "mi_scalar"])
def test_python_list_samples_give_the_typed_results(variant, request, tmp_path):
    # Mitsuba's C++ emitters take Python lists for samples; this Python emitter converts them itself
    mi = request.getfixturevalue(variant)
    e = load(mi, lobe_b_file(tmp_path, 3.0))
    r_list, w_list = e.sample_ray(0.0, 0.5, [0.3, 0.9], [0.2, 0.7])
    r_typed, w_typed = e.sample_ray(0.0, 0.5, mi.Point2f(0.3, 0.9), mi.Point2f(0.2, 0.7))
    np.testing.assert_array_equal(np.asarray(r_list.d).ravel(), np.asarray(r_typed.d).ravel())
    np.testing.assert_array_equal(np.asarray(w_list).ravel(), np.asarray(w_typed).ravel())
    # control: another direction sample moves the ray
    r_other, _ = e.sample_ray(0.0, 0.5, [0.3, 0.9], [0.6, 0.1])
    assert not np.allclose(np.asarray(r_other.d).ravel(), np.asarray(r_typed.d).ravel())
    it = mi.Interaction3f()
    it.p, it.time = mi.Point3f(0.3, -0.6, 0.7), 0.0
    (ds_l, v_l), (ds_t, v_t) = e.sample_direction(it, [0.2, 0.3]), e.sample_direction(it, mi.Point2f(0.2, 0.3))
    np.testing.assert_array_equal(np.asarray(v_l).ravel(), np.asarray(v_t).ravel())
    # the light seen from it.p: I(d) / r^2, d = it.p / |it.p| the emission direction (identity frame)
    d = np.array([[0.3, -0.6, 0.7]]) / math.sqrt(0.94)
    assert np.asarray(v_l).ravel()[0] == pytest.approx(lobe_b(d, 3.0)[0] / 0.94, rel=1e-5)

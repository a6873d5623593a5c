"""The shading study (compare/shading/), its meshes and its command.

Convergence and highlight claims are checked against the analytic sphere
rendered per pixel, with margins derived from the reference's Monte Carlo
standard error (independent passes); the ambient fit is checked on synthetic
data with a known answer and on the path-traced room.
"""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from steradian import paths
from steradian.compare import shading

RES = 48


def _make_meshes():
    spec = importlib.util.spec_from_file_location("make_meshes", paths.scene("shading/make_meshes.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_committed_meshes_are_what_the_generator_writes():
    mm = _make_meshes()
    for name, data in mm.all_meshes().items():
        assert paths.scene("shading/meshes/" + name).read_bytes() == data, name


def test_generated_spheres_are_closed_outward_and_on_the_unit_sphere():
    mm = _make_meshes()
    for pos, nrm, faces in [mm.uv_sphere(12, 6), mm.icosphere(2)]:
        assert np.allclose(np.linalg.norm(pos, axis=1), 1.0, atol=1e-12)
        assert np.allclose(nrm, pos)
        p0, p1, p2 = (pos[faces[:, k]] for k in range(3))
        cross = np.cross(p1 - p0, p2 - p0)
        assert np.all(np.einsum("ij,ij->i", cross, p0 + p1 + p2) > 0)  # wound outward
        # Divergence theorem: the enclosed volume sum (p0 . (p1 x p2)) / 6 is positive and
        # below the sphere's 4 pi / 3 (an inscribed polyhedron); it fails for a mesh with holes
        # or flipped faces.
        vol = np.einsum("ij,ij->i", p0, np.cross(p1, p2)).sum() / 6
        assert 0.6 * 4 * np.pi / 3 < vol < 4 * np.pi / 3
        # closed: every edge is shared by exactly two faces, once in each direction
        edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
        assert len({tuple(e) for e in edges}) == len(edges)
        assert {tuple(e) for e in edges} == {(b, a) for a, b in edges}
    assert len(mm.uv_sphere(12, 6)[2]) == 2 * 12 * 5 and len(mm.icosphere(2)[2]) == 20 * 16


def test_erode_and_metrics_on_known_arrays():
    m = np.zeros((5, 5), bool)
    m[1:4, 1:4] = True
    e = shading.erode(m)
    assert e.sum() == 1 and e[2, 2]
    ref = np.ones((4, 4, 3))
    img = ref * 1.1
    mask = np.ones((4, 4), bool)
    assert shading.relative_rms(img, ref, mask) == pytest.approx(0.1, rel=1e-12)
    assert shading.peak_ratio(img, ref, mask) == pytest.approx(1.1, rel=1e-12)
    assert shading.luminance(np.ones((1, 1, 3)))[0, 0] == pytest.approx(1.0, rel=1e-12)  # BT.709 weights sum to 1
    with pytest.raises(shading.ShadingError, match="covers no pixel"):
        shading.relative_rms(img, ref, ~mask)


def test_coverage_mask_is_where_the_image_has_the_object(mi_rgb):
    case = [c for c in shading.default_cases(["quad"]) if c.name == "quad_diag02"][0]
    img, *_, mask = shading.render_case(case, "phong", RES, 4, 0, {})
    lit = shading.luminance(img) > 0
    inner = shading.erode(mask)
    # every pixel whose 3x3 neighbourhood hits the quad is lit (the light reaches all of it),
    # and every pixel wholly off the quad is black: the mask is not flipped or transposed
    assert inner.any() and np.all(lit[inner])
    assert np.all(~lit[shading.erode(~mask)])
    assert 0.2 < mask.mean() < 0.9


def _sphere(levels):
    return [c for c in shading.default_cases(["icosphere"]) if c.name in [f"icosphere_{lv}" for lv in levels]]


def _converging(errors, noise):
    """Each subdivision at least halves the error, up to the noise of an error estimate.

    A subdivision halves the edge length h; the inscribed mesh's position and
    interpolated-normal errors are O(h^2) (a quarter per level), so "at least
    halving" is a margin of 2 over that rate.
    """
    return all(b < 0.5 * a + noise for a, b in zip(errors, errors[1:]))


def test_phong_converges_to_the_analytic_sphere_and_coarse_gouraud_loses_the_highlight(mi_rgb):
    spp, ref_spp, passes = 256, 2048, 4
    cases = _sphere([0, 1, 2, 3])
    ref, ref_se, ref_mask = shading.render_reference(cases[0], RES, ref_spp, passes, 0, {})
    m_all = shading.erode(ref_mask)
    # noise of an spp-sample image's relative RMS error: the reference's relative standard
    # error scaled by sqrt(ref_spp / spp) (independent samples), plus the reference's own
    noise = np.sqrt(np.mean(ref_se[m_all] ** 2)) / np.sqrt(np.mean(ref[m_all] ** 2)) * (np.sqrt(ref_spp / spp) + 1)
    errors, wrong = [], []
    for case in cases:
        img, *_, mask = shading.render_case(case, "phong", RES, spp, 0, {})
        m = shading.erode(mask & ref_mask)
        errors.append(shading.relative_rms(img, ref, m))
        wrong.append(shading.relative_rms(img, ref * 1.1, m))  # a reference 10 % too bright
    assert _converging(errors, noise), (errors, noise)
    # The same check fails against a wrong reference: the error stalls near 10 %.
    assert not _converging(wrong, noise), (wrong, noise)

    img, *_, mask = shading.render_case(cases[1], "gouraud", RES, spp, 0, {})
    m = shading.erode(mask & ref_mask)
    peak = shading.peak_ratio(img, ref, m)
    # The reference's peak luminance is known to its standard error there (from passes);
    # a Gouraud peak 5 standard errors below it is below it, not noise.
    y = shading.luminance(ref)
    i = np.unravel_index(np.argmax(np.where(m, y, -np.inf)), y.shape)
    se_peak = float(shading.luminance(ref_se[i][None, None, :])[0, 0] / y[i])
    assert peak < 1 - 5 * se_peak, (peak, se_peak)
    assert peak < 0.5  # and by far: icosphere level 1 has no vertex near the highlight
    img, *_, mask = shading.render_case(cases[1], "phong", RES, spp, 0, {})
    # per-pixel (Phong) shading on the same mesh keeps much more of it
    assert shading.peak_ratio(img, ref, shading.erode(mask & ref_mask)) > peak + 5 * se_peak


def test_study_refuses_phong_and_gouraud_on_a_mesh_without_vertex_normals(mi_rgb):
    case = _sphere([1])[0]
    for method in ("phong", "gouraud"):
        with pytest.raises(shading.ShadingError, match=f"{method} shading: mesh 'sphere' has no vertex normals"):
            shading.render_case(case, method, 16, 1, 0, {"face_normals": "true"})
    img, *_ = shading.render_case(case, "flat", 16, 1, 0, {})  # flat needs none
    assert img.max() > 0


def test_ambient_fit_recovers_a_known_constant_and_reports_the_residual():
    rng = np.random.default_rng(1)
    albedo = rng.uniform(0.1, 0.8, size=(40, 50, 3))
    ia = np.array([0.2, 0.3, 0.1])
    noise = 0.01
    indirect = albedo * ia + rng.normal(0, noise, size=albedo.shape)
    fit = shading.ambient_fit(indirect, albedo)
    # least-squares slope standard error: sigma / sqrt(sum k^2) per channel; 5 of them
    se = noise / np.sqrt(np.sum(albedo ** 2, axis=(0, 1)))
    assert np.all(np.abs(fit["I_a"] - ia) < 5 * se)
    assert fit["rms"] == pytest.approx(noise, rel=0.05)  # 6000 residuals: sample sd within ~1 %
    assert np.allclose(fit["residual"], indirect - albedo * fit["I_a"])
    # A model error shows up: an extra constant offset is not k_a I_a
    off = shading.ambient_fit(indirect + 0.1, albedo)
    assert off["rms"] > 3 * noise and np.all(off["r2"] < fit["r2"])
    with pytest.raises(shading.ShadingError, match="differ in shape"):
        shading.ambient_fit(indirect, albedo[..., :1])


def test_room_ambient_is_a_poor_stand_in_for_interreflection(mi_rgb):
    room = shading.room_study(res=32, spp=256, passes=4, seed=0, defines={})
    fit = room["fit"]
    se = np.sqrt(np.mean(room["indirect_stderr"] ** 2))
    assert fit["rms"] > 2 * se  # the residual is the model's, beyond Monte Carlo noise
    assert np.all(fit["r2"] < 0.9)
    # Scale check against the integrating-sphere estimate E_ind/pi (exact only for a sphere).
    # The fitted I_a is exactly the k^2-weighted mean of E_ind/pi over the visible pixels
    # (L_ind = k E_ind / pi on a Lambertian wall), so fit/estimate measures how far the
    # cube's E_ind strays from the sphere's uniform value where the camera looks: measured
    # 1.03, 1.14, 1.11 (R, G, B; here and at 96 px, 1024 spp). The plausible pipeline
    # errors below are off by factors of 1.78 or more. A bound of a factor 1.25 sits between
    # the two (1.10 times the worst measured gap, 1/1.42 of the nearest wrong factor): it
    # passes the right pipeline and fails each wrong one, both checked here.
    est = room["sphere_estimate"]

    def scale_ok(ia):
        return bool(np.all(np.abs(np.log(ia / est)) <= np.log(1.25)))

    assert scale_ok(fit["I_a"]), fit["I_a"] / est
    rho = np.sum([a * np.array(r) for a, r in shading.ROOM_WALLS], axis=0) / 24.0  # area-weighted, A = 24 m^2
    wrong = {"full light fitted instead of indirect": shading.ambient_fit(room["full"], room["albedo"])["I_a"],
             "L_ind ~ I_a without k_a": room["indirect"].mean(axis=(0, 1)),
             "E_total/pi (direct included)": est / rho,
             "no 1/(1 - rho)": est * (1 - rho)}
    for name, ia in wrong.items():
        assert not scale_ok(ia), (name, ia / est)
    # energy bookkeeping: indirect light is non-negative on average in every channel
    assert np.all(room["indirect"].mean(axis=(0, 1)) > 0)


def test_shading_command_writes_the_report(tmp_path, mi_rgb):
    from steradian import commands as cli

    out = tmp_path / "rep"
    rc = cli.main(["shading", "quad", "bigtriangle", "icosphere", "room", "--levels", "2", "--res", "24", "--spp", "2",
                   "--reference-spp", "8", "--room-spp", "16", "--room-res", "16", "-o", str(out)])
    assert rc == 0
    md = (out / "report.md").read_text()
    for heading in ("Spheres: error against tessellation", "Two triangulations of one quad",
                    "A highlight inside one large triangle", "The ambient term"):
        assert heading in md
    html = (out / "index.html").read_text()
    assert "data:image/png;base64," in html
    assert (out / "images" / "error_vs_triangles.png").stat().st_size > 1000
    assert (out / "exr" / "icosphere_1_gouraud.exr").is_file()


def test_shading_command_bad_input(tmp_path, capsys):
    from steradian import commands as cli

    assert cli.main(["shading", "nosuchscene", "-o", str(tmp_path)]) == 2
    assert "nosuchscene: scene file does not exist" in capsys.readouterr().err
    plain = tmp_path / "plain.xml"
    plain.write_text('<scene version="3.0.0"><shape type="sphere"/></scene>')
    assert cli.main(["shading", str(plain), "-o", str(tmp_path)]) == 2
    assert "needs the parameters $integrator, $face_normals" in capsys.readouterr().err
    assert cli.main(["shading", "quad", "--res", "0", "-o", str(tmp_path)]) == 2
    assert cli.main(["shading", "quad", "-D", "mesh=x.ply", "-o", str(tmp_path)]) == 2
    assert "the study sets $mesh itself" in capsys.readouterr().err
    assert cli.main(["shading", "quad", "--workers", "0", "-o", str(tmp_path / "w")]) == 2
    err = capsys.readouterr().err
    assert err == "steradian: error: --workers 0: allowed range 1 to 256\n" and not (tmp_path / "w").exists()


# --- the report's conclusions follow the measured numbers ---------------------------------------

from steradian.compare.shading import judge as shading_judge  # noqa: E402


def test_quad_conclusion_explains_only_the_pattern_it_measured():
    expected = {"flat": 9e-8, "facet": 0.82, "gouraud": 0.71, "phong": 1e-7}
    assert "flat and Phong shading cannot see the diagonal" in shading_judge.quad_conclusion(expected)
    # Negative control: flat seeing the split (a bug in face normals) must not be explained away.
    wrong = dict(expected, flat=0.05)
    text = shading_judge.quad_conclusion(wrong)
    assert "cannot see" not in text and "flat sees the diagonal (relative RMS difference 0.05)" in text


def test_highlight_conclusion_explains_only_the_pattern_it_measured():
    expected = {"flat": 1.004, "facet": 0.116, "gouraud": 0.041, "phong": 1.004}
    assert "Gouraud shading has no highlight at all" in shading_judge.highlight_conclusion(expected)
    wrong = dict(expected, gouraud=0.95)  # a Gouraud that kept the highlight contradicts the explanation
    text = shading_judge.highlight_conclusion(wrong)
    assert "no highlight at all" not in text and "gouraud keeps the highlight (peak 0.95)" in text


def test_room_conclusion_follows_the_residual_and_the_noise():
    pattern = {"upper": 0.02, "lower": -0.01, "bleed_left": 0.003, "bleed_right": 0.002}
    text = shading_judge.room_conclusion(pattern, rms=0.04, se=0.01)
    assert "too dark: near the light" in text and "colour bleeding" in text and "4.0 times" in text
    assert "mostly the model's error" in text
    flipped = shading_judge.room_conclusion(dict(pattern, upper=-0.02, lower=0.01), rms=0.04, se=0.01)
    assert "near the light" not in flipped and "-0.02 in the upper half" in flipped
    noisy = shading_judge.room_conclusion(dict(pattern, bleed_left=-0.001), rms=0.015, se=0.01)
    assert "colour bleeding" not in noisy and "raise --room-spp" in noisy


def test_residual_pattern_reads_halves_and_thirds():
    residual = np.zeros((4, 6, 3))
    residual[:2] += 0.1          # upper half too dark
    residual[2:] -= 0.1          # lower half too bright
    residual[:, :2, 0] += 0.05   # red excess on the left third
    albedo = np.full((4, 6, 3), 0.6)
    p = shading_judge.residual_pattern(residual, albedo)
    assert p["upper"] > 0 > p["lower"] and p["bleed_left"] == pytest.approx(0.05) and p["bleed_right"] == 0


def _mitsuba_uses(source: str) -> list[str]:
    """Imports of mitsuba/drjit and attribute uses of ``mi``/``dr`` in Python source."""
    import ast

    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            names = [a.name for a in node.names] + ([node.module] if isinstance(node, ast.ImportFrom) else [])
            found += [n for n in names if n and n.split(".")[0] in ("mitsuba", "drjit")]
        elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in ("mi", "dr"):
            found.append(f"{node.value.id}.{node.attr}")
    return found


def test_compare_package_calls_mitsuba_only_in_study_render_and_the_atlas_measurements():
    # Rendering goes through the core (steradian.render, steradian.spectral) and compare/study_render.py;
    # the stability atlas's measuring modules (and its light kinds' measure(), run in sweep workers)
    # call Mitsuba themselves, as does the explorer's API. Nothing else in steradian.compare does (judge and report modules import
    # none of these: test_architecture).
    assert _mitsuba_uses("import mitsuba as mi\nimg = mi.render(scene)\n") == ["mitsuba", "mi.render"]  # the check bites
    import steradian.compare as pkg
    from pathlib import Path

    root = Path(pkg.__file__).parent
    # sweep.py's init_worker sets a worker's Mitsuba variant and Dr.Jit thread count
    measuring = {"study_render.py", "sweep.py", *(f"stability/{m}.py" for m in ("run", "bsdf", "harness", "warp", "arrays")),
                 *(f"stability/lights/{k}.py" for k in ("area", "lobe", "point", "warnspot")),
                 "explore/api.py",  # the explorer's panels are computed by the plugins themselves
                 "fit/run.py"}  # image-space fits put each candidate on the scene's shapes (set_bsdf, mi.traverse);
    # their renders go through the core (steradian.image_fit)
    sources = sorted(root.rglob("*.py"))
    assert len(sources) >= 10
    assert _mitsuba_uses((root / "study_render.py").read_text())  # the exception is real
    for f in sources:
        if str(f.relative_to(root)) not in measuring:
            assert not _mitsuba_uses(f.read_text()), f.relative_to(root)

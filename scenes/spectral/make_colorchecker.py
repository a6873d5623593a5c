"""Write the ColorChecker scene of the spectral composition study (``steradian spectral``).

Run ``.venv/bin/python scenes/spectral/make_colorchecker.py`` to (re)write
``scenes/spectral/colorchecker.xml`` and ``scenes/spectral/illuminants/<NAME>.spd``; the output is
deterministic, so the committed files can be checked against a fresh run (tests/test_spectral.py does).

Data (through colour-science 0.4 [colour-science], ``steradian.colorimetry``):

- the 24 patches' spectral reflectances: colour-science's ``ColorChecker N Ohta``, measured by
  N. Ohta, "The basis of color reproduction engineering" (Corona-sha, Tokyo, 1997) [Ohta1997], the
  same values as ISO 17321-1:2012; 380-780 nm every 5 nm;
- the lights: CIE illuminants A, D65, FL2, FL7, FL11 (CIE 15:2004 [CIE15]) and LED-B3 (CIE 15:2018),
  colour-science's ``SDS_ILLUMINANTS``, 380-780 nm every 5 nm, each scaled so that a perfect white
  diffuser under it reads film Y = 1 (its radiance's ybar-weighted mean, W m^-2 sr^-1 nm^-1).

The scene: the patches as 0.8 m squares on a 1 m pitch (6 columns x 4 rows, chart order from the top
left) 1 mm in front of a grey board (reflectance 0.2, flat), lit along -z by one directional emitter
whose irradiance spectrum is ``illuminants/$illuminant.spd`` (``-D illuminant=NAME``, default D65),
seen straight down by an orthographic camera, 60 x 40 pixels of 0.1 m (each patch 8 x 8 pixels, box
filter), direct lighting. The radiance of a patch is R(lambda) E(lambda) / pi exactly (no shadows, no
interreflection), so the only Monte Carlo noise is the wavelength sampling of spectral variants.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))  # run from a source tree: steradian itself

from steradian import colorimetry  # noqa: E402
from steradian.compare.spectral.cases import patch_id  # noqa: E402

COLUMNS, ROWS = 6, 4
PITCH, HALF = 1.0, 0.4  # m: patch centre spacing and half side
RES = (60, 40)  # pixels: 10 per metre


def _spectrum_text(s: colorimetry.Spectrum) -> str:
    return ", ".join(f"{w:g}:{v:.6g}" for w, v in zip(s.wavelengths, s.values))


def patch_centre(i: int) -> tuple[float, float]:
    """(x, y) of patch i (chart order, row by row from the top left), m."""
    col, row = i % COLUMNS, i // COLUMNS
    return (col - (COLUMNS - 1) / 2) * PITCH, ((ROWS - 1) / 2 - row) * PITCH


def scene_xml() -> str:
    shapes = []
    for i, (name, refl) in enumerate(colorimetry.colorchecker()):
        x, y = patch_centre(i)
        shapes.append(f"""    <shape type="rectangle" id="{patch_id(name)}">  <!-- {name} -->
        <transform name="to_world"><scale value="{HALF:g}"/><translate x="{x:g}" y="{y:g}" z="0"/></transform>
        <bsdf type="diffuse"><spectrum name="reflectance" value="{_spectrum_text(refl)}"/></bsdf>
    </shape>""")
    w, h = RES
    return f"""<scene version="3.0.0">
    <!-- The 24 ColorChecker patches (Ohta 1997 reflectances, colour-science's ColorChecker N Ohta) under one
         directional light of spectrum illuminants/$illuminant.spd (A, D65, FL2, FL7, FL11, LED-B3; a white
         diffuser reads film Y = 1). Written by make_colorchecker.py; do not edit by hand.
         Patch radiance = R(lambda) E(lambda) / pi (direct light, no shadows). -->
    <default name="illuminant" value="D65"/>
    <default name="spp" value="64"/>
    <integrator type="direct"/>
    <sensor type="orthographic">
        <!-- straight down from z = 1 onto x in [-3, 3] m, y in [-2, 2] m -->
        <transform name="to_world">
            <scale x="3" y="3" z="1"/>
            <lookat origin="0, 0, 1" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="{w}"/><integer name="height" value="{h}"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="directional" id="light">
        <vector name="direction" x="0" y="0" z="-1"/>
        <spectrum name="irradiance" filename="illuminants/$illuminant.spd"/>
    </emitter>
    <shape type="rectangle" id="board">
        <transform name="to_world"><scale x="3.2" y="2.2" z="1"/><translate z="-0.001"/></transform>
        <bsdf type="diffuse"><spectrum name="reflectance" value="0.2"/></bsdf>
    </shape>
{chr(10).join(shapes)}
</scene>
"""


def spd_text(name: str) -> str:
    light = colorimetry.illuminant(name)
    light = light.scaled(1.0 / colorimetry.white_xyz(light)[1])
    lines = [f"# CIE illuminant {name} (colour-science SDS_ILLUMINANTS), 380-780 nm, scaled so that a white",
             "# diffuser reads film Y = 1; wavelength (nm) and irradiance (W m^-2 nm^-1). make_colorchecker.py."]
    return "\n".join(lines + [f"{w:g} {v:.6g}" for w, v in zip(light.wavelengths, light.values)]) + "\n"


def files() -> dict[Path, str]:
    """Every file the generator writes, by path."""
    out = {HERE / "colorchecker.xml": scene_xml()}
    out.update({HERE / "illuminants" / f"{n}.spd": spd_text(n) for n in colorimetry.ILLUMINANTS})
    return out


def main() -> int:
    for path, text in files().items():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The planned model against the full model at the same target error (``steradian render --target-error``).

For each scene, ``steradian render`` runs twice per round with ``--target-error E``: the planned
model (``--variant auto --depth auto``, the defaults) and the full one (``--variant
llvm_ad_spectral --depth -1``: spectral, unbounded path). Both stop at the same achieved error
(the two-stage design sizes each run for it), so their times compare the models' cost for one
answer. Reported per scene: the model each used, the achieved errors, the fastest of ``ROUNDS``
wall times of the whole command (loads, plan, pilot and final run; rounds interleaved so that load
drift hits both alike) and their ratio full / planned. The machine is shared: quote the ratios,
measured in one run, not the seconds.

Usage: ``.venv/bin/python benchmarks/bench_plan.py [--markdown]``.
"""

from __future__ import annotations

import contextlib
import io
import sys
import tempfile
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from steradian import exr  # noqa: E402
from steradian.commands import main  # noqa: E402

ROUNDS = 2
TARGET = "0.03"
SENSOR = """<sensor type="perspective"><float name="fov" value="60"/>
  <transform name="to_world"><lookat origin="0,0,2.5" target="0,0,0" up="0,1,0"/></transform>
  <sampler type="independent"><integer name="sample_count" value="4"/></sampler>
  <film type="hdrfilm"><integer name="width" value="24"/><integer name="height" value="24"/>
  <rfilter type="box"/></film></sensor>"""
ROOM = """<scene version="3.0.0"><integrator type="path"/>{sensor}
  <emitter type="point"><point name="position" x="0.5" y="1.5" z="1.5"/><rgb name="intensity" value="10"/></emitter>
  <shape type="sphere"><float name="radius" value="0.5"/><bsdf type="diffuse">
    <rgb name="reflectance" value="{ball}"/></bsdf></shape>
  <shape type="cube"><boolean name="flip_normals" value="true"/><transform name="to_world"><scale value="3"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="{walls}"/></bsdf></shape></scene>"""
SCENES = {
    "grey room, walls 0.5": ROOM.format(sensor=SENSOR, ball="0.5", walls="0.5"),
    "grey room, walls 0.8": ROOM.format(sensor=SENSOR, ball="0.5", walls="0.8"),
    "red ball, walls 0.5": ROOM.format(sensor=SENSOR, ball="0.8,0.1,0.1", walls="0.5"),
}
MODELS = {"planned": [], "full": ["--variant", "llvm_ad_spectral", "--depth", "-1"]}


def _run(scene: Path, out: Path, extra: list[str]) -> tuple[float, dict]:
    t0 = time.perf_counter()
    with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
        warnings.simplefilter("ignore")
        rc = main(["render", str(scene), "-o", str(out), "--no-progress", "--no-preview", "--target-error", TARGET,
                   *extra])
    seconds = time.perf_counter() - t0
    if rc != 0:
        raise SystemExit(f"bench_plan: render {scene.name} {' '.join(extra)} exited {rc}")
    return seconds, exr.read(out).header


def main_bench(markdown: bool) -> None:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, xml in SCENES.items():
            scene = Path(tmp) / "scene.xml"
            scene.write_text(xml)
            best: dict[str, float] = {}
            headers: dict[str, dict] = {}
            for _ in range(ROUNDS):
                for model, extra in MODELS.items():
                    seconds, headers[model] = _run(scene, Path(tmp) / f"{model}.exr", extra)
                    best[model] = min(best.get(model, seconds), seconds)
            used = {}
            for model, h in headers.items():
                d = {x["topic"]: x["choice"] for x in h["model"]["decisions"]}
                used[model] = (f"{d['variant'].removeprefix('llvm_ad_')}, {d['depth']}, "
                               f"{h['target']['final_spp']} spp, error {h['target']['achieved_error']:.3f}")
            rows.append((name, used["planned"], used["full"], best["planned"], best["full"],
                         best["full"] / best["planned"]))
    if markdown:
        print(f"| scene | planned model | full model | planned s | full s | full / planned |\n|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]:.1f} | {r[4]:.1f} | {r[5]:.2f} |")
    else:
        for r in rows:
            print(f"{r[0]:24s} planned ({r[1]}) {r[3]:.1f} s; full ({r[2]}) {r[4]:.1f} s; full / planned {r[5]:.2f}")


if __name__ == "__main__":
    main_bench("--markdown" in sys.argv)

"""The fixed cost of ``steradian render`` against the same plain Mitsuba script.

Both are whole processes started afresh, so imports, variant selection, scene loading, rendering and
writing are all counted: a 16 x 16 image at 1 spp is almost nothing but fixed cost. The plain script is
what a Mitsuba user would write for the same output:

    import mitsuba as mi
    mi.set_variant("llvm_ad_rgb")
    scene = mi.load_file(SCENE, res=16, spp=1)
    mi.Bitmap(mi.render(scene, spp=1)).write("out.exr")

``steradian render SCENE -D res=16 --spp 1`` runs with its defaults (``--variant auto``, which
chooses llvm_ad_rgb for this coloured scene; the planned depth; the PNG preview beside the EXR) and
``--no-progress``; the variant is checked to be the plain script's. Each is run once before timing so
that Dr.Jit's disk kernel cache (``~/.drjit``) holds their kernels (warm kernel cache, as a second
render of a scene finds it); then ``--repeats`` rounds, each running the two one after the other
(interleaved, so that drift of the machine's load hits both alike). Printed: the median and the
fastest wall time of each, and the ratio of the medians (the figure the goal of 1.3x is judged on)
and of the minima. The machine is shared: quote the ratios, measured in one run, not the seconds.

Usage: ``.venv/bin/python benchmarks/bench_render_overhead.py [--repeats N] [--scene XML]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "scenes" / "lights" / "point.xml"
PLAIN = """import sys
import mitsuba as mi
mi.set_variant("llvm_ad_rgb")
scene = mi.load_file(sys.argv[1], res=16, spp=1)
mi.Bitmap(mi.render(scene, spp=1)).write(sys.argv[2])
"""


def _commands(scene: Path, folder: Path) -> dict[str, list[str]]:
    script = folder / "plain_mitsuba.py"
    script.write_text(PLAIN)
    return {"plain Mitsuba": [sys.executable, str(script), str(scene), str(folder / "plain.exr")],
            "steradian render": [sys.executable, "-m", "steradian", "render", str(scene), "-D", "res=16",
                                 "--spp", "1", "--no-progress", "-o", str(folder / "steradian.exr")]}


def _run(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"bench_render_overhead: {' '.join(cmd)} exited {done.returncode}: {done.stderr.strip()}")
    return seconds


def _variant(exr_path: Path) -> str:
    sys.path.insert(0, str(ROOT))
    from steradian import exr

    return exr.read(exr_path).header["variant"]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=9, help="timed rounds (default 9)")
    p.add_argument("--scene", type=Path, default=SCENE, help="scene XML with $res and $spp (default lights/point.xml)")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="steradian-overhead-") as tmp:
        cmds = _commands(args.scene.resolve(), Path(tmp))
        for cmd in cmds.values():  # warm Dr.Jit's disk kernel cache; not timed
            _run(cmd)
        variant = _variant(Path(tmp) / "steradian.exr")
        if variant != "llvm_ad_rgb":
            raise SystemExit(f"bench_render_overhead: steradian chose {variant}, the plain script llvm_ad_rgb")
        times: dict[str, list[float]] = {name: [] for name in cmds}
        for _ in range(args.repeats):
            for name, cmd in cmds.items():
                times[name].append(_run(cmd))
    med = {n: statistics.median(t) for n, t in times.items()}
    low = {n: min(t) for n, t in times.items()}
    print(f"render overhead: {args.scene.name} at 16 x 16, 1 spp, {variant}, {args.repeats} interleaved rounds, "
          "warm kernel cache (whole processes)")
    print(f"| command | median s | min s |\n|---|---|---|")
    for n in times:
        print(f"| {n} | {med[n]:.3f} | {low[n]:.3f} |")
    ratio = med["steradian render"] / med["plain Mitsuba"]
    print(f"ratio steradian / plain: {ratio:.2f}x (medians), "
          f"{low['steradian render'] / low['plain Mitsuba']:.2f}x (minima); goal <= 1.3x: "
          + ("met" if ratio <= 1.3 else "not met"))
    print(json.dumps({"median_s": med, "min_s": low, "ratio_median": ratio}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

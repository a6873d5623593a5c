"""The fixed cost of ``steradian render`` against the same plain Mitsuba script.

Both are whole processes started afresh, so imports, variant selection, scene loading, rendering and
writing are all counted: a 16 x 16 image at 1 spp is almost nothing but fixed cost. The plain script is
what a Mitsuba user would write for the same output:

    import mitsuba as mi
    mi.set_variant("llvm_ad_rgb")
    scene = mi.load_file(SCENE, res=16, spp=1)
    mi.Bitmap(mi.render(scene, spp=1)).write("out.exr")

``steradian render SCENE -D res=16 --spp 1 --no-progress`` runs with its defaults otherwise
(``--variant auto``, which chooses llvm_ad_rgb for this coloured scene; the planned depth; the PNG
preview beside the EXR); the variant is checked to be the plain script's. Each is run once before
timing, so that Dr.Jit's disk kernel cache (``~/.drjit``) holds their kernels and Python's bytecode
cache their modules (a warm start, as every start after the first of an installed package: pip
compiles the bytecode at install). The bytecode goes to a temporary ``PYTHONPYCACHEPREFIX`` (nothing
is written into the source tree). Then ``--repeats`` rounds, each running the two one after the other
(interleaved, so that drift of the machine's load hits both alike). Printed: the median and the
fastest wall time of each, and the ratio of the medians (the figure the goal of 1.3x is judged on)
and of the minima. ``--no-bytecode`` times the same with ``PYTHONDONTWRITEBYTECODE=1`` and no cache
instead (a source tree whose shell sets it: every steradian module is compiled on every start; the
plain script's Mitsuba modules come compiled from the wheel). The machine is shared: quote the ratios,
measured in one run, not the seconds.

Usage: ``.venv/bin/python benchmarks/bench_render_overhead.py [--repeats N] [--scene XML] [--no-bytecode]``.
"""

from __future__ import annotations

import argparse
import json
import os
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


#: One ``steradian render`` in a fresh process with a CPU-time mark around each stage of the command
#: (``--stages``): where the fixed cost goes. Run with the same environment as the timed rounds.
STAGES = """import contextlib, importlib, io, sys, time
marks = [("python start-up", time.process_time())]
import steradian.commands as commands
marks.append(("import steradian, its command line (importlib.metadata, argparse, plugins package)", time.process_time()))
for mod, name, label in [("steradian.scenecheck", "check_scene", "scene check (imports mitsuba, Dr.Jit)"),
                         ("steradian.backend", "set_variant", "set_variant (Mitsuba's, and steradian's plugins)"),
                         ("steradian.render", "load_scene", "load_file"),
                         ("steradian.planning", "plan_scene", "plan (albedo bounds: one launch per BSDF)"),
                         ("steradian.render", "render_layers", "render"),
                         ("steradian.exr", "write", "EXR write (OpenEXR)"),
                         ("steradian.preview", "write_png", "PNG preview")]:
    module = importlib.import_module(mod)
    def timed(*a, _f=getattr(module, name), _label=label, **k):
        marks.append(("the command between stages (imports: numpy, core modules)", time.process_time()))
        out = _f(*a, **k)
        marks.append((_label, time.process_time()))
        return out
    setattr(module, name, timed)
with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
    rc = commands.main(sys.argv[1:])
marks.append(("the command between stages (imports: numpy, core modules)", time.process_time()))
total, prev = {}, 0.0
for label, t in marks:
    total[label] = total.get(label, 0.0) + t - prev
    prev = t
for label, t in total.items():
    print(f"| {label} | {1000 * t:.0f} |")
print(f"| total | {1000 * prev:.0f} |")
"""

#: The plain script's stages, timed the same way.
PLAIN_STAGES = """import sys, time
marks = [("python start-up", time.process_time())]
import mitsuba as mi
marks.append(("import mitsuba (Dr.Jit)", time.process_time()))
mi.set_variant("llvm_ad_rgb")
marks.append(("set_variant", time.process_time()))
scene = mi.load_file(sys.argv[1], res=16, spp=1)
marks.append(("load_file", time.process_time()))
image = mi.render(scene, spp=1)
marks.append(("render", time.process_time()))
mi.Bitmap(image).write(sys.argv[2])
marks.append(("EXR write (mi.Bitmap)", time.process_time()))
prev = 0.0
for label, t in marks:
    print(f"| {label} | {1000 * (t - prev):.0f} |")
    prev = t
print(f"| total | {1000 * prev:.0f} |")
"""


def _commands(scene: Path, folder: Path) -> dict[str, list[str]]:
    script = folder / "plain_mitsuba.py"
    script.write_text(PLAIN)
    return {"plain Mitsuba": [sys.executable, str(script), str(scene), str(folder / "plain.exr")],
            "steradian render": [sys.executable, "-m", "steradian", "render", str(scene), "-D", "res=16",
                                 "--spp", "1", "--no-progress", "-o", str(folder / "steradian.exr")]}


def _environment(folder: Path, bytecode: bool) -> dict[str, str]:
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env.pop("PYTHONPYCACHEPREFIX", None)
    if bytecode:
        env["PYTHONPYCACHEPREFIX"] = str(folder / "pycache")
    else:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def _run(cmd: list[str], env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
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
    p.add_argument("--no-bytecode", action="store_true",
                   help="no bytecode cache (PYTHONDONTWRITEBYTECODE=1) instead of a warm one")
    p.add_argument("--stages", action="store_true", help="also print the CPU time of each stage of one render")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="steradian-overhead-") as tmp:
        cmds = _commands(args.scene.resolve(), Path(tmp))
        env = _environment(Path(tmp), bytecode=not args.no_bytecode)
        for cmd in cmds.values():  # warm Dr.Jit's disk kernel cache (and the bytecode cache); not timed
            _run(cmd, env)
        variant = _variant(Path(tmp) / "steradian.exr")
        if variant != "llvm_ad_rgb":
            raise SystemExit(f"bench_render_overhead: steradian chose {variant}, the plain script llvm_ad_rgb")
        times: dict[str, list[float]] = {name: [] for name in cmds}
        for _ in range(args.repeats):
            for name, cmd in cmds.items():
                times[name].append(_run(cmd, env))
        if args.stages:
            stage_cmd = [sys.executable, "-c", STAGES] + cmds["steradian render"][3:]
            stages = subprocess.run(stage_cmd, cwd=ROOT, env=env, capture_output=True, text=True, check=True).stdout
            plain_cmd = [sys.executable, "-c", PLAIN_STAGES] + cmds["plain Mitsuba"][2:]
            plain_stages = subprocess.run(plain_cmd, cwd=ROOT, env=env, capture_output=True, text=True,
                                          check=True).stdout
    med = {n: statistics.median(t) for n, t in times.items()}
    low = {n: min(t) for n, t in times.items()}
    cache = "no bytecode cache (PYTHONDONTWRITEBYTECODE=1)" if args.no_bytecode else "warm bytecode cache"
    print(f"render overhead: {args.scene.name} at 16 x 16, 1 spp, {variant}, {args.repeats} interleaved rounds, "
          f"warm kernel cache, {cache} (whole processes)")
    print("| command | median s | min s |\n|---|---|---|")
    for n in times:
        print(f"| {n} | {med[n]:.3f} | {low[n]:.3f} |")
    ratio = med["steradian render"] / med["plain Mitsuba"]
    print(f"ratio steradian / plain: {ratio:.2f}x (medians), "
          f"{low['steradian render'] / low['plain Mitsuba']:.2f}x (minima); goal <= 1.3x: "
          + ("met" if ratio <= 1.3 else "not met"))
    if args.stages:
        print("CPU time by stage (ms; process_time, one process each):")
        print("| plain Mitsuba | ms |\n|---|---|\n" + plain_stages.rstrip())
        print("| steradian render | ms |\n|---|---|\n" + stages.rstrip())
    print(json.dumps({"median_s": med, "min_s": low, "ratio_median": ratio, "bytecode_cache": not args.no_bytecode}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

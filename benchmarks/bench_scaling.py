"""Scaling: wall time and peak memory of ``steradian render`` against resolution, spp and triangle count.

Usage::

    .venv/bin/python benchmarks/bench_scaling.py [--quick] [--doc docs/performance.md]

Every configuration is one ``python -m steradian render`` command (the user's path: scene loading,
compilation, the passes' float64 accumulators, the EXR and its PNG preview) in its own process; its wall
time is measured here and its peak memory is that process's peak resident set size, ``ru_maxrss`` of the
``rusage`` that ``os.wait4`` returns for it (Linux: KiB; the child alone, not this process).

- resolution: ``scenes/demo/showcase.xml`` (path tracing, max_depth 6) at 16 spp, 480 x 270 to
  1920 x 1080;
- spp: the same scene at 1920 x 1080, 16 to 256 spp (the samples are split into launches of at most
  ``steradian.render.LAUNCH_SAMPLES``, so the memory must not grow with the spp: checked here, the run fails
  (exit 1) when the largest of these peaks exceeds the smallest by more than 10 %);
- triangles: a wavy grid mesh (binary PLY written to a temporary folder) of 2 x 10^2 to 2 x 10^6 triangles
  under a point light, ``direct``, 480 x 270 at 16 spp (the time includes the BVH build).

``--quick``: small images and meshes for testing; writes under ``out/bench_scaling/quick/`` only.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _convergence as cv  # noqa: E402

__all__ = ["MEMORY_GROWTH_LIMIT", "main", "measure", "run_render", "write_grid_ply"]

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "out" / "bench_scaling"
#: The largest peak over the smallest among the spp rows (one resolution) above which the run fails.
MEMORY_GROWTH_LIMIT = 1.10

GRID_SCENE = """<scene version="3.0.0">
    <integrator type="direct"/>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world"><lookat origin="0, -3, 2.5" target="0, 0, 0" up="0, 0, 1"/></transform>
        <sampler type="independent"><integer name="sample_count" value="16"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$width"/><integer name="height" value="$height"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="point"><point name="position" x="1" y="-1" z="3"/><rgb name="intensity" value="20"/></emitter>
    <shape type="ply"><string name="filename" value="grid.ply"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf></shape>
</scene>
"""


def write_grid_ply(path: Path, cells: int) -> int:
    """A 4 x 4 m height field of ``cells`` x ``cells`` quads (2 cells^2 triangles), z = 0.1 sin(6x) cos(6y);
    binary little-endian PLY. Returns the triangle count."""
    u = np.linspace(-2.0, 2.0, cells + 1, dtype=np.float32)
    x, y = np.meshgrid(u, u, indexing="xy")
    z = (0.1 * np.sin(6 * x) * np.cos(6 * y)).astype(np.float32)
    verts = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    i = np.arange(cells, dtype=np.int32)
    a = (i[None, :] + (cells + 1) * i[:, None]).ravel()  # lower-left corner of each cell
    tris = np.concatenate([np.stack([a, a + 1, a + cells + 2], 1), np.stack([a, a + cells + 2, a + cells + 1], 1)])
    faces = np.zeros(len(tris), dtype=[("n", "u1"), ("i", "<i4", 3)])
    faces["n"], faces["i"] = 3, tris
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(verts)}\nproperty float x\n"
              f"property float y\nproperty float z\nelement face {len(tris)}\n"
              "property list uchar int vertex_indices\nend_header\n")
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(verts.astype("<f4").tobytes())
        f.write(faces.tobytes())
    return len(tris)


def run_render(scene: Path, width: int, height: int, spp: int, out_dir: Path) -> dict:
    """Wall seconds and peak RSS (bytes) of one ``steradian render`` process."""
    cmd = [sys.executable, "-m", "steradian", "render", str(scene), "-D", f"width={width}", "-D", f"height={height}",
           "--spp", str(spp), "--no-progress", "-o", str(out_dir / "scaling.exr")]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    seconds = time.perf_counter() - t0
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}): {err.strip()[-500:]}")
    return {"seconds": seconds, "peak": usage.ru_maxrss * 1024, "width": width, "height": height, "spp": spp}


def _progress(kind: str, r: dict) -> None:
    print(f"  {kind:10s} {r['width']}x{r['height']} {r['spp']:4d} spp {r.get('triangles', ''):>9} "
          f"{r['seconds']:7.2f} s {r['peak'] / 1e9:6.3f} GB", flush=True)


def measure(quick: bool) -> dict:
    showcase = ROOT / "scenes" / "demo" / "showcase.xml"
    if quick:
        sizes, spp_res, spps, cells, grid_res = [(160, 90), (320, 180)], (320, 180), [4, 16], [10, 100], (160, 90)
    else:
        sizes, spp_res, spps = [(480, 270), (960, 540), (1920, 1080)], (1920, 1080), [16, 64, 256]
        cells, grid_res = [10, 100, 1000], (480, 270)
    res = {"resolution": [], "spp": [], "triangles": []}
    with tempfile.TemporaryDirectory(prefix="bench_scaling_") as tmp:
        tmp = Path(tmp)
        for w, h in sizes:
            res["resolution"].append(r := run_render(showcase, w, h, spps[0], tmp))
            _progress("resolution", r)
        for spp in spps:
            same = [r for r in res["resolution"] if (r["width"], r["height"], r["spp"]) == (*spp_res, spp)]
            res["spp"].append(r := same[0] if same else run_render(showcase, *spp_res, spp, tmp))
            _progress("spp", r)
        (tmp / "grid.xml").write_text(GRID_SCENE, encoding="utf-8")
        for c in cells:
            n = write_grid_ply(tmp / "grid.ply", c)
            r = run_render(tmp / "grid.xml", *grid_res, 16, tmp)
            r["triangles"] = n
            res["triangles"].append(r)
            _progress("triangles", r)
    return res


def chart(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    axes_of = {"resolution": ("pixels", lambda r: r["width"] * r["height"]),
               "spp": ("spp (1920 x 1080)" if res["spp"][0]["width"] == 1920 else "spp", lambda r: r["spp"]),
               "triangles": ("triangles", lambda r: r["triangles"])}
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for ax, (kind, (label, x_of)) in zip(axes, axes_of.items()):
        rows = res[kind]
        x = [x_of(r) for r in rows]
        ax.plot(x, [r["seconds"] for r in rows], "o-", color="C0", label="wall time")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())  # minor labels of a log axis overlap
        ax.set_xlabel(label)
        ax.set_ylabel("seconds (whole command)", color="C0")
        ax.grid(True, which="both", alpha=0.2)
        ax2 = ax.twinx()
        ax2.plot(x, [r["peak"] / 1e9 for r in rows], "s--", color="C3", label="peak RSS")
        ax2.set_ylabel("peak resident memory (GB)", color="C3")
        ax2.set_ylim(0, max(r["peak"] for r in rows) / 1e9 * 1.25)
        ax.set_title(f"against {kind}", fontsize=10)
    fig.suptitle("steradian render: time and peak memory", fontsize=11)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def section(res: dict, png_rel: str, header: str, verdict: str) -> str:
    lines = ["## Scaling: time and peak memory (generated by `benchmarks/bench_scaling.py`)", "", header, "",
             f"![time and peak memory against resolution, spp and triangles]({png_rel})", "",
             "| against | width x height | spp | triangles | wall s | peak RSS (GB) |", "|---|---|---:|---:|---:|---:|"]
    for kind, rows in res.items():
        for r in rows:
            lines.append(f"| {kind} | {r['width']} x {r['height']} | {r['spp']} | {r.get('triangles', '-')} "
                         f"| {r['seconds']:.2f} | {r['peak'] / 1e9:.3f} |")
    lines += ["", verdict]
    return "\n".join(lines)


def run_text(argv: list[str], started: float, load0: float) -> str:
    """The command, machine, load and duration of a measurement, and what a row is (saved with the results)."""
    return (f"Command: `.venv/bin/python benchmarks/bench_scaling.py{(' ' + ' '.join(argv)) if argv else ''}` (part "
            f"of `make bench`). Machine: {platform.machine()}, {os.cpu_count()} CPU threads, Python "
            f"{platform.python_version()}; load average {load0:.1f} at the start and {os.getloadavg()[0]:.1f} at "
            f"the end (above the core count the machine was shared with other work, which adds to the times, "
            f"not to the memory). Date {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; the run took "
            f"{time.perf_counter() - started:.0f} s. Each row is one `python -m steradian render` process (one "
            f"run, not repeated: its time includes start-up, scene loading, compilation and writing the EXR and "
            f"preview); peak RSS is that process's `ru_maxrss` from `os.wait4`. Resolution and spp: "
            f"`scenes/demo/showcase.xml` (path, max_depth 6); triangles: a wavy grid mesh under a point light "
            f"(`direct`, diffuse).")


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small configurations for testing; writes under out/")
    ap.add_argument("--replot", action="store_true", help="rewrite the section and chart from the results the "
                    "last run saved (out/bench_scaling/results-{quick,full}.json), measuring nothing")
    ap.add_argument("--doc", type=Path, default=None, help="Markdown file whose generated section is rewritten "
                    "(default docs/performance.md; with --quick out/bench_scaling/quick/performance.md)")
    args = ap.parse_args(argv)
    started, load0 = time.perf_counter(), os.getloadavg()[0]
    doc = args.doc or (OUT / "quick" / "performance.md" if args.quick else ROOT / "docs" / "performance.md")
    img_dir = doc.parent / "img" if doc.parent.name == "docs" else doc.parent
    saved = OUT / f"results-{'quick' if args.quick else 'full'}.json"
    if args.replot:
        data = json.loads(saved.read_text(encoding="utf-8"))
        res, header = data["results"], data["header"]
    else:
        res = measure(args.quick)
        header = run_text(argv, started, load0)
        saved.parent.mkdir(parents=True, exist_ok=True)
        saved.write_text(json.dumps({"header": header, "results": res}, indent=1), encoding="utf-8")
    spp_rows = res["spp"]
    peaks = [r["peak"] for r in spp_rows]
    growth = max(peaks) / min(peaks)
    ok = growth <= MEMORY_GROWTH_LIMIT
    verdict = (f"Memory flat in spp: the largest peak over the smallest among {', '.join(str(r['spp']) for r in spp_rows)} "
               f"spp at {spp_rows[0]['width']} x {spp_rows[0]['height']} = {growth:.3f} "
               f"({max(peaks) / 1e9:.3f} / {min(peaks) / 1e9:.3f} GB); limit {MEMORY_GROWTH_LIMIT:.2f}: "
               f"**{'met' if ok else 'NOT met'}**.")
    png = img_dir / "perf_scaling.png"
    chart(res, png)
    cv.replace_section(doc, "bench_scaling", section(res, os.path.relpath(png, doc.parent), header, verdict))
    print(verdict.replace("**", ""))
    print(f"wrote {doc} and {png} in {time.perf_counter() - started:.0f} s")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

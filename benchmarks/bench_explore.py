"""``steradian explore``: from a slider change to the first updated 64x64 sphere picture.

Starts ``python -m steradian explore --no-browser`` (the command), warms it up (the kernels of the
sphere are compiled once; Dr.Jit's kernel cache makes later parameter values reuse them: the
plugins' parameters are opaque), then times ``ROUNDS`` requests ``/api/sphere?...&passes=2``, each
with a new exponent (what a slider move sends: the quick picture of two passes of 4 spp, the fewest
with a standard error), over HTTP as the page does. Baseline, in the same run and process kind: the
same scene built and rendered by a plain Mitsuba script (``mi.load_dict`` + two ``mi.render`` +
``dr.eval``), each with a new exponent, the light where the page puts it by default. Goal: the explorer's median under 0.3 s on 2 cores.

Usage: ``.venv/bin/python benchmarks/bench_explore.py``.
"""

from __future__ import annotations

import json
import re
import signal
import statistics
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

ROUNDS = 20
GOAL_S = 0.3


def _explorer_times() -> list[float]:
    proc = subprocess.Popen([sys.executable, "-m", "steradian", "explore", "--no-browser"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        base = re.search(r"http://127\.0\.0\.1:\d+", proc.stdout.readline()).group(0)

        def picture(exponent: float) -> float:
            url = (f"{base}/api/sphere?model=phong&exponent={exponent}&specular_reflectance=0.7"
                   f"&diffuse_reflectance=0.1&light=point&passes=2")
            t0 = time.perf_counter()
            with urllib.request.urlopen(url, timeout=120) as r:
                body = json.loads(r.read())
            assert body["passes"] == 2 and body["width"] == 64
            return time.perf_counter() - t0

        for e in (3.0, 4.0, 5.0):  # warm-up: compilation and the kernel cache
            picture(e)
        return [picture(10.0 + i) for i in range(ROUNDS)]
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=30)


def _plain_times() -> list[float]:
    import drjit as dr
    import mitsuba as mi

    import steradian

    steradian.set_variant("llvm_ad_rgb")
    cam = mi.ScalarTransform4f().look_at(origin=[0, 0, 5], target=[0, 0, 0], up=[0, 1, 0])

    def picture(exponent: float) -> float:
        t0 = time.perf_counter()
        scene = mi.load_dict({
            "type": "scene", "integrator": {"type": "direct"},
            "sensor": {"type": "perspective", "fov": 28.0, "to_world": cam, "sampler": {"type": "independent"},
                       "film": {"type": "hdrfilm", "width": 64, "height": 64, "rfilter": {"type": "box"}}},
            "sphere": {"type": "sphere", "bsdf": {"type": "phong", "exponent": exponent,
                                                  "specular_reflectance": {"type": "rgb", "value": 0.7},
                                                  "diffuse_reflectance": {"type": "rgb", "value": 0.1}}},
            "light": {"type": "point", "position": [2.0, 2.5, 3.8406], "intensity": {"type": "rgb", "value": 30.0}}})
        for seed in (0, 1):
            img = mi.render(scene, spp=4, seed=seed)
            dr.eval(img)
            dr.sync_thread()
        return time.perf_counter() - t0

    for e in (3.0, 4.0, 5.0):
        picture(e)
    return [picture(10.0 + i) for i in range(ROUNDS)]


def main() -> int:
    explore = _explorer_times()
    plain = _plain_times()
    me, mp = statistics.median(explore), statistics.median(plain)
    print(f"slider change -> first 64x64 sphere picture (2 passes x 4 spp), {ROUNDS} changes after warm-up")
    print(f"| path | median s | max s | median / plain |\n|---|---|---|---|")
    print(f"| steradian explore (HTTP, /api/sphere) | {me:.4f} | {max(explore):.4f} | {me / mp:.2f} |")
    print(f"| plain Mitsuba script (load_dict + 2 renders) | {mp:.4f} | {max(plain):.4f} | 1.00 |")
    print(f"goal: median under {GOAL_S} s: {'met' if me < GOAL_S else 'NOT met'}")
    return 0 if me < GOAL_S else 1


if __name__ == "__main__":
    raise SystemExit(main())

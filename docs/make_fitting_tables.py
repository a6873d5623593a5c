"""Print the tables of docs/fitting.md (and their JSON to ``out/fitting-tables.json``).

Usage::

    .venv/bin/python docs/make_fitting_tables.py

1. Phong and Blinn exponents fitted (BRDF space, one incidence at a time, diffuse_reflectance held at 0)
   to Beckmann and GGX mirrors (``roughconductor``, F = 1) over alpha 0.05-0.8 at 0, 30, 60, 80 degrees,
   beside Walter et al.'s n = 2/alpha^2 - 2, with each fit's residual.
2. Mitsuba's ``roughplastic`` and ``plastic`` fitted by phong, blinn and cooktorrance (both hemispheres).
3. The coverage of the Gauss-Newton 95 % intervals over 40 noisy synthetic phong trials.
Each fit's seconds are measured in the same run (llvm_ad_rgb).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path


def mapping_table(rows, dist: str) -> list[str]:
    from steradian.compare.fit import cases

    incs = cases.MAPPING_INCIDENCES
    head = "| alpha | Walter n | " + " | ".join(f"phong n ({i:g} deg) | blinn n ({i:g} deg)" for i in incs) + " |"
    out = [head, "|" + "---|" * (2 + 2 * len(incs))]
    for alpha in cases.MAPPING_ALPHAS:
        cells = []
        for inc in incs:
            r = next(x for x in rows if x["distribution"] == dist and x["alpha"] == alpha and x["incidence"] == inc)
            cells += [f"{r['phong']['exponent']:.3g} (r {r['phong']['residual']:.2f})",
                      f"{r['blinn']['exponent']:.3g} (r {r['blinn']['residual']:.2f})"]
        out.append(f"| {alpha:g} | {cases.walter_exponent(alpha):.3g} | " + " | ".join(cells) + " |")
    return out


def plastic_table(rows) -> list[str]:
    out = ["| reference | model | parameters | residual | seconds |", "|---|---|---|---|---|"]
    for r in rows:
        for f in r["fits"]:
            shown = ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in f["params"].items())
            out.append(f"| {r['name']} | {f['model']} | {shown} | {f['residual']:.3g} | {f['seconds']:.1f} |")
    return out


def coverage_table(trials) -> list[str]:
    from steradian.compare.fit import cases, judge

    c = cases.COVERAGE
    truth = cases.SYNTHETIC[c["reference"]][2]
    out = ["| parameter | true | covered (95 % intervals) | covered (intervals / 3) |", "|---|---|---|---|"]
    for name, value in truth.items():
        v = [t["params"][name] for t in trials]
        e = [t["stderr"][name] for t in trials]
        a = judge.coverage(v, e, value, c["z"], c["level"], c["p_fail"])
        b = judge.coverage(v, [x / c["shrink"] for x in e], value, c["z"], c["level"], c["p_fail"])
        out.append(f"| {name} | {value:g} | {a['covered']}/{a['trials']} ({'pass' if a['pass'] else 'FAIL'}) | "
                   f"{b['covered']}/{b['trials']} ({'pass' if b['pass'] else 'FAIL'}) |")
    return out


def main() -> None:
    from steradian.backend import set_variant
    from steradian.compare.fit import cases, run

    set_variant(run.FIT_VARIANT)
    t0 = time.perf_counter()
    mapping = run.mapping_rows()
    t1 = time.perf_counter()
    plastics = run.plastic_rows()
    t2 = time.perf_counter()
    trials = run.coverage_trials(cases.COVERAGE["sigma"], cases.COVERAGE["trials"])
    t3 = time.perf_counter()
    for dist in cases.MAPPING_DISTRIBUTIONS:
        print(f"\n{dist}:\n" + "\n".join(mapping_table(mapping, dist)))
    print("\n" + "\n".join(plastic_table(plastics)))
    print("\n" + "\n".join(coverage_table(trials)))
    print(f"\nseconds: mapping {t1 - t0:.0f} ({len(mapping) * 2} fits), plastics {t2 - t1:.0f}, coverage {t3 - t2:.0f} "
          f"({len(trials)} fits); load average {os.getloadavg()[0]:.1f}")
    Path("out").mkdir(exist_ok=True)
    Path("out/fitting-tables.json").write_text(json.dumps({"mapping": mapping, "plastics": plastics,
                                                            "coverage": trials}, indent=1, default=float))


if __name__ == "__main__":
    main()

"""The validation suite's outputs: ``index.html`` (self-contained), ``report.md`` and ``results.json``.

The HTML/Markdown writer itself is :class:`steradian.compare.report.Report`;
this module decides what the validation report says.

Public API: :func:`write_outputs`, :func:`results_json`, :func:`summary_rows`, :func:`model_rows`,
:func:`time_rows`, :func:`check_label`, :data:`HEADERS`, :data:`MODEL_HEADERS`.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from .. import stats
from .judge import SuiteResult

__all__ = ["HEADERS", "MODEL_HEADERS", "check_label", "model_rows", "results_json", "summary_rows", "time_rows",
           "write_outputs"]

#: "time (s)": the case's wall time (scene loading, expectations, measurement), on its first check's row.
HEADERS = ["case", "check", "value", "stderr", "analytic", "expected (z)", "units", "z", "|z| bound", "rel. error",
           "tol.", "verdict", "spp", "passes", "time (s)"]

#: The model table: one row per case (--variant, --depth, --target-error; what was chosen and why).
MODEL_HEADERS = ["case", "variant", "why", "depth", "warnings", "target error", "achieved", "final spp x passes",
                 "met"]


def _vec(v) -> str:
    return "(" + ", ".join(f"{float(x):g}" for x in v) + ")"


def check_label(check: dict) -> str:
    """What a check is, for display: its geometry where it has one, else its name.

    A probe check is named by its point (the name in the case file stays its identity, e.g. for
    ``--check``): ``point (0, 3, 0)`` rather than a name that gives one coordinate or a distance.
    """
    name = check["name"]
    if "position" not in check:
        return name
    normal = check.get("normal")
    facing = "" if normal is None or list(map(float, normal)) == [0.0, 0.0, 1.0] else f" facing {_vec(normal)}"
    point = _vec(check["position"])
    if point in name:  # the name already says where: "wall (0, 2, 1.5)"
        return name + facing
    if _COORDINATE_NAME.match(name):  # "x=3" for the point (0, 3, 0): the point says it better
        return f"point {point}{facing}"
    return f"{name}, point {point}{facing}"


#: A check name that is one coordinate or distance ("x=3", "h = 1.5"): shown as its point instead.
_COORDINATE_NAME = re.compile(r"^[a-z]\s*=\s*[-+0-9.eE]+$")


def _labels(suite: SuiteResult) -> dict[tuple[str, str], str]:
    return {(c.name, ck["name"]): check_label(ck) for c in suite.cases for ck in c.checks}


def results_json(suite: SuiteResult) -> dict:
    return {
        "command": suite.command, "mode": suite.mode, "seed": suite.seed, "variant": suite.variant,
        "alpha": suite.alpha, "checks": suite.m, "bound_normal": stats.z_bound(max(suite.m, 1), suite.alpha),
        "passed": suite.passed, "seconds": suite.seconds, "ran_on": suite.ran_on, "model_asked": suite.asked,
        "target_missed": suite.target_missed,
        "cpu_seconds": suite.cpu_seconds, "case_seconds": suite.case_seconds,
        "case_cpu_seconds": suite.case_cpu_seconds, "study_seconds": suite.study_seconds,
        "study_cpu_seconds": suite.study_cpu_seconds,
        "cases": [r.as_dict() for r in suite.results],
        "skipped": [{"case": n, "reason": why} for n, why in suite.skipped],
        "studies": suite.studies,
    }


def summary_rows(suite: SuiteResult) -> list[list]:
    rows = []
    labels = _labels(suite)
    shown: set[str] = set()  # a case's time on its first row only, so that the column adds up
    for r in suite.results:
        v = r.verdict
        time_cell = "" if r.case in shown else f"{r.case_seconds:.2f}"
        shown.add(r.case)
        rows.append([r.case, labels.get((r.case, r.check), r.check), f"{r.value:.6g}", f"{r.stderr:.3g}", f"{r.analytic:.6g}",
                     "" if r.expected is None else f"{r.expected:.6g}", r.units,
                     f"{v.z:+.2f}", f"{v.bound:.2f}", f"{v.rel_error:.2e}", f"{v.tolerance:.0e}",
                     "pass" if v.passed else "FAIL", r.spp, r.passes, time_cell])
    return rows


def model_rows(suite: SuiteResult) -> list[list[str]]:
    """One row per case that ran: its variant and why, its depth (with its source), the warnings of an
    explicit choice, and the --target-error run (the error reached over the fresh run's passes)."""
    rows, seen = [], set()
    for r in suite.results:
        if r.case in seen:
            continue
        seen.add(r.case)
        decisions = {d["topic"]: d for d in r.model.get("decisions", [])}
        variant = decisions.get("variant", {"choice": r.variant, "why": "", "source": ""})
        depth = decisions.get("depth")
        t = r.target or {}
        achieved = t.get("achieved_error")
        rows.append([r.case, variant["choice"], f"{variant['source']}: {variant['why']}",
                     "" if depth is None else f"{depth['choice']} ({depth['source']}: {depth['why']})",
                     "; ".join(r.model.get("warnings", [])),
                     "" if not t else f"{t['target_error']:g}",
                     "" if not t else ("exact" if t.get("exact") else
                                       "unknown" if achieved is None else f"{achieved:.3g}"),
                     "" if not t else f"{t['final_spp']} x {t['final_passes']}"
                                      + (f" (capped by {t['capped_by']})" if t.get("capped_by") else ""),
                     "" if not t else ("yes" if t["target_met"] else "NO")])
    return rows


def _model(rep, suite: SuiteResult) -> None:
    rep.heading("Model: variant, depth and target per case")
    rep.paragraph("What each case ran in and why (validate --variant, --depth, --target-error; steradian plan "
                  "gives the rules). With a target error the value and its standard error come from the fresh "
                  "run alone (the pilot is not reused), so the z-test's Student t with passes - 1 degrees of "
                  "freedom applies as it does at the case's own settings.")
    rep.table(MODEL_HEADERS, model_rows(suite))


def _summary(rep, suite: SuiteResult) -> None:
    n_fail = len(suite.failures)
    rep.paragraph(f"{'ALL PASS' if suite.passed else f'{n_fail} of {suite.m} checks FAIL'}: {suite.m} checks "
                  f"in {len({r.case for r in suite.results})} cases, mode {suite.mode}, variant {suite.variant}, "
                  f"seed {suite.seed}, {suite.seconds:.1f} s; {len(suite.skipped)} cases skipped.")
    if suite.command:
        rep.code(suite.command)
    rep.paragraph("Verdict per check: z = (x - a)/sigma_eff with sigma_eff = sqrt(sigma^2 + (f a)^2), sigma the "
                  "standard error over K independent passes (where a control-variate area light's passes agree "
                  "exactly, no shadow ray blocked: the bound on an occluder every ray missed, docs/radiometry.md) "
                  "and f = 8 * 2^-23 the float32 floor; pass when "
                  f"|z| <= the Sidak bound for {suite.m} checks at family-wise alpha = {suite.alpha} (Student t "
                  "with K - 1 degrees of freedom; normal for exact estimates) AND the relative error is within "
                  "the case's tolerance. Where a check states the estimator's own expectation (column "
                  "'expected (z)': the solid-angle meter's pixel-footprint bias), z is taken against it and the "
                  "relative error against the analytic value."
                  + "".join(f" Spectral variant {v}: the analytic values are multiplied by {f:.7f}, "
                            "what the film reports for an emitter given as rgb 1 (Mitsuba's rgb -> spectrum -> film "
                            "round trip; steradian.spectral.film_colour_factor)."
                            for v, f in suite.film_factors.items() if f != 1.0))


def _results(rep, suite: SuiteResult, charts) -> None:
    rep.heading("Results")
    rep.table(HEADERS, summary_rows(suite))
    if suite.failures:
        rep.heading("Failures")
        labels = _labels(suite)
        rep.table(["case", "check", "reason"], [[r.case, labels.get((r.case, r.check), r.check), r.verdict.reason]
                                                for r in suite.failures])
    if suite.skipped:
        rep.heading("Skipped")
        rep.table(["case", "reason"], [list(s) for s in suite.skipped])
    if suite.results:
        rep.heading("z-scores")
        labels = _labels(suite)
        fig = charts.z_chart([f"{r.case}: {labels.get((r.case, r.check), r.check)}" for r in suite.results],
                             [r.verdict.z for r in suite.results], [r.verdict.bound for r in suite.results])
        rep.figure("zscores", fig, "z = (x - a) / sigma_eff per check, the z the verdict judges, with its Sidak "
                                   "bound (black ticks); bars beyond the axis are clipped and labelled with "
                                   "their value")
        charts.close(fig)


def _studies(rep, suite: SuiteResult, charts) -> None:
    conv = suite.studies.get("convergence")
    if conv:
        rep.heading("Convergence")
        fig = charts.convergence_chart({n: (d["spp"], d["rms_rel_error"], *([d["rms_rel_error_stderr"]]
                                                                           if "rms_rel_error_stderr" in d else []))
                                        for n, d in conv.items()})
        rep.figure("convergence", fig, "RMS relative error of one render (over 16 independent renders; error "
                                       "bars: its standard error) against spp; fitted slopes (Monte Carlo "
                                       "predicts -1/2)")
        charts.close(fig)
        rep.table(["case", "spp", "RMS rel. error", "fitted slope"],
                  [[n, " ".join(map(str, d["spp"])), " ".join(f"{e:.2e}" for e in d["rms_rel_error"]),
                    f"{d['slope']:.3f}"] for n, d in conv.items()])
    sa = suite.studies.get("speed_accuracy")
    if sa:
        from .judge import speed_accuracy_problems

        rep.heading("Speed against accuracy")
        for n, d in sa.items():
            fig = charts.speed_accuracy_chart(d, title=n)
            rep.figure(f"speed-{n}", fig, f"{n}: RMS relative error of one render against its wall time, per "
                                         "sampling method, each point the mean over independent renders "
                                         "(error bars: standard errors; labels: spp) with the Monte Carlo "
                                         "rate time^-1/2 dashed (lower left is better)")
            charts.close(fig)
            rep.table(["method", "spp", "renders", "seconds per render", "RMS rel. error"],
                      [[m, str(spp), str(v.get("repetitions", 1)), _pm(t, ts, ".3g"), _pm(e, es, ".2e")]
                       for m, v in d.items()
                       for spp, t, ts, e, es in zip(v["spp"], v["seconds"], v.get("seconds_stderr", []),
                                                    v["rms_rel_error"], v.get("rms_rel_error_stderr", []))])
            problems = speed_accuracy_problems(d)
            rep.paragraph("Each method's error falls with spp within its error bars." if not problems else
                          "Not as a speed-accuracy chart should be: " + "; ".join(problems))


def _pm(x: float, se: float, fmt: str) -> str:
    return f"{x:{fmt}} +- {se:.2g}"


def time_rows(suite: SuiteResult) -> list[list[str]]:
    """Where the run's time went: each case and each study, slowest first (wall), with its CPU time and share."""
    items = [(f"case {n}", s, suite.case_cpu_seconds.get(n, 0.0)) for n, s in suite.case_seconds.items()]
    items += [(f"study {study.replace('_', ' ')} {n}", s, suite.study_cpu_seconds.get(study, {}).get(n, 0.0))
              for study, d in suite.study_seconds.items() for n, s in d.items()]
    total = suite.seconds or sum(s for _, s, _ in items) or 1.0
    items.append(("the rest of the run (which cases can run, judging; the reports not included)",
                  max(0.0, total - sum(s for _, s, _ in items)),
                  max(0.0, suite.cpu_seconds - sum(c for _, _, c in items))))
    return [[what, f"{s:.2f}", f"{c:.2f}", f"{100 * s / total:.0f} %"]
            for what, s, c in sorted(items, key=lambda x: -x[1])]


def _times(rep, suite: SuiteResult) -> None:
    rep.heading("Time")
    rep.paragraph(f"Wall time of each case (scene loading, expectations, measurement) and each study, of the "
                  f"{suite.seconds:.1f} s of the run ({suite.cpu_seconds:.1f} s CPU); variant {suite.variant}. "
                  + ("CPU: this process, all threads; " if suite.ran_on == "this process" else
                     f"the cases and studies ran on {suite.ran_on}: each one's CPU is that of the process that ran "
                     "it, all threads, and the run's adds them to this process's; ")
                  + "on a machine shared with other jobs the wall time grows and "
                  "the CPU time much less. Times are those of this run on its machine.")
    rep.table(["what", "time (s)", "CPU (s)", "share of the wall time"], time_rows(suite))


def _renders(rep, suite: SuiteResult) -> None:
    if not suite.images:
        return
    rep.heading("Renders (previews; measured values come from the linear renders)")
    items = []
    windows = {r.case: [] for r in suite.results}
    for c in suite.cases:
        windows[c.name] = [ck["window"] for ck in c.checks if "window" in ck]
    for name, imgs in suite.images.items():
        if len(imgs) == 1:
            items.append((name, _preview(imgs[0], windows.get(name, [])),
                          name + (" (red: the measured windows)" if windows.get(name) else "")))
        else:
            items.append((name, _preview(np.concatenate(imgs, axis=1), []), f"{name} (cube map faces)"))
    rep.images_row(items)


def _cases(rep, suite: SuiteResult) -> None:
    rep.heading("Cases")
    ran = {r.case for r in suite.results}
    cases = [c for c in suite.cases if c.name in ran]
    rep.table(["case", "title", "quantity", "source", "tolerance", "why this tolerance"],
              [[c.name, c.title, f"{c.quantity} ({c.units})", c.source, f"{c.tolerance:.0e}", c.tolerance_why]
               for c in cases])
    rep.heading("Checks: what each one measures and its analytic value", 3)
    rows = []
    for c in cases:
        for ck in c.checks:
            rows.append([c.name, ck["name"], _where(ck, c.measure),
                         ck["analytic"], ck.get("expected", "")])
    rep.table(["case", "check (name in the case file)", "where", "analytic expression",
               "estimator's expectation"], rows)


def _where(check: dict, measure: str) -> str:
    """Where a check measures: probe point and normal, pixel window, box (the case file's geometry)."""
    if "position" in check:
        return f"point {_vec(check['position'])}, normal {_vec(check.get('normal', (0, 0, 1)))}"
    if "window" in check:
        return "pixels [x0, y0, x1, y1] = " + str(list(check["window"]))
    if "box" in check:
        return "box " + str(check["box"])
    return "the whole image" if measure == "pixels" else measure.replace("_", " ")


def write_outputs(suite: SuiteResult, directory: str | Path) -> dict[str, Path]:
    """Write ``index.html`` (self-contained), ``report.md`` and ``results.json`` into ``directory``."""
    from steradian.outputs import atomic_path

    from .. import charts
    from ..report import Report

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    rep = Report("steradian validation")
    _summary(rep, suite)
    _results(rep, suite, charts)
    _model(rep, suite)
    _studies(rep, suite, charts)
    _times(rep, suite)
    _renders(rep, suite)
    _cases(rep, suite)
    html, md = rep.write(directory)
    js = directory / "results.json"
    with atomic_path(js) as tmp:
        Path(tmp).write_text(json.dumps(results_json(suite), indent=1))
    return {"html": html, "markdown": md, "json": js}


def _preview(img: np.ndarray, windows: list, min_size: int = 160) -> np.ndarray:
    """sRGB preview (99th percentile at 0.8), enlarged by pixel repetition, check windows outlined in red."""
    from steradian.preview import to_srgb8

    hi = float(np.percentile(img, 99)) if img.size else 1.0
    rgb = to_srgb8(img * (0.8 / hi) if hi > 0 else img)
    k = max(1, -(-min_size // rgb.shape[0]))
    rgb = np.repeat(np.repeat(rgb, k, axis=0), k, axis=1)
    for x0, y0, x1, y1 in windows:
        X0, Y0, X1, Y1 = x0 * k, y0 * k, x1 * k - 1, y1 * k - 1
        rgb[Y0:Y1 + 1, [X0, X1]] = (220, 0, 0)
        rgb[[Y0, Y1], X0:X1 + 1] = (220, 0, 0)
    return rgb

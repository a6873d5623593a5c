"""The findings table of the stability atlas: ``method | regime | symptom | measured figure | what
steradian does``, from judged results (plain dicts; no Mitsuba here).

:func:`findings` makes one row per method and symptom that any cell showed (the flags of
:func:`.judge.judge`), grouped by regime (grazing incidence apart from the rest, and the
regimes of each light kind), then the rows of regimes found right (:func:`verified_rows`).
:func:`known_fixes` sets a fix against the failure it fixes (Kulla & Conty's energy
compensation against single-scattering Cook-Torrance). The last column comes from
:mod:`.knowledge`.
"""

from __future__ import annotations

import fnmatch
import math

from .. import stats
from . import knowledge
from .lights import LIGHTS, kind_of
from .symptoms import CHI2_CAUSES, Symptom
from .text import span
from .tolerances import COMPENSATION_ACCURACY, F32_HALF_VECTOR_SHIFT, GRAZING_DEG, float32_node_shift

__all__ = ["TABLE_HEADERS", "UNCOMPENSATED", "COMPENSATED", "findings", "verified_rows", "known_fixes", "figure"]

TABLE_HEADERS = ["method", "regime", "symptom", "measured figure", "what steradian does"]


def _action(method: str, symptom: str, regime: str, labelled: int, total: int) -> str:
    """What steradian does: measured (the material's nonphysical label), from the knowledge table
    (:data:`.knowledge.KNOWN`), or "none (reported here only)"; each with the test that shows it."""
    detected = knowledge.detected_by(symptom)
    if method.startswith("control"):
        return f"negative control: must fail ({detected})"
    if symptom == Symptom.ENERGY_GAIN and labelled == total:
        return knowledge.CLASSIC_LABEL.text()
    if symptom == Symptom.ENERGY_GAIN and labelled:
        return f"label on {labelled} of {total} cells (nonphysical); none on the others ({detected})"
    known = knowledge.known_action(method, symptom, regime)
    if known is not None:
        return known
    if "(Mitsuba)" in method:
        return f"baseline: Mitsuba built-in, reported here only (detected: {detected})"
    return f"none (reported here only; detected: {detected})"


def figure(rows: list[dict], symptom: str) -> str:
    """The worst measured value of ``symptom`` over ``rows`` (failing cells of one method), in words."""
    kind = kind_of(rows[0])
    own = kind.describe(rows, symptom) if kind is not None else None
    if own is not None:
        return own
    at = kind.at if kind is not None else _bsdf_at
    if symptom == Symptom.CHI2 or symptom in CHI2_CAUSES.values():
        r = min(rows, key=lambda r: r.get("chi2_p") if r.get("chi2_p") is not None else -1)
        harness = sum(1 for r in rows if r.get("chi2_harness_fail"))
        text = f"p = {r.get('chi2_p') or 0:.2g}{at(r)}" + (f"; {harness} by the harness's sanity checks" if harness
                                                         else "")
        retest = [float(f"{c['retest_p'] or 0.0:.2g}") for c in rows if "retest_p" in c]
        if retest:
            text += f"; fresh run p {span(retest)}"
        second = [float(f"{c['retest2_p'] or 0.0:.2g}") for c in rows if "retest2_p" in c]
        if second:
            text += f", second fresh run p {span(second)}"
        if symptom != Symptom.CHI2 and any("control_p" in c for c in rows):  # the exact lobe, this grid and the finer
            ctrl = [float(f"{c.get('control_p') or 0.0:.2g}") for c in rows]
            text += f"; exact lobe p {span(ctrl)}"
            fine = [float(f"{c['control_fine_p']:.2g}") for c in rows if c.get("control_fine_p") is not None]
            if fine:
                text += f", on the finer grid {span(fine)}"
            integrated = [float(f"{c['integrated_p'] or 0.0:.2g}") for c in rows if "integrated_p" in c]
            if integrated:
                text += f"; fresh samples, pdf on finer nodes: p {span(integrated)}"
        return text
    if symptom == Symptom.ENERGY_GAIN:
        r = max(rows, key=lambda r: r["albedo_mc"])
        return f"albedo {r['albedo_mc']:.4g} +- {r['albedo_se']:.2g}{at(r)}"
    if symptom == Symptom.PDF_INTEGRAL:
        r = max(rows, key=lambda r: r["pdf_integral"])
        return f"pdf integral {r['pdf_integral']:.4g}{at(r)}"
    if symptom == Symptom.PDF_BELOW_HORIZON:
        r = max(rows, key=lambda r: r["pdf_below"])
        return f"integral of pdf below the horizon {r['pdf_below']:.3g}{at(r)}"
    if symptom == Symptom.SAMPLE_PDF_ZERO:
        r = max(rows, key=lambda r: r["sample_pdf_zero"])
        return f"{r['sample_pdf_zero']} of {r['albedo_samples']} samples{at(r)}"
    if symptom == Symptom.WEIGHT_BIAS:
        r = max(rows, key=lambda r: abs(r["albedo_mc"] - r["albedo_quad"]))
        return f"mean weight {r['albedo_mc']:.4g} vs quadrature {r['albedo_quad']:.4g} +- {r['quad_err']:.1g}{at(r)}"
    if symptom == Symptom.RECIPROCITY:
        r = max(rows, key=lambda r: r["reciprocity_err"] or 0)
        return f"max |f(wi,wo) - f(wo,wi)| / max f = {r['reciprocity_err']:.2g}{at(r)}"
    if symptom == Symptom.BAD_VALUES:
        # spelled out: "NaN" in a report reads as a failed computation of the report itself
        return f"{sum(r.get('nan', 0) for r in rows)} not-a-number, {sum(r.get('inf', 0) for r in rows)} " \
               f"infinite, {sum(r.get('neg', 0) for r in rows)} negative values"
    return f"{len(rows)} cells"


def _bsdf_at(r: dict) -> str:
    return f" at {r['x_name']} {r['x']:g}, {r['theta']:g} deg"


def _regime(rows: list[dict], total: int) -> str:
    """The part of the grid that ``rows`` (cells of one method) cover, of ``total`` cells."""
    kind = kind_of(rows[0])
    if kind is not None:
        text = kind.regime(rows)
    else:
        text = (f"{rows[0]['x_name']} {span([r['x'] for r in rows])}, "
                f"incidence {span([r['theta'] for r in rows], ' deg')}")
    return f"{text} ({len(rows)} of {total} cells)"


def _regime_class(r: dict) -> str:
    """A regime reported apart from the rest: grazing incidence (there the horizon, not the
    parameter, is the cause) and cones of 1 degree or less (float32 directions)."""
    kind = kind_of(r)
    if kind is not None:
        return kind.regime_class(r)
    if r.get("x_name") == "alpha" and r.get("n_eff") and \
            float32_node_shift(r["theta"], r["n_eff"]) >= F32_HALF_VECTOR_SHIFT:
        return "float32 half vectors"
    return "grazing" if r["theta"] >= GRAZING_DEG else "below grazing"


def _verified_bsdfs(results: list[dict]) -> list[list[str]]:
    rows = []
    for pattern, words, where, cleared, action in knowledge.FIXED_REGIMES:
        cells = [r for r in results if r["kind"] == "bsdf" and not r["method"].startswith("control")
                 and fnmatch.fnmatchcase(r["method"], pattern + "*") and where(r)]
        good = [r for r in cells if not set(cleared) & set(r.get("flags", []))]
        if not good:
            continue
        worst = {
            Symptom.RECIPROCITY:
                f"max |f(wi,wo) - f(wo,wi)| / max f = {max(r['reciprocity_err'] or 0 for r in good):.2g}",
            Symptom.CHI2: f"min chi-square p = {min(r['chi2_p'] or 0 for r in good):.2g}",
            Symptom.PDF_INTEGRAL: f"max pdf integral {max(r['pdf_integral'] or 0 for r in good):.4g}",
            Symptom.WEIGHT_BIAS:
                f"max |z| mean weight vs quadrature {max(abs(r.get('consistency_z', 0)) for r in good):.2g}"}
        methods = sorted({r["method"] for r in cells})
        rows.append([", ".join(methods) if len(methods) <= 2 else pattern.rstrip("/") + " (every combination)",
                     f"{words}: {good[0]['x_name']} {span([r['x'] for r in good])}, incidence "
                     f"{span([r['theta'] for r in good], ' deg')} ({len(good)} of {len(cells)} cells)",
                     "none of: " + ", ".join(cleared), "; ".join(worst[c] for c in cleared), action])
    return rows


def verified_rows(results: list[dict]) -> list[list[str]]:
    """Rows for regimes where steradian clamps, fixed or does better and the sweep found it right."""
    return _verified_bsdfs(results) + [row for kind in LIGHTS.values() for row in kind.verified(results)]


def findings(results: list[dict]) -> list[list[str]]:
    """Rows ``[method, regime, symptom, measured figure, what steradian does]``: one per method and
    symptom that any cell of the sweep showed (the flags of :func:`judge`), worst figure first."""
    by_method: dict[str, list[dict]] = {}
    for r in results:
        by_method.setdefault(r["method"], []).append(r)
    rows = []
    for method, cells in by_method.items():
        symptoms: dict[tuple, list[dict]] = {}
        for r in cells:
            # grazing incidence apart: there the horizon, not the parameter, is the cause
            regime = _regime_class(r)
            for f in r.get("flags", []) + ([Symptom.REFUSED] if r.get("refused") else []):
                if f == Symptom.CHI2 and r.get("chi2_cause"):  # re-tested for its cause
                    f = CHI2_CAUSES[r["chi2_cause"]]
                symptoms.setdefault((f, regime), []).append(r)
        for (symptom, regime), bad in symptoms.items():
            labelled = sum(1 for r in bad if r.get("labelled"))
            action = _action(method, symptom, regime, labelled, len(bad))
            rows.append([method, _regime(bad, len(cells)), symptom, figure(bad, symptom), action])
    return rows + verified_rows(results)


#: The single-scattering model and its fix, measured side by side (a perfect mirror: the white furnace).
UNCOMPENSATED = "cooktorrance ggx/smith/conductor"
COMPENSATED = "cooktorrance ggx/smith/conductor energy_compensation=true"


def _compensation_action(pairs: list, z_bound: float, loss: list, gain: list) -> str:
    """What the known-fixes row of one alpha says energy_compensation=true does, from its cells
    ``pairs`` = [(theta, uncompensated, compensated)]: each claim is checked on every compensated
    cell, whose energy is the quadrature of eval with its error (``albedo_quad_err``, :func:`.judge.bsdf_flags`)."""
    def error(c):
        return c.get("albedo_quad_err", c.get("quad_err")) or 0.0

    over = max((c["albedo_quad"] - 1.0 for t, _, c in pairs if t in gain), default=math.inf)
    # short of 1 by more than the tables' accuracy and the quadrature's error together
    short = [t for t, _, c in pairs
             if 1.0 - c["albedo_quad"] > COMPENSATION_ACCURACY + z_bound * math.hypot(error(c), stats.FLOAT32_FLOOR)]
    if gain and over <= COMPENSATION_ACCURACY and not short:
        return (f"over-correction at {span(gain, ' deg')} by up to {over:.1g}, within the "
                f"{COMPENSATION_ACCURACY:g} the tables are built to ({knowledge.COMPENSATION_TEST})")
    if gain:
        return (f"over-correction at {span(gain, ' deg')}: reported here only, not yet handled "
                f"(detected: {knowledge.DETECTED_BY[Symptom.ENERGY_GAIN]})")
    if short:
        return (f"energy_compensation=true falls short of 1 by more than the tables' {COMPENSATION_ACCURACY:g} at "
                f"{span(short, ' deg')}: reported here only, not yet handled (detected: {knowledge.COMPENSATION_TEST})")
    if loss:
        dev = max(abs(c["albedo_quad"] - 1.0) for _, _, c in pairs)
        err = max(error(c) for _, _, c in pairs)
        within = (f"inside the {COMPENSATION_ACCURACY:g} its tables are built to (quadrature of eval, error up to "
                  f"{err:.1g})" if dev <= COMPENSATION_ACCURACY else
                  f"the tables' {COMPENSATION_ACCURACY:g} and the quadrature's error (up to {err:.1g}) together")
        return (f"fix: energy_compensation=true reads 1 within {dev:.1g} at every angle, {within} "
                f"(Kulla & Conty 2017) ({knowledge.KULLA_CONTY_TEST})")
    return f"none needed; energy_compensation=true changes nothing measurable ({knowledge.KULLA_CONTY_TEST})"


def known_fixes(results: list[dict], z_bound: float, command: str) -> list[list[str]]:
    """Rows ``[method, regime, symptom, measured figure (command), what steradian does]``: per alpha, the
    white furnace of single-scattering Cook-Torrance (GGX, Smith, F = 1) against the same cells with
    ``energy_compensation=true`` (Kulla & Conty 2017), from the sweep's own cells. Energy loss: the
    furnace below 1 by more than ``z_bound`` standard errors; a compensated cell flagged for energy
    gain is reported as over-correction."""
    cell = {(r["method"], r["x"], r["theta"]): r for r in results if r.get("albedo_mc") is not None
            and r["method"] in (UNCOMPENSATED, COMPENSATED)}
    alphas = sorted({x for (m, x, _) in cell if m == COMPENSATED} & {x for (m, x, _) in cell if m == UNCOMPENSATED},
                    reverse=True)
    rows = []
    for alpha in alphas:
        thetas = sorted(t for (m, x, t) in cell if m == UNCOMPENSATED and x == alpha and (COMPENSATED, x, t) in cell)
        pairs = [(t, cell[(UNCOMPENSATED, alpha, t)], cell[(COMPENSATED, alpha, t)]) for t in thetas]
        loss = [t for t, b, _ in pairs if (1.0 - b["albedo_mc"]) > z_bound * math.hypot(b["albedo_se"],
                                                                                       stats.FLOAT32_FLOOR)]
        gain = [t for t, _, c in pairs if Symptom.ENERGY_GAIN in c.get("flags", [])]
        # the fix's figure is the quadrature of eval: deterministic, where the mean weight carries its sample error
        figure = "; ".join(f"{t:g} deg: {b['albedo_mc']:.4f} -> {c['albedo_quad']:.4f}" for t, b, c in pairs)
        symptom = (f"energy loss at {span(loss, ' deg')}: the light scattered between microfacets is dropped"
                   if loss else "none within the Monte Carlo error")
        action = _compensation_action(pairs, z_bound, loss, gain)
        rows.append([f"{UNCOMPENSATED}: single scattering -> energy_compensation=true", f"alpha {alpha:g}",
                     symptom, f"white furnace, mean weight ({pairs[0][1]['albedo_samples']} samples) -> quadrature of "
                     f"eval with the fix: {figure} "
                     f"(`{command}`)", action])
    return rows


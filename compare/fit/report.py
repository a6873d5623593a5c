"""The fit's page (``steradian fit -o FIT.json`` writes ``FIT.html``): the fits' table, each fit's
loss curve, the reference's and each fit's lobes in the incidence plane, and the XML fragments.
Plain data in (the JSON result and :func:`steradian.compare.fit.run.lobes`' curves), no Mitsuba.
"""

from __future__ import annotations

__all__ = ["fit_page", "lobe_figure", "loss_figure"]


def loss_figure(fits: list[dict]):
    from ..charts import plt

    fig, ax = plt.subplots(figsize=(6.0, 3.4))
    for f in fits:
        curve = [max(v, 1e-12) for v in f["loss_curve"]]
        ax.semilogy(range(1, len(curve) + 1), curve, label=f["model"])
    ax.set_xlabel("evaluation of the residual (least squares, after the start grid)")
    ax.set_ylabel("relative L2 residual of f cos")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return fig


def lobe_figure(lobes: dict):
    from ..charts import plt

    incs = lobes["incidences"]
    fig, axes = plt.subplots(1, len(incs), figsize=(2.8 * len(incs), 3.0), sharey=False)
    for ax, i in zip(axes, range(len(incs))):
        for label, curves in lobes["curves"].items():
            style = {"color": "black", "lw": 2.2} if label == "reference" else {"lw": 1.2, "ls": "--"}
            ax.plot(lobes["theta_o_deg"], curves[i], label=label, **style)
        ax.set_title(f"theta_i = {incs[i]:g} deg", fontsize=9)
        ax.set_xlabel("theta_o (deg; > 0: mirror side)", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0].set_ylabel("f cos(theta_o) (sr^-1)", fontsize=8)
    axes[-1].legend(fontsize=7)
    fig.tight_layout()
    return fig


def _shown(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return "(" + ", ".join(f"{x:.3g}" if x is not None else "-" for x in v) + ")"
    return "-" if v is None else str(v)


def fit_page(result: dict, lobes: dict) -> str:
    """The page as one self-contained HTML string."""
    from ..charts import close
    from ..report import Report

    ref = result["reference"]
    r = Report(f"Fit of {ref['class']} '{ref['bsdf']}'")
    r.paragraph(f"Space: {result['space']}; tolerance {result['tolerance']:g} (relative L2 residual of f cos over "
                f"{ref['quadrature_pairs']} direction pairs, weighted as reflected radiance under uniform "
                f"incidence). Simplest model that suffices: {result['simplest'] or 'none'}.")
    for note in ref["notes"]:
        r.paragraph(f"Note: {note}")
    rows = []
    for f in result["fits"]:
        params = "; ".join(f"{k} = {_shown(v)}" + (f" +- {_shown(f['stderr'][k])}" if f["stderr"].get(k) is not None
                                                  else "") for k, v in f["params"].items())
        rows.append([f["model"], params, f"{f['residual']:.3g}", "yes" if f["suffices"] else "no",
                     f"{f['seconds']:.2f}", f["iterations"]])
    r.table(["model", "parameters +- standard error (Gauss-Newton)", "residual", "suffices", "seconds",
             "iterations"], rows, widths=[13, 52, 10, 9, 8, 8])
    fig = loss_figure(result["fits"])
    r.figure("loss", fig, "Residual at each evaluation of the least-squares solver (best form of each model)")
    close(fig)
    fig = lobe_figure(lobes)
    r.figure("lobes", fig, "The reference (black) and each fit in the incidence plane")
    close(fig)
    for f in result["fits"]:
        r.heading(f"{f['model']}: the fitted XML", 3)
        r.code(f["xml"])
    return r.to_html()

"""The fit's page (``steradian fit -o FIT.json`` writes ``FIT.html``): the fits' table, each fit's
loss curve, the reference's and each fit's lobes in the incidence plane (BRDF space) or the target
and each fit's residual map (image space), and the XML fragments. Plain data in (the JSON result,
:func:`steradian.compare.fit.run.lobes`' curves, the images of
:func:`steradian.compare.fit.run.fit_in_image`), no Mitsuba.
"""

from __future__ import annotations

import numpy as np

__all__ = ["fit_page", "image_fit_page", "lobe_figure", "loss_figure", "residual_z"]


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


#: Family-wise level of the residual maps' per-pixel bound (Sidak over the pixels).
MAP_ALPHA = 0.01


def residual_z(image: np.ndarray, target: np.ndarray, stderr: np.ndarray | None, spp_ratio: float):
    """Per-pixel z of a fit's residual, the channel mean of (fit - target) over the mean of the channels'
    standard deviations sigma_ref sqrt(1 + spp_ref / spp) (the image-fit's noise model; fully correlated
    channels, the grey case, so a coloured pixel's z is if anything too small), NaN where sigma is 0.
    Without a stderr layer: the residual relative to the target's largest channel mean (not a z), and None."""
    diff = (np.asarray(image) - np.asarray(target)).mean(axis=-1)
    if stderr is None:
        return diff / max(float(np.abs(np.asarray(target).mean(axis=-1)).max()), 1e-30), None
    sigma = (np.asarray(stderr) * np.sqrt(1 + spp_ratio)).mean(axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(sigma > 0, diff / np.where(sigma > 0, sigma, 1.0), np.nan)
    return z, int(np.count_nonzero(sigma > 0))


def image_fit_page(result: dict, images: dict) -> str:
    """The image-space page: the table, the loss curves, the target and each fit's residual map."""
    from ..charts import close, error_map_figure, plt, z_map_figure
    from ..report import Report
    from ..stats import z_bound
    from steradian.preview import to_srgb8

    ref = result["reference"]
    r = Report(f"Image-space fit of {ref['class']} '{ref['bsdf']}'")
    r.paragraph(f"Target: {ref['target']}. Each model replaces the BSDF '{ref['bsdf']}' in the scene and its "
                f"continuous parameters are moved by differentiable rendering (prb, Levenberg-Marquardt). "
                f"Tolerance {result['tolerance']:g} on the relative residual, or within the reference's noise "
                f"(reduced chi-square bound). Simplest model that suffices: {result['simplest'] or 'none'}.")
    rows = []
    for f in result["fits"]:
        params = "; ".join(f"{k} = {_shown(v)}" + (f" +- {_shown(f['stderr'][k])}" if f["stderr"].get(k) is not None
                                                  else "") for k, v in f["params"].items())
        params += "".join(f"; {k} = {v:g} (held)" for k, v in f["held"].items())
        rows.append([f["model"], f["start"], params, f"{f['residual']:.3g}", f"{f['reduced_chi2']:.3g}",
                     "yes" if f["suffices"] else "no", f"{f['seconds']:.1f}", f"{f['render_cost']:.3g}"])
    r.table(["model", "start", "parameters +- standard error (sandwich)", "residual", "reduced chi-square",
             "suffices", "seconds", "render cost (ns per lane)"], rows, widths=[10, 14, 36, 8, 9, 7, 7, 9])
    fig, ax = plt.subplots(figsize=(6.0, 3.4))
    for f in result["fits"]:
        ax.semilogy(range(len(f["loss_curve"])), [max(v, 1e-12) for v in f["loss_curve"]], marker="o",
                    label=f["model"])
    ax.set_xlabel("accepted Levenberg-Marquardt step")
    ax.set_ylabel("sum of squared pixel residuals / (m - p)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    r.figure("loss", fig, "The image-space loss at each accepted step")
    close(fig)
    target, stderr = images["target"], images["stderr"]
    shown = to_srgb8(target, "auto")
    k = max(1, -(-256 // max(shown.shape[:2])))  # at least 256 px a side, whole pixels (nearest neighbour)
    r.image("target", np.repeat(np.repeat(shown, k, axis=0), k, axis=1), "The target (auto exposure)")
    maps = []
    for f in result["fits"]:
        ratio = f.get("spp_ratio", 1.0)
        z, m = residual_z(images[f["model"]], target, stderr, ratio)
        if m is None:
            fig = error_map_figure(np.abs(z), title=f"{f['model']}: |fit - target| / max target", log=False)
        else:
            # the stderr comes from a few passes: Student t with passes - 1 degrees of freedom where known
            fig = z_map_figure(z, z_bound(max(m, 1), MAP_ALPHA, images.get("dof")),
                               title=f"{f['model']}: (fit - target) / sigma")
        maps.append((f"residual-{f['model']}", fig, f"{f['model']}: residual map"))
    r.images_row(maps)
    for _, fig, _ in maps:
        close(fig)
    for f in result["fits"]:
        r.heading(f"{f['model']}: the fitted XML", 3)
        r.code(f["xml"])
    return r.to_html()

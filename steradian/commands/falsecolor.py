"""``steradian falsecolor EXR``: a false-colour PNG of one layer, with a labelled scale bar;
and ``render --falsecolor``, the same picture of the rendered layer.

Which figure the pixels show is :mod:`steradian.luminaires.falsecolor`; the chart
:func:`steradian.luminaires.charts.falsecolor_figure`.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import SteradianError
from ..outputs import atomic_path, check_writable

__all__ = ["add_render_option", "register", "render_falsecolor", "render_falsecolor_path", "run_falsecolor"]

SCALES = ("linear", "log")


def register(sub) -> None:
    p = sub.add_parser("falsecolor", help="a false-colour PNG of one EXR layer with a scale bar in its unit",
                       description="False colour of one layer of a steradian EXR, with a scale bar labelled in "
                                   "the layer's unit (from the EXR header).")
    p.add_argument("exr", type=Path, help="a steradian EXR (render or measure output)")
    p.add_argument("--layer", default=None, help="the layer (default: the file's primary quantity)")
    p.add_argument("--channel", default=None,
                   help="one channel (R, G, B, Y ...); default: the only one, or for R, G, B the Rec. 709 "
                        "weighted sum 0.2126 R + 0.7152 G + 0.0722 B")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--log", dest="scale", action="store_const", const="log",
                   help="logarithmic colour scale (the largest value down to the 1st percentile of the positive "
                        "values, at least 1e-6 of the largest)")
    g.add_argument("--linear", dest="scale", action="store_const", const="linear", help="linear scale (default)")
    p.add_argument("-o", "--output", type=Path, default=None, help="output PNG (default <exr>_falsecolor.png)")
    p.set_defaults(func=run_falsecolor, scale="linear")


def _write_png(out: Path, image, units: str, label: str, scale: str, title: str) -> None:
    from ..figures import figure_png
    from ..luminaires.charts import falsecolor_figure

    png = figure_png(falsecolor_figure(image, units, label, log=scale == "log", title=title))
    with atomic_path(out) as tmp:
        Path(tmp).write_bytes(png)


def run_falsecolor(args) -> int:
    from ..luminaires.falsecolor import read_layer

    out = args.output or args.exr.with_name(args.exr.stem + "_falsecolor.png")
    if out.suffix.lower() != ".png":
        raise SteradianError(f"-o {out}: the output must be a .png file")
    check_writable(out)
    lay = read_layer(args.exr, args.layer, args.channel)
    _write_png(out, lay.image, lay.units, lay.label, args.scale, args.exr.name)
    note = f"; {lay.nonfinite} pixels not finite (black)" if lay.nonfinite else ""
    print(f"wrote {out} ({lay.label}, {lay.units}, {args.scale} scale{note})")
    return 0


# --- render --falsecolor -------------------------------------------------------------------------

def add_render_option(p) -> None:
    p.add_argument("--falsecolor", nargs="?", const="linear", default=None, choices=SCALES,
                   help="also write <output>_falsecolor.png: the first layer in false colour with a scale bar "
                        "in its unit (linear, or log)")


def render_falsecolor_path(args, out: Path) -> list[Path]:
    """The false-colour PNG ``render`` writes (none without --falsecolor)."""
    return [out.with_name(out.stem + "_falsecolor.png")] if getattr(args, "falsecolor", None) else []


def render_falsecolor(args, out: Path, layers: dict, names: list[str], units: dict) -> str:
    """Write the first rendered layer in false colour; the message to print."""
    import numpy as np

    from ..luminaires.falsecolor import scalar_image
    from ..spectral import channel_names

    name = names[0]
    data = np.asarray(layers[name])
    image, what = scalar_image(data, channel_names(data.shape[-1] if data.ndim == 3 else 1), where=name)
    path = render_falsecolor_path(args, out)[0]
    _write_png(path, image, units[name], f"{name}: {what}", args.falsecolor, args.scene.name)
    return f"wrote {path} ({name}: {what}, {units[name]}, {args.falsecolor} scale)"

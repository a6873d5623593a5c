"""Writes the synthetic luminaire files of this folder (run: python make_luminaires.py).

They carry the features of manufacturers' files that the datasheet and export tests need, with
made-up names (no real product): an asymmetric IES table with its maximum off the C0/C90 planes,
full keywords and luminous dimensions (asymmetric.ies); a bilateral IES road-light table, absolute
photometry, dimensions in feet (bilateral.ies); a EULUMDAT file of symmetry Isym 0 with its text
fields, dimensions and lamp data (isym0.ldt). Licence: as the repository (written for steradian).
"""

from pathlib import Path

import numpy as np

HERE = Path(__file__).parent


def lobe(c_deg, g_deg, c0, g0, power):
    """max(0, d . a)^power: a lobe about the direction (c0, g0) (degrees)."""
    c, g, c0, g0 = (np.radians(x) for x in (c_deg, g_deg, c0, g0))
    dot = np.sin(g) * np.sin(g0) * np.cos(c - c0) + np.cos(g) * np.cos(g0)
    return np.clip(dot, 0, None) ** power


def numbers(values, per_line=10):
    v = [f"{x:.6g}" for x in values]
    return [" ".join(v[i:i + per_line]) for i in range(0, len(v), per_line)]


def ies(name, keywords, lumens, c, g, table, units, dims, watts):
    out = ["IESNA:LM-63-2002"] + [f"[{k}] {t}" for k, t in keywords] + ["TILT=NONE"]
    out += [f"1 {lumens:g} 1 {len(g)} {len(c)} 1 {units} {dims[0]:g} {dims[1]:g} {dims[2]:g}", f"1 1 {watts:g}"]
    out += numbers(g) + numbers(c)
    for row in table:
        out += numbers(row)
    (HERE / name).write_text("\r\n".join(out) + "\r\n")


def main():
    c, g = np.arange(0, 361, 15.0), np.arange(0, 181, 5.0)
    C, G = np.meshgrid(c, g, indexing="ij")
    table = 350 * lobe(C, G, 315, 55, 6) + 120 * lobe(C, G, 90, 20, 2) + 4.0
    ies("asymmetric.ies", [("TEST", "EX-1234 synthetic"), ("TESTLAB", "steradian test data"),
                           ("ISSUEDATE", "2026-12-24"), ("MANUFAC", "Example Lighting Ltd"),
                           ("LUMCAT", "EX-AS-600"), ("LUMINAIRE", "Asym 600 wall washer, synthetic"),
                           ("MORE", "second line of the description"), ("LAMPCAT", "LED-2000"),
                           ("LAMP", "LED module 2000 lm, 3000 K"), ("_PRIVATE", "kept as the file says")],
        2000, c, g, table, 2, (0.3, 0.6, 0.05), 18)
    c, g = np.arange(0, 181, 10.0), np.arange(0, 90.1, 2.5)
    C, G = np.meshgrid(c, g, indexing="ij")
    table = 5200 * lobe(C, G, 20, 65, 8) + 3100 * lobe(C, G, 160, 60, 8) + 2600 * lobe(C, G, 90, 45, 4) + 300
    table[:, -1] = 0.0  # full cut-off at 90 degrees
    ies("bilateral.ies", [("TEST", "RD-77 synthetic"), ("MANUFAC", "Example Roads Inc"),
                          ("LUMINAIRE", "Bilateral road light, type II, synthetic"), ("LUMCAT", "EX-RD-77")],
        -1, c, g, table, 1, (1.5, 2.0, 0.25), 95)
    c, g = np.arange(0, 360, 15.0), np.arange(0, 181, 10.0)
    C, G = np.meshgrid(c, g, indexing="ij")
    table = 420 * lobe(C, G, 200, 35, 5) + 40 * lobe(C, G, 0, 180, 1) + 10
    head = ["Beispiel Leuchten GmbH", "1", "0", "24", "15", "19", "10", "PR-2026-17", "Downlight 200 asymmetric",
            "BL-200-A", "isym0.ldt", "2026-12-24 synthetic", "220", "0", "80", "200", "0", "0", "0", "0", "0",
            "85", "78", "1", "0", "1", "1", "LED 3000K", "3000", "3000 K", "1B", "24"]
    head += ["0.5"] * 10
    body = [f"{v:g}" for v in c] + [f"{v:g}" for v in g] + [f"{v:.6g}" for v in table.ravel()]
    (HERE / "isym0.ldt").write_text("\r\n".join(head + body) + "\r\n")


if __name__ == "__main__":
    main()

"""Print the directional-albedo tables of docs/models.md.

Usage::

    .venv/bin/python docs/make_albedo_tables.py

phong and blinn: the lobe's albedo (rho_s = 1) by float64 quadrature of the
published formulas (steradian.compare.analytic.albedo_phong / albedo_blinn)
for n <= 30; its 160-node grid cannot resolve the n = 1000 lobe, so that row is
the mean sample weight of the plugin's own sampler. cooktorrance: the
perfect-mirror albedo (Beckmann, Smith, F = 1), likewise from the sampler.
Sampler figures use 1e6 samples (standard error < 0.001), in llvm_ad_rgb.
"""

from __future__ import annotations

import numpy as np


def row(label, values):
    return f"| {label} | " + " | ".join(f"{v:.3f}" for v in values) + " |"


def main() -> None:
    import drjit as dr

    import steradian
    from steradian.compare import analytic

    mi = steradian.set_variant("llvm_ad_rgb")
    count = 1_000_000
    rng = np.random.default_rng(1)
    u1 = mi.Float(rng.random(count))
    u2 = mi.Point2f(rng.random(count), rng.random(count))

    def sampled_albedo(bsdf, theta_deg):
        si = dr.zeros(mi.SurfaceInteraction3f)
        th = np.radians(theta_deg)
        si.wi = mi.Vector3f(float(np.sin(th)), 0.0, float(np.cos(th)))
        _, weight = bsdf.sample(mi.BSDFContext(), si, u1, u2)
        return dr.mean(weight[0]).numpy().item()

    angles = (0, 20, 45, 60, 80, 89)
    for name, albedo in (("phong", analytic.albedo_phong), ("blinn", analytic.albedo_blinn)):
        print(f"{name}: | n \\ theta_i | " + " | ".join(map(str, angles)) + " deg |")
        for n in (1, 10, 30):
            print(row(n, [float(albedo(np.cos(np.radians(t)), 1.0, n)) for t in angles]))
        lobe = mi.load_dict({"type": name, "exponent": 1000.0, "diffuse_reflectance": 0.0,
                             "specular_reflectance": 1.0})
        print(row(1000, [sampled_albedo(lobe, t) for t in angles]))

    angles = (0, 60, 80, 85, 89)
    print("cooktorrance: | alpha \\ theta_i | " + " | ".join(map(str, angles)) + " deg |")
    for alpha in (0.1, 0.3, 0.5, 1.0):
        bsdf = mi.load_dict({"type": "cooktorrance", "alpha": alpha})
        print(row(alpha, [sampled_albedo(bsdf, t) for t in angles]))


if __name__ == "__main__":
    main()

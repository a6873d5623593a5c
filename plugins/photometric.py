"""Photometric luminaire (:monosp:`photometric`)
=============================================

.. pluginparameters::

 * - filename
   - string
   - An IES LM-63 (``.ies``; 1986 to 2019) or EULUMDAT (``.ldt``) file of
     type C photometry, or an IES file of type B photometry (floodlights),
     read by :mod:`steradian.luminaires.files` (every type C symmetry
     expanded to C = 0..360 degrees); a relative name is
     resolved as Mitsuba resolves file names (next to the scene).
     (Default: none, an isotropic 683 cd luminaire, 1 W sr^-1)
   - -
 * - scale
   - float
   - Factor on the file's intensities, finite and > 0. Not with ``flux``.
     (Default: 1)
   - -
 * - flux
   - float
   - Total radiant flux in W to normalise the table to (per channel),
     finite and > 0; the file's absolute values are then replaced by its
     shape. Not with ``scale``. (Default: none, the file's own values)
   - -
 * - spectrum
   - spectrum
   - Spectral variants: the relative spectrum s(lambda) of the light, any
     Mitsuba spectrum that is not spatially varying (``blackbody``, ``d65``,
     ``regular``, ``irregular``, ``wavelength:value`` lists); only its shape
     counts (normalised so that the photometric reading is the file's
     candela, see Units); values finite and >= 0, with some light in
     360..830 nm. A given spectrum is traversed as ``spectrum`` in spectral
     variants (its own keys, e.g. ``spectrum.temperature``), so that the
     planner sees spectral data. RGB and mono variants read it but do not
     use it (the luminaire stays grey) and say so in the units note.
     (Default: CIE standard illuminant D65, Mitsuba's ``d65``)
   - -
 * - to_world
   - transform
   - Emitter-to-world transform, as Mitsuba's ``spot``: the luminaire's
     nadir (gamma = 0) is local +z, so ``<lookat>`` aims it; the C0 plane
     contains local +x and C90 local +y. Must be rigid. (Default: identity)
   - |exposed|
 * - sampling_weight
   - float
   - Relative weight of this emitter when the integrator picks one, as for
     every Mitsuba emitter. (Default: 1)
   - |exposed|

Model
-----
A point source whose radiant intensity I(C, gamma) interpolates the file's
table of luminous intensities. Local direction of (C, gamma):

    d = (sin(gamma) cos(C), sin(gamma) sin(C), cos(gamma)),

C the azimuth from local +x towards +y (the CIE type C photometry planes
[CIE121]), gamma the angle from the nadir +z.

IES type B [LM63]: the planes share the horizontal axis local -y/+y (the
polar axis), V is the angle of a plane about it and H the angle in the
plane; (H, V) = (0, 0) is the nadir +z and (0, 90) local +x, as for type C
(photometric zero and photometric horizontal), and H = +90 is local -y
(H counted clockwise where C is counterclockwise [LM63]; Radiance's
``source.cal`` [Radiance-ies2rad], Cycles' ``IESFile::process_type_b``
[Cycles-IES]):

    d(H, V) = (cos H sin V, -sin H, cos H cos V),  H, V in [-90, 90] degrees.

The table is kept on the web's own pole (no resampling): azimuth V + 90 and
polar angle 90 - H about -y, reached from a local direction by the
orthogonal map t = (-x, z, -y). The same bilinear interpolation, flux and
sampling as type C then hold, with solid angle dV d(sin H); no light behind
the luminaire (local z < 0, V outside -90..90).

Units. Candela are converted to W sr^-1 through the maximum luminous
efficacy K_m = 683 lm/W (CIE S 010/E:2004 [CIES010], the SI definition of
the candela at 540 THz, about 555 nm): I [W sr^-1] = scale x I_v [cd] / 683,
the same value in every RGB channel. With steradian's photometric read-out
of RGB figures (:mod:`steradian.photometry`: 683 lm/W x Rec.709 luminance),
the emitter reads back the file's candela. This is a stated assumption: a
file carries no spectrum.

Spectral variants: a spectrum s(lambda) is assumed (the ``spectrum``
property; default CIE standard illuminant D65 [CIE15], the spectrum Mitsuba
gives white ``rgb`` emitters, so a spectral render has the colour of the RGB
one) and the spectral radiant intensity, in W sr^-1 nm^-1, is

    I_e(C, gamma, lambda) = I_v(C, gamma) s(lambda) / (K_m integral s(lambda) V(lambda) dlambda),

V the CIE 1924 photopic luminous efficiency [CIE1924], the integral the
1 nm sum over 360..830 nm of :func:`steradian.photometry.luminous_from_spectrum`
(colour-science's V table, the one steradian's photometric measurements use).
Then K_m integral V I_e dlambda = I_v (CIE S 010/E:2004 [CIES010], CIE 15:2004
[CIE15]): ``steradian measure intensity --photometric`` reads back the
file's candela and ``measure flux --photometric`` its lumens. Photometric
renders weight the film's CIE 1931 ybar instead, which differs from V by at
most 2.2e-3 absolute (docs/radiometry.md). The units note of every output's
header states s and the value of the integral.

Interpolation: bilinear in (C, cos gamma) between the table's nodes, so
continuous, exact at the nodes and never negative (a convex combination of
values >= 0); zero outside the file's gamma range. Linear in cos(gamma)
rather than in gamma makes the flux and the sampling exact: the solid angle
is dC d(cos gamma), so each table cell is a rectangle of that measure on
which I is bilinear. Between nodes the two interpolants differ by
O(dgamma^2), the interpolation error of either (docs/luminaires.md).

Total flux, exact for the interpolant (the integral of a bilinear function
over a rectangle is its area times the mean of its four corner values):

    Phi = sum over cells (C_i+1 - C_i)(mu_j+1 - mu_j)(I_00 + I_10 + I_01 + I_11)/4,
    mu = cos(gamma), C in radians.

Sampling (``sample_ray``): a cell is picked with probability Phi_cell/Phi
(``mi.DiscreteDistribution``, from ``spatial_sample.x``), then a point in it
with density proportional to the bilinear I (``mi.warp.square_to_bilinear``,
from ``direction_sample``). The density per steradian is exactly I(d)/Phi,
so every ray carries the weight Phi. Spectral variants: the wavelengths
are importance-sampled from s(lambda) (``Texture.sample_spectrum``, as
Mitsuba's ``spot``), and the weight is Phi s(lambda)/pdf(lambda) /
integral s V dlambda, whose expectation is the spectral flux Phi_e(lambda)
that ``flux()`` returns; ``eval`` (``sample_direction``) returns I_e / r^2
at the receiver's wavelengths.

Python API beyond Mitsuba's: ``flux(wavelengths=None)`` (numpy float64:
W per channel; spectral variants W nm^-1 at ``wavelengths`` in nm, default
550), ``intensity_local(dirs)`` (scale x I_v / K_m in W sr^-1 for local unit
directions, numpy (n, 3) -> (n,)), ``spectral_factor(wavelengths)``
(spectral variants: s(lambda) / integral s V dlambda in nm^-1, so that
I_e = intensity_local x spectral_factor), ``photometry`` (the :class:`steradian.luminaires.files.Photometry`
read) and ``conversion_note`` (the one-line statement of the units).

XML example
-----------
.. code-block:: xml

    <emitter type="photometric">
        <string name="filename" value="downlight.ies"/>
        <transform name="to_world">
            <lookat origin="0, 0, 2.5" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
    </emitter>

References (docs/references.md)
-------------------------------
- [CIE121] CIE 121-1996, The Photometry and Goniophotometry of Luminaires
  (type C planes, C and gamma angles).
- [CIES010] CIE S 010/E:2004, Photometry - The CIE System of Physical
  Photometry (K_m = 683 lm/W; luminous quantities K_m integral V X_e,lambda dlambda).
- [CIE15] CIE 15:2004, Colorimetry, 3rd ed. (standard illuminant D65;
  the photometric integral).
- [CIE1924] The CIE 1924 photopic luminous efficiency function V(lambda).
- [LM63] ANSI/IES LM-63-19 and LM-63-02 (type B: photometric zero and
  horizontal, horizontal angles clockwise, planes about a horizontal axis).
- [Radiance-ies2rad] Radiance ``ies2rad`` and ``source.cal`` (``srcB_horiz``,
  ``srcB_vert``).
- [Cycles-IES] Blender Cycles ``util/ies.cpp`` (``process_type_b``) and
  ``kernel/svm/ies.h``.
"""

from __future__ import annotations

import math

import numpy as np

from steradian.luminaires.files import Photometry, read_photometry
from steradian.photometry import K_M, luminous_from_spectrum, wavelength_grid

from ._props import FLOAT32_MAX, Spec, check_rigid, float_table, fmt_g, gather_table, is_finite32, param, spectrum_at

__all__ = ["PLUGIN_NAME", "PLUGIN_KIND", "SPEC", "CONVERSION_NOTE", "DEFAULT_SPECTRUM", "SPECTRUM_UNUSED_NOTE",
           "isotropic_photometry", "radiant_table", "cell_flux", "spectral_note", "make_plugin"]

PLUGIN_NAME = "photometric"
PLUGIN_KIND = "emitter"

#: The parameters, declared once (plugins/_props.py).
SPEC = Spec(PLUGIN_NAME, (
    param("filename", "string"),
    param("scale", "float", lo=0.0, lo_open=True, default=1.0, allowed="finite and > 0"),
    param("flux", "float", lo=0.0, lo_open=True, allowed="finite and > 0 (W)"),
    param("spectrum", "spectrum", lo=0.0, allowed="finite in float32 and >= 0"),
    param("to_world", "transform", "exposed"),
    param("sampling_weight", "float", "exposed", lo=0.0, default=1.0, allowed="finite in float32 and >= 0"),
), show=fmt_g)

#: The units statement carried by the emitter (``conversion_note``).
CONVERSION_NOTE = ("photometric: candela -> W sr^-1 through K_m = 683 lm/W (CIE S 010), "
                   "equal RGB channels; a luminaire file carries no spectrum")

#: Added to the units statement in RGB and mono variants when the scene gives a ``spectrum``.
SPECTRUM_UNUSED_NOTE = ("; the spectrum property is not used in RGB and mono variants (grey); "
                        "a spectral variant (llvm_ad_spectral, scalar_spectral) uses it")

#: The relative spectrum of spectral variants when the scene gives none.
DEFAULT_SPECTRUM = ("CIE standard illuminant D65 (Mitsuba's d65 table; the default: the spectrum Mitsuba "
                    "gives white rgb emitters)")


def spectral_note(spectrum: str, integral_sv: float) -> str:
    """The units statement of spectral variants: I_e(lambda) = I_v s(lambda) / (K_m integral s V dlambda)."""
    return (f"photometric: candela -> W sr^-1 nm^-1 as I_e(lambda) = I_v s(lambda) / (K_m integral "
            f"s(lambda) V(lambda) dlambda), K_m = 683 lm/W (CIE S 010), V = CIE 1924 V(lambda) at 1 nm over "
            f"360-830 nm (CIE 015); s = {spectrum}; integral s V dlambda = {integral_sv:.6g} nm x s; "
            f"683 x integral V I_e dlambda reads back the file's candela")


def isotropic_photometry() -> Photometry:
    """683 cd in every direction (1 W sr^-1): the luminaire without a file."""
    return Photometry("(none)", "isotropic", np.array([0.0, 360.0]), np.array([0.0, 180.0]),
                      np.full((2, 2), K_M), None, "vertical axis")


def radiant_table(ph: Photometry, scale: float):
    """(C in rad ascending, mu = cos(gamma) ascending, I in W sr^-1 of shape (nC, nmu)), float64."""
    c = np.radians(ph.c_angles)
    mu = np.cos(np.radians(ph.gamma_angles))[::-1]
    mu[-1] = min(mu[-1], 1.0)
    intensity = ph.candela[:, ::-1] * (scale / K_M)
    return c, mu, intensity


def cell_flux(c, mu, intensity) -> np.ndarray:
    """Flux of each (C, mu) cell in W (shape (nC-1, nmu-1)): area x mean of the corners (exact, bilinear)."""
    corners = intensity[:-1, :-1] + intensity[1:, :-1] + intensity[:-1, 1:] + intensity[1:, 1:]
    return np.diff(c)[:, None] * np.diff(mu)[None, :] * corners / 4.0


def make_plugin():
    import drjit as dr
    import mitsuba as mi

    jit = dr.is_jit_v(mi.Float)

    class Photometric(mi.Emitter):
        """Point luminaire from an IES or EULUMDAT file; see the module docstring."""

        _plugin = PLUGIN_NAME

        def __init__(self, props):
            SPEC.number(props, "sampling_weight")  # before Mitsuba's Emitter stores it as float32
            mi.Emitter.__init__(self, props)
            self.m_flags = mi.EmitterFlags.DeltaPosition
            self.m_to_world = self.world_transform()
            check_rigid(self.m_to_world, self._plugin)
            self.m_photometry = self._read_file(props)
            self.m_type_b = self.m_photometry.photometric_type == "B"
            self.nonphysical = None
            self._build_table(props)
            self._read_spectrum(props)
            self._update()

        # -- parameters ---------------------------------------------------------------------

        def _read_file(self, props):
            if "filename" not in props:
                return isotropic_photometry()
            name = str(props.get("filename"))
            path = mi.file_resolver().resolve(name)
            try:
                return read_photometry(str(path))
            except Exception as e:  # LuminaireFileError: one line naming the file and the line
                raise ValueError(f"{self._plugin}: filename: {e}") from None

        def _build_table(self, props):
            scale = SPEC.number(props, "scale")
            c, mu, table = radiant_table(self.m_photometry, scale)
            cells = cell_flux(c, mu, table)
            total = float(cells.sum())
            if not total > 0:
                raise ValueError(f"{self._plugin}: {self.m_photometry.source}: the table emits no light "
                                 "(total flux 0); nothing to sample")
            if "flux" in props:
                if "scale" in props:
                    raise ValueError(f"{self._plugin}: give scale or flux, not both")
                target = SPEC.number(props, "flux")
                table, cells, total = table * (target / total), cells * (target / total), target
            if not (is_finite32(float(table.max())) and is_finite32(total)):
                factor = "flux" if "flux" in props else "scale"
                raise ValueError(f"{self._plugin}: {factor} x the candela of {self.m_photometry.source} gives "
                                 f"{float(table.max()):.3g} W sr^-1 and a flux of {total:.3g} W; allowed: both "
                                 f"finite in float32 (<= {FLOAT32_MAX:.4g}), so {factor} at most "
                                 f"{self._largest(props, factor, table, total):.3g}")
            self.m_c_np, self.m_mu_np, self.m_table_np, self.m_flux_f64 = c, mu, table, total
            self.m_n_c, self.m_n_mu = len(c), len(mu)
            self.m_c, self.m_mu, self.m_table = float_table(c), float_table(mu), float_table(table)
            self.m_cells = mi.DiscreteDistribution(float_table(cells))

        def _largest(self, props, factor, table, total):
            """The largest scale (or flux) whose table and flux stay finite in float32."""
            value = SPEC.number(props, factor)
            return value * FLOAT32_MAX / max(float(table.max()), total)

        def _read_spectrum(self, props):
            """The relative spectrum s(lambda) (spectral variants; default CIE D65) and its normalisation."""
            given = "spectrum" in props
            SPEC.constant(props, "spectrum")  # a constant: finite in float32 and >= 0 in every variant
            self.m_spectrum_given = given
            if given:
                tex = props.get_emissive_texture("spectrum", 1.0)
                if tex.is_spatially_varying():
                    raise ValueError(f"{self._plugin}: spectrum must not be spatially varying "
                                     "(a spectrum such as blackbody, d65, regular or irregular, not a bitmap)")
            if not mi.is_spectral:  # RGB and mono variants: grey, as without a spectrum
                self.m_spectrum = None
                self.conversion_note = CONVERSION_NOTE + (SPECTRUM_UNUSED_NOTE if given else "")
                return
            self.m_spectrum = tex if given else mi.load_dict({"type": "d65"})
            self._normalise_spectrum()

        def _normalise_spectrum(self):
            """g = K_m / (K_m integral s V dlambda) in nm^-1 (per unit of s), from s on the 1 nm grid."""
            values = self._spectrum_values(wavelength_grid())
            if not (np.all(np.isfinite(values)) and np.all(values >= 0)):
                raise ValueError(f"{self._plugin}: spectrum has a negative or non-finite value on 360..830 nm; "
                                 "allowed: finite and >= 0")
            luminous = float(luminous_from_spectrum(values))  # K_m integral s V dlambda (CIE S 010, CIE 015)
            if not (luminous > 0 and math.isfinite(luminous)):
                raise ValueError(f"{self._plugin}: spectrum has no luminous content (K_m integral of s(lambda) "
                                 "V(lambda) over 360..830 nm is 0); allowed: a spectrum that is visible")
            self.m_spectral_scale_f64 = K_M / luminous
            self.conversion_note = spectral_note(self._describe_spectrum(), luminous / K_M)

        def _describe_spectrum(self):
            if not self.m_spectrum_given:
                return DEFAULT_SPECTRUM
            text = " ".join(str(self.m_spectrum).split())
            return text if len(text) <= 120 else text[:117] + "..."

        def _spectrum_values(self, wavelengths):
            """s(lambda) of the texture at ``wavelengths`` (nm), numpy float64 (spectral variants)."""
            return spectrum_at(self.m_spectrum, wavelengths)

        def _update(self):
            self.m_to_local = self.m_to_world.inverse()
            self.m_origin = self.m_to_world @ mi.Point3f(0, 0, 0)
            self.m_axis = dr.normalize(self.m_to_world @ mi.Vector3f(0, 0, 1))
            self.m_flux = mi.Float(self.m_flux_f64)
            self.m_spectral_scale = mi.Float(self.m_spectral_scale_f64 if mi.is_spectral else 1.0)
            if jit:
                dr.make_opaque(self.m_origin, self.m_axis, self.m_to_local, self.m_to_world, self.m_flux,
                               self.m_spectral_scale)

        def traverse(self, cb):
            mi.Emitter.traverse(self, cb)
            cb.put("to_world", self.m_to_world, mi.ParamFlags.NonDifferentiable)
            if self.m_spectrum is not None and self.m_spectrum_given:  # the scene's own spectral data
                cb.put("spectrum", self.m_spectrum, mi.ParamFlags.NonDifferentiable)

        def parameters_changed(self, keys=[]):
            check_rigid(self.m_to_world, self._plugin)
            if self.m_spectrum is not None:
                self._normalise_spectrum()
            self._update()
            mi.Emitter.parameters_changed(self, keys)

        # -- the model ----------------------------------------------------------------------

        def _cell(self, nodes, n, x):
            """(index k of the cell [x_k, x_k+1] holding x, fraction in it), nodes ascending."""
            k = dr.binary_search(0, n - 1, lambda i: gather_table(nodes, i) <= x)
            k = dr.clip(mi.UInt32(k), 1, n - 1) - 1
            x0, x1 = gather_table(nodes, k), gather_table(nodes, k + 1)
            return k, dr.clip((x - x0) / (x1 - x0), 0.0, 1.0)

        def _corners(self, i, j):
            n = self.m_n_mu
            base = i * n + j
            g = lambda k: gather_table(self.m_table, k)  # noqa: E731
            return g(base), g(base + n), g(base + 1), g(base + n + 1)

        def _to_table(self, d):
            """A local direction in the table's polar frame (type C: itself; type B: the web's pole
            -y as the polar axis, V + 90 as the azimuth, :func:`_type_b_web`)."""
            return mi.Vector3f(-d.x, d.z, -d.y) if self.m_type_b else d

        def _from_table(self, t):
            """Inverse of :meth:`_to_table` (an orthogonal map: solid angle is kept)."""
            return mi.Vector3f(-t.x, -t.z, t.y) if self.m_type_b else t

        def _intensity(self, local_d):
            """Bilinear I(C, cos gamma) in W sr^-1 for a unit local direction; 0 outside the table's range."""
            t = self._to_table(local_d)
            c = dr.atan2(t.y, t.x)
            c = dr.select(c < 0, c + 2 * math.pi, c)
            mu = dr.clip(t.z, -1.0, 1.0)
            i, u = self._cell(self.m_c, self.m_n_c, c)
            j, v = self._cell(self.m_mu, self.m_n_mu, mu)
            f00, f10, f01, f11 = self._corners(i, j)
            val = dr.lerp(dr.lerp(f00, f10, u), dr.lerp(f01, f11, u), v)
            inside = (mu >= gather_table(self.m_mu, 0)) & (mu <= gather_table(self.m_mu, self.m_n_mu - 1))
            if self.m_type_b:  # the web's azimuth covers V = -90..90 only: no light behind
                inside &= c <= gather_table(self.m_c, self.m_n_c - 1)
            return dr.select(inside, dr.maximum(val, 0.0), 0.0)

        def _spectral_factor(self, wavelengths, active):
            """s(lambda) K_m / (K_m integral s V dlambda) in nm^-1 at the lanes' wavelengths; 1 in RGB/mono."""
            if self.m_spectrum is None:
                return mi.Spectrum(1.0)
            si = dr.zeros(mi.SurfaceInteraction3f)
            if dr.width(wavelengths) == 0:  # a receiver built without wavelengths: 555 nm, V's peak
                wavelengths = mi.UnpolarizedSpectrum(555.0)
            si.wavelengths = wavelengths
            return self.m_spectrum.eval(si, active) * self.m_spectral_scale

        def _sample_spectrum(self, wavelength_sample, active):
            """(wavelengths, s(lambda)/pdf(lambda) x the normalisation): importance-sampled as spot.cpp does."""
            si = dr.zeros(mi.SurfaceInteraction3f) if jit else mi.SurfaceInteraction3f()
            if self.m_spectrum is None:
                return si.wavelengths, mi.Spectrum(1.0)
            wavelengths, weight = self.m_spectrum.sample_spectrum(si, mi.sample_shifted(mi.Float(wavelength_sample)),
                                                                 active)
            return wavelengths, weight * self.m_spectral_scale

        def _radiant(self, it, d_to_light, dist, active):
            local = dr.normalize(self.m_to_local @ mi.Vector3f(-d_to_light))
            val = self._intensity(local) / (dist * dist)
            return dr.select(active, mi.Spectrum(val) * self._spectral_factor(it.wavelengths, active), 0.0)

        def _sample_local(self, u_cell, u_dir):
            idx, _ = self.m_cells.sample_pmf(u_cell)
            cols = self.m_n_mu - 1
            i, j = idx // cols, idx % cols
            f00, f10, f01, f11 = self._corners(i, j)
            p, _ = mi.warp.square_to_bilinear(f00, f10, f01, f11, u_dir)
            c0, c1 = gather_table(self.m_c, i), gather_table(self.m_c, i + 1)
            m0, m1 = gather_table(self.m_mu, j), gather_table(self.m_mu, j + 1)
            c = dr.lerp(c0, c1, p.x)
            mu = dr.clip(dr.lerp(m0, m1, p.y), -1.0, 1.0)
            s = dr.safe_sqrt(1.0 - mu * mu)
            sc, cc = dr.sincos(c)
            return self._from_table(mi.Vector3f(s * cc, s * sc, mu))

        # -- Mitsuba's emitter interface ----------------------------------------------------

        def sample_direction(self, it, sample, active=True):
            ds = mi.DirectionSample3f()
            p = mi.Point3f(self.m_origin)
            d = mi.Vector3f(p - it.p)
            dist = dr.norm(d)
            d = d * dr.rcp(dist)
            ds.p, ds.n, ds.uv, ds.time = p, mi.Normal3f(0.0), mi.Point2f(0.0), it.time
            ds.pdf, ds.delta = mi.Float(1.0), mi.Bool(True)
            ds.emitter = mi.EmitterPtr(self) if jit else self
            ds.d, ds.dist = d, dist
            return ds, self._radiant(it, d, dist, active)

        def pdf_direction(self, it, ds, active=True):
            return mi.Float(0.0)

        def eval_direction(self, it, ds, active=True):
            return self._radiant(it, ds.d, ds.dist, active)

        def eval(self, si, active=True):
            return mi.Spectrum(0.0)

        def sample_wavelengths(self, si, sample, active=True):
            return self._sample_spectrum(sample, active)

        def sample_position(self, time, sample, active=True):
            ps = mi.PositionSample3f()
            ps.p, ps.n, ps.uv = mi.Point3f(self.m_origin), mi.Normal3f(self.m_axis), mi.Point2f(0.5)
            ps.time, ps.pdf, ps.delta = mi.Float(time), mi.Float(1.0), mi.Bool(True)
            return ps, mi.Float(1.0)

        def sample_ray(self, time, wavelength_sample, spatial_sample, direction_sample, active=True):
            spatial_sample, direction_sample = mi.Point2f(spatial_sample), mi.Point2f(direction_sample)
            local = self._sample_local(spatial_sample.x, direction_sample)
            d = dr.normalize(self.m_to_world @ local)
            wavelengths, spec_weight = self._sample_spectrum(wavelength_sample, active)
            ray = mi.Ray3f(mi.Point3f(self.m_origin), d, mi.Float(time), wavelengths)
            # density I(d)/Phi per steradian: I/pdf = Phi for every ray; spectral variants: times
            # s(lambda)/pdf(lambda) x K_m / (K_m integral s V dlambda), so E[weight] = Phi_e(lambda)
            return ray, dr.select(active, spec_weight * self.m_flux, 0.0)

        def bbox(self):
            t = np.asarray(self.m_origin, dtype=np.float64).ravel()
            # scalar variants have no Scalar* aliases: their own types are the scalar ones
            point = getattr(mi, "ScalarPoint3f", mi.Point3f)
            box = getattr(mi, "ScalarBoundingBox3f", mi.BoundingBox3f)
            p = point(*(float(v) for v in t[:3]))
            return box(p, p)

        # -- Python API ---------------------------------------------------------------------

        def flux(self, wavelengths=None):
            """Total flux, exact for the interpolated table (float64). RGB/mono variants: W per
            channel. Spectral variants: W nm^-1 at ``wavelengths`` (nm; default 550),
            Phi x s(lambda) / integral s V dlambda."""
            if self.m_spectrum is None:
                return np.full(3 if mi.is_rgb else 1, self.m_flux_f64)
            return self.m_flux_f64 * self.spectral_factor(550.0 if wavelengths is None else wavelengths)

        def spectral_factor(self, wavelengths):
            """s(lambda) / integral s V dlambda in nm^-1 at ``wavelengths`` (nm), numpy float64; the
            spectral radiant intensity is intensity_local x this (spectral variants only)."""
            if self.m_spectrum is None:
                raise ValueError(f"{self._plugin}: spectral_factor needs a spectral variant")
            return self._spectrum_values(wavelengths) * self.m_spectral_scale_f64

        def intensity_local(self, dirs):
            """I in W sr^-1 of the interpolant for local unit directions (numpy (n, 3)): scale x I_v / K_m
            (spectral variants: times :meth:`spectral_factor` for W sr^-1 nm^-1)."""
            dirs = np.asarray(dirs, dtype=np.float32).reshape(-1, 3)
            d = mi.Vector3f(dirs[:, 0], dirs[:, 1], dirs[:, 2])
            return np.asarray(self._intensity(d), dtype=np.float64).ravel()

        def sample_local(self, u_cell, u_dir):
            """Sampled local directions (numpy (n, 3)) from numpy uniforms: (n,) and (n, 2)."""
            u_dir = np.asarray(u_dir, dtype=np.float32)
            d = self._sample_local(mi.Float(np.asarray(u_cell, dtype=np.float32)),
                                   mi.Point2f(u_dir[:, 0], u_dir[:, 1]))
            return np.stack([np.asarray(d.x), np.asarray(d.y), np.asarray(d.z)], axis=1)

        def to_string(self):
            ph = self.m_photometry
            return (f"{type(self).__name__}[\n  filename = {ph.source} ({ph.format}, symmetry: {ph.symmetry}),\n"
                    f"  flux = {self.m_flux_f64:.6g} W,\n  units = {self.conversion_note},\n"
                    f"  to_world = {self.m_to_world}\n]")

    return Photometric

"""Reading and range-checking plugin properties: the one home for every plugin.

A plugin's constructor receives a ``mi.Properties``; this module turns its
entries into checked Python values or textures, raising ``ValueError`` with
one line that names the plugin, the parameter and the allowed values (Mitsuba
wraps it into the "failed to instantiate" error, and ``steradian`` commands
print that line).

- :func:`constant_values`: the number(s) of a float, integer or colour
  property (None for a texture or an absent one);
- :func:`check_constant`, :func:`check_texture`, :func:`texture_range`,
  :func:`texture_out_of_range`: range checks of constants and of the values a
  texture stores;
- :func:`choice`, :func:`boolean`, :func:`integer`, :func:`number`: typed
  scalar parameters;
- :func:`check_float32`, :data:`FLOAT32_MAX`: every numeric parameter ends up
  in float32 (Dr.Jit's ``Float`` in the variants steradian uses), so a value
  that is finite in float64 but not in float32 is refused as not finite;
- :func:`check_attenuation`, :func:`check_attenuation_peak`, :func:`intensity_texture`, :func:`check_rigid`:
  the emitters' decay coefficients (and the peak I / a they allow), radiant intensity and placement;
- :func:`traversable_float`, :func:`kernel_value`: one-number parameters
  that ``mi.traverse`` can update in scalar and JIT variants alike (read back
  in Python with :func:`steradian.estimators.dr_scalar`);
- :func:`channel_mean`, :func:`first`, :func:`opaque_float`: small
  conversions shared by the plugins' constructors.

- :class:`Param`, :class:`Spec`, :func:`param`: a plugin's parameters declared once (name, kind,
  range, default, flags); the range checks and their one-line messages come from the spec, and
  ``tests/test_plugin_docs.py`` checks the docstring's parameter table against it.

Formats of the numbers in messages: :func:`fmt_g` (``%g``) and
:func:`fmt_repr` (Python's repr), as the plugins have always printed them.

References (docs/references.md):

- [IEEE754] IEEE 754-2008, IEEE Standard for Floating-Point Arithmetic
  (binary32, rounding to nearest).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

__all__ = [
    "SPEC_FLAGS", "Param", "param", "Spec",
    "FLOAT32_MAX", "is_finite32", "check_float32", "constant_values", "all_inside", "check_constant",
    "texture_range", "texture_out_of_range", "check_texture", "choice", "boolean", "integer", "number",
    "PHYSICAL_ATTENUATION", "check_attenuation", "check_attenuation_peak", "intensity_texture", "check_rigid",
    "channel_mean", "first", "float_table", "gather_table", "opaque_float", "traversable_float", "kernel_value", "fmt_g", "fmt_repr",
    "spectrum_at",
]

#: Largest finite IEEE-754 binary32 value, (2 - 2^-23) 2^127.
FLOAT32_MAX = 3.4028234663852886e38
#: float32's smallest normal number, 2^-126 (IEEE 754-2008 [IEEE754], table 3.2).
FLOAT32_MIN_NORMAL = 1.1754943508222875e-38


def is_finite32(v: float) -> bool:
    """True where ``v`` is a finite number that stays finite when rounded to float32.

    Values up to half an ulp above :data:`FLOAT32_MAX` round to it; anything
    larger rounds to infinity, so that is the bound tested (IEEE 754-2008
    [IEEE754], sec. 4.3.1, round to nearest).
    """
    return math.isfinite(v) and abs(v) < FLOAT32_MAX * (1.0 + 2.0 ** -25)


def check_float32(plugin: str, name: str, v: float) -> float:
    """``v`` if it is finite in float32, else a ValueError naming the limit."""
    if not is_finite32(v):
        raise ValueError(f"{plugin}: {name} = {v:g} is out of range; allowed: a finite float32 number "
                         f"(|{name}| <= {FLOAT32_MAX:.7g})")
    return v


def fmt_g(vals) -> str:
    """``0.5`` or ``(0.1, 0.2, 0.3)`` with ``%g``."""
    return f"{vals[0]:g}" if len(vals) == 1 else "(" + ", ".join(f"{v:g}" for v in vals) + ")"


def fmt_repr(vals):
    """The value itself for one number, a tuple for several (printed with repr)."""
    return vals[0] if len(vals) == 1 else tuple(vals)


# --- constants and textures ------------------------------------------------------------

def constant_values(props, name) -> list[float] | None:
    """The value(s) of a float, integer or colour property as floats; None when
    ``name`` is absent or given as a texture (or any other type)."""
    import mitsuba as mi

    if name not in props:
        return None
    t = props.type(name)
    if t in (mi.Properties.Type.Float, mi.Properties.Type.Integer):
        return [float(props.get(name))]
    if t == mi.Properties.Type.Color:
        c = props.get(name)
        return [float(c[i]) for i in range(3)]
    return None


def all_inside(vals, lo: float, hi: float) -> bool:
    """Every value finite in float32 and in ``[lo, hi]``."""
    return all(is_finite32(v) and lo <= v <= hi for v in vals)


def check_constant(props, name, lo: float, hi: float, message) -> list[float] | None:
    """:func:`constant_values` of ``name``, checked against ``[lo, hi]``.

    ``message(values)`` gives the error text (the plugin's own wording).
    """
    vals = constant_values(props, name)
    if vals is not None and not all_inside(vals, lo, hi):
        raise ValueError(message(vals))
    return vals


def spectrum_at(tex, wavelengths):
    """A spectral texture's value at ``wavelengths`` (nm), a float64 numpy array (spectral variants;
    a spatially uniform texture: the interaction carries wavelengths only). JIT variants: one lane
    per wavelength, one kernel."""
    import drjit as dr
    import mitsuba as mi
    import numpy as np

    wl = np.atleast_1d(np.asarray(wavelengths, dtype=np.float64))
    if dr.is_jit_v(mi.Float):
        si = dr.zeros(mi.SurfaceInteraction3f, len(wl))
        si.wavelengths = mi.UnpolarizedSpectrum(mi.Float(wl.astype(np.float32)))
        return np.asarray(tex.eval(si)[0], dtype=np.float64).ravel()
    out = []
    for w in wl:
        si = mi.SurfaceInteraction3f()
        si.wavelengths = mi.UnpolarizedSpectrum(float(w))
        out.append(float(tex.eval(si)[0]))
    return np.array(out)


def texture_range(tex):
    """``(min, max)`` of the values a texture stores; either is None where that
    cannot be known.

    ``Texture::max()`` is not implemented by every texture (not by ``bitmap`` in
    Mitsuba 3.9: it raises), so the texture's own parameters are read through
    ``mi.traverse`` instead: a bitmap's ``data``, a checkerboard's colours. In
    spectral variants those hold spectral upsampling coefficients, not
    reflectances, so only ``max()`` is tried there and the minimum is unknown.
    """
    import mitsuba as mi
    import numpy as np

    hi = lo = None
    try:
        hi = float(tex.max())
    except Exception:
        pass
    if mi.is_spectral:
        return None, hi
    try:
        values = [np.ravel(np.array(v, dtype=np.float64)) for k, v in mi.traverse(tex).items()
                  if k == "data" or k == "value" or k.endswith(".value") or k.endswith(".data")]
    except Exception:
        return None, hi
    values = [v for v in values if v.size]
    if not values:
        return None, hi
    v = np.concatenate(values)
    lo = float(np.min(v))  # NaN if any value is NaN
    if hi is None:
        hi = float(np.max(v))
    return lo, hi


def texture_out_of_range(tex, lo_ok: float, hi_ok: float):
    """The first stored value of ``tex`` outside ``[lo_ok, hi_ok]`` (NaN and
    infinities count as outside), or None if none is known to be."""
    lo, hi = texture_range(tex)
    if hi is not None and not (math.isfinite(hi) and hi <= hi_ok):
        return hi
    if lo is not None and not (math.isfinite(lo) and lo >= lo_ok):
        return lo
    return None


def check_texture(tex, lo: float, hi: float, message):
    """``tex`` if its stored values lie in ``[lo, hi]``; else ValueError(``message(bad value)``)."""
    bad = texture_out_of_range(tex, lo, hi)
    if bad is not None:
        raise ValueError(message(bad))
    return tex


# --- typed scalar parameters -----------------------------------------------------------

def choice(props, plugin: str, name: str, default: str, allowed, message=None, fold_case: bool = True) -> str:
    """One of ``allowed`` (strings). ``fold_case``: compare without case and
    surrounding blanks. ``message(raw)`` overrides the default error text."""
    if name not in props:
        return default
    raw = props.get(name)
    v = str(raw).strip().lower() if fold_case else str(raw)
    if v not in allowed:
        text = message(raw) if message else f"unknown {name} {raw!r}; allowed: {', '.join(allowed)}"
        raise ValueError(f"{plugin}: {text}")
    return v


def boolean(props, plugin: str, name: str, default: bool) -> bool:
    """A ``<boolean>`` property. A string (``<string value="false"/>``), a
    number or anything else is refused: Python's truth of ``"false"`` is True."""
    import mitsuba as mi

    if name not in props:
        return default
    value = props.get(name)
    if props.type(name) != mi.Properties.Type.Bool or not isinstance(value, bool):
        raise ValueError(f"{plugin}: {name} must be a boolean (true or false), got {value!r}")
    return value


def integer(props, plugin: str, name: str, default: int, lo: int, hi: int) -> int:
    """An integer in ``lo..hi`` (a float with an integral value is accepted, a boolean is not)."""
    value = props.get(name, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or int(value) != value or not lo <= int(value) <= hi:
        raise ValueError(f"{plugin}: parameter {name!r} = {value!r}: must be an integer in {lo}..{hi}")
    return int(value)


def number(props, plugin: str, name: str, default: float) -> float:
    """A float or integer property as a Python float (range checks are the caller's,
    which also runs them on values set through ``mi.traverse``)."""
    value = props.get(name, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{plugin}: {name} must be a number (<float>), got {value!r}")
    return float(value)


# --- small conversions -----------------------------------------------------------------

def channel_mean(s):
    """Mean over the channels of a Spectrum (1 in mono, 3 in RGB, 4 wavelengths), not over lanes.

    A Float is broadcast to the spectrum first (its mean is itself).
    """
    import mitsuba as mi

    s = mi.UnpolarizedSpectrum(s)
    total = s[0]
    for i in range(1, len(s)):
        total = total + s[i]
    return total * (1.0 / len(s))


def first(x) -> float:
    """The first channel of a colour/array, or the number itself, as a Python float."""
    import drjit as dr

    return float(x[0]) if dr.is_array_v(x) else float(x)


def traversable_float(v: float):
    """A one-number parameter that ``mi.traverse`` can expose and update in
    every variant: an opaque ``mi.Float`` in JIT variants (a new value reuses
    the compiled kernel), a ``mi.Vector1f`` in scalar ones, where ``mi.Float``
    is a Python float and ``SceneParameters.update`` refuses it with a
    nanobind TypeError. Read it in kernels with :func:`kernel_value`."""
    import drjit as dr
    import mitsuba as mi

    if dr.is_jit_v(mi.Float):
        return opaque_float(v)
    return mi.Vector1f(v)


def kernel_value(x):
    """The Float a :func:`traversable_float` stands for (its one entry in scalar variants)."""
    import drjit as dr
    import mitsuba as mi

    return x if dr.is_jit_v(mi.Float) or not dr.is_array_v(x) else x[0]


def opaque_float(v: float):
    """``mi.Float(v)``, made opaque in JIT variants so that a new value set
    through ``mi.traverse`` reuses the compiled kernel."""
    import drjit as dr
    import mitsuba as mi

    x = mi.Float(v)
    if dr.is_jit_v(mi.Float):
        dr.make_opaque(x)
    return x


# --- emitter properties (warnspot, attenuatedpoint) ----------------------------------

#: (a, b, c) of the decay 1/(a + b r + c r^2) that is the inverse-square law.
PHYSICAL_ATTENUATION = (0.0, 0.0, 1.0)


def check_attenuation(value, plugin: str) -> tuple[float, float, float]:
    """(a, b, c) of 1/(a + b r + c r^2) as floats; ValueError naming the range."""
    try:
        a, b, c = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{plugin}: attenuation = {value!r} must be three numbers a, b, c "
                         "of the decay 1/(a + b r + c r^2)") from None
    if not all(is_finite32(v) for v in (a, b, c)) or min(a, b, c) < 0:
        raise ValueError(f"{plugin}: attenuation = ({a:g}, {b:g}, {c:g}) is out of range; "
                         "each coefficient of 1/(a + b r + c r^2) must be >= 0")
    if a == b == c == 0:
        raise ValueError(f"{plugin}: attenuation = (0, 0, 0) is out of range; at least one of "
                         "a, b, c in 1/(a + b r + c r^2) must be > 0")
    tiny = [f"{k} = {v:g}" for k, v in zip("abc", (a, b, c)) if 0 < v < FLOAT32_MIN_NORMAL]
    if tiny:  # float32 keeps such a value with fewer digits, or flushes it to 0 (then 1 / 0 where all are)
        raise ValueError(f"{plugin}: attenuation {', '.join(tiny)} is out of range; each coefficient of "
                         f"1/(a + b r + c r^2) must be 0 or >= {FLOAT32_MIN_NORMAL:.4g} (float32's smallest "
                         "normal number)")
    return a, b, c


def check_attenuation_peak(att, intensity_max: float, plugin: str) -> None:
    """A constant term a > 0 caps the decay at 1/a (at r -> 0): the light's largest radiant intensity
    over a, ``intensity_max / a`` (W sr^-1 m^0 at the light), must stay a float32 number, or the
    renders and measurements near the light overflow; ValueError naming the allowed range."""
    a = float(att[0])
    if a > 0 and intensity_max > 0 and not is_finite32(intensity_max / a):
        raise ValueError(f"{plugin}: attenuation a = {a:g} is out of range for an intensity of up to "
                         f"{intensity_max:g} W sr^-1: the decay's peak I / a = {intensity_max / a:.3g} is beyond "
                         f"float32 ({FLOAT32_MAX:.4g}); allowed: a >= {intensity_max / FLOAT32_MAX:.3g}")


def intensity_texture(props, plugin: str):
    """``intensity`` as an emissive texture, rejecting negative or spatially varying values."""
    import mitsuba as mi

    if "intensity" in props:
        raw = props.get("intensity")
        values = None
        if isinstance(raw, (int, float)):
            values = [float(raw)]
        elif isinstance(raw, (mi.ScalarColor3d, mi.ScalarColor3f)):
            values = [float(v) for v in raw]
        elif hasattr(raw, "values") and hasattr(raw, "is_uniform"):  # Properties.Spectrum
            values = [float(v) for v in raw.values]
        if values is not None and (min(values) < 0 or not all(is_finite32(v) for v in values)):
            raise ValueError(f"{plugin}: intensity = {values} is out of range; radiant intensity "
                             "must be finite and >= 0 (W sr^-1; per nm in spectral variants)")
    tex = props.get_emissive_texture("intensity", 1.0)
    if tex.is_spatially_varying():
        raise ValueError(f"{plugin}: intensity must not be spatially varying (a spectrum, not a bitmap)")
    return tex


def check_rigid(transform, plugin: str) -> None:
    """to_world must be a rotation plus a translation: the emission lobe and its sampling assume it."""
    import numpy as np

    m = np.asarray(transform.matrix, dtype=np.float64).reshape(4, 4)
    if not np.all(np.isfinite(m)) or np.abs(m).max() > FLOAT32_MAX:
        raise ValueError(f"{plugin}: to_world must be finite (float32)")
    m = m[:3, :3]
    if not np.allclose(m.T @ m, np.eye(3), atol=1e-4):
        raise ValueError(f"{plugin}: to_world must be rigid (rotation and translation only); "
                         "a scale or shear would distort the emission lobe")


def float_table(values):
    """A flat float32 table the kernels gather from (:func:`gather_table`): a Dr.Jit array in JIT
    variants, a dynamic array (``drjit.scalar.ArrayXf``) in scalar ones, which
    ``mi.DiscreteDistribution`` also takes."""
    import drjit as dr
    import mitsuba as mi
    import numpy as np

    flat = np.asarray(values, dtype=np.float32).ravel()
    return mi.Float(flat) if dr.is_jit_v(mi.Float) else dr.scalar.ArrayXf(flat.tolist())


def gather_table(table, index):
    """``table[index]`` of a :func:`float_table`, per lane in JIT variants."""
    import drjit as dr
    import mitsuba as mi

    return dr.gather(mi.Float, table, mi.UInt32(index)) if dr.is_jit_v(mi.Float) else table[int(index)]


# --- the declarative parameter spec ----------------------------------------------------------

#: The flags a :class:`Param` may carry: the docstring table's three (plugins/__init__.py, FLAGS)
#: and ``nonphysical`` (a value of this parameter can make the plugin non-physical; labelled).
SPEC_FLAGS = ("exposed", "differentiable", "discontinuous", "nonphysical")


@dataclass(frozen=True)
class Param:
    """One parameter of a plugin, declared once.

    ``kind`` is the type cell of the docstring table (``float or texture``, ``boolean`` ...);
    numbers are allowed in ``[lo, hi]`` (``lo_open``: ``lo`` itself excluded) and finite in
    float32, and ``allowed`` says so in the words the messages print; ``default`` is the value
    used when the parameter is absent (None: no default, or one the plugin derives);
    ``choices`` the strings a ``string`` parameter takes; ``flags`` a subset of
    :data:`SPEC_FLAGS`; ``show`` prints the value(s) in a message (default: the spec's)."""

    name: str
    kind: str
    lo: float = -math.inf
    hi: float = math.inf
    default: object = None
    allowed: str = ""
    flags: frozenset = frozenset()
    choices: tuple = ()
    lo_open: bool = False
    show: Callable | None = None

    def __post_init__(self):
        unknown = set(self.flags) - set(SPEC_FLAGS)
        if unknown:
            raise ValueError(f"parameter {self.name!r}: unknown flags {sorted(unknown)}")

    def inside(self, v: float, hi: float | None = None) -> bool:
        """``v`` finite in float32 and in the allowed range (``hi`` overrides the declared bound)."""
        hi = self.hi if hi is None else hi
        above = v > self.lo if self.lo_open else v >= self.lo
        return is_finite32(v) and above and v <= hi


def param(name: str, kind: str, flags: str = "", **fields) -> Param:
    """A :class:`Param` with its flags written as one string (``"exposed differentiable"``)."""
    return Param(name, kind, flags=frozenset(flags.split()), **fields)


@dataclass(frozen=True)
class Spec:
    """The parameters of one plugin and the wording of its messages.

    ``out_of_range`` and ``texture_out_of_range`` are the one-line messages, formatted with
    ``plugin``, ``name``, ``value`` (the value(s) as ``show`` prints them) or ``bad`` (the first
    stored texture value outside the range) and ``allowed``; ``show`` prints values (default:
    :func:`fmt_repr`)."""

    plugin: str
    params: tuple
    out_of_range: str = "{plugin}: {name} = {value} is out of range; allowed: {allowed}"
    texture_out_of_range: str = "{plugin}: {name} texture reaches {bad:g}, out of range; allowed: {allowed}"
    show: Callable = field(default=fmt_repr)

    def __post_init__(self):
        names = [p.name for p in self.params]
        if len(set(names)) != len(names):
            raise ValueError(f"{self.plugin}: a parameter is declared twice: {names}")

    def __getitem__(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(f"{self.plugin} declares no parameter {name!r}")

    def names(self) -> list[str]:
        return [p.name for p in self.params]

    def table(self) -> dict[str, frozenset]:
        """name -> the flags the docstring table carries (``nonphysical`` is not one of them)."""
        return {p.name: frozenset(p.flags) - {"nonphysical"} for p in self.params}

    # -- messages -----------------------------------------------------------------------

    def error(self, text: str) -> ValueError:
        """A ValueError of one line that names the plugin."""
        return ValueError(f"{self.plugin}: {text}")

    def message(self, name: str, values, allowed: str | None = None) -> str:
        """The one-line message for ``values`` (a list) of ``name`` outside its range."""
        p = self[name]
        show = p.show or self.show
        return self.out_of_range.format(plugin=self.plugin, name=name, value=show(list(values)),
                                        allowed=p.allowed if allowed is None else allowed)

    def texture_message(self, name: str, bad: float, allowed: str | None = None) -> str:
        p = self[name]
        return self.texture_out_of_range.format(plugin=self.plugin, name=name, bad=bad,
                                                allowed=p.allowed if allowed is None else allowed)

    # -- checks -------------------------------------------------------------------------

    def check_values(self, name: str, values, hi: float | None = None, allowed: str | None = None) -> list:
        """``values`` (numbers) if each is inside the range of ``name``; else ValueError with its message."""
        values = list(values)
        if not all(self[name].inside(v, hi) for v in values):
            raise ValueError(self.message(name, values, allowed))
        return values

    def value(self, name: str, v: float) -> float:
        """One number checked against the range of ``name`` (also for values set through ``mi.traverse``)."""
        return self.check_values(name, [v])[0]

    def constant(self, props, name: str, hi: float | None = None, allowed: str | None = None):
        """:func:`constant_values` of ``name`` checked against its range (None: absent or a texture)."""
        vals = constant_values(props, name)
        if vals is not None:
            self.check_values(name, vals, hi, allowed)
        return vals

    def texture(self, tex, name: str, hi: float | None = None, allowed: str | None = None, slack: float = 0.0):
        """``tex`` if its stored values lie in the range of ``name`` (``slack`` added to the upper
        bound: a bitmap's stored 1 may read 1 + 1e-7); else ValueError with the texture message."""
        p = self[name]
        top = (p.hi if hi is None else hi) + slack
        bad = texture_out_of_range(tex, p.lo, top)
        if bad is not None:
            raise ValueError(self.texture_message(name, bad, allowed))
        return tex

    def number(self, props, name: str) -> float:
        """A float or integer property (its default when absent), checked against its range."""
        return self.value(name, number(props, self.plugin, name, self[name].default))

    def integer(self, props, name: str) -> int:
        p = self[name]
        return integer(props, self.plugin, name, p.default, int(p.lo), int(p.hi))

    def boolean(self, props, name: str) -> bool:
        return boolean(props, self.plugin, name, self[name].default)

    def choice(self, props, name: str, choices=None, message=None, fold_case: bool = True) -> str:
        p = self[name]
        return choice(props, self.plugin, name, p.default, tuple(choices or p.choices), message, fold_case)

"""The render pipeline: scene XML -> Mitsuba (with steradian's plugins) -> arrays.

Public API
----------
- :func:`load_scene`: load an XML scene with ``$name`` parameters, turning
  Mitsuba's errors into one-line :class:`SceneError` messages.
- :func:`render_passes`: render a sample budget in K independent passes and
  return the mean and the per-pixel standard error of the mean; with
  ``lanes`` (samples per spp, the film's pixels) each pass is split into
  launches of at most :data:`LAUNCH_SAMPLES` samples (:func:`chunk_spp`).
- :func:`check_film`: the film size, spp and their product checked before
  any work, against :data:`MAX_FILM_PIXELS`, :data:`MAX_SPP` and
  :data:`MAX_RENDER_SAMPLES`.
- :func:`provenance`: the header fields every output carries.
- :func:`parse_quantities`, :func:`render_layer_names`, :func:`render_layers`:
  ``steradian render --quantity`` (radiance, irradiance and flux layers from
  the same camera passes).

Why passes: Monte Carlo error is only honest when estimated from
independent estimates. K passes with different seeds give K i.i.d. images;
their mean is the render and s/sqrt(K) (s the sample standard deviation over
passes) its standard error, per pixel.

Why launches within a pass: a Mitsuba kernel launch cannot be interrupted
(Ctrl-C is seen when it returns) and holds at most 2^32 - 1 samples (its
wavefront). A pass of ``n`` spp over ``lanes`` pixels is rendered as launches
of ``c_j`` spp (sum c_j = n, lanes x c_j <= :data:`LAUNCH_SAMPLES`), each with
its own seed; the pass image is their spp-weighted mean sum c_j I_j / n. Each
I_j is the film's estimate from c_j independent samples per pixel, so the
mean is an estimate of the pass from n samples: with a box filter it is the
same estimator as one launch of n spp (every sample lands in its own pixel
with weight 1, and I_j is the plain mean of its samples); with a wider
filter each launch normalizes by its own filter weights, as each pass
already does. Ctrl-C between launches discards the unfinished pass: the
result keeps whole passes only.

Reproducibility: a seed reproduces a render bit for bit for one loaded
scene. Mitsuba 3.9 does not always list a scene's emitters in the same order
on another load of the same XML (measured: about 1 load in 10 swapped the two
area lights of a small scene, with ``parallel=False`` too), which hands the
random numbers to the lights differently. Each load is an unbiased estimate
and the standard errors stay valid; only bit-identity across processes is lost.
"""

from __future__ import annotations

import hashlib
import re
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import SceneError, SteradianError
from .outputs import interrupt_handled, raise_if_interrupted

__all__ = ["LAUNCH_SAMPLES", "LOADER_ARGUMENTS", "MAX_FILM_PIXELS", "MAX_LAUNCH_SAMPLES", "MAX_PASSES",
           "MAX_RENDER_SAMPLES", "MAX_SPP",
           "QUANTITIES", "ELIDED", "Accumulator", "PassResult", "SceneError", "check_film", "chunk_spp", "default_quantities", "file_sha256",
           "film_pixels", "foreign_text_elided", "caustic_warning", "integrator_name", "load_scene", "luminaire_header", "mitsuba_render_fn", "nonphysical_notes", "output_header",
           "parse_defines", "parse_quantities", "pass_seed", "provenance", "render_layer_names", "render_layers",
           "render_passes", "split_spp"]

_PARAM_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
#: Distinct per-pass seeds: a large odd stride (2^32 / golden ratio) keeps
#: the seeds of neighbouring user seeds apart.
_SEED_STRIDE = 0x9E3779B1

#: Samples per pixel are 32-bit in Mitsuba (``Sampler::sample_count``, the ``spp`` of ``mi.render``):
#: a larger --spp reached Mitsuba as a nanobind signature error.
MAX_SPP = 2**32 - 1
#: Samples in one Mitsuba launch (its wavefront): ``SamplingIntegrator::render`` splits a larger one into
#: passes, or refuses it ("sample_count should be a multiple of samples_per_wavefront") when the spp does
#: not divide evenly.
MAX_LAUNCH_SAMPLES = 2**32 - 1
#: Samples per launch when the caller gives the samples per spp (``lanes``): a launch runs to its end before
#: Ctrl-C is seen. Measured on a shared two-core machine: 2^21 samples of scenes/lights/point.xml (256 x 256
#: at 32 spp, path tracing) take 0.8-1.5 s, and a launch costs a few milliseconds besides.
LAUNCH_SAMPLES = 2**21
#: Pixels of a film (its crop window). Memory: Mitsuba's image block (R, G, B, alpha, weight in float32),
#: the developed tensor, steradian's float64 accumulators over launches and passes (mean, M2, weighted
#: mean) and the EXR's layers; measured: 3.2 GB peak for a 4096 x 4096 RGB render in 2 passes, about 200
#: bytes per pixel, so 2^25 pixels (8K UHD, 7680 x 4320, fits) need about 7 GB. And one sample per pixel
#: must fit a launch (2^25 < 2^32).
MAX_FILM_PIXELS = 2**25
#: Samples of one render (pixels x spp): bounded work for an untrusted scene, whose sampler may ask for
#: 4e9 spp. 2^44 = 1.8e13 samples is about two days at 10^8 samples per second.
MAX_RENDER_SAMPLES = 2**44
#: Passes of one run: each is at least one launch (milliseconds of its own) and one image accumulated, so
#: 2^20 passes are minutes of overhead alone; a standard error needs a few dozen (targeting: 32).
MAX_PASSES = 2**20


#: Keyword arguments of ``mi.load_file`` besides the scene's $-parameters.
LOADER_ARGUMENTS = ("optimize", "parallel", "update_scene")


def parse_defines(defines: list[str] | None) -> dict[str, str]:
    """``["name=value", ...]`` -> ``{name: value}``, as Mitsuba's ``-D``."""
    params: dict[str, str] = {}
    for d in defines or []:
        name, eq, value = d.partition("=")
        if not eq or not _PARAM_NAME.match(name):
            raise SceneError(f"-D {d!r}: expected name=value with a name of letters, digits and _")
        if name in LOADER_ARGUMENTS:  # mi.load_file's own keywords: a -D of that name would set them
            raise SceneError(f"-D {d!r}: {name} is an argument of Mitsuba's scene loader, not a scene parameter "
                             f"(reserved: {', '.join(LOADER_ARGUMENTS)}); rename the $-parameter in the scene")
        params[name] = value
    return params


def _one_line(message: str) -> str:
    """Mitsuba's message without its source-file tag, on one line.

    A Python plugin's constructor error reaches us wrapped in its traceback:
    keep Mitsuba's "At file (line, col)" prefix and the exception's own text.
    """
    msg = str(message).strip()
    head, tb, tail = msg.partition("Traceback (most recent call last):")
    if tb:
        last = [l for l in tail.strip().splitlines() if l.strip()][-1:] or [""]
        msg = head.strip() + " " + re.sub(r"^\w+(Error|Exception): ", "", last[0].strip())
    msg = re.sub(r"^\[[\w.]+:\d+\]\s*", "", msg)
    msg = re.sub(r"\s*\n\s*", " ", msg)
    return msg


_QUOTED = re.compile(r'"([^"\n]*)"')
#: What stands in a message for quoted text that came from a file the scene reads.
ELIDED = '"<text of the file, not shown>"'


def foreign_text_elided(message: str, checked) -> str:
    """Mitsuba's message with every double-quoted text that is not the scene's own replaced by
    :data:`ELIDED`. Mitsuba quotes what it failed to read (a spectrum file's whole line, a PLY
    header's token), and a scene may name a file outside its folder (``../secret/x.spd``, a link to
    /etc/passwd): what is read there must not come back in a message. The scene's own text is kept
    (its attribute values after ``$`` substitution, the ``-D`` values, the files it names, as named
    and as found), so that plugin types, parameter names and file names still show. ``checked``:
    the :class:`~steradian.scenecheck.CheckedScene`."""
    known = {str(checked.path), Path(checked.path).name, *checked.params.values()}
    for element in checked.elements:
        known.update(element.attrs.values())
    for f in checked.files:
        known.add(f.name)
        if f.path is not None:
            known.update((str(f.path), f.path.name, str(Path(f.path).resolve())))
    return _QUOTED.sub(lambda m: m.group(0) if m.group(1) in known else ELIDED, message)


def load_scene(path: str | Path, params: dict[str, str] | None = None, checked=None):
    """Load ``path`` with the current variant; raise :class:`SceneError` on failure.

    ``checked``: the :class:`~steradian.scenecheck.CheckedScene` of this path and these parameters, when
    the caller has checked the XML already (it is parsed once per command); else it is checked here."""
    import mitsuba as mi

    from .scenecheck import check_scene

    path = Path(path)
    if checked is None or Path(checked.path) != path or checked.params != dict(params or {}):
        checked = check_scene(path, params)  # before Mitsuba: a plugin type must never name a library file
    try:
        # optimize=False: Mitsuba would otherwise merge meshes that share a BSDF into one nameless
        # mesh, and a shape named by its id (--grid ID, flux onto a receiver) could not be found.
        scene = mi.load_file(str(path), optimize=False, **(params or {}))
    except Exception as e:  # Mitsuba raises RuntimeError/ValueError with file and line
        raise_if_interrupted()  # a Ctrl-C/SIGTERM inside a plugin's constructor comes back as a load error
        msg = foreign_text_elided(_one_line(str(e)), checked)
        if str(path) not in msg and path.name not in msg:
            msg = f"{path}: {msg}"
        raise SceneError(msg) from e
    raise_if_interrupted()  # one that the loader swallowed
    return scene


def file_sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def provenance(scene_path: str | Path | None = None) -> dict:
    """Header fields naming where an output came from."""
    import mitsuba as mi

    from .backend import versions

    meta = {"variant": mi.variant(), "versions": versions()}
    if scene_path is not None:
        meta["scene"] = str(scene_path)
        meta["scene_sha256"] = file_sha256(scene_path)
    return meta


def pass_seed(seed: int, index: int) -> int:
    return (seed + index * _SEED_STRIDE) % (1 << 32)


def split_spp(spp: int, passes: int, spp_name: str = "--spp {}", passes_name: str = "--passes {}") -> list[int]:
    """Split ``spp`` over ``passes`` as evenly as possible (each pass >= 1).

    ``spp_name``, ``passes_name``: how the messages name them, with ``{}``
    for the value: the option the user typed (``--reference-spp {}``) or
    where the number came from (``the sample_count {} of the sampler in
    scene.xml``).
    """
    if spp <= 0:
        raise SteradianError(f"{spp_name.format(spp)}: must be a positive integer")
    if spp > MAX_SPP:
        raise SteradianError(f"{spp_name.format(spp)}: must be at most {MAX_SPP} (Mitsuba's sample counts are 32-bit)")
    if passes <= 0:
        raise SteradianError(f"{passes_name.format(passes)}: must be a positive integer")
    if passes > MAX_PASSES:
        raise SteradianError(f"{passes_name.format(passes)}: must be at most {MAX_PASSES} (2^20; each pass costs a "
                             f"launch of its own, and 32 give a standard error)")
    if passes > spp:
        raise SteradianError(f"{passes_name.format(passes)}: must not exceed {spp_name.format(spp)} (each pass needs a "
                             f"sample)")
    base, extra = divmod(spp, passes)
    return [base + (i < extra) for i in range(passes)]


def chunk_spp(spp: int, lanes: int | None, limit: int | None = None) -> list[int]:
    """``spp`` split into launches of at most ``limit`` samples (default
    :data:`LAUNCH_SAMPLES`; ``lanes`` samples per spp), as evenly as possible;
    one launch when ``lanes`` is None or the whole fits. A launch has at least
    1 spp, so ``lanes`` > ``limit`` gives launches of 1 spp (``lanes`` samples
    each, at most :data:`MAX_FILM_PIXELS` after :func:`check_film`)."""
    limit = LAUNCH_SAMPLES if limit is None else limit
    if lanes is None or lanes * spp <= limit:
        return [spp]
    per = max(1, limit // lanes)
    count = -(-spp // per)
    base, extra = divmod(spp, count)
    return [base + (i < extra) for i in range(count)]


def film_pixels(sensor) -> tuple[int, int]:
    """Width and height of what ``sensor`` renders: its film's crop window (the whole film by default)."""
    w, h = sensor.film().crop_size()
    return int(w), int(h)


def check_film(sensor, spp: int, where: str, spp_source: str = "--spp") -> None:
    """Before any work: the film has at least one pixel per side and at most
    :data:`MAX_FILM_PIXELS`, and pixels x spp is at most
    :data:`MAX_RENDER_SAMPLES`. ``where`` names the scene (its file and -D
    parameters); ``spp_source`` where the spp came from. Raise
    :class:`SceneError`."""
    w, h = film_pixels(sensor)
    full = tuple(int(v) for v in sensor.film().size())
    what = "film" if (w, h) == full else "film's crop window"
    if w < 1 or h < 1:
        raise SceneError(f"{where}: the {what} is {w} x {h} pixels; width and height must be at least 1")
    if w * h > MAX_FILM_PIXELS:
        raise SceneError(f"{where}: the {what} is {w} x {h} = {w * h} pixels, more than the limit of "
                         f"{MAX_FILM_PIXELS} (2^25, 8K UHD fits): about 200 bytes per pixel of memory, and one "
                         f"sample per pixel must fit Mitsuba's 2^32-sample launch")
    if w * h * spp > MAX_RENDER_SAMPLES:
        raise SceneError(f"{where}: {w} x {h} pixels x {spp} spp ({spp_source}) = {w * h * spp:.3g} samples, more "
                         f"than the limit of 2^44 = {MAX_RENDER_SAMPLES:.3g} samples per render (about two days at "
                         f"10^8 samples per second)")


@dataclass
class PassResult:
    """Mean over passes and the standard error of that mean, per pixel."""

    mean: np.ndarray
    stderr: np.ndarray | None  # None with a single pass: no error estimate
    passes_done: int
    passes_planned: int
    spp_done: int
    seconds: float
    interrupted: bool = False
    extra: dict = field(default_factory=dict)
    discarded_spp: int = 0  # spp of the pass that Ctrl-C cut short: rendered, then thrown away


class Accumulator:
    """Running mean and variance over passes (Welford), weighted by spp.

    Passes of unequal spp (when spp is not a multiple of K) are weighted by
    their spp for the mean; the standard error uses the unweighted spread,
    which is exact for equal passes and a close estimate otherwise.
    """

    def __init__(self):
        self.n = 0
        self.mean = None
        self.m2 = None
        self.wsum = 0.0
        self.wmean = None

    def add(self, image: np.ndarray, weight: float = 1.0) -> None:
        x = np.asarray(image, dtype=np.float64)
        self.n += 1
        if self.mean is None:
            self.mean = x.copy()
            self.m2 = np.zeros_like(x)
            self.wmean = x.copy()
            self.wsum = weight
            return
        delta = x - self.mean
        self.mean += delta / self.n
        self.m2 += delta * (x - self.mean)
        self.wsum += weight
        self.wmean += (x - self.wmean) * (weight / self.wsum)

    def result(self) -> tuple[np.ndarray, np.ndarray | None]:
        if self.n < 2:
            return self.wmean.astype(np.float32), None
        var = self.m2 / (self.n - 1)
        return self.wmean.astype(np.float32), np.sqrt(var / self.n).astype(np.float32)


def render_passes(render_one, spp: int, passes: int = 1, seed: int = 0, progress: bool = True,
                  desc: str = "render", lanes: int | None = None, chunk=None, tails=None) -> PassResult:
    """Run ``render_one(seed, spp) -> np.ndarray`` K times and accumulate.

    ``lanes``: samples one spp takes (the film's pixels). With it a pass is
    rendered in launches of at most :data:`LAUNCH_SAMPLES` samples
    (:func:`chunk_spp`), and the progress bar advances per launch. Without
    it (a caller whose ``render_one`` is not a plain mean over samples) a
    pass is one call. Seeds: the first launch of pass i uses
    ``pass_seed(seed, i)`` (an unsplit pass is rendered as before); the
    further launches take ``pass_seed(seed, K), pass_seed(seed, K + 1), ...``
    in order, so that no two launches share a seed (the stride is odd: the
    seeds of fewer than 2^32 launches are distinct).

    ``chunk(spp, lanes) -> launch counts``: how a pass is split (default :func:`chunk_spp`; a
    sampler's, :func:`steradian.samplers.launch_counts`). ``tails``: also given every pass image
    (``tails.add(image)``; :class:`steradian.reliability.TailStatistics`).

    Ctrl-C after at least one finished pass returns the finished passes with
    ``interrupted=True`` (and ``discarded_spp``, the spp of the cut pass that
    was thrown away); before that it propagates.
    """
    budget = split_spp(spp, passes)
    acc = Accumulator()
    done_spp = 0
    interrupted = False
    t0 = time.perf_counter()
    bar = _progress_bar(spp, desc) if progress else _NoBar()
    state = {"launch": passes, "partial": 0}  # the next extra launch's seed index; spp of the pass under way
    try:
        for i, n in enumerate(budget):
            bar.set_postfix_str(f"pass {i + 1}/{passes}", refresh=False)
            image = _render_pass(render_one, seed, i, n, lanes, state, bar, chunk or chunk_spp)
            acc.add(image, n)
            if tails is not None:
                tails.add(image)
            done_spp += n
    except KeyboardInterrupt:
        if acc.n == 0:
            raise
        interrupted = True
        interrupt_handled()  # the passes done are the result, marked as interrupted
    finally:
        bar.close()
    mean, stderr = acc.result()
    return PassResult(mean, stderr, acc.n, passes, done_spp, time.perf_counter() - t0, interrupted,
                      discarded_spp=state["partial"] if interrupted else 0)


class _NoBar:
    """What :func:`render_passes` calls on its progress bar, doing nothing (no progress asked for: tqdm
    is not imported)."""

    def set_postfix_str(self, *_args, **_kwargs) -> None:
        pass

    def update(self, *_args) -> None:
        pass

    def close(self) -> None:
        pass


def _progress_bar(spp: int, desc: str):
    from tqdm import tqdm

    return tqdm(total=spp, desc=desc, unit="spp", leave=False,
                bar_format="{desc}: {n}/{total} spp{postfix} |{bar}| {elapsed} elapsed, {remaining} left")


def _render_pass(render_one, seed: int, index: int, spp: int, lanes: int | None, state: dict, bar, chunk):
    """Pass ``index`` of ``spp`` samples per pixel in launches (``chunk``): their spp-weighted mean."""
    parts = chunk(spp, lanes)
    state["partial"] = 0
    if len(parts) == 1:  # as before launches existed: the image itself, bit for bit
        image = render_one(pass_seed(seed, index), spp)
        bar.update(spp)
        return image
    total = None
    for j, n in enumerate(parts):
        if j == 0:
            s = pass_seed(seed, index)
        else:
            s = pass_seed(seed, state["launch"])
            state["launch"] += 1
        part = np.asarray(render_one(s, n), dtype=np.float64) * n
        total = part if total is None else total + part
        state["partial"] += n
        bar.update(n)
    return total / spp


def mitsuba_render_fn(scene, sensor=0, integrator=None):
    """A ``render_one(seed, spp)`` for :func:`render_passes` from a Mitsuba scene.

    The film is checked here (:func:`check_film`) and each call against
    Mitsuba's launch size (:data:`MAX_LAUNCH_SAMPLES`: a larger one fails in
    Mitsuba unless the spp divides evenly): one-line errors instead of
    Mitsuba's text. :func:`render_passes` with ``lanes`` keeps every call
    within it.
    """
    import drjit as dr
    import mitsuba as mi

    sensor_obj = scene.sensors()[sensor] if isinstance(sensor, int) else sensor
    check_film(sensor_obj, 1, "the scene")
    w, h = film_pixels(sensor_obj)

    def render_one(seed: int, spp: int) -> np.ndarray:
        if w * h * spp > MAX_LAUNCH_SAMPLES:
            raise SteradianError(f"{w} x {h} pixels x {spp} spp = {w * h * spp} samples in one pass, more than "
                                 f"Mitsuba's {MAX_LAUNCH_SAMPLES} samples per launch: use more passes")
        try:
            img = mi.render(scene, sensor=sensor, integrator=integrator, seed=seed, spp=spp)
            dr.eval(img)
        except (RuntimeError, ValueError, TypeError) as e:
            # AD variants wrap a plugin's error in "drjit.custom(...)"; the
            # user needs the innermost message.
            while e.__cause__ is not None:
                e = e.__cause__
            if isinstance(e, KeyboardInterrupt):  # Ctrl-C/SIGTERM inside a plugin call: an interrupt, not a failure
                raise e
            raise SteradianError(f"render failed: {_one_line(str(e))}") from e
        arr = np.array(img, dtype=np.float32)
        return arr if arr.ndim == 3 else arr[..., None]

    return render_one


def integrator_name(integrator) -> str:
    """Mitsuba's class name of an integrator (``PathIntegrator`` ...).

    A steradian (Python) plugin reports its own class name: Mitsuba's
    ``class_name()`` would name only the base class it derives from.
    """
    if type(integrator).__module__.startswith("steradian."):
        return type(integrator).__name__
    if hasattr(integrator, "class_name"):
        return integrator.class_name()
    return str(integrator).split("[")[0].strip() or type(integrator).__name__


def caustic_warning(scene, integrator=None) -> str | None:
    """:func:`steradian.selection.caustic_warning` for ``integrator`` (default: the scene's own)."""
    from .selection import caustic_warning as warning

    return warning(scene, integrator_name(integrator if integrator is not None else scene.integrator()))


def nonphysical_notes(scene) -> list[str]:
    """Labels of non-physical options used by the scene's plugins.

    A steradian plugin with a non-physical setting (a decay other than
    1/r^2, classic un-normalized Phong) sets ``self.nonphysical`` to a short
    description; outputs carry these in their header.
    """
    notes = []
    objects = [scene.integrator()] + list(scene.emitters())
    for shape in scene.shapes():
        objects.append(shape.bsdf())
    for obj in objects:
        note = getattr(obj, "nonphysical", None)
        if note and note not in notes:
            notes.append(str(note))
    return notes


def luminaire_header(scene) -> dict:
    """``{"luminaire_units": [...]}`` when the scene has luminaires that state their units (the 683 lm/W
    conversion of their files, :func:`steradian.photometry.luminaire_notes`), else empty."""
    from .photometry import luminaire_notes

    notes = luminaire_notes(scene)
    return {"luminaire_units": notes} if notes else {}


def output_header(scene, result: PassResult, seed: int, integrator=None) -> dict:
    """Header fields describing a multi-pass render (``integrator``: the one that rendered, when it is
    not the scene's own)."""
    meta = {
        "spp": result.spp_done,
        "passes": result.passes_done,
        "passes_planned": result.passes_planned,
        "seed": seed,
        "integrator": integrator_name(integrator if integrator is not None else scene.integrator()),
        "render_seconds": result.seconds,
        "interrupted": result.interrupted,
    }
    if result.interrupted:  # only then: the header of a finished render stays as it was
        meta["discarded_spp"] = result.discarded_spp
    notes = nonphysical_notes(scene)
    if notes:
        meta["nonphysical"] = notes
    return meta


# --- render --quantity: several layers from the same camera passes -------------------------

#: What steradian computes from a camera's passes: the layers of ``render --quantity`` and the quantities
#: ``plan --quantity`` plans for (:func:`steradian.planning.plan_scene`); the one list of them.
QUANTITIES = ("radiance", "irradiance", "flux")


def parse_quantities(text: str) -> list[str]:
    """``"radiance,irradiance"`` -> ["radiance", "irradiance"] (validated)."""
    from .errors import MeasureError

    qs = [q.strip() for q in str(text).split(",") if q.strip()]
    bad = [q for q in qs if q not in QUANTITIES]
    if not qs or bad:
        raise MeasureError(f"--quantity {text!r}: expected a comma-separated list of {', '.join(QUANTITIES)}")
    return list(dict.fromkeys(qs))


def default_quantities(scene) -> list[str]:
    """The layers a scene renders without ``--quantity``: what its integrator measures, i.e.
    irradiance (and flux with an orthographic sensor) for steradian's ``irradiance``, else radiance."""
    from .estimators import ortho_pixel_area

    if not _renders_irradiance(scene.integrator()):
        return ["radiance"]
    return ["irradiance"] + (["flux"] if ortho_pixel_area(scene.sensors()[0]) is not None else [])


def render_layer_names(quantities: list[str], photometric: bool = False) -> list[str]:
    """Layer names of ``quantities``: themselves, or their photometric twins
    (radiance -> luminance, irradiance -> illuminance, flux -> luminous_flux)."""
    from . import photometry

    return [photometry.PHOTOMETRIC[q] if photometric else q for q in quantities]


def _renders_irradiance(integrator) -> bool:
    """Whether an integrator's film is irradiance (steradian's ``irradiance``
    plugin says so with ``film_quantity``), not radiance."""
    return getattr(integrator, "film_quantity", "radiance") == "irradiance"


def _check_layers(scene, quantities: list[str]) -> None:
    """The scene can render ``quantities``: flux needs an orthographic sensor,
    irradiance and flux an emitter, radiance an integrator of radiance."""
    from .estimators import ortho_pixel_area
    from .errors import MeasureError
    from .selection import check_emitters, measurement_medium

    sensor = scene.sensors()[0]
    if "flux" in quantities and ortho_pixel_area(sensor) is None:
        raise MeasureError(f"--quantity flux needs an orthographic sensor (the scene's first sensor is "
                           f"{sensor.class_name()})")
    if ("irradiance" in quantities or "flux" in quantities):
        check_emitters(scene)
        # Media the irradiance layers cannot describe are refused here, in one line, before any pass.
        measurement_medium(scene, getattr(scene.integrator(), "interreflections", 0)
                           if _renders_irradiance(scene.integrator()) else 0)
    if "radiance" in quantities and _renders_irradiance(scene.integrator()):
        raise MeasureError("the scene's integrator is 'irradiance': it renders irradiance (W m^-2), not radiance; "
                           "use --quantity irradiance (or irradiance,flux)")


def _split_layers(stacked: np.ndarray, names: list[str], widths: list[int], suffix: str = "") -> dict:
    """Channels stacked in ``names`` order -> ``{name + suffix: array}``."""
    layers, start = {}, 0
    for name, w in zip(names, widths):
        layers[name + suffix] = stacked[..., start:start + w]
        start += w
    return layers


def render_layers(scene, quantities: list[str], spp: int, passes: int, seed: int, progress: bool = True,
                  desc: str = "render", photometric: bool = False, integrator=None, chunk=None, tails=None):
    """Render ``quantities`` from the scene's first sensor in the same passes;
    return ``(PassResult of the first layer, {layer: array})`` with
    ``<layer>_stderr`` layers when passes >= 2.

    radiance: the scene's integrator (W m^-2 sr^-1); irradiance: the
    ``irradiance`` integrator (W m^-2); flux: its ``flux`` AOV (W per pixel),
    which needs an orthographic sensor.

    ``integrator``: renders the radiance layer instead of the scene's own (the planned depth,
    :func:`steradian.model.path_integrator`). ``chunk``, ``tails``: as :func:`render_passes`.

    ``photometric``: the layers are named and valued as their photometric
    twins (:func:`render_layer_names`; cd m^-2, lx, lm per pixel), one channel
    ``Y`` from :func:`steradian.spectral.film_to_luminous`. The conversion is
    applied to every pass before the passes are accumulated, so
    ``<layer>_stderr`` is the spread of the converted passes: converting the
    RGB standard errors afterwards would ignore the covariance between
    channels (the standard error of w . C is sqrt(w^T Cov w) / sqrt(K), not
    w . stderr).
    """
    import mitsuba as mi

    from .spectral import color_channels, film_to_luminous

    quantities = parse_quantities(",".join(quantities))
    _check_layers(scene, quantities)
    if "radiance" in quantities and (message := caustic_warning(scene, integrator)):
        warnings.warn(message, stacklevel=2)
    k = len(color_channels())
    own = scene.integrator()
    radiance_fn = mitsuba_render_fn(scene, integrator=integrator) if "radiance" in quantities else None
    # The scene's own irradiance integrator keeps its parameters (interreflections ...).
    irradiance_fn = None
    if {"irradiance", "flux"} & set(quantities):
        integ = own if _renders_irradiance(own) else mi.load_dict({"type": "irradiance"})
        irradiance_fn = mitsuba_render_fn(scene, integrator=integ)
    widths: dict[str, int] = {}

    def one(s, n):
        parts = {}
        if radiance_fn is not None:
            parts["radiance"] = radiance_fn(s, n)
        if irradiance_fn is not None:
            arr = irradiance_fn(s, n)
            parts["irradiance"] = arr[..., :k]
            parts["flux"] = arr[..., arr.shape[-1] - k:]
        chosen = [parts[q] for q in quantities]
        if photometric:
            chosen = [film_to_luminous(a) for a in chosen]
        for q, a in zip(quantities, chosen):
            widths[q] = a.shape[-1]
        return np.concatenate(chosen, axis=-1)

    w, h = film_pixels(scene.sensors()[0])
    res = render_passes(one, spp, passes, seed, progress=progress, desc=desc, lanes=w * h, chunk=chunk, tails=tails)
    names = render_layer_names(quantities, photometric)
    w = [widths[q] for q in quantities]
    layers = _split_layers(res.mean, names, w)
    if res.stderr is not None:
        layers.update(_split_layers(res.stderr, names, w, "_stderr"))
    res.mean = layers[names[0]]
    res.stderr = layers.get(names[0] + "_stderr")
    res.extra["quantities"] = names
    return res, layers

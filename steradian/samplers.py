"""The per-pass sampler of a render (``steradian render --sampler-type``).

Each pass (and each launch within a pass, :func:`steradian.render.chunk_spp`) runs Mitsuba's
sampler with its own seed, so the passes are independent replicates of a randomized quasi-Monte
Carlo estimate: each is unbiased, and the sample standard deviation over them divided by sqrt(K)
is a valid standard error of their mean [Owen1997; LEcuyerLemieux2002]. Stratifying within a pass
lowers its variance; the replicates measure what is left.

What Mitsuba 3.9.1 runs for a sample count it is given (``Sampler.set_sample_count``; measured
for 1 to 256, the rule below reproduces every value):

- ``independent``: any count;
- ``stratified``: the next square, ceil(sqrt(n))^2 (17 -> 25);
- ``multijitter`` [Kensler2013]: a x b with b = floor(sqrt(n)), a = ceil(n / b) (17 -> 20);
  every b^2, b(b+1) and b(b+2) is kept;
- ``orthogonal`` (orthogonal array-based Latin hypercubes [Jarosz2019]): p^2 for the smallest prime
  p >= max(2, ceil(sqrt(n))) (16 -> 25, 1 -> 4);
- ``ldsampler``: the next power of four, at least 4 (8 -> 16, 32 -> 64).

So that the spp asked is the spp run, a pass is split into launches whose counts the sampler
keeps (:func:`launch_counts`): ``multijitter`` and ``stratified`` always can (1 is a valid
count of both); ``orthogonal`` into prime squares of at most :data:`ORTHOGONAL_LAUNCH` spp (every
count but 1-3, 5-7, 10, 11, 14, 15, 19 and 23 is a sum of 4, 9, 25 and 49); ``ldsampler`` only where
every launch's count is a power of four; else the render is refused in one line.

``auto`` (:func:`choose_sampler`): a sampler the scene names other than ``independent`` is kept;
else ``multijitter`` for a render of one pass (a picture: no error layer, and multijitter is unbiased
per pixel; 0.07-0.48 of independent's time to 1 %, median 0.17, on the bundled scenes), and for a render
with error bars (2 passes or more) ``orthogonal`` where every pass has at least
:data:`AUTO_MIN_PASS_SPP` (392) spp and a launch holds 49 spp of the film (at most 42799 pixels under
:data:`steradian.render.LAUNCH_SAMPLES`), each pass split into launches of prime squares of at most
:data:`ORTHOGONAL_LAUNCH` (49) spp; else ``independent``. Measured (docs/performance.md, "auto with
error bars"; ``benchmarks/bench_render_samplers.py --error-bars``, the bundled scenes at 32 x 32
against a multijitter reference of 65536 spp, its variance in z): with passes of 196 spp (4 launches
of 49) orthogonal's coverage of |z| < 2 among the unflagged pixels is independent's at 32 x 32 (8
passes: 0.890-0.923 against 0.893-0.923, Student t 0.914; 16 passes: 0.919-0.942 against 0.918-0.941,
t 0.936), but at 128 x 128 it is 0.903 against 0.911-0.912 on the showcase and the soft-shadow scene;
with passes of 392 spp (8 launches) 0.909 and 0.911 against 0.912 and 0.914, so ``auto`` asks for 392.
With passes of 49 spp (one launch) it fell to 0.879 on the soft-shadow scene at 32 x 32 (independent
0.906; launches of at most 25 or 9 spp there: 0.892, 0.884, and slower).
``--target-error`` plans the passes' spp, so ``auto`` keeps ``independent`` for it.
``stratified`` and ``ldsampler`` (Mitsuba 3.9.1) are biased per pixel (1024 passes: mean z^2 1.6-2.8),
``multijitter`` and ``orthogonal`` are not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from .errors import SteradianError

__all__ = ["AUTO", "SAMPLER_TYPES", "SamplerChoice", "choose_sampler", "largest_kept", "launch_counts",
           "load_with_sampler", "mitsuba_count", "orthogonal_fits", "scene_sampler"]

AUTO = "auto"
#: The values of ``render --sampler-type`` (Mitsuba's sampler plugins, and auto).
SAMPLER_TYPES = (AUTO, "independent", "stratified", "multijitter", "orthogonal", "ldsampler")
#: The sampler ``auto`` picks for a scene that names ``independent`` (measured grounds: the module docstring),
#: for a render with error bars (2 passes or more), and for a picture (one pass).
AUTO_CHOICE = "independent"
AUTO_PICTURE = "multijitter"
#: ... and for a render with error bars in a JIT variant (below, and the module docstring).
AUTO_ERROR_BARS = "orthogonal"
ERROR_BARS_WHY = ("error bars (2 passes or more, each of 392 spp or more): orthogonal, each pass as launches of "
                  "prime squares of at most 49 spp (unbiased per pixel; coverage of |z| < 2 among unflagged pixels "
                  "measured within 0.003 of independent's at 392 spp per pass; time to 1 % 0.06-0.66 of "
                  "independent's, median 0.12, on the bundled scenes at 128 x 128 and 196 spp per pass, 0.18-0.27 "
                  "at 392; docs/performance.md)")
#: Fewest spp per pass for which ``auto`` takes orthogonal with error bars (8 launches of 49).
AUTO_MIN_PASS_SPP = 392
#: The largest launch of ``orthogonal`` (a pass is split into launches of prime squares, 4, 9, 25, 49, of at
#: most this many spp; Mitsuba's orthogonal array costs more per sample as its prime grows).
ORTHOGONAL_LAUNCH = 49


def _is_prime(p: int) -> bool:
    return p >= 2 and all(p % d for d in range(2, math.isqrt(p) + 1))


def mitsuba_count(sampler_type: str, n: int) -> int:
    """The sample count Mitsuba 3.9.1's ``sampler_type`` runs when asked for ``n`` (see the module)."""
    if n < 1:
        raise ValueError(f"sample count {n} must be positive")
    if sampler_type == "independent":
        return n
    root = math.isqrt(n - 1) + 1  # ceil(sqrt(n))
    if sampler_type == "stratified":
        return root * root
    if sampler_type == "multijitter":
        b = math.isqrt(n)
        return -(-n // b) * b
    if sampler_type == "orthogonal":
        p = max(2, root)
        while not _is_prime(p):
            p += 1
        return p * p
    if sampler_type == "ldsampler":
        c = 4
        while c < n:
            c *= 4
        return c
    raise ValueError(f"unknown sampler {sampler_type!r}")


def _largest_kept(sampler_type: str, m: int) -> int:
    """The largest count <= m that ``sampler_type`` keeps (multijitter, stratified: always >= 1)."""
    b = math.isqrt(m)
    if sampler_type == "stratified":
        return b * b
    return next(c for c in (b * (b + 2), b * (b + 1), b * b) if c <= m)  # multijitter


def largest_kept(sampler_type: str, n: int) -> int:
    """The largest count <= ``n`` that ``sampler_type`` runs as asked (:func:`mitsuba_count`), or its
    smallest kept count where none is <= ``n`` (orthogonal, ldsampler: 4)."""
    n = max(1, int(n))
    if sampler_type == "independent":
        return n
    if sampler_type in ("stratified", "multijitter"):
        return _largest_kept(sampler_type, n)
    if sampler_type == "ldsampler":
        c = 4
        while c * 4 <= n:
            c *= 4
        return c
    if sampler_type == "orthogonal":
        p = math.isqrt(n)
        while p >= 2 and not _is_prime(p):
            p -= 1
        return max(p, 2) ** 2
    raise ValueError(f"unknown sampler {sampler_type!r}")


def launch_counts(sampler_type: str, spp: int, lanes: int | None, limit: int | None = None) -> list[int]:
    """A pass of ``spp`` samples per pixel as launches of at most ``limit`` samples (``lanes`` per spp;
    :func:`steradian.render.chunk_spp`), each a count ``sampler_type`` keeps, summing to ``spp``.

    independent, orthogonal, ldsampler: :func:`~steradian.render.chunk_spp`'s even split (refused
    in one line where orthogonal or ldsampler would change a count); multijitter, stratified: the
    largest kept count that fits, repeated (the last launches take the remainder)."""
    from .render import LAUNCH_SAMPLES, chunk_spp

    if sampler_type == "orthogonal":
        return _prime_square_launches(spp, lanes, limit)
    even = chunk_spp(spp, lanes, limit)
    if sampler_type in ("independent", "ldsampler"):
        bad = sorted({c for c in even if mitsuba_count(sampler_type, c) != c})
        if bad:
            raise SteradianError(f"sampler {sampler_type} (--sampler-type or the scene's): it would run {mitsuba_count(sampler_type, bad[0])} "
                                 f"samples per pixel where {bad[0]} are asked (launches of {sorted(set(even))} spp); "
                                 f"{sampler_type} keeps only {_kept_words(sampler_type)}: choose --spp and --passes "
                                 f"to match, or multijitter")
        return even
    limit = LAUNCH_SAMPLES if limit is None else limit
    per = spp if lanes is None or lanes * spp <= limit else max(1, limit // lanes)  # chunk_spp's launch
    counts, left = [], spp
    while left:
        c = _largest_kept(sampler_type, min(per, left))
        counts.append(c)
        left -= c
    return counts


def _prime_squares(top: int) -> list[int]:
    """The counts orthogonal keeps up to ``top``, largest first."""
    return [p * p for p in range(math.isqrt(max(top, 0)), 1, -1) if _is_prime(p)]


def _sums_to(n: int, parts: tuple[int, ...]) -> bool:
    """Whether ``n`` is a sum of ``parts`` (repeats allowed; every n >= 24 is, where 4 and 9 are parts:
    the Frobenius number of {4, 9} is 4 x 9 - 4 - 9 = 23)."""
    if n >= 24 and 4 in parts and 9 in parts:
        return True
    ok = [True] + [False] * n
    for m in range(1, n + 1):
        ok[m] = any(c <= m and ok[m - c] for c in parts)
    return ok[n]


def _prime_square_launches(spp: int, lanes: int | None, limit: int | None) -> list[int]:
    """orthogonal's launches of a pass: prime squares of at most :data:`ORTHOGONAL_LAUNCH` spp (and of at most
    ``limit`` samples), the largest that leaves a remainder that is still such a sum, summing to ``spp``."""
    from .render import LAUNCH_SAMPLES

    limit = LAUNCH_SAMPLES if limit is None else limit
    top = min(ORTHOGONAL_LAUNCH, spp if lanes is None else max(1, limit // lanes))
    parts = tuple(_prime_squares(top))
    if not parts or not _sums_to(spp, parts):
        raise SteradianError(f"sampler orthogonal (--sampler-type or the scene's): a pass of {spp} samples per pixel "
                             f"is no sum of the counts it keeps, squares of primes of at most {top} spp per launch "
                             f"({', '.join(map(str, parts[::-1])) or 'none'}): choose --spp and --passes to match, "
                             f"or multijitter")
    counts, left = [], spp
    while left:
        c = next(c for c in parts if c <= left and (left - c == 0 or _sums_to(left - c, parts)))
        counts.append(c)
        left -= c
    return counts


def orthogonal_fits(spp: int, passes: int, lanes: int | None) -> bool:
    """Whether every pass of ``spp`` in ``passes`` (:func:`steradian.render.split_spp`) splits into
    orthogonal's launches (:func:`launch_counts`)."""
    from .render import split_spp

    try:
        for n in set(split_spp(spp, passes)):
            _prime_square_launches(n, lanes, None)
    except SteradianError:
        return False
    return True


def _kept_words(sampler_type: str) -> str:
    return {"orthogonal": "squares of primes (4, 9, 25, 49, 121, ...) per launch",
            "ldsampler": "powers of four (4, 16, 64, 256, ...) per launch"}.get(sampler_type, "any count")


@dataclass
class SamplerChoice:
    """The per-pass sampler and why; ``replace``: the scene's sampler must be swapped for it."""

    name: str
    why: str
    replace: bool

    def decision(self):
        from .planning import Decision

        return Decision("sampler", self.name, self.why)


def scene_sampler(scene) -> str:
    """The plugin name of the scene's first sensor's sampler (``independent`` ...)."""
    return scene.sensors()[0].sampler().class_name().removesuffix("Sampler").lower().replace(
        "lowdiscrepancy", "ldsampler")


def choose_sampler(scene, asked: str, scalar: bool, passes: int = 2, spp: int | None = None) -> SamplerChoice:
    """The sampler a render runs per pass: ``asked`` (one of :data:`SAMPLER_TYPES`), or for ``auto``
    the scene's own where it is not ``independent``, else :data:`AUTO_PICTURE` where the render states
    no error bars (one pass: no error layer, so only the estimate's variance counts), and
    :data:`AUTO_ERROR_BARS` where it does (``passes`` >= 2 of ``spp`` in all) if every pass has at least
    :data:`AUTO_MIN_PASS_SPP` spp and a launch holds :data:`ORTHOGONAL_LAUNCH` spp of the film
    (:func:`orthogonal_fits`), else ``independent``.
    ``spp`` None: not known yet (``--target-error`` plans it), independent. ``scalar``: a scalar variant,
    where only ``independent`` is offered (the samplers were measured in JIT variants)."""
    if asked not in SAMPLER_TYPES:
        raise SteradianError(f"--sampler-type {asked}: must be one of {', '.join(SAMPLER_TYPES)}")
    own = scene_sampler(scene)
    if scalar and asked not in (AUTO, "independent"):
        raise SteradianError(f"--sampler-type {asked}: needs a llvm_* or cuda_* variant (scalar: independent or auto)")
    if asked != AUTO:
        return SamplerChoice(asked, f"asked for (--sampler-type); the scene's: {own}", asked != own)
    if own != "independent":
        return SamplerChoice(own, f"the scene's {own} is kept (it names a sampler other than independent)", False)
    if scalar:
        return SamplerChoice(AUTO_CHOICE, "a scalar variant: the scene's independent is kept, each pass its own seed "
                                          "(the stratified samplers were measured in JIT variants only)", False)
    if passes < 2:
        return SamplerChoice(AUTO_PICTURE, "one pass, so no error layer: multijitter (unbiased per pixel, 2-30x less "
                                           "variance per sample than independent on the bundled scenes; "
                                           "docs/performance.md)", True)
    why = ("the scene's independent is kept, each pass its own seed: ")
    if spp is None:
        return SamplerChoice(AUTO_CHOICE, why + "--target-error plans the passes' spp, which orthogonal's launches "
                                                "may not hold (it keeps only sums of prime squares)", False)
    from .render import LAUNCH_SAMPLES

    w, h = _film_pixels(scene)
    if spp // passes < AUTO_MIN_PASS_SPP:
        return SamplerChoice(AUTO_CHOICE, why + f"passes of {spp // passes} spp, under the {AUTO_MIN_PASS_SPP} at "
                                                "which orthogonal's error bars measured calibrated (fewer: coverage "
                                                "down to 0.88 against Student t's 0.91; docs/performance.md)", False)
    if w * h * ORTHOGONAL_LAUNCH > LAUNCH_SAMPLES or not orthogonal_fits(spp, passes, w * h):
        return SamplerChoice(AUTO_CHOICE, why + f"{w} x {h} pixels: a launch of {LAUNCH_SAMPLES} samples holds "
                                                f"fewer than {ORTHOGONAL_LAUNCH} spp, orthogonal's measured launch",
                             False)
    return SamplerChoice(AUTO_ERROR_BARS, ERROR_BARS_WHY, True)


def _film_pixels(scene) -> tuple[int, int]:
    from .render import film_pixels

    return film_pixels(scene.sensors()[0])


def load_with_sampler(path, params: dict[str, str], sampler_type: str):
    """The scene at ``path`` loaded again in the current variant with its first sensor's sampler
    swapped for ``sampler_type`` (Mitsuba's parser: the same file, ``-D`` parameters and loader
    options as :func:`steradian.render.load_scene`, which checked it first)."""
    import mitsuba as mi

    from .render import _one_line

    config = mi.parser.ParserConfig(mi.variant())
    config.merge_meshes = config.merge_equivalent = False  # as load_scene's optimize=False
    # mi.load_file resolves the scene's relative file names against its folder first; the parser
    # alone does not, so the folder is put first here too (and the resolver restored after).
    resolver = mi.file_resolver()
    kept = [str(resolver[i]) for i in range(len(resolver))]
    resolver.prepend(str(Path(path).resolve().parent))
    try:
        state = mi.parser.parse_file(config, str(path), **(params or {}))
        sensors = [n for n in state.nodes if n.type == mi.ObjectType.Sensor]
        samplers = [n for n in state.nodes if n.type == mi.ObjectType.Sampler]
        if samplers:  # the sensor's <sampler>: its type, with its sample_count only
            node = samplers[0]
            for key in [k for k in node.props.keys() if k != "sample_count"]:
                node.props.remove_property(key)
            node.props.set_plugin_name(sampler_type)
        else:
            sensors[0].props["sampler"] = mi.load_dict({"type": sampler_type})
        mi.parser.transform_all(config, state)
        # The XML's sample_count is not what runs (each launch sets its own count, launch_counts): Mitsuba's
        # warning that the new sampler would round it is noise here, so the log is at Error while loading.
        level = mi.logger().log_level()
        mi.logger().set_log_level(mi.LogLevel.Error)
        try:
            return mi.parser.instantiate(config, state)
        finally:
            mi.logger().set_log_level(level)
    except (RuntimeError, ValueError) as e:
        raise SteradianError(f"{path}: loading with --sampler-type {sampler_type}: {_one_line(str(e))}") from e
    finally:
        resolver.clear()
        for folder in kept:
            resolver.append(folder)

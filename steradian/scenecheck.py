"""Check a scene XML before Mitsuba sees it: no plugin type may name a library path.

Why: Mitsuba 3.9's plugin manager turns an unknown plugin type into a library
file name relative to its plugin folder, so ``<bsdf type="../../x/evil"/>``
makes it ``dlopen`` that file (and run its constructor) before it reports the
plugin as missing. A scene is untrusted input: it must never choose code to
load. So every ``type`` attribute, after ``$name`` substitution, must be a
plugin name (:data:`PLUGIN_NAME`), in the scene and in every file it includes.

What is emulated (Mitsuba 3.9 ``src/core/parser.cpp`` [Mitsuba3]), element by element in
document order, because ``<default>`` changes what later elements see:

- ``$name`` substitution in every attribute value, parameters tried longest
  name first (``-D`` values, then ``<default name=... value=...>`` for names
  not given), ``\\$`` left alone;
- ``<include filename=...>`` resolved against the including file's folder,
  then the folders of the files that include it, then Mitsuba's file resolver
  (``<path value=...>`` prepends a folder);
- an unknown ``type`` would be loaded only after the whole tree has parsed,
  so this check runs on the whole tree first.

Beyond Mitsuba: a parameter that could be substituted into a ``type`` must
itself be a plain name (so no order of substitution can build a path), a
DOCTYPE (entities) is refused, and the work is bounded (file size, element
count, include depth; include cycles are refused).

Public API: :func:`check_scene` (which returns the :class:`CheckedScene`: every element with its
substituted attributes, so that the XML is parsed once, and every file the scene reads),
:func:`scene_files` (those files as the scene's own folders resolve them: what
``steradian.distributed`` ships to workers), :data:`PLUGIN_NAME` and the limits.

References (docs/references.md): [Mitsuba3] W. Jakob et al., Mitsuba 3
renderer, version 3.9.1 (its ``src/core/parser.cpp``).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from xml.parsers import expat

from .errors import SceneError
from .inputfiles import read_bounded, require_regular_file

__all__ = ["MAX_ELEMENTS", "MAX_FILE_BYTES", "MAX_INCLUDE_DEPTH", "MAX_NESTING", "MAX_REFERENCED_BYTES",
           "PLUGIN_NAME", "CheckedScene", "SceneFile", "XmlElement", "check_scene", "scene_files"]

#: What a Mitsuba plugin name looks like; anything else is refused as a ``type``.
PLUGIN_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_NAME_CHARS = re.compile(r"[A-Za-z0-9_]*")
_TOKEN = re.compile(r"\$([A-Za-z0-9_]*)")
#: Bytes per XML file (the bundled scenes are a few kB; meshes live in their own files).
MAX_FILE_BYTES = 16 * 2**20
#: Elements over the scene and all its includes.
MAX_ELEMENTS = 200_000
#: Nested ``<include>`` levels below the scene file.
MAX_INCLUDE_DEPTH = 15
#: Elements open at once, over the scene and its includes: Mitsuba's XML reader recurses per level
#: (100,000 nested ``<bsdf>`` crashed Mitsuba 3.9 with SIGSEGV, 5,000 gave its own error); scenes
#: nest about ten deep.
MAX_NESTING = 256
#: Bytes of a file a scene names (``filename``: meshes, textures, spectra, luminaire files), read
#: by Mitsuba or a plugin: it must be a regular file (a FIFO or device would block or never end).
MAX_REFERENCED_BYTES = 4 * 2**30


@dataclass
class _Param:
    key: str      # "$name"
    value: str
    origin: str   # where it was set: "-D name=..." or "file line N"


@dataclass(frozen=True)
class XmlElement:
    """One element as Mitsuba sees it: its tag, its attributes after ``$name`` substitution, where it is."""

    tag: str
    attrs: dict[str, str]
    where: str  # "file line N"


@dataclass(frozen=True)
class SceneFile:
    """A file the scene reads. ``path``: where it was found (a folder of the resolver chain joined
    with the name), None when found nowhere; ``name``: as the XML gives it after ``$`` substitution;
    ``where``: the referring file and line (``"scene"`` for the scene file); ``kind``: "xml" (the
    scene, an ``<include>``) or "data" (meshes, textures, luminaire files, spectra)."""

    path: Path | None
    name: str
    where: str
    kind: str


@dataclass
class CheckedScene:
    """A scene that passed :func:`check_scene`: its path, the ``-D`` parameters it was checked with and
    its elements in document order, includes inlined where they stand."""

    path: Path
    params: dict[str, str]
    elements: list[XmlElement]
    files: list[SceneFile] = field(default_factory=list)  # the scene file, its includes, its data files


@dataclass
class _State:
    params: list[_Param]
    elements: int = 0
    open_elements: int = 0
    stack: list[Path] = field(default_factory=list)
    seen: list[XmlElement] = field(default_factory=list)
    files: list[SceneFile] = field(default_factory=list)


def check_scene(path: str | os.PathLike, params: dict[str, str] | None = None,
                resolver_paths: list[str | os.PathLike] | None = None) -> CheckedScene:
    """Raise :class:`~steradian.errors.SceneError` (one line: file, line, value)
    unless ``path`` is a ``<scene>`` whose plugin types are all plain names; return its elements.

    ``params`` are the ``-D`` values; ``resolver_paths`` the folders of
    Mitsuba's file resolver (default: asked from Mitsuba, else the working
    folder).
    """
    path = require_regular_file(path, "scene file", SceneError)
    items = [_Param("$" + k, str(v), f"-D {k}={v}") for k, v in (params or {}).items()]
    # Longest first, as Mitsuba; the order of equal lengths can only change an <include> name
    # (types are checked for every order by _check_type_params).
    items.sort(key=lambda p: -len(p.key))
    base = [Path(p) for p in resolver_paths] if resolver_paths is not None else _mitsuba_resolver()
    state = _State(items, files=[SceneFile(path, path.name, "scene", "xml")])
    _check_file(path, state, base, depth=0)
    return CheckedScene(path, dict(params or {}), state.seen, state.files)


def scene_files(path: str | os.PathLike, params: dict[str, str] | None = None) -> list[SceneFile]:
    """:func:`check_scene`, returning the scene file, its ``<include>``s and every data file named by
    a ``filename`` (``<string name="filename" value=...>`` of meshes, textures, luminaire files; a
    ``filename`` attribute of a spectrum), the latter once for every folder of the resolver chain
    where the name exists (Mitsuba takes the first; shipping them all keeps its choice). Only the
    scene's own folders are searched, not the working folder: what is found can be given to a
    worker."""
    return check_scene(path, params, resolver_paths=[]).files


def _mitsuba_resolver() -> list[Path]:
    try:
        import mitsuba as mi
        resolver = mi.file_resolver()
        return [Path(str(resolver[i])) for i in range(len(resolver))]
    except Exception:  # no variant set yet, or an older API: the working folder is Mitsuba's default
        return [Path.cwd()]


def _check_file(path: Path, state: _State, above: list[Path], depth: int) -> None:
    real = Path(os.path.realpath(path))
    if real in state.stack:
        chain = " includes ".join(p.name for p in state.stack + [real])
        raise SceneError(f"{path}: include cycle ({chain})")
    data = read_bounded(path, "scene XML file", MAX_FILE_BYTES, SceneError)
    parent = path.parent if str(path.parent) else Path(".")
    resolver = [parent] + above  # this file's folder first, then the including files', as Mitsuba does
    state.stack.append(real)
    try:
        _parse(path, data, state, resolver, depth)
    finally:
        state.stack.pop()


def _parse(path: Path, data: bytes, state: _State, resolver: list[Path], depth: int) -> None:
    parser = expat.ParserCreate()
    root_seen = [False]

    def where() -> str:
        return f"{path} line {parser.CurrentLineNumber}"

    def refuse_dtd(*_args):
        raise SceneError(f"{where()}: a DOCTYPE (entity definitions) is not allowed in a scene file")

    def start(tag: str, attrs: dict[str, str]) -> None:
        state.elements += 1
        state.open_elements += 1
        if state.elements > MAX_ELEMENTS:
            raise SceneError(f"{where()}: more than {MAX_ELEMENTS} XML elements in the scene and its includes")
        if state.open_elements > MAX_NESTING:
            raise SceneError(f"{where()}: elements nested deeper than {MAX_NESTING} levels; allowed: at most "
                             f"{MAX_NESTING}")
        if not root_seen[0]:
            root_seen[0] = True
            if depth == 0 and tag != "scene":
                raise SceneError(f"{path}: the root element is <{tag}>, not <scene>; "
                                 "steradian renders Mitsuba <scene> files")
        values, undefined = {}, set()
        for name, raw in attrs.items():
            if name == "type" and "$" in raw:
                _check_type_params(raw, state.params, where)
            values[name], missing = _substitute(raw, state.params)
            if missing:
                undefined.add(name)  # Mitsuba stops at an undefined $name before it loads anything
        if "type" in values and not PLUGIN_NAME.fullmatch(values["type"]):
            via = f" (from {attrs['type']!r})" if values["type"] != attrs["type"] else ""
            raise SceneError(f"{where()}: <{tag}> type {values['type']!r}{via} is not a plugin name "
                             "(letters, digits and _); refusing to load the scene")
        state.seen.append(XmlElement(tag, values, where()))
        if tag == "default" and "name" in values:
            _add_default(state.params, values["name"], values.get("value", ""), where())
        elif tag == "path" and "value" in values and "value" not in undefined:
            folder = _resolve(values["value"], resolver)
            if folder.is_dir():
                resolver.insert(0, folder)
        elif tag == "include" and "filename" in values and "filename" not in undefined:
            _include(values["filename"], state, resolver, depth, where())
        elif _names_file(tag, values, undefined):
            name = values.get("filename") or values["value"]
            _check_referenced(name, resolver, where())
            if tag == "spectrum" and "filename" in values:
                _check_spectrum_file(name, resolver, where())
            _data_file(name, state, resolver, where())

    def end(_tag: str) -> None:
        state.open_elements -= 1

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.StartDoctypeDeclHandler = refuse_dtd
    parser.EntityDeclHandler = refuse_dtd
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    try:
        parser.Parse(data, True)
    except expat.ExpatError as e:
        raise SceneError(f"{path} line {e.lineno}: malformed XML ({expat.ErrorString(e.code)})") from None


def _include(filename: str, state: _State, resolver: list[Path], depth: int, where: str) -> None:
    if depth + 1 > MAX_INCLUDE_DEPTH:
        raise SceneError(f"{where}: <include> nested deeper than {MAX_INCLUDE_DEPTH} levels")
    target = _resolve(filename, resolver)
    if not target.exists():
        raise SceneError(f"{where}: included file {filename!r} not found")
    target = require_regular_file(target, "included file", SceneError)
    state.files.append(SceneFile(target, filename, where, "xml"))
    _check_file(target, state, list(resolver), depth + 1)


def _names_file(tag: str, values: dict[str, str], undefined: set[str]) -> bool:
    """A data file reference: ``<string name="filename" value=...>`` or a ``filename`` attribute."""
    if tag == "string" and values.get("name") == "filename":
        return "value" in values and "value" not in undefined
    return "filename" in values and "filename" not in undefined


def _data_file(name: str, state: _State, resolver: list[Path], where: str) -> None:
    p = Path(name)
    found = ([p] if p.exists() else []) if p.is_absolute() else [b / p for b in resolver if (b / p).exists()]
    for path in dict.fromkeys(found) or [None]:
        state.files.append(SceneFile(path, name, where, "data"))


def _check_referenced(filename: str, resolver: list[Path], where: str) -> None:
    """A ``filename`` the scene names must be a regular file of bounded size; a missing one is left
    to Mitsuba's own message. Only the name goes into a message, never the file's content."""
    target = _resolve(filename, resolver)
    if not os.path.lexists(target):
        return
    target = require_regular_file(target, f"file {filename!r} named by the scene ({where})", SceneError)
    size = target.stat().st_size
    if size > MAX_REFERENCED_BYTES:
        raise SceneError(f"{where}: file {filename!r} has {size} bytes; allowed: at most {MAX_REFERENCED_BYTES}")


def _check_spectrum_file(filename: str, resolver: list[Path], where: str) -> None:
    """A ``<spectrum filename=...>`` file: lines of ``wavelength value`` (nm, then the value), ``#``
    comments; Mitsuba's reader takes any float, ``inf`` and ``nan`` included, and renders what they
    give. Each data line must hold two finite numbers, the wavelengths positive and increasing. The
    message names the file and line and what was expected, never the line's text (a scene may name a
    file outside its folder)."""
    target = _resolve(filename, resolver)
    if not target.is_file():
        return  # missing: Mitsuba's own message
    text = read_bounded(target, f"spectrum file {filename!r}", MAX_REFERENCED_BYTES, SceneError)
    last = 0.0
    for number, line in enumerate(text.decode("utf-8", errors="replace").splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        fields = line.split()
        try:
            wavelength, value = (float(f) for f in fields) if len(fields) == 2 else (math.nan, math.nan)
        except ValueError:
            wavelength = value = math.nan
        if not (math.isfinite(wavelength) and math.isfinite(value)):
            raise SceneError(f"{where}: spectrum file {filename!r} line {number}: expected two finite numbers "
                             "(wavelength in nm, value)")
        if wavelength <= last:
            raise SceneError(f"{where}: spectrum file {filename!r} line {number}: wavelengths must be positive and "
                             "increasing")
        last = wavelength


def _resolve(name: str, resolver: list[Path]) -> Path:
    """Mitsuba's FileResolver.resolve: the first folder holding ``name``, else ``name`` as given."""
    p = Path(name)
    if not p.is_absolute():
        for base in resolver:
            if (base / p).exists():
                return base / p
    return p


def _substitute(value: str, params: list[_Param]) -> tuple[str, bool]:
    """Mitsuba's ``substitute_parameters``: each key in turn, longest first;
    ``\\$`` stays a ``$``. Returns the value and whether an undefined ``$name`` is left."""
    if "$" not in value:
        return value, False
    for p in params:
        pos = value.find(p.key)
        while pos != -1:
            if pos > 0 and value[pos - 1] == "\\":
                pos += len(p.key)
            else:
                value = value[:pos] + p.value + value[pos + len(p.key):]
                pos += len(p.value)
            pos = value.find(p.key, pos)
    undefined = re.search(r"(?<!\\)\$", value) is not None
    return value.replace("\\$", "$"), undefined


def _check_type_params(raw: str, params: list[_Param], where) -> None:
    """Any parameter that some substitution order could put into ``raw`` must be a plain name.

    A ``$run`` in ``raw`` is replaced by a parameter whose name starts with the
    run (a longer name can match once a following token is replaced), or, when
    no parameter has exactly that name, by one whose name is a prefix of it.
    """
    names = {p.key[1:] for p in params}
    for m in _TOKEN.finditer(raw):
        run = m.group(1)
        for p in params:
            name = p.key[1:]
            if name.startswith(run) or (run not in names and run.startswith(name)):
                if not _NAME_CHARS.fullmatch(p.value):
                    raise SceneError(f"{where()}: type {raw!r} takes ${name} = {p.value!r} ({p.origin}), "
                                     "which is not a plugin name (letters, digits and _); refusing to load the scene")


def _add_default(params: list[_Param], name: str, value: str, where: str) -> None:
    key = "$" + name
    if any(p.key == key for p in params):
        return
    # Mitsuba inserts before the first shorter key: after every key at least as long.
    at = next((i for i, p in enumerate(params) if len(key) > len(p.key)), len(params))
    params.insert(at, _Param(key, value, f"<default> at {where}"))

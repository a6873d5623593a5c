"""A scene and every file it reads, as content-addressed bytes that a worker materialises.

Public API
----------
- :func:`bundle_scene` ``(scene, params, extra=()) -> (SceneBundle, {sha256: bytes})``: read on the
  client the scene, its ``<include>``s and every data file they name (meshes, textures, luminaire
  files, spectra; :func:`steradian.scenecheck.scene_files` walks the XML), plus ``extra`` input
  files (a point CSV). Files are keyed by the SHA-256 of their bytes, so a file used twice (or by
  every one of 64 passes) travels once.
- :class:`SceneBundle`: the manifest (relative path -> SHA-256; the scene's relative path), small
  enough to travel with every task; its :attr:`~SceneBundle.bundle_id` names one tree.
- :func:`materialise` ``(bundle, blobs, scratch) -> Path``: write the tree under ``scratch`` once
  (on a worker: its own ``--local-directory``) and return the scene's path there.
- :data:`MAX_SHIPPED_FILE_BYTES`, :data:`MAX_SHIPPED_BYTES`, :data:`MAX_SHIPPED_FILES`: the limits.

Why the folder layout is kept: Mitsuba resolves a name relative to the scene's folder (and an
include's), so every file is written at its path relative to the deepest folder that holds them
all; every relative reference then resolves on the worker as on the client, whatever the order
of the folders Mitsuba searches (:func:`~steradian.scenecheck.scene_files` ships each folder's
copy where a name exists in several).

Untrusted input on both sides: the client reads only regular files
(:func:`steradian.inputfiles.require_regular_file`) within the size limits and refuses an
absolute file name (it would name a path outside the worker's tree); the worker writes only
relative paths of plain components (no ``..``, no absolute path, no symbolic link followed),
checks every blob's SHA-256 against the manifest, and writes each file through a temporary name
renamed into place, so a tree is whole or absent. The scene itself is checked again when it is
loaded there (:func:`steradian.render.load_scene` runs the scene check).
"""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from ..errors import SceneError, SteradianError
from ..inputfiles import require_regular_file
from ..scenecheck import scene_files

__all__ = ["MAX_SHIPPED_BYTES", "MAX_SHIPPED_FILES", "MAX_SHIPPED_FILE_BYTES", "SceneBundle", "ShippingError",
           "bundle_scene", "materialise"]

#: Bytes of one shipped file: a dense 4K texture or a 20-million-triangle PLY fits.
MAX_SHIPPED_FILE_BYTES = 2**31
#: Bytes of one bundle (held in the client's memory while it is sent).
MAX_SHIPPED_BYTES = 2**32
#: Files of one bundle.
MAX_SHIPPED_FILES = 10_000
#: A path component the worker writes: no separators, not "." or "..", printable, bounded.
_COMPONENT = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+@=,-]{0,254}")
_SHA256 = re.compile(r"[0-9a-f]{64}")


class ShippingError(SteradianError):
    """A scene or input file cannot be shipped to the workers, or a bundle is malformed."""


@dataclass(frozen=True)
class SceneBundle:
    """What a task needs to rebuild a scene's folder: ``files`` maps a relative POSIX path to the
    SHA-256 of its bytes; ``scene`` is the scene file's relative path; ``extra`` the relative paths of
    the ``extra`` inputs, in the order given."""

    scene: str
    files: tuple[tuple[str, str], ...]
    extra: tuple[str, ...] = ()

    @property
    def bundle_id(self) -> str:
        """SHA-256 of the manifest: equal bundles (same paths, same bytes) share one tree on a worker."""
        text = "\n".join([self.scene, *self.extra, *(f"{p} {h}" for p, h in self.files)])
        return hashlib.sha256(text.encode()).hexdigest()


def bundle_scene(scene: str | os.PathLike, params: dict[str, str] | None = None,
                 extra: tuple[str | os.PathLike, ...] = ()) -> tuple[SceneBundle, dict[str, bytes]]:
    """Read ``scene`` and every file it reads (with the ``-D`` ``params``), and ``extra`` inputs.

    Raise :class:`ShippingError` (one line, naming the file and where it is referred to) for an
    absolute or missing file name, a file that is not regular, or a limit passed.
    """
    found = []
    for f in scene_files(scene, params):
        if f.path is None:
            raise ShippingError(f"{f.where}: file {f.name!r} not found beside the scene (workers are sent only "
                                "files found relative to the scene or an include)")
        if Path(f.name).is_absolute():
            raise ShippingError(f"{f.where}: file {f.name!r} is an absolute path, which a worker cannot be given; "
                                "name it relative to the scene file")
        found.append((f.path, f"{f.where}: {f.kind} file {f.name!r}"))
    found += [(Path(p), f"input file {p}") for p in extra]
    paths = {os.path.abspath(p): what for p, what in found}
    if len(paths) > MAX_SHIPPED_FILES:
        raise ShippingError(f"{scene}: the scene reads {len(paths)} files; at most {MAX_SHIPPED_FILES} are shipped")
    root = Path(os.path.commonpath([os.path.dirname(p) for p in paths]))
    files, blobs, total = {}, {}, 0
    for path, what in paths.items():
        data = _read(path, what)
        total += len(data)
        if total > MAX_SHIPPED_BYTES:
            raise ShippingError(f"{scene}: the scene's files exceed {MAX_SHIPPED_BYTES} bytes in all, the limit of "
                                "one shipped bundle")
        sha = hashlib.sha256(data).hexdigest()
        files[Path(path).relative_to(root).as_posix()] = sha
        blobs[sha] = data
    rel = lambda p: Path(os.path.abspath(p)).relative_to(root).as_posix()  # noqa: E731
    return SceneBundle(rel(scene), tuple(sorted(files.items())), tuple(rel(p) for p in extra)), blobs


def _read(path: str, what: str) -> bytes:
    p = require_regular_file(path, what, ShippingError)
    size = p.stat().st_size
    if size > MAX_SHIPPED_FILE_BYTES:
        raise ShippingError(f"{path}: {what} has {size} bytes; at most {MAX_SHIPPED_FILE_BYTES} are shipped per file")
    with open(p, "rb") as f:
        data = f.read(MAX_SHIPPED_FILE_BYTES + 1)
    if len(data) != size:  # changed while read: refuse rather than ship a torn file
        raise ShippingError(f"{path}: {what} changed while it was read")
    return data


def _safe_relative(rel: str) -> PurePosixPath:
    """``rel`` as a relative path of plain components, or :class:`ShippingError`."""
    parts = rel.split("/")  # the raw components: PurePosixPath would fold "a//b" and "a/./b" silently
    if len(parts) > 64 or not all(_COMPONENT.fullmatch(c) for c in parts):
        raise ShippingError(f"bundle path {rel!r}: not a relative path of plain names (letters, digits, _.+@=,-; "
                            "no '..', at most 64 levels)")
    return PurePosixPath(rel)


def materialise(bundle: SceneBundle, blobs: dict[str, bytes], scratch: str | os.PathLike) -> Path:
    """Write ``bundle``'s tree under ``scratch/<bundle_id>`` (once: an existing whole tree is reused)
    and return the scene's path in it. Every path is checked (:func:`_safe_relative`), every blob
    against its SHA-256; the tree is built in a temporary folder renamed into place."""
    if len(bundle.files) > MAX_SHIPPED_FILES:
        raise ShippingError(f"bundle {bundle.bundle_id[:12]}: {len(bundle.files)} files, more than {MAX_SHIPPED_FILES}")
    scratch = Path(scratch)
    final = scratch / bundle.bundle_id
    scene = final / _safe_relative(bundle.scene)
    if scene.is_file() and not scene.is_symlink():
        return scene
    scratch.mkdir(parents=True, exist_ok=True)
    building = Path(tempfile.mkdtemp(prefix=".building-", dir=scratch))
    for rel, sha in bundle.files:
        target = building / _safe_relative(rel)
        if not _SHA256.fullmatch(sha):
            raise ShippingError(f"bundle path {rel!r}: {sha!r} is not a SHA-256")
        data = blobs.get(sha)
        if data is None or hashlib.sha256(data).hexdigest() != sha:
            raise ShippingError(f"bundle path {rel!r}: its bytes did not arrive intact (SHA-256 mismatch)")
        target.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(target, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
    if not (building / bundle.scene).is_file():
        raise SceneError(f"bundle {bundle.bundle_id[:12]}: the scene {bundle.scene!r} is not among its files")
    try:
        os.rename(building, final)
    except OSError:  # another task on this worker finished the same tree first: keep that one
        import shutil

        shutil.rmtree(building, ignore_errors=True)
    return scene

"""Where steradian's bundled scenes live, in a source tree and in a wheel alike.

- :func:`scenes_dir`, :func:`scene`: the folder of bundled scenes and a scene in it.
- :class:`BundledScene`, :func:`portable`, :func:`located`: a path under the bundled scenes named by
  its place among them, so that a value sent to another process or machine (a validation or
  shading case on a cluster's worker) names the scene of *that* process's installed steradian,
  not the client's absolute path; :class:`PortableScenes`: a case type that pickles its paths so.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path, PurePosixPath

__all__ = ["BundledScene", "PortableScenes", "located", "portable", "scene", "scenes_dir"]


def scenes_dir() -> Path:
    """The folder of bundled scenes (``scenes/`` of the repository)."""
    return Path(str(files("steradian.scenes")))


def scene(relative: str) -> Path:
    """Path of a bundled scene, e.g. ``scene("demo/showcase.xml")``."""
    return scenes_dir() / relative


@dataclass(frozen=True)
class BundledScene:
    """A file of the bundled scenes by its path among them (``"shading/sphere.xml"``): plain names,
    no ``..`` (:func:`located` refuses others)."""

    relative: str


def _each(value, leaf):
    """``leaf`` applied to ``value``, and through tuples, lists and dict values to what they hold."""
    if isinstance(value, tuple):
        return tuple(_each(v, leaf) for v in value)
    if isinstance(value, list):
        return [_each(v, leaf) for v in value]
    if isinstance(value, dict):
        return {k: _each(v, leaf) for k, v in value.items()}
    return leaf(value)


def portable(value):
    """``value`` with every :class:`~pathlib.Path` under :func:`scenes_dir` replaced by its
    :class:`BundledScene` (in tuples, lists and dict values too); other paths stay as they are."""
    def leaf(v):
        if isinstance(v, Path):
            root = scenes_dir()
            return BundledScene(v.relative_to(root).as_posix()) if v.is_relative_to(root) else v
        return v
    return _each(value, leaf)


def located(value):
    """:func:`portable` undone against this process's :func:`scenes_dir`."""
    def leaf(v):
        if isinstance(v, BundledScene):
            rel = PurePosixPath(v.relative)
            if rel.is_absolute() or any(part in ("", ".", "..") for part in v.relative.split("/")):
                raise ValueError(f"bundled scene {v.relative!r}: not a path among the bundled scenes")
            return scenes_dir().joinpath(*rel.parts)
        return v
    return _each(value, leaf)


class PortableScenes:
    """A (dataclass) case whose fields name bundled scenes: pickled with :func:`portable`, unpickled
    with :func:`located`, so that a worker with steradian installed anywhere finds them."""

    def __getstate__(self) -> dict:
        return {k: portable(v) for k, v in self.__dict__.items()}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update({k: located(v) for k, v in state.items()})

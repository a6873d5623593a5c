"""steradian's Mitsuba plugins, written in Python/Dr.Jit, one file per plugin.

Each plugin module defines

- ``PLUGIN_NAME``: the type name used in XML and ``mi.load_dict`` (lowercase,
  no underscores, as Mitsuba names its plugins);
- ``PLUGIN_KIND``: ``"bsdf"``, ``"emitter"`` or ``"integrator"``;
- ``make_plugin()``: returns the plugin class for the *current* Mitsuba
  variant (a Python plugin derives from that variant's ``mi.BSDF`` etc., so
  the class is built after ``mi.set_variant``).

:func:`register_all` registers every module found here. Importing this package
adds it to the backend's plugin sets (:func:`steradian.backend.add_plugin_set`),
so :func:`steradian.set_variant` registers the plugins once per variant;
``import steradian`` imports it.

Parameter tables
----------------
Every plugin module's docstring lists its parameters in one table, in the
layout of Mitsuba 3's ``pluginparameters`` directive: one row per parameter
(or per group of names written ``a, b``) with four cells,

1. the name, as in XML and ``mi.load_dict``;
2. the type (``float``, ``spectrum or texture``, ``boolean`` ...);
3. the description, with the allowed range and ``(Default: ...)``;
4. the flags, or ``-`` for none:

   - ``|exposed|``: reachable through ``mi.traverse`` under this name (a
     texture's values under ``name.value``, ``name.data`` ...);
   - ``|differentiable|``: Dr.Jit's AD tracks it (``mi.ParamFlags`` without
     ``NonDifferentiable``);
   - ``|discontinuous|``: changing it moves discontinuities of the image
     (``mi.ParamFlags.Discontinuous``).

:func:`parameter_table` reads such a table back (``tests/test_plugin_docs.py``
checks every table against what the plugin's ``traverse()`` exposes, and
against the plugin's declared parameters, ``SPEC``: the same names, types,
flags and defaults).

Each plugin module also defines ``SPEC``, its parameters declared once
(``_props.Spec``: name, kind, range, default, flags), from which its range
checks and their one-line messages come.

Internal modules (names starting with ``_``): ``_props`` reads and checks
properties for every plugin (and holds the spec), ``_warps`` holds the shared
sampling warps, ``_glossy`` the machinery of ``phong`` and ``blinn``,
``_microfacet`` and ``_fresnel`` the microfacet and Fresnel terms, ``_ior``
Mitsuba's indices of refraction, ``_ms_tables`` the energy compensation of
``cooktorrance``.
"""

from __future__ import annotations

import importlib
import pkgutil
import re
import sys

# The source folder is also importable as a top-level "plugins" from the repository root; a second
# copy of the package would register every plugin again under other module names.
if __name__ != "steradian.plugins":
    raise ImportError(f"import steradian.plugins, not {__name__!r} (the plugins are a subpackage of steradian)")

from steradian import backend

__all__ = ["FLAGS", "plugin_modules", "plugin_names", "register_all", "parameter_rows", "parameter_table"]

#: The flags a parameter table's fourth cell may hold.
FLAGS = ("exposed", "differentiable", "discontinuous")

_REGISTER = {"bsdf": "register_bsdf", "emitter": "register_emitter", "integrator": "register_integrator"}


def plugin_modules():
    """The plugin modules of this package, sorted by name."""
    mods = []
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{__name__}.{info.name}")
        if hasattr(mod, "PLUGIN_NAME") and hasattr(mod, "make_plugin"):
            mods.append(mod)
    return mods


def plugin_names() -> list[str]:
    return [m.PLUGIN_NAME for m in plugin_modules()]


def register_all() -> None:
    """Register every plugin with the current Mitsuba variant."""
    import mitsuba as mi

    for mod in plugin_modules():
        cls = mod.make_plugin()
        getattr(mi, _REGISTER[mod.PLUGIN_KIND])(mod.PLUGIN_NAME, lambda props, cls=cls: cls(props))


def parameter_rows(doc: str) -> dict[str, tuple[str, str, frozenset[str]]]:
    """The ``pluginparameters`` table of a plugin docstring: name -> (type, description, flags).

    Raises ValueError if the docstring has no table, a row lacks one of its
    four cells, or a flag is not one of :data:`FLAGS`.
    """
    lines = doc.splitlines()
    try:
        start = next(i for i, line in enumerate(lines) if line.strip() == ".. pluginparameters::")
    except StopIteration:
        raise ValueError("no '.. pluginparameters::' table") from None
    rows: list[list[str]] = []
    for line in lines[start + 1:]:
        if not line.strip():
            continue
        if not line.startswith(" "):
            break  # the table ends at the first unindented line
        m = re.match(r"\s*(\*\s+)?-\s+(.*)$", line)
        if m and m.group(1):
            rows.append([m.group(2).strip()])
        elif m and rows:
            rows[-1].append(m.group(2).strip())
        elif rows:
            rows[-1][-1] += " " + line.strip()  # continuation of a cell
    table = {}
    for row in rows:
        if len(row) != 4:
            raise ValueError(f"parameter row {row[0]!r} has {len(row)} cells, not 4 (name, type, description, flags)")
        flags = frozenset() if row[3] == "-" else frozenset(f.strip().strip("|") for f in row[3].split(","))
        unknown = flags - set(FLAGS)
        if unknown:
            raise ValueError(f"parameter row {row[0]!r}: unknown flags {sorted(unknown)}")
        for name in row[0].split(","):
            table[name.strip().strip("`")] = (row[1], row[2], flags)
    return table


def parameter_table(doc: str) -> dict[str, frozenset[str]]:
    """The ``pluginparameters`` table of a plugin docstring: name -> its flags (:func:`parameter_rows`)."""
    return {name: flags for name, (_, _, flags) in parameter_rows(doc).items()}


backend.add_plugin_set(sys.modules[__name__])

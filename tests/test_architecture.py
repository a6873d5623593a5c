"""The architecture's rules, checked on the source tree (docs/architecture.md).

- Layers: commands -> compare -> core <- plugins. The command layer
  (``steradian.commands``) may import anything; ``steradian.compare`` imports
  the core and itself; the core (``steradian.*`` outside ``commands``) imports
  only the core; the plugins (``steradian.plugins``) import the core and
  themselves. The package root ``steradian/__init__.py`` is the composition
  root: it imports the core and the plugins (so that ``import steradian``
  registers them), and no library module imports the root.
- No import circle between modules, counting imports inside functions too.
- No function over 80 lines, apart from the methods of the Mitsuba plugin
  classes (a plugin class is built inside ``make_plugin()``; its body is one
  unit, as in Mitsuba's C++ plugins), and not counting a nested class body.
- Studies: each package of ``steradian.compare`` is a study whose modules are
  its parts (``cases``, ``run``, ``judge``, ``report``; a module named
  otherwise is given its part in :data:`PART_OF`). A ``judge`` or ``report``
  module imports no Mitsuba or Dr.Jit and no ``run`` module (nor a run-side
  shared module, :data:`RUN_SIDE`) anywhere in its body, and what it imports
  at module level loads none of them either (transitively; a parent package's
  ``__init__`` re-exports are not followed).
- docs/architecture.md names every module, one table row each (the file's path
  relative to the folder of the section's heading), and no module that does
  not exist.

Each rule has a negative control: the checker is run on a small made-up
module set that breaks it.
"""

from __future__ import annotations

import ast
import textwrap
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: source folder -> import package (pyproject.toml's package-dir mapping)
SOURCES = {"steradian": "steradian", "plugins": "steradian.plugins", "compare": "steradian.compare"}
MAX_FUNCTION_LINES = 80


def module_files() -> dict[str, Path]:
    mods = {}
    for folder, package in SOURCES.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            rel = path.relative_to(ROOT / folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            mods[".".join([package, *parts])] = path
    return mods


def _is_package(path: Path) -> bool:
    return path.name == "__init__.py"


def imports_of(name: str, tree: ast.AST, is_package: bool, known: set[str]) -> set[str]:
    """The project modules that module ``name`` imports (anywhere in its body)."""
    out = set()
    base = name if is_package else name.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                pkg = base
                for _ in range(node.level - 1):
                    pkg = pkg.rpartition(".")[0]
                mod = f"{pkg}.{node.module}" if node.module else pkg
            else:
                mod = node.module or ""
            # "from pkg import sub" imports the submodule when one exists
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in known:  # "import steradian.plugins.phong" -> the deepest known module
                t = t.rpartition(".")[0]
            if t and t != name:
                out.add(t)
    return out


def import_graph(sources: dict[str, str], packages: set[str]) -> dict[str, set[str]]:
    known = set(sources)
    return {name: imports_of(name, ast.parse(text), name in packages, known) for name, text in sources.items()}


def layer(module: str) -> str:
    if module == "steradian":
        return "root"
    if module == "steradian.__main__" or module.startswith("steradian.commands"):
        return "commands"
    for prefix in ("steradian.compare", "steradian.plugins"):
        if module == prefix or module.startswith(prefix + "."):
            return prefix.rpartition(".")[2]
    return "core"


#: layer -> the layers it may import
ALLOWED = {"commands": {"commands", "compare", "core", "plugins", "root"}, "compare": {"compare", "core"},
           "core": {"core"}, "plugins": {"plugins", "core"}, "root": {"core", "plugins"}}


def layer_violations(graph: dict[str, set[str]]) -> list[str]:
    return sorted(f"{m} ({layer(m)}) imports {t} ({layer(t)})" for m, ts in graph.items() for t in ts
                  if layer(t) not in ALLOWED[layer(m)])


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _tree_graph():
    files = module_files()
    return import_graph({m: p.read_text() for m, p in files.items()},
                        {m for m, p in files.items() if _is_package(p)})


def test_layers_are_respected():
    assert layer_violations(_tree_graph()) == []


def test_no_import_circle():
    assert cycles(_tree_graph()) == []


def test_checker_detects_violations_and_circles():
    # negative control: a core module importing a plugin and the command layer, and a circle
    graph = import_graph({
        "steradian.render": "from steradian.plugins import phong\nfrom . import commands\n",
        "steradian.plugins.phong": "from steradian import render\n",
        "steradian.commands": "", "steradian.plugins": "",
        "steradian.a": "def f():\n    from . import b\n", "steradian.b": "from steradian import a\n",
    }, packages={"steradian.commands", "steradian.plugins"})
    assert layer_violations(graph) == ["steradian.render (core) imports steradian.commands (commands)",
                                       "steradian.render (core) imports steradian.plugins.phong (plugins)"]
    assert sorted(map(tuple, cycles(graph))) == [("steradian.a", "steradian.b"),
                                                  ("steradian.plugins.phong", "steradian.render")]


def long_functions(name: str, tree: ast.AST, plugin_module: bool) -> list[str]:
    """Functions over MAX_FUNCTION_LINES lines, nested class bodies not counted."""
    out = []

    def visit(node, in_plugin_class: bool):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.ClassDef):
                # a class built inside a function of a plugin module is a Mitsuba plugin class
                visit(child, in_plugin_class or (plugin_module and not isinstance(node, ast.Module)))
            elif isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                nested = sum(c.end_lineno - c.lineno + 1 for c in ast.walk(child)
                             if isinstance(c, ast.ClassDef) and c is not child)
                lines = child.end_lineno - child.lineno + 1 - nested
                if lines > MAX_FUNCTION_LINES and not in_plugin_class:
                    out.append(f"{name}.{child.name} ({lines} lines)")
                visit(child, in_plugin_class)
            else:
                visit(child, in_plugin_class)

    visit(tree, False)
    return out


def test_no_function_over_80_lines():
    found = []
    for name, path in module_files().items():
        found += long_functions(name, ast.parse(path.read_text()), layer(name) == "plugins")
    assert found == []


def test_long_function_checker_fails_on_a_long_function():
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    long_def = f"def f():\n{body}\n"
    assert long_functions("m", ast.parse(long_def), False) == [f"m.f ({MAX_FUNCTION_LINES + 1} lines)"]
    assert long_functions("m", ast.parse("def f():\n    pass\n"), False) == []
    # a plugin class inside make_plugin() is exempt in plugins/, its size not counted for make_plugin
    plugin = "def make_plugin():\n    class P:\n" + textwrap.indent(long_def, " " * 8) + "    return P\n"
    assert long_functions("steradian.plugins.x", ast.parse(plugin), True) == []
    assert long_functions("steradian.x", ast.parse(plugin), False) == [f"steradian.x.f ({MAX_FUNCTION_LINES + 1} lines)"]


@pytest.mark.parametrize("name", sorted(m for m in module_files() if not m.rpartition(".")[2].startswith("_")))
def test_public_modules_declare_all(name):
    path = module_files()[name]
    tree = ast.parse(path.read_text())
    names = {t.id for node in tree.body if isinstance(node, (ast.Assign, ast.AnnAssign))
             for t in (node.targets if isinstance(node, ast.Assign) else [node.target]) if isinstance(t, ast.Name)}
    assert "__all__" in names, f"{path.relative_to(ROOT)} has no __all__"


def test_the_plugins_folder_cannot_be_imported_under_a_second_name():
    """From the repository root `import plugins` would load a second copy that registers every plugin
    again; it is refused. Control: steradian.plugins imports."""
    import subprocess
    import sys

    root = Path(__file__).resolve().parent.parent
    bad = subprocess.run([sys.executable, "-c", "import plugins"], cwd=root, capture_output=True, text=True)
    assert bad.returncode != 0 and "import steradian.plugins, not 'plugins'" in bad.stderr
    good = subprocess.run([sys.executable, "-c", "import steradian.plugins"], cwd=root, capture_output=True, text=True)
    assert good.returncode == 0, good.stderr


# --- studies: cases, run, judge, report -------------------------------------------------------------

STUDIES_PACKAGE = "steradian.compare"
#: The parts of a study, and those whose modules must not reach Mitsuba or a run module.
STUDY_PARTS = ("cases", "run", "judge", "report")
PURE_PARTS = ("judge", "report")
#: Study modules named otherwise, and the part each belongs to.
_ATLAS = "steradian.compare.stability"
PART_OF = {"steradian.compare.validation.expression": "cases", "steradian.compare.validation.measure": "run",
           # the atlas: its cells are the grid; its light kinds hold their cells, flags and figures, and
           # import the measuring modules only inside their measure() (nothing Mitsuba loads at import)
           f"{_ATLAS}.grid": "cases", f"{_ATLAS}.lights": "cases", f"{_ATLAS}.lights.base": "cases",
           **{f"{_ATLAS}.lights.{k}": "cases" for k in ("area", "lobe", "point", "warnspot")},
           **{f"{_ATLAS}.{k}": "run" for k in ("arrays", "bsdf", "harness", "warp")},
           **{f"{_ATLAS}.{k}": "judge" for k in ("symptoms", "tolerances", "knowledge", "findings")},
           **{f"{_ATLAS}.{k}": "report" for k in ("text", "figures", "doc")},
           # the explorer: its API computes each panel through Mitsuba (run side); the server only routes
           "steradian.compare.explore.api": "run", "steradian.compare.explore.server": "run"}
#: Shared modules of steradian.compare that only run modules may import (they call Mitsuba).
RUN_SIDE = {"steradian.compare.study_render"}
NATIVE = ("mitsuba", "drjit")


def _external_imports(tree: ast.AST, module_level: bool) -> set[str]:
    """Top-level names of the absolute imports of ``tree`` (those inside functions too unless ``module_level``)."""
    out, todo = set(), [tree]
    while todo:
        node = todo.pop()
        for child in ast.iter_child_nodes(node):
            if module_level and isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                continue
            if isinstance(child, ast.Import):
                out |= {a.name.split(".")[0] for a in child.names}
            elif isinstance(child, ast.ImportFrom) and not child.level and child.module:
                out.add(child.module.split(".")[0])
            todo.append(child)
    return out


def _module_level_graph(sources: dict[str, str], packages: set[str]) -> dict[str, set[str]]:
    """Project imports executed when each module is imported (function bodies left out)."""
    known = set(sources)
    graph = {}
    for name, text in sources.items():
        tree = ast.parse(text)
        for node in ast.walk(tree):  # empty every function body: what is left runs at import
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                node.body = [ast.Pass()]
        graph[name] = imports_of(name, tree, name in packages, known)
    return graph


def study_part(module: str, packages: set[str]) -> str | None:
    """The part of a study module (None: not in a study, or a study's ``__init__``)."""
    parent, _, leaf = module.rpartition(".")
    if parent.rpartition(".")[0] != STUDIES_PACKAGE or module in packages:
        return None
    return PART_OF.get(module, leaf if leaf in STUDY_PARTS else "unknown")


def study_violations(sources: dict[str, str], packages: set[str]) -> list[str]:
    graph = import_graph(sources, packages)
    loaded = _module_level_graph(sources, packages)
    parts = {m: study_part(m, packages) for m in sources}
    run_side = {m for m, p in parts.items() if p == "run"} | (RUN_SIDE & set(sources))
    native = {m for m, text in sources.items() if _external_imports(ast.parse(text), True) & set(NATIVE)}
    out = [f"{m}: a study module that is none of {', '.join(STUDY_PARTS)} (name its part in PART_OF)"
           for m, p in parts.items() if p == "unknown"]
    for m in sorted(m for m, p in parts.items() if p in PURE_PARTS):
        out += [f"{m} imports {n}" for n in sorted(_external_imports(ast.parse(sources[m]), False) & set(NATIVE))]
        out += [f"{m} imports {t} (run side)" for t in sorted(graph[m] & run_side)]
        seen, todo = set(), [m]
        while todo:  # what importing m loads
            for t in loaded[todo.pop()] - seen:
                seen.add(t)
                todo.append(t)
        direct_run = graph[m] & run_side  # reported above
        out += [f"{m} loads {t} at import ({'run side' if t in run_side else 'Mitsuba or Dr.Jit'})"
                for t in sorted((seen & (run_side | native)) - direct_run)]
    return sorted(set(out))


def test_study_parts_keep_judge_and_report_free_of_mitsuba_and_run():
    files = module_files()
    packages = {m for m, p in files.items() if _is_package(p)}
    studies = {m.rpartition(".")[0] for m in files if study_part(m, packages)}
    assert {"steradian.compare.validation", "steradian.compare.shading", "steradian.compare.gallery"} <= studies
    assert study_violations({m: p.read_text() for m, p in files.items()}, packages) == []


def test_study_checker_catches_each_way_of_breaking_the_rule():
    # negative control: a made-up study whose modules break the rule in each way; good.* and the
    # drjit import inside fine.f (not run at import) are the controls that pass
    c = "steradian.compare"
    sources = {
        c: "", f"{c}.demo": "from .run import go\n", f"{c}.study_render": "import mitsuba as mi\n",
        f"{c}.helper": "import drjit as dr\n", f"{c}.fine": "import numpy as np\ndef f():\n    import drjit\n",
        f"{c}.demo.cases": "X = 1\n",
        f"{c}.demo.run": "from ..study_render import render\nfrom .judge import verdict\n",
        f"{c}.demo.judge": "import numpy as np\nfrom .. import helper\nfrom .. import fine\n",
        f"{c}.demo.report": "from .judge import verdict\ndef page():\n    import mitsuba\n    from . import run\n",
        f"{c}.demo.extra": "",
        f"{c}.good": "", f"{c}.good.judge": "from .cases import X\n", f"{c}.good.cases": "X = 1\n",
        f"{c}.good.report": "from .judge import X\nfrom .. import fine\n",
    }
    packages = {c, f"{c}.demo", f"{c}.good"}
    assert study_violations(sources, packages) == [
        f"{c}.demo.extra: a study module that is none of cases, run, judge, report (name its part in PART_OF)",
        f"{c}.demo.judge loads {c}.helper at import (Mitsuba or Dr.Jit)",
        f"{c}.demo.report imports mitsuba",
        f"{c}.demo.report imports {c}.demo.run (run side)",
        f"{c}.demo.report loads {c}.helper at import (Mitsuba or Dr.Jit)",  # through its judge
    ]
    # a report that reaches study_render through a shared module at import is caught too
    sources[f"{c}.good.report"] = "from .. import relay\n"
    sources[f"{c}.relay"] = "from . import study_render\n"
    assert study_violations(sources, packages) == [
        f"{c}.demo.extra: a study module that is none of cases, run, judge, report (name its part in PART_OF)",
        f"{c}.demo.judge loads {c}.helper at import (Mitsuba or Dr.Jit)",
        f"{c}.demo.report imports mitsuba",
        f"{c}.demo.report imports {c}.demo.run (run side)",
        f"{c}.demo.report loads {c}.helper at import (Mitsuba or Dr.Jit)",
        f"{c}.good.report loads {c}.study_render at import (run side)",
    ]


# --- docs/architecture.md names every module ---------------------------------------------------------

DOC = ROOT / "docs" / "architecture.md"
_FOLDER = re.compile(r"`([A-Za-z0-9_./]+/)`")
_FIRST_CELL = re.compile(r"^\|\s*([^|]*)\|")


def documented_modules(text: str) -> tuple[list[str], list[str]]:
    """(file paths named by the table rows of ``text``, rows that name more or less than one file).

    A section (``###`` heading) names its folder as the heading's last backticked ``folder/``; a row
    of its tables names one file in backticks in its first cell, relative to that folder (``.py``
    added to a plugin's type name). Sections without a folder are not module tables."""
    folder, named, bad = None, [], []
    for line in text.splitlines():
        if line.startswith("#"):
            found = _FOLDER.findall(line) if line.startswith("###") else []
            folder = found[-1] if found else None
            continue
        cell = _FIRST_CELL.match(line)
        if folder is None or not cell or set(cell.group(1).strip()) <= set("- "):
            continue
        names = re.findall(r"`([^`]+)`", cell.group(1))
        if not names:  # the header row
            continue
        if len(names) != 1:
            bad.append(line)
            continue
        name = names[0] if names[0].endswith(".py") else names[0] + ".py"
        named.append(folder + name)
    return named, bad


def doc_problems(text: str, files: list[str]) -> list[str]:
    named, bad = documented_modules(text)
    out = [f"row names {len(re.findall(r'`[^`]+`', _FIRST_CELL.match(b).group(1)))} files: {b[:60]}" for b in bad]
    out += [f"{f}: no row" for f in sorted(set(files) - set(named))]
    out += [f"{f}: a row, but no such module" for f in sorted(set(named) - set(files))]
    out += [f"{f}: {named.count(f)} rows" for f in sorted(set(named)) if named.count(f) > 1]
    return out


def test_architecture_doc_names_every_module():
    files = [p.relative_to(ROOT).as_posix() for p in module_files().values()]
    assert doc_problems(DOC.read_text(), files) == []


def test_doc_checker_catches_a_missing_a_stale_and_a_shared_row():
    # negative control: a made-up doc and module set
    doc = textwrap.dedent("""\
        ### The core: `steradian/`

        | module | what |
        | --- | --- |
        | `render.py` | rendering |
        | `old.py` | gone |
        | `a.py`, `b.py` | two in one row |

        Luminaires, `luminaires/`:

        | module | what |
        | --- | --- |
        | `luminaires/files.py` | files |

        ### Plugins: `plugins/`

        | plugin | kind | what |
        | --- | --- | --- |
        | `phong` | bsdf | modified Phong |

        ### Everything else

        | folder | what |
        | --- | --- |
        | `scenes/` | not a module |
        """)
    files = ["steradian/render.py", "steradian/luminaires/files.py", "steradian/new.py", "plugins/phong.py",
             "steradian/a.py", "steradian/b.py"]
    assert doc_problems(doc, files) == ["row names 2 files: | `a.py`, `b.py` | two in one row |",
                                        "steradian/a.py: no row", "steradian/b.py: no row",
                                        "steradian/new.py: no row", "steradian/old.py: a row, but no such module"]
    fixed = doc.replace("| `old.py` | gone |", "| `new.py` | new |").replace(
        "| `a.py`, `b.py` | two in one row |", "| `a.py` | a |\n| `b.py` | b |")
    assert doc_problems(fixed, files) == []

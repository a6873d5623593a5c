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

Each rule has a negative control: the checker is run on a small made-up
module set that breaks it.
"""

from __future__ import annotations

import ast
import textwrap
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

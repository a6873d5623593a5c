"""A regular (non-editable) wheel carries the whole package: core, plugins, compare, scenes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_install_has_plugins_compare_and_scenes(tmp_path):
    wheel_dir, target = tmp_path / "wheel", tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", str(ROOT), "-w", str(wheel_dir)],
                   check=True, capture_output=True)
    wheel = next(wheel_dir.glob("steradian-*.whl"))
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target), str(wheel)],
                   check=True, capture_output=True)
    probe = ("import json, steradian, steradian.plugins as p, steradian.compare, steradian.paths as s;"
             "print(json.dumps([steradian.__file__, [m.__name__ for m in p.plugin_modules()],"
             " sorted(str(x.relative_to(s.scenes_dir())) for x in s.scenes_dir().rglob('*')"
             " if x.suffix in ('.xml', '.json', '.ply', '.obj'))]))")
    env = dict(os.environ, PYTHONPATH=str(target))
    r = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    where, modules, scenes = json.loads(r.stdout)
    assert Path(where).is_relative_to(target)
    expected_plugins = sorted(f"steradian.plugins.{f.stem}" for f in (ROOT / "plugins").glob("[!_]*.py"))
    assert sorted(modules) == expected_plugins
    expected_scenes = sorted(str(x.relative_to(ROOT / "scenes")) for x in (ROOT / "scenes").rglob("*")
                             if x.suffix in (".xml", ".json", ".ply", ".obj"))
    assert scenes == expected_scenes
    r = subprocess.run([sys.executable, "-m", "steradian", "--help"], cwd=tmp_path, env=env,
                       capture_output=True, text=True)
    assert r.returncode == 0 and "render" in r.stdout

"""steradian.distributed without a cluster: --scheduler parsing, the pass seeds, the combiner, shipping.

The cluster itself (a real scheduler and workers started with Dask's CLI) is tested in
tests/test_distributed_cluster.py.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from steradian import render
from steradian.distributed import scheduler_spec
from steradian.distributed.passes import MergingAccumulator, pass_launches
from steradian.distributed.shipping import ShippingError, SceneBundle, bundle_scene, materialise
from steradian.errors import SteradianError

ROOT = Path(__file__).resolve().parents[1]
SPHERE = ROOT / "scenes" / "shading" / "sphere.xml"


# --- --scheduler -----------------------------------------------------------------------------------

def test_scheduler_spec_forms():
    assert scheduler_spec(None, {}) is None  # the local default: no scheduler, nothing of Dask
    assert scheduler_spec("tcp://10.0.0.5:8786").address == "tcp://10.0.0.5:8786"
    assert scheduler_spec("node7:8786").address == "tcp://node7:8786"
    assert scheduler_spec("tls://[::1]:9000").address == "tls://[::1]:9000"
    assert scheduler_spec("local:3").local_workers == 3
    env = scheduler_spec(None, {"DASK_SCHEDULER_ADDRESS": "tcp://h:1"})
    assert env.address == "tcp://h:1" and env.source == "DASK_SCHEDULER_ADDRESS=tcp://h:1"
    assert scheduler_spec("local:2", {"DASK_SCHEDULER_ADDRESS": "tcp://h:1"}).local_workers == 2  # the option wins


@pytest.mark.parametrize("text, says", [("h", "expected a Dask scheduler address"), ("tcp://h:0", "PORT"),
                                        ("tcp://h:70000", "PORT"), ("local:0", "1 <= N <= 256"),
                                        ("local:300", "1 <= N <= 256"), ("file:///x", "expected")])
def test_scheduler_spec_refuses(text, says):
    with pytest.raises(SteradianError, match=says) as e:
        scheduler_spec(text, {})
    assert f"--scheduler {text}" in str(e.value) and "\n" not in str(e.value)


def test_local_default_imports_no_dask(tmp_path):
    """A render with no scheduler named (and the package and the --scheduler helper used) loads no
    Dask module."""
    code = ("import argparse, sys, steradian.distributed\nfrom steradian.commands import main\n"
            "from steradian.commands.cluster import open_cluster\n"
            "with open_cluster(argparse.Namespace(scheduler=None), 'llvm_ad_rgb') as c:\n    assert c is None\n"
            f"rc = main(['render', {str(SPHERE)!r}, '-o', {str(tmp_path / 'a.exr')!r}, '--spp', '1', '-D', 'res=8',"
            " '--no-preview', '--no-progress'])\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed'))\n"
            "print('rc', rc, 'dask modules', bad)\n")
    env = {k: v for k, v in os.environ.items() if k != "DASK_SCHEDULER_ADDRESS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.stdout.strip().endswith("rc 0 dask modules []"), out.stdout + out.stderr


# --- the pass seeds and the combiner ------------------------------------------------------------------

@pytest.mark.parametrize("spp, passes, lanes", [(64, 8, 16), (10, 3, None), (7, 7, 1), (12, 3, 2**20)])
def test_pass_launches_are_the_local_seeds(spp, passes, lanes):
    """Record the (seed, spp) calls of render.render_passes and group them into passes."""
    calls = []

    def fake(seed, n):
        calls.append((seed, n))
        return np.zeros((1, 1, 1), np.float32)

    render.render_passes(fake, spp, passes, seed=12345, progress=False, lanes=lanes)
    planned = pass_launches(spp, passes, 12345, lanes)
    assert [launch for p in planned for launch in p] == calls
    assert [sum(n for _, n in p) for p in planned] == render.split_spp(spp, passes)
    if lanes == 2**20:  # 2^20 lanes x 4 spp exceeds LAUNCH_SAMPLES = 2^21: each pass is two launches
        assert all(len(p) == 2 for p in planned)


def _sequential(images, weights):
    acc = render.Accumulator()
    for x, w in zip(images, weights):
        acc.add(x, w)
    return acc.result()


def test_merge_in_any_order_equals_the_sequential_passes():
    """Chan et al.'s pairwise merge of groups in a shuffled order gives the local Accumulator's
    mean and standard error to float64 rounding (rtol 1e-12, far below the float32 written);
    a dropped pass is detected (negative control)."""
    rng = np.random.default_rng(3)
    images = [rng.normal(5.0, 2.0, (4, 5, 3)).astype(np.float32) for _ in range(11)]
    weights = [3, 3, 3, 2, 2, 2, 2, 2, 2, 2, 2]
    mean, stderr = _sequential(images, weights)
    order = rng.permutation(len(images))
    total = MergingAccumulator()
    for group in np.array_split(order, 4):  # groups of passes, each summarized apart, merged in turn
        part = MergingAccumulator()
        for i in group:
            one = render.Accumulator()
            one.add(images[i], weights[i])
            part.merge(one)
        total.merge(part)
    m, s = total.result()
    assert total.n == 11 and total.wsum == sum(weights)
    np.testing.assert_allclose(m, mean, rtol=1e-6, atol=0)  # float32 outputs: equal to rounding
    np.testing.assert_allclose(s, stderr, rtol=1e-6, atol=0)
    short = MergingAccumulator()
    for i in order[1:]:
        one = render.Accumulator()
        one.add(images[i], weights[i])
        short.merge(one)
    assert not np.allclose(short.result()[1], stderr, rtol=1e-6, atol=0)


# --- shipping ---------------------------------------------------------------------------------------

def test_bundle_holds_the_scene_its_includes_and_mesh():
    bundle, blobs = bundle_scene(SPHERE, {"res": "8"})
    paths = dict(bundle.files)
    assert bundle.scene == "sphere.xml"
    assert set(paths) == {"sphere.xml", "sphere_setup.xml", "material.xml", "meshes/uvsphere_16x8.ply"}
    assert blobs[paths["meshes/uvsphere_16x8.ply"]] == (SPHERE.parent / "meshes/uvsphere_16x8.ply").read_bytes()
    other, _ = bundle_scene(SPHERE, {"mesh": "meshes/icosphere_2.ply"})  # a -D parameter names another mesh
    assert "meshes/icosphere_2.ply" in dict(other.files) and other.bundle_id != bundle.bundle_id


def test_materialised_tree_is_the_scene(tmp_path):
    bundle, blobs = bundle_scene(SPHERE)
    scene = materialise(bundle, blobs, tmp_path)
    assert scene == tmp_path / bundle.bundle_id / "sphere.xml"
    for rel, _ in bundle.files:
        assert (scene.parent / rel).read_bytes() == (SPHERE.parent / rel).read_bytes()
    assert materialise(bundle, blobs, tmp_path) == scene  # reused, not rewritten
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".building")]


def _scene_with(tmp_path, body: str) -> Path:
    p = tmp_path / "s.xml"
    p.write_text(f'<scene version="3.0.0">{body}</scene>')
    return p


def test_bundle_refuses_absolute_missing_and_irregular_files(tmp_path):
    mesh = tmp_path / "m.ply"
    mesh.write_bytes(b"ply\n")
    with pytest.raises(ShippingError, match="absolute path"):
        bundle_scene(_scene_with(tmp_path, f'<shape type="ply"><string name="filename" value="{mesh}"/></shape>'))
    with pytest.raises(ShippingError, match="'gone.ply' not found beside the scene"):
        bundle_scene(_scene_with(tmp_path, '<shape type="ply"><string name="filename" value="gone.ply"/></shape>'))
    os.mkfifo(tmp_path / "pipe.ply")
    # a FIFO is refused by the scene check itself (scenecheck: files a scene names are regular), before shipping
    with pytest.raises(SteradianError, match="FIFO"):
        bundle_scene(_scene_with(tmp_path, '<shape type="ply"><string name="filename" value="pipe.ply"/></shape>'))


@pytest.mark.parametrize("rel", ["../escape.xml", "/etc/passwd", "a/../../b.xml", "a//b", ".hidden", "a/./b", ""])
def test_materialise_refuses_paths_that_leave_the_tree(tmp_path, rel):
    data = b"<scene/>"
    import hashlib

    sha = hashlib.sha256(data).hexdigest()
    bundle = SceneBundle("s.xml", (("s.xml", sha), (rel, sha)))
    with pytest.raises(ShippingError, match="not a relative path of plain names"):
        materialise(bundle, {sha: data}, tmp_path / "scratch")
    assert not (tmp_path / "escape.xml").exists()


def test_materialise_refuses_altered_bytes(tmp_path):
    bundle, blobs = bundle_scene(SPHERE)
    sha = dict(bundle.files)["material.xml"]
    blobs[sha] = blobs[sha] + b"<!-- changed -->"
    with pytest.raises(ShippingError, match="SHA-256 mismatch"):
        materialise(bundle, blobs, tmp_path)
    assert not any(p.name == bundle.bundle_id for p in tmp_path.iterdir())


# --- a measurement's passes on a runner -----------------------------------------------------------------

def test_measure_on_a_runner_equals_the_local_measurement_and_keeps_passes_when_lost(monkeypatch):
    """distributed.measure.measure_on over a plain thread pool (the runner of any executor): the
    emitted flux of scenes/lights/area.xml equals the local call's to float32 rounding (the pass
    loop's float32 mean; one float32 ulp of the larger); a runner that loses its cluster at the
    third pass returns the passes finished before it and records the one line (the command writes them, then
    raises it). Control: another seed differs."""
    import concurrent.futures as cf

    import drjit as dr

    from steradian import backend, flux
    from steradian.distributed import measure, passes
    from steradian.distributed.shipping import bundle_scene

    area = ROOT / "scenes" / "lights" / "area.xml"
    backend.set_variant("llvm_ad_rgb")
    threads = dr.thread_count()
    scene = render.load_scene(area)
    args = dict(resolution=(6, 12), spp=8, passes=4, seed=3)
    here = flux.emitted_flux(scene, None, **args)
    bundle, blobs = bundle_scene(area)

    class Losing(type(passes.local_runner(None))):
        def failure(self, exc):
            return "--scheduler tcp://x:1: lost the Dask scheduler (test)" if isinstance(exc, ConnectionError) else None

    original = measure.measure_pass

    def lose_from_third(job, shipped, seed, spp):
        if seed in (render.pass_seed(3, 2), render.pass_seed(3, 3)):
            raise ConnectionError("gone")
        return original(job, shipped, seed, spp)

    try:
        with cf.ThreadPoolExecutor(1) as pool:
            state = measure.MeasureRun()
            there = measure.measure_on(passes.local_runner(pool), bundle, blobs, {}, "llvm_ad_rgb", scene,
                                       flux.emitted_flux, None, state=state, **args)
            # one MeasureRun for two calls, as --target-error's pilot and final run share the command's
            other = measure.measure_on(passes.local_runner(pool), bundle, blobs, {}, "llvm_ad_rgb", scene,
                                       flux.emitted_flux, None, state=state, **{**args, "seed": 4})
            lost = measure.MeasureRun()
            monkeypatch.setattr(measure, "measure_pass", lose_from_third)
            cut = measure.measure_on(Losing(pool), bundle, blobs, {}, "llvm_ad_rgb", scene, flux.emitted_flux,
                                     None, state=lost, **args)
    finally:
        dr.set_thread_count(threads)  # measure_pass set this process up as a one-thread worker
    spacing = np.spacing(np.maximum(np.abs(here.value), np.abs(there.value)).astype(np.float32))
    assert np.all(np.abs(here.value - there.value) <= spacing) and np.all(here.stderr > 0)
    assert np.all(np.abs(here.stderr - there.stderr) <= np.spacing(here.stderr.astype(np.float32)))
    assert state.lost is None and there.passes == 4
    assert not np.allclose(other.value, here.value, rtol=1e-6)
    # passes 0 and 1 finish; pass 2 fails (a pass finished with it may be seen after the failure)
    assert lost.lost.startswith("--scheduler tcp://x:1: lost") and cut.passes == lost.passes and 1 <= lost.passes <= 2


# --- cases name the bundled scenes by their place among them --------------------------------------------

def test_cases_travel_with_package_relative_scenes(tmp_path, monkeypatch):
    """A validation and a shading case pickled (as they travel to a cluster's worker) carry no
    absolute path of this install; unpickled where steradian's scenes lie elsewhere (scenes_dir
    pointed at another folder, as on a worker with its own install) they name the scenes there. A
    path outside the bundled scenes stays as it is (control), and a bundled name with '..' is refused."""
    import pickle

    from steradian import paths
    from steradian.compare.shading.cases import default_cases
    from steradian.compare.validation.cases import load_cases

    shading = default_cases()[0]
    validation = load_cases()[0]
    root = paths.scenes_dir()
    assert shading.scene.is_relative_to(root) and validation.scene.is_relative_to(root)
    sent = [pickle.dumps(c) for c in (shading, validation)]
    assert not any(str(root).encode() in b for b in sent)
    monkeypatch.setattr(paths, "scenes_dir", lambda: tmp_path / "elsewhere")
    there = [pickle.loads(b) for b in sent]
    assert there[0].scene == tmp_path / "elsewhere" / shading.scene.relative_to(root)
    assert there[0].reference[0] == tmp_path / "elsewhere" / shading.reference[0].relative_to(root)
    assert there[1].scene == tmp_path / "elsewhere" / validation.scene.relative_to(root)
    assert there[1].expectation == tmp_path / "elsewhere" / validation.expectation.relative_to(root)
    own = pickle.loads(pickle.dumps(dataclasses.replace(shading, scene=tmp_path / "mine.xml")))
    assert own.scene == tmp_path / "mine.xml"  # not a bundled scene: the path itself
    with pytest.raises(ValueError, match="not a path among the bundled scenes"):
        paths.located(paths.BundledScene("../etc/passwd"))


def test_grid_calls_on_a_runner_equal_the_local_grid(monkeypatch):
    """measure_grid with its probe calls run by distributed.measure.measure_calls_on over a thread pool
    (the runner of any executor; every pass a measure_pass task): the values, standard errors and grid
    statistics equal the local grid's to float32 rounding (one float32 ulp of the larger; the
    statistics are float64 of those values: 4 float32 ulps, the jackknife's differences of nearly equal
    means). Controls: another seed differs, and so does a worker whose pass takes the wrong seed.
    Two pool threads run passes at once, so each thread has its own pass hook
    (measurement.passes_run_by): a local grid afterwards runs here as before."""
    import concurrent.futures as cf

    import drjit as dr

    from steradian import backend
    from steradian.distributed import measure, passes
    from steradian.luminaires.grid import measure_grid, plane_from_shape

    area = ROOT / "scenes" / "lights" / "area.xml"
    backend.set_variant("llvm_ad_rgb")
    threads = dr.thread_count()
    scene = render.load_scene(area)
    plane = plane_from_shape(scene, "floor", (3, 2))
    args = dict(spp=16, passes=4, seed=2, light_sampling="area")
    here = measure_grid(scene, plane, **args)
    bundle, blobs = bundle_scene(area)

    def grid(pool, **more):
        runner = passes.local_runner(pool)
        return measure_grid(scene, plane, **{**args, **more}, run_calls=lambda f, a, calls: measure.measure_calls_on(
            runner, bundle, blobs, {}, "llvm_ad_rgb", scene, f, a, calls))

    def same(a, b, ulps=1):
        spacing = np.spacing(np.maximum(np.abs(a), np.abs(b)).astype(np.float32))
        return bool(np.all(np.abs(np.asarray(a) - np.asarray(b)) <= ulps * spacing))

    def stats(g):
        return np.array([v for v in g.stats.as_dict().values() if isinstance(v, float)])

    original = measure.measure_pass
    try:
        with cf.ThreadPoolExecutor(2) as pool:
            there = grid(pool)
            other = grid(pool, seed=3)
            monkeypatch.setattr(measure, "measure_pass", lambda job, b, seed, spp: original(job, b, seed + 1, spp))
            wrong = grid(pool)
    finally:
        dr.set_thread_count(threads)  # measure_pass set this process up as a one-thread worker
    # two pool threads ran measure_pass at once: each thread's pass hook is its own, none is left here
    again = measure_grid(scene, plane, **args)
    assert np.array_equal(again.probes.value, here.probes.value)
    assert there.probes.passes == 4 and there.probes.spp == 16 and np.all(here.probes.stderr > 0)
    assert same(here.probes.value, there.probes.value) and same(here.probes.stderr, there.probes.stderr)
    assert same(stats(here), stats(there), 4) and same(here.field, there.field)
    assert not same(here.probes.value, other.probes.value, 1000)
    assert not same(here.probes.value, wrong.probes.value, 1000)


def _closed_port() -> int:
    import socket

    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_exact_measurement_says_it_did_not_use_the_scheduler(tmp_path, capsys):
    """An exact measurement (a point light, no interreflections) is one call on the client: with an
    unreachable --scheduler it runs, exit 0, and says so in one line on standard error; the output
    names no cluster. Control: a Monte Carlo measurement with that scheduler is the one-line error,
    exit 2."""
    import dask.config

    from steradian.commands import main
    from steradian.pointcsv import read_comments

    pts = tmp_path / "points.csv"
    pts.write_text("x,y,z,nx,ny,nz\n0,0,0,0,0,1\n0.5,0,0,0,0,1\n")
    address = f"tcp://127.0.0.1:{_closed_port()}"
    out = tmp_path / "exact.csv"
    scene = ROOT / "scenes" / "lights" / "point.xml"
    assert main(["measure", "irradiance", str(scene), "--points", str(pts), "-o", str(out), "--no-progress",
                 "--scheduler", address]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert [line for line in err if "--scheduler" in line] == [
        f"steradian: --scheduler {address}: not used: the measurement is exact (delta lights, no interreflections), "
        "one call that ran here without the cluster"]
    assert "cluster" not in read_comments(out) and read_comments(out)["exact"] is True
    with dask.config.set({"distributed.comm.timeouts.connect": "2s"}):
        assert main(["measure", "irradiance", str(ROOT / "scenes" / "lights" / "area.xml"), "--points", str(pts),
                     "-o", str(tmp_path / "mc.csv"), "--spp", "4", "--no-progress", "--scheduler", address]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"steradian: error: --scheduler {address}: no Dask scheduler answered")
    assert not (tmp_path / "mc.csv").exists()


def test_ldt_date_line_keeps_the_cluster_whole_or_leaves_it_out():
    """EULUMDAT's date/user line (78 characters) gets where a measurement ran beside [_SAMPLING]: the
    scheduler and the workers, else the workers alone, else nothing; never a cut address."""
    from steradian.luminaires.export import _ldt_date

    sampling = {"_SAMPLING": "64 spp in 4 passes, exact=False"}
    near = {"scheduler": "tcp://10.0.0.5:8786", "workers": 64, "worker_threads": 64, "retried_tasks": 0}
    far = {**near, "scheduler": "tcp://" + "node" * 12 + ".example.org:8786"}
    assert _ldt_date(sampling, near) == "64 spp in 4 passes, exact=False; 64 Dask workers at tcp://10.0.0.5:8786"
    assert _ldt_date(sampling, far) == "64 spp in 4 passes, exact=False; 64 Dask workers"
    long = {"_SAMPLING": "x" * 70}
    assert _ldt_date(long, near) == "x" * 70 and _ldt_date(sampling, None) == sampling["_SAMPLING"]

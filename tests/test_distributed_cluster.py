"""steradian on a real Dask cluster: a scheduler and two workers started with Dask's CLI from this venv.

Each process runs in its own scratch folder and session and is stopped by its id at the end. What
is shown: a render and atlas cells equal to the local run; a worker SIGKILLed mid-sweep leaves the
result unchanged and the rerun tasks are counted; Ctrl-C cancels the queued tasks on the cluster;
a scene in a folder the worker cannot see (a tmpfs mounted over it in the worker's own mount
namespace) renders; an unreachable scheduler is one line and exit 2.

Equality of renders: the passes are rendered from the same seeds (``pass_launches``) and only the
float64 order in which they are combined differs, so each float32 value written may differ by its
rounding alone: at most one float32 ulp (``np.spacing``) of the larger of the two. A render with
another seed differs far beyond that (the negative control).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from steradian import backend, exr, render
from steradian.distributed import scheduler_spec
from steradian.distributed.passes import render_layers_on
from steradian.distributed.shipping import bundle_scene

import distributed  # noqa: E402 - a dependency (pyproject.toml): missing, the module fails rather than skips
from steradian.distributed.cluster import connect  # noqa: E402

pytestmark = pytest.mark.xdist_group("dask-cluster")  # one cluster for the module (--dist loadgroup)

ROOT = Path(__file__).resolve().parents[1]
DASK = Path(sys.executable).parent / "dask"
VARIANT = "llvm_ad_rgb"
SPHERE = ROOT / "scenes" / "shading" / "sphere.xml"
PARAMS = {"res": "24"}


class Processes:
    """Processes this test module started, each in its own session; stopped by id."""

    def __init__(self):
        self.procs: list[subprocess.Popen] = []

    def start(self, cmd: list, folder: Path, log: str) -> subprocess.Popen:
        env = {k: v for k, v in os.environ.items() if k != "DASK_SCHEDULER_ADDRESS"}
        with open(folder / log, "wb") as out:
            p = subprocess.Popen([str(c) for c in cmd], cwd=folder, stdout=out, stderr=subprocess.STDOUT, env=env,
                                 start_new_session=True)
        self.procs.append(p)
        return p

    def scheduler(self, folder: Path) -> str:
        folder.mkdir(parents=True, exist_ok=True)
        sf = folder / "scheduler.json"
        self.start([DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", sf],
                   folder, "scheduler.log")
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                return json.loads(sf.read_text())["address"]
            except (OSError, ValueError, KeyError):
                time.sleep(0.2)
        raise RuntimeError(f"no scheduler file after 60 s: {(folder / 'scheduler.log').read_text()[-2000:]}")

    def worker(self, address: str, folder: Path, prefix: tuple = ()) -> subprocess.Popen:
        (folder / "local").mkdir(parents=True, exist_ok=True)
        return self.start([*prefix, DASK, "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                           "--local-directory", folder / "local"], folder, "worker.log")

    def stop(self) -> None:
        for p in reversed(self.procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in reversed(self.procs):
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=5)


def _wait_workers(address: str, n: int, timeout: float = 120) -> None:
    with distributed.Client(address, timeout=30) as client:
        client.wait_for_workers(n, timeout=timeout)


@pytest.fixture(scope="module")
def scheduler_address(tmp_path_factory):
    base = tmp_path_factory.mktemp("dask")
    procs = Processes()
    try:
        address = procs.scheduler(base / "scheduler")
        for i in (1, 2):
            procs.worker(address, base / f"worker{i}")
        _wait_workers(address, 2)
        yield address
    finally:
        procs.stop()


@pytest.fixture(scope="module")
def local_sphere():
    """The sphere rendered locally (this process): 8 passes of 4 spp, seed 7."""
    backend.set_variant(VARIANT)
    scene = render.load_scene(SPHERE, PARAMS)
    res, layers = render.render_layers(scene, ["radiance"], 32, 8, 7, progress=False)
    return scene, layers


def _distributed_sphere(cluster, scene, seed=7, spp=32, passes=8, path=SPHERE, progress=None):
    bundle, blobs = bundle_scene(path, PARAMS)
    w, h = render.film_pixels(scene.sensors()[0])
    return render_layers_on(cluster, bundle, blobs, PARAMS, VARIANT, ["radiance"], spp, passes, seed, w * h,
                            progress=progress)


def _equal_to_rounding(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.all(np.abs(a - b) <= np.spacing(np.maximum(np.abs(a), np.abs(b)).astype(np.float32))))


def _assert_same_render(local: dict, got: dict) -> None:
    assert set(got) == set(local) == {"radiance", "radiance_stderr"}
    for name in local:
        assert got[name].dtype == np.float32 and got[name].shape == local[name].shape
        assert _equal_to_rounding(local[name], got[name]), name


def test_render_equals_the_local_run(scheduler_address, local_sphere):
    scene, local = local_sphere
    with connect(scheduler_spec(scheduler_address), VARIANT) as cluster:
        res, layers = _distributed_sphere(cluster, scene)
        header = cluster.header()
        other, _ = _distributed_sphere(cluster, scene, seed=8)  # negative control: another seed
    _assert_same_render(local, layers)
    assert res.passes_done == 8 and res.spp_done == 32 and not res.interrupted
    assert header["workers"] == 2 and header["scheduler"] == scheduler_address and header["retried_tasks"] == 0
    assert not _equal_to_rounding(local["radiance"], other.mean)


def _render_argv(scene: Path, out: Path, *extra) -> list[str]:
    """steradian render of the sphere in 4 passes of 7 spp of multijitter, each pass two launches
    (multijitter runs 6 of 7, then 1: :func:`steradian.samplers.launch_counts`), so that the sampler
    swapped in on the workers and the launch seeds are those of the local run; two photometric layers
    (their passes are float64, converted per launch: a worker must not round them to float32)."""
    return [str(x) for x in ("render", scene, "-D", "res=24", "--spp", 28, "--passes", 4, "--sampler-type",
                             "multijitter", "--quantity", "radiance,irradiance", "--photometric", "--seed", 7,
                             "--no-progress", "--no-preview", "-o", out, *extra)]


@pytest.fixture(scope="module")
def local_exr(tmp_path_factory):
    """The sphere rendered by the command in this process (no scheduler)."""
    from steradian.commands import main

    out = tmp_path_factory.mktemp("local") / "local.exr"
    env = os.environ.pop("DASK_SCHEDULER_ADDRESS", None)
    try:
        assert main(_render_argv(SPHERE, out)) == 0
    finally:
        if env is not None:
            os.environ["DASK_SCHEDULER_ADDRESS"] = env
    return exr.read(out)


def _assert_same_exr(local, got) -> None:
    """Every layer, in the same order, equal to float32 rounding (the heavy-tail flags exactly: the same
    passes' statistics in another float64 order); the header the same but for the cluster and the timing."""
    assert list(got.layers) == list(local.layers) == ["luminance", "illuminance", "luminance_stderr",
                                                      "illuminance_stderr", "luminance_stderr_reliable"]
    for name, layer in local.layers.items():
        assert got.layers[name].data.dtype == np.float32
        assert _equal_to_rounding(layer.data, got.layers[name].data), name
    assert np.array_equal(got.layers["luminance_stderr_reliable"].data, local.layers["luminance_stderr_reliable"].data)
    differ = {k for k in set(local.header) | set(got.header) if str(local.header.get(k)) != str(got.header.get(k))}
    assert differ <= {"cluster", "render_seconds", "scene"} and "cluster" in differ


def test_render_command_on_the_cluster_equals_the_local_run(scheduler_address, local_exr, tmp_path, monkeypatch):
    """steradian render with DASK_SCHEDULER_ADDRESS set (as Dask's own commands read it): the same
    layers as the local command to float32 rounding, and the header says where it ran; another seed
    differs (the negative control)."""
    from steradian.commands import main

    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", scheduler_address)
    assert main(_render_argv(SPHERE, tmp_path / "dask.exr")) == 0
    assert main(_render_argv(SPHERE, tmp_path / "other.exr", "--seed", 8)) == 0
    got = exr.read(tmp_path / "dask.exr")
    _assert_same_exr(local_exr, got)
    assert got.header["cluster"] == {"scheduler": scheduler_address, "workers": 2, "worker_threads": 2,
                                     "retried_tasks": 0}
    other = exr.read(tmp_path / "other.exr").layers["luminance"].data
    assert not _equal_to_rounding(local_exr.layers["luminance"].data, other)


AREA = ROOT / "scenes" / "lights" / "area.xml"  # an area light over a floor, a sphere and a cube: Monte Carlo


def _measure(*argv, scheduler=None, capsys=None) -> str:
    from steradian.commands import main

    extra = ("--scheduler", scheduler) if scheduler else ()
    capsys.readouterr()
    assert main([str(a) for a in (*argv, "--no-progress", *extra)]) == 0
    return capsys.readouterr()


def test_measure_irradiance_on_the_cluster_equals_the_local_run(scheduler_address, tmp_path, capsys):
    """measure irradiance --points --scheduler: every point's value and standard error equal to the
    local run's to float32 rounding (the CSV writes float32 in 9 digits), the cluster in its header;
    another seed differs (the negative control)."""
    from steradian.pointcsv import read_comments

    rng = np.random.default_rng(5)
    pts = tmp_path / "points.csv"
    rows = [f"{x:.4f},{y:.4f},0,0,0,1" for x, y in rng.uniform(-0.8, 0.8, (12, 2))]
    pts.write_text("x,y,z,nx,ny,nz\n" + "\n".join(rows) + "\n")

    def run(name, *extra, scheduler=None):
        out = tmp_path / name
        _measure("measure", "irradiance", AREA, "--points", pts, "--spp", 64, "--passes", 4, "--light-sampling",
                 "area", "-o", out, *extra, scheduler=scheduler, capsys=capsys)
        lines = [line for line in out.read_text().splitlines() if line and not line.startswith("#")]
        return np.float32([line.split(",")[6:] for line in lines[1:]]), read_comments(out)

    here, h_here = run("here.csv")
    there, h_there = run("there.csv", scheduler=scheduler_address)
    other, _ = run("other.csv", "--seed", 1, scheduler=scheduler_address)
    # Monte Carlo: standard errors (a point the cube shadows from the whole light has none)
    assert here.shape == (12, 6) and np.count_nonzero(here[:, 3] > 0) >= 6
    assert _equal_to_rounding(here, there)
    assert not _equal_to_rounding(here, other)
    assert h_there["cluster"]["workers"] == 2 and "cluster" not in h_here


def test_measure_flux_on_the_cluster_equals_the_local_run(scheduler_address, capsys):
    """measure flux --scheduler, emitted and received (--json): value and standard error equal to the
    local run's to float32 rounding, the cluster recorded; another seed differs (negative control)."""
    for extra in ((), ("--receiver", "floor")):
        def run(*more, scheduler=None):
            out = _measure("measure", "flux", AREA, *extra, "--spp", 16, "--passes", 4, "--resolution", "18x36",
                           "--json", *more, scheduler=scheduler, capsys=capsys)
            data = json.loads(out.out)
            return np.float32([data["flux"]["value"], data["flux"]["stderr"]]), data, out.err

        here, d_here, _ = run()
        there, d_there, err = run(scheduler=scheduler_address)
        other, _, _ = run("--seed", 3, scheduler=scheduler_address)
        assert np.all(here[1] > 0) and _equal_to_rounding(here, there), extra
        assert not _equal_to_rounding(here, other), extra
        assert d_there["cluster"]["scheduler"] == scheduler_address and "cluster" not in d_here
        assert f"ran on {scheduler_address}: 2 workers" in err


def test_measure_grid_on_the_cluster_equals_the_local_run(scheduler_address, tmp_path, capsys):
    """measure irradiance --grid --scheduler: every point's value and standard error and the grid's
    statistics (CSV header) equal to the local run's to float32 rounding (the statistics, float64 of
    float32 values: 4 float32 ulps), the cluster in its header; another seed differs (negative control)."""
    from steradian.pointcsv import read_comments

    def run(name, *extra, scheduler=None):
        out = tmp_path / name
        _measure("measure", "irradiance", AREA, "--grid", "floor", "4x3", "--spp", 32, "--passes", 4,
                 "--light-sampling", "area", "-o", out, *extra, scheduler=scheduler, capsys=capsys)
        lines = [line for line in out.read_text().splitlines() if line and not line.startswith("#")]
        h = read_comments(out)
        stats = np.float64([h[k] for k in sorted(h) if k.startswith("grid_") and isinstance(h[k], float)])
        return np.float32([line.split(",")[10:] for line in lines[1:]]), stats, h

    here, s_here, h_here = run("here.csv")
    there, s_there, h_there = run("there.csv", scheduler=scheduler_address)
    other, _, _ = run("other.csv", "--seed", 1, scheduler=scheduler_address)
    assert here.shape == (12, 6) and np.count_nonzero(here[:, 3] > 0) >= 6 and len(s_here) >= 8
    assert _equal_to_rounding(here, there)
    assert np.all(np.abs(s_here - s_there) <= 4 * np.spacing(np.abs(s_here).astype(np.float32)))
    assert not _equal_to_rounding(here, other)
    assert h_there["cluster"]["workers"] == 2 and "cluster" not in h_here and h_there["passes"] == 4
    assert (tmp_path / "there.png").is_file() and (tmp_path / "there.html").is_file()


def test_ies_ldt_and_preview_record_the_cluster(scheduler_address, tmp_path, capsys):
    """Where the other outputs have ``cluster``: an IES file's [_CLUSTER] keyword and a EULUMDAT file's
    date/user line (where steradian writes its [_SAMPLING] note) of measure intensity --scheduler name
    the scheduler and the workers, and so does a render preview's tEXt chunk (the EXR header's field
    as JSON); the same outputs of a local run name none (the control)."""
    from steradian import preview
    from steradian.commands import main

    def intensity(suffix, scheduler=None):
        out = tmp_path / f"{'there' if scheduler else 'here'}{suffix}"
        _measure("measure", "intensity", AREA, "--spp", 8, "--passes", 2, "--resolution", "9x12", "--no-diagram",
                 "-o", out, scheduler=scheduler, capsys=capsys)
        return out.read_text().splitlines()

    ies, ies_here = intensity(".ies", scheduler_address), intensity(".ies")
    cluster = [line for line in ies if line.startswith("[_CLUSTER]")]
    assert cluster == [f"[_CLUSTER] {scheduler_address}: 2 Dask workers (2 threads), 0 tasks rerun after lost workers"]
    assert not [line for line in ies_here if "_CLUSTER" in line]
    ldt, ldt_here = intensity(".ldt", scheduler_address), intensity(".ldt")
    assert ldt[11] == f"8 spp in 2 passes, exact=False; 2 Dask workers at {scheduler_address}"  # line 12: date/user
    assert ldt_here[11] == "8 spp in 2 passes, exact=False"
    for name, extra in (("there.exr", ("--scheduler", scheduler_address)), ("here.exr", ())):
        assert main([str(x) for x in ("render", SPHERE, "-D", "res=16", "--spp", 4, "--passes", 2, "--no-progress",
                                      "-o", tmp_path / name, *extra)]) == 0
    there, here = preview.png_text(tmp_path / "there.png"), preview.png_text(tmp_path / "here.png")
    assert json.loads(there["cluster"]) == exr.read(tmp_path / "there.exr").header["cluster"]
    assert json.loads(there["cluster"])["scheduler"] == scheduler_address and there["Software"] == "steradian"
    assert "cluster" not in here and here["Software"] == "steradian"


def _unfinished(cluster, prefix: str) -> list[str]:
    """The states of the tasks named ``prefix...`` the scheduler holds that are not finished."""
    return cluster.client.run_on_scheduler(
        lambda dask_scheduler: sorted(ts.state for k, ts in dask_scheduler.tasks.items()
                                      if str(k).startswith(prefix) and ts.state != "memory"))


def _points(tmp_path: Path, n: int = 3) -> Path:
    """``n`` points on the floor of scenes/lights/area.xml, facing up."""
    pts = tmp_path / "points.csv"
    xy = np.random.default_rng(2).uniform(-0.8, 0.8, (n, 2))
    pts.write_text("x,y,z,nx,ny,nz\n" + "".join(f"{x:.4f},{y:.4f},0,0,0,1\n" for x, y in xy))
    return pts


def test_ctrl_c_during_a_measure_cancels_its_queued_passes(scheduler_address, tmp_path, monkeypatch, capsys):
    """SIGINT to the client when the first of 48 passes of measure irradiance --scheduler arrives: the
    passes still queued are cancelled on the cluster (checked on the scheduler through the command's
    own connection, before it closes), the finished ones are written marked interrupted, exit 130."""
    from steradian.commands import main
    from steradian.distributed import measure
    from steradian.pointcsv import read_comments

    given, before, left, held = measure.merge_passes, [], [], []

    class Holding:
        """The cluster's executor, keeping every future it hands out: a pass dropped by the client
        alone would also leave the scheduler, so the futures are held to show the cancellation."""

        def __init__(self, executor):
            self.executor = executor

        def submit(self, *args, **kwargs):
            held.append(self.executor.submit(*args, **kwargs))
            return held[-1]

        def __getattr__(self, name):
            return getattr(self.executor, name)

    def interrupted(runner, tasks, *args, **kwargs):
        if len(tasks) != 48:  # the run's cost probe (options.planned_run): not the run
            return given(runner, tasks, *args, **kwargs)

        def sigint(done, total, spp):
            if done == 1:
                before.extend(_unfinished(runner, "measure_pass"))
                os.kill(os.getpid(), signal.SIGINT)

        executor, runner.executor = runner.executor, Holding(runner.executor)
        try:
            merged = given(runner, tasks, *args, **{**kwargs, "progress": sigint})
            time.sleep(0.5)  # the scheduler handles the cancellation
            left.extend(_unfinished(runner, "measure_pass"))
        finally:
            runner.executor = executor
        return merged

    monkeypatch.setattr(measure, "merge_passes", interrupted)
    out = tmp_path / "cut.csv"
    # passes of 2048 points x 512 spp: long enough that queued ones are still queued half a second later
    rc = main(["measure", "irradiance", str(AREA), "--points", str(_points(tmp_path, 2048)), "--spp", "24576",
               "--passes", "48", "--light-sampling", "area", "--no-progress", "--scheduler", scheduler_address,
               "-o", str(out)])
    assert rc == 130
    assert before  # the control: passes were queued or running when the interrupt came
    assert left == [] and len(held) == 48  # nothing of the run is queued or running on the cluster any more
    h = read_comments(out)
    assert h["interrupted"] is True and 1 <= h["passes"] < 48 and h["passes_planned"] == 48
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.csv", "points.csv"]


def _kill_scheduler_after(procs, done_at: int = 2):
    """A progress callback that SIGKILLs the test's scheduler once ``done_at`` passes have finished."""
    def kill_scheduler(done, total, spp):
        if done == done_at:
            os.killpg(procs.procs[0].pid, signal.SIGKILL)
    return kill_scheduler


def _run_losing_the_scheduler(procs, tmp_path: Path, capsys, argv: list[str]) -> tuple[int, str, str]:
    """``steradian argv --scheduler ADDRESS`` on a fresh scheduler and one worker (whose scheduler the
    caller's patch kills mid-run); checks that exactly one error line names the lost scheduler and
    returns the exit code, that line and the address."""
    import dask.config

    from steradian.commands import main

    try:
        address = procs.scheduler(tmp_path / "scheduler")
        procs.worker(address, tmp_path / "worker")
        _wait_workers(address, 1)
        capsys.readouterr()
        with dask.config.set({"distributed.comm.timeouts.connect": "3s"}):  # how long the client tries to reconnect
            rc = main(argv + ["--scheduler", address])
    finally:
        procs.stop()
    err = capsys.readouterr().err.strip().splitlines()
    lines = [line for line in err if line.startswith("steradian: error:")]
    assert len(lines) == 1 and lines[0].startswith(f"steradian: error: --scheduler {address}: lost the Dask scheduler")
    return rc, lines[0], address


def test_a_lost_scheduler_during_measure_is_one_line_with_the_finished_passes(tmp_path, monkeypatch, capsys):
    """measure irradiance --scheduler with the scheduler SIGKILLed after the second of 48 passes: one
    line naming the scheduler, exit 2, the finished passes written (renamed into place, no temporary
    file left), marked interrupted."""
    from steradian.distributed import measure
    from steradian.pointcsv import read_comments

    procs = Processes()
    given = measure.merge_passes

    def kill_after_two(runner, tasks, *args, **kwargs):
        if len(tasks) != 48:  # the run's cost probe (options.planned_run): not the run
            return given(runner, tasks, *args, **kwargs)
        return given(runner, tasks, *args, **{**kwargs, "progress": _kill_scheduler_after(procs)})

    monkeypatch.setattr(measure, "merge_passes", kill_after_two)
    folder = tmp_path / "out"
    folder.mkdir()
    out = folder / "lost.csv"
    pts = _points(tmp_path)
    rc, line, address = _run_losing_the_scheduler(procs, tmp_path, capsys, [
        "measure", "irradiance", str(AREA), "--points", str(pts), "--spp", "768", "--passes", "48",
        "--light-sampling", "area", "--no-progress", "-o", str(out)])
    assert rc == 2
    assert line.endswith("the passes that finished were written, marked interrupted")
    h = read_comments(out)
    assert h["interrupted"] is True and 2 <= h["passes"] < 48 and h["passes_planned"] == 48
    assert h["cluster"]["scheduler"] == address
    assert sorted(p.name for p in folder.iterdir()) == ["lost.csv"]  # no temporary file left


def _worker_killer(cluster):
    """A progress callback that SIGKILLs the cluster's first worker at its first call, and the list it
    appends that worker's address to."""
    pids, killed = cluster.client.run(os.getpid), []

    def kill_one(*progress):
        if not killed:
            address, pid = sorted(pids.items())[0]
            os.kill(pid, signal.SIGKILL)
            killed.append(address)

    return kill_one, killed


def _atlas_subset():
    """The first quick-atlas cell of every kind (each BSDF model and variant, each light), but the energy-
    compensated Cook-Torrance (its first cell builds tables for about 20 s): 21 cells."""
    from steradian.compare import stability

    seen, pick = set(), []
    for c in stability.all_cells("quick", 0):
        kind = (c.kind, c.method if c.kind == "bsdf" else c.light)
        if kind not in seen and "energy_compensation" not in str(kind):
            seen.add(kind)
            pick.append(c)
    return pick


def _comparable(results: list[dict]) -> list[str]:
    return [json.dumps({k: v for k, v in r.items() if k != "seconds"}, sort_keys=True, default=str) for r in results]


def test_atlas_cells_equal_the_local_pool_in_groups_and_with_a_worker_killed(scheduler_address):
    """Atlas cells through the sweep runner on the cluster, in guided groups (several cells a task),
    give every figure of the local process pool exactly; so do they when one worker is SIGKILLed as
    the first group arrives (its group is rerun on the other worker and counted). The killed worker's
    nanny starts a new one; the test waits for it."""
    from steradian.compare import stability, sweep
    from steradian.compare.stability.grid import cost

    cells = _atlas_subset()
    local = stability.run_sweep(cells, VARIANT, workers=1)
    with connect(scheduler_spec(scheduler_address), VARIANT) as cluster:
        # workers=1 sizes the groups for one worker (shares of 1/4): groups of several cells
        remote = sweep.run_cells(cells, stability.run_cell, executor=cluster.executor, workers=1, cost=cost,
                                 grouped=True)
        tasks = len(cluster.executor.keys)
    assert _comparable(remote) == _comparable(local)
    assert tasks < len(cells)  # control: grouping did send several cells per task
    with connect(scheduler_spec(scheduler_address), VARIANT) as cluster:
        kill_one, killed = _worker_killer(cluster)
        remote = sweep.run_cells(cells, stability.run_cell, executor=cluster.executor, workers=1, cost=cost,
                                 grouped=True, progress=kill_one)
        retried = cluster.retried_tasks()
    assert _comparable(remote) == _comparable(local)
    assert killed and retried >= 1
    _wait_workers(scheduler_address, 2)


def test_stability_command_on_the_cluster_equals_the_local_pool(scheduler_address, tmp_path, monkeypatch):
    """steradian stability --scheduler (its cells cut to the 21 of _atlas_subset): every cell's
    figures equal those of --workers 1, and the results record the cluster; the local run records none."""
    from steradian.commands import main
    from steradian.compare import stability

    cells = _atlas_subset()
    monkeypatch.setattr(stability, "all_cells", lambda mode, seed: cells)

    def run(out, *extra):
        assert main(["stability", "--quick", "--no-progress", "-o", str(out), *extra]) == 0
        return json.loads((out / "results.json").read_text())

    here = run(tmp_path / "here", "--workers", "1")
    there = run(tmp_path / "there", "--scheduler", scheduler_address)
    assert there["meta"]["cluster"]["scheduler"] == scheduler_address and "cluster" not in here["meta"]
    assert _comparable(there["cells"]) == _comparable(here["cells"]) and len(here["cells"]) == 21


def test_validate_on_the_cluster_equals_the_run_in_this_process(scheduler_address, tmp_path):
    """steradian validate --scheduler: the cases run as Dask tasks and every check's figures equal
    the in-process run's (cases are pure functions of their parameters and seed)."""
    import json

    from steradian.commands import main

    def checks(*extra):
        out = tmp_path / ("dask" if extra else "here")
        assert main(["validate", "--quick", "--cases", "point_plane,lambertian_disk", "--no-studies",
                     "--no-progress", "-o", str(out), *extra]) == 0
        data = json.loads((out / "results.json").read_text())
        return data["checks"], _without_seconds(data["cases"]), data["ran_on"]

    n_here, here, where_here = checks()
    n_there, there, where_there = checks("--scheduler", scheduler_address)
    assert where_here == "this process" and where_there.startswith(f"ran on {scheduler_address}: 2 workers")
    assert n_here == n_there == len(here) == 5 and there == here  # every check: value, stderr, z, verdict


def _without_seconds(x):
    """results.json without its timings (the only figures that may differ between runs)."""
    if isinstance(x, dict):
        return {k: _without_seconds(v) for k, v in x.items() if "second" not in k}
    return [_without_seconds(v) for v in x] if isinstance(x, list) else x


def test_ctrl_c_cancels_the_queued_passes_on_the_cluster(scheduler_address, local_sphere):
    scene, _ = local_sphere

    def unfinished(cluster):
        return cluster.client.run_on_scheduler(
            lambda dask_scheduler: sorted(ts.state for k, ts in dask_scheduler.tasks.items()
                                          if str(k).startswith("render_pass") and ts.state != "memory"))

    with connect(scheduler_spec(scheduler_address), VARIANT) as cluster:
        before = []

        def interrupt(done, total, spp):
            before.extend(unfinished(cluster))
            raise KeyboardInterrupt

        res, layers = _distributed_sphere(cluster, scene, spp=64, passes=64, progress=interrupt)
        time.sleep(0.5)  # the scheduler handles the cancellation
        left = unfinished(cluster)
    assert res.interrupted and res.passes_done == 1 and "radiance_stderr" not in layers
    assert before  # the control: passes were queued or running when Ctrl-C came (10 of 32 in a loaded run)
    assert left == []  # nothing of the run is queued or running on the cluster any more


def test_unreachable_scheduler_is_one_line_exit_2(tmp_path):
    import socket

    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {**os.environ, "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "2s"}
    env.pop("DASK_SCHEDULER_ADDRESS", None)
    out = subprocess.run([sys.executable, "-m", "steradian", "cluster", "--scheduler", f"tcp://127.0.0.1:{port}"],
                         capture_output=True, text=True, env=env, timeout=120, cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert lines == [f"steradian: error: --scheduler tcp://127.0.0.1:{port}: no Dask scheduler answered within 2 s "
                     f"(Timed out trying to connect to tcp://127.0.0.1:{port} after 2 s)"], out.stderr


def _can_unshare() -> bool:
    return os.geteuid() == 0 and shutil.which("unshare") is not None


@pytest.mark.skipif(not _can_unshare(), reason="needs root and unshare(1) for a private mount namespace")
def test_a_scene_the_worker_cannot_see_renders(tmp_path, local_exr):
    """steradian render --scheduler of a copy of the scene under tmp_path; the worker runs with an
    empty tmpfs over that folder, and renders it equal to the local run."""
    from steradian.commands import main

    hidden = tmp_path / "scenes"
    shutil.copytree(SPHERE.parent, hidden / "shading")
    procs = Processes()
    try:
        address = procs.scheduler(tmp_path / "scheduler")
        mount = f'mount -t tmpfs none "{hidden}" && exec "$0" "$@"'
        procs.worker(address, tmp_path / "worker", prefix=("unshare", "-m", "sh", "-c", mount))
        _wait_workers(address, 1)
        with distributed.Client(address, timeout=30) as client:
            seen = client.run(os.listdir, str(hidden))
        out = tmp_path / "hidden.exr"
        assert main(_render_argv(hidden / "shading" / "sphere.xml", out, "--scheduler", address)) == 0
    finally:
        procs.stop()
    assert list(seen.values()) == [[]]  # the worker sees the folder empty
    _assert_same_exr(local_exr, exr.read(out))


@pytest.mark.skipif(not _can_unshare(), reason="needs root and unshare(1) for a private mount namespace")
def test_validate_on_a_worker_whose_steradian_lies_elsewhere(tmp_path):
    """The bundled scenes travel by their place among them (steradian.paths.PortableScenes): a worker
    whose steradian is a copy in a temporary folder (first on its PYTHONPATH) and to which this
    checkout's scenes folder is an empty tmpfs runs steradian validate's cases from its own copy of the
    scenes, with every check's figures equal to the in-process run's. (A case that carried this
    checkout's absolute path would find nothing there.)"""
    from steradian.commands import main
    from steradian.paths import scenes_dir

    copy = tmp_path / "elsewhere"
    skip = shutil.ignore_patterns("__pycache__")
    shutil.copytree(ROOT / "steradian", copy / "steradian", ignore=skip)
    for part in ("plugins", "compare", "scenes"):  # pyproject.toml's package-dir: they are steradian.<part>
        shutil.copytree(ROOT / part, copy / "steradian" / part, ignore=skip)
    procs = Processes()
    argv = ["validate", "--quick", "--cases", "point_plane,lambertian_disk", "--no-studies", "--no-progress"]
    try:
        address = procs.scheduler(tmp_path / "scheduler")
        mount = f'mount -t tmpfs none "{scenes_dir()}" && exec "$0" "$@"'
        procs.worker(address, tmp_path / "worker", prefix=("unshare", "-m", "env", f"PYTHONPATH={copy}", "sh", "-c",
                                                           mount))
        _wait_workers(address, 1)
        with distributed.Client(address, timeout=30) as client:
            seen = client.run(os.listdir, str(scenes_dir()))
            where = client.run(lambda: __import__("steradian.paths").paths.scenes_dir().as_posix())
        assert main(argv + ["-o", str(tmp_path / "there"), "--scheduler", address]) == 0
    finally:
        procs.stop()
    assert list(seen.values()) == [[]]  # this checkout's scenes: empty to the worker
    assert list(where.values()) == [(copy / "steradian" / "scenes").as_posix()]
    assert main(argv + ["-o", str(tmp_path / "here")]) == 0
    here, there = (json.loads((tmp_path / d / "results.json").read_text()) for d in ("here", "there"))
    assert there["ran_on"].startswith(f"ran on {address}: 1 workers")
    assert there["checks"] == here["checks"] == 5
    assert _without_seconds(there["cases"]) == _without_seconds(here["cases"])


def test_a_lost_scheduler_ends_in_one_line_with_the_finished_passes(tmp_path, monkeypatch, capsys):
    """steradian render --scheduler with the scheduler SIGKILLed after the second of 64 passes: one
    line naming the scheduler, exit 2, and the finished passes written (renamed into place whole),
    marked interrupted."""
    from steradian.distributed import passes

    procs = Processes()
    given = passes.render_layers_on

    def kill_after_two(*args, **kwargs):
        return given(*args, **{**kwargs, "progress": _kill_scheduler_after(procs)})

    monkeypatch.setattr(passes, "render_layers_on", kill_after_two)
    out = tmp_path / "out" / "lost.exr"
    rc, line, address = _run_losing_the_scheduler(procs, tmp_path, capsys, [
        "render", str(SPHERE), "-D", "res=24", "--spp", "256", "--passes", "64", "--no-progress", "--no-preview",
        "-o", str(out)])
    assert rc == 2
    assert f"wrote {out} with the" in line and "of 64 passes that finished, marked interrupted" in line
    written = exr.read(out)
    h = written.header
    assert h["interrupted"] is True and 2 <= h["passes"] < 64 and h["passes_planned"] == 64
    assert h["cluster"]["scheduler"] == address and {"radiance", "radiance_stderr"} <= set(written.layers)
    assert sorted(p.name for p in out.parent.iterdir()) == ["lost.exr"]  # no temporary file left


def test_a_worker_killed_mid_sweep_changes_nothing(scheduler_address, local_sphere):
    """SIGKILL one worker when the first pass arrives: its tasks are rerun on the other, the render
    equals the local one, and the rerun tasks are counted. (Last in the module: the killed worker's
    nanny starts a new one, and the test waits for it.)"""
    scene, _ = local_sphere
    backend.set_variant(VARIANT)
    res_local, local = render.render_layers(scene, ["radiance"], 96, 24, 11, progress=False)
    with connect(scheduler_spec(scheduler_address), VARIANT) as cluster:
        kill_one, killed = _worker_killer(cluster)
        res, layers = _distributed_sphere(cluster, scene, seed=11, spp=96, passes=24, progress=kill_one)
        retried = cluster.retried_tasks()
    _assert_same_render(local, layers)
    assert res.passes_done == 24 and not res.interrupted
    assert killed and retried >= 1
    _wait_workers(scheduler_address, 2)


def test_local_workers_run_without_dasks_malloc_trim_and_profiler():
    """``local:N`` starts its workers with cluster.WORKER_CONFIG: no MALLOC_TRIM_THRESHOLD_ from the nanny
    and no statistical profiler (their effect on speed: docs/distributed.md). Control:
    a LocalCluster of Dask's defaults, where the same probe sees both."""
    import dask.config

    from steradian.distributed.cluster import connect

    assert dask.config.get("distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_") == 65536  # Dask's default

    def seen():
        import dask.config as config

        return os.environ.get("MALLOC_TRIM_THRESHOLD_"), config.get("distributed.worker.profile.enabled")

    with connect(scheduler_spec("local:1"), "llvm_ad_rgb") as cluster:
        assert cluster.client.submit(seen, pure=False).result() == (None, False)
    # Control: a LocalCluster of Dask's defaults gives its worker both, and the same probe sees them.
    import distributed

    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=":0") as plain, distributed.Client(plain) as client:
        assert client.submit(seen, pure=False).result() == ("65536", True)

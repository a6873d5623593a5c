"""A run of --spp (no --target-error): its planned work said before a long run, and --max-seconds cuts it
(steradian.targeting.plan_run), in render and measure. No long run: the commands' cases ask for hours on
a film of 8 x 6 pixels and a --max-seconds of 2, so the run made takes about 2 s."""

from __future__ import annotations

import argparse
import json
import signal
from pathlib import Path

import pytest

from steradian import exr, targeting
from steradian.commands import main
from steradian.commands.options import planned_run
from steradian.render import pass_seed

from _cli_checks import one_line

DATA = Path(__file__).parent / "data"
SCENE = DATA / "constant.xml"  # 8 x 6 pixels, a uniform environment
HUGE = 2**31  # spp: 48 pixels x 2^31 = 1e11 samples, within the 2^44 bound, hours of work


class FakeRun:
    """A measure(n, passes, seed) whose seconds follow passes x o + n x c, recording its calls."""

    def __init__(self, o=0.02, c=1e-4):
        self.o, self.c, self.calls = o, c, []

    def __call__(self, n, passes, seed):
        self.calls.append((n, passes, seed))
        return None, None, None, passes * self.o + n * self.c, True

    def seconds(self, n, passes):
        return passes * self.o + n * self.c


def test_a_small_run_is_not_probed():
    run = FakeRun()
    plan = targeting.plan_run(run, 64, 4, 0, samples_per_spp=48)
    assert run.calls == [] and plan.estimated_seconds is None and not plan.announce()
    assert (plan.spp, plan.passes) == (64, 4)


def test_a_long_run_is_estimated_and_announced_and_its_seeds_kept():
    run = FakeRun()
    spp, passes, seed = 10**7, 8, 5
    plan = targeting.plan_run(run, spp, passes, seed, samples_per_spp=48)
    truth = run.seconds(spp, passes)  # 1000 s
    # The fake's times are exact: the two-point fit gives the model back up to float rounding.
    assert plan.estimated_seconds == pytest.approx(truth, rel=1e-6)
    assert plan.announce() and (plan.spp, plan.passes) == (spp, passes) and not plan.capped
    line = plan.line()
    assert "48 pixels x 10000000 spp = 4.8e+08 samples in 8 passes" in line and "16.7 min" in line, line
    run_seeds = {pass_seed(seed, i) for i in range(passes)}
    assert not run_seeds & {s for _, _, s in run.calls}, "a probe used a seed of the run"
    assert all(p == 1 for _, p, _ in run.calls)
    assert sum(run.seconds(n, p) for n, p, _ in run.calls) < 5  # the probes are short


def test_a_short_probed_run_is_not_announced():
    run = FakeRun(o=1e-3, c=1e-7)
    plan = targeting.plan_run(run, 10**6, 4, 0, samples_per_spp=48)
    assert run.calls and plan.estimated_seconds < targeting.ANNOUNCE_SECONDS and not plan.announce()


@pytest.mark.parametrize("passes", [4, 5000])
def test_max_seconds_cuts_the_run_to_what_fits(passes):
    run = FakeRun()
    plan = targeting.plan_run(run, 10**7, passes, 0, max_seconds=10, samples_per_spp=48)
    assert plan.capped and plan.capped_by == "--max-seconds 10"
    assert run.seconds(plan.spp, plan.passes) <= 10
    assert run.seconds(plan.spp, plan.passes) > 5  # not cut far below the budget
    assert 2 <= plan.passes <= passes and plan.spp >= plan.passes
    assert plan.header()["budget"]["asked_spp"] == 10**7
    # negative control: within the budget, nothing is cut
    assert not targeting.plan_run(FakeRun(), 10**7, passes, 0, max_seconds=2000, samples_per_spp=48).capped


def test_a_probe_that_compiled_is_timed_again():
    """The first probe at a count costs a compilation (a sampler chosen by count): the estimate comes
    from the compiled time. Negative control: without the second timing the estimate would be 0."""
    class Compiling(FakeRun):
        def __call__(self, n, passes, seed):
            first = all(c[0] != n for c in self.calls)
            res = super().__call__(n, passes, seed)
            return (*res[:3], res[3] + (0.5 if first else 0.0), True)

    run = Compiling(o=0.01, c=1e-6)
    plan = targeting.plan_run(run, 10**9, 4, 0)
    truth = run.seconds(10**9, 4)  # 1000 s
    assert plan.estimated_seconds == pytest.approx(truth, rel=0.05)


def test_planned_run_says_the_work_on_stderr_before_it_starts(capsys):
    args = argparse.Namespace(seed=0, max_seconds=None)
    plan = planned_run(args, FakeRun(), 10**7, 4, 48)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("steradian: planned work: ") and "estimated" in err
    assert not plan.capped


def _no_longer_than(seconds):
    """Fail instead of running for hours (the code before the cap rendered every spp asked)."""
    def stop(*_):
        raise AssertionError(f"the command ran longer than {seconds} s")
    old = signal.signal(signal.SIGALRM, stop)
    signal.alarm(seconds)
    return old


@pytest.fixture
def bounded():
    old = _no_longer_than(120)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


def test_render_with_max_seconds_writes_a_marked_partial_result(tmp_path, capsys, bounded):
    out = tmp_path / "r.exr"
    assert main(["render", str(SCENE), "-o", str(out), "--spp", str(HUGE), "--passes", "4", "--max-seconds", "2",
                 "--no-progress"]) == 0
    cap = capsys.readouterr()
    planned = [l for l in cap.err.splitlines() if "planned work" in l]
    assert len(planned) == 1 and "48 pixels x 2147483648 spp" in planned[0], cap.err
    assert "capped by --max-seconds 2" in planned[0] and "capped by --max-seconds 2" in cap.out
    budget = exr.read(out).header["budget"]
    assert budget["asked_spp"] == HUGE and budget["spp"] < HUGE and budget["estimated_seconds_asked"] > 60
    assert exr.read(out).header["spp"] == budget["spp"]


def test_render_strict_exits_1_when_max_seconds_cut_the_run(tmp_path, capsys, bounded):
    assert main(["render", str(SCENE), "-o", str(tmp_path / "r.exr"), "--spp", str(HUGE), "--max-seconds", "1",
                 "--strict", "--no-progress"]) == 1


def test_measure_flux_with_max_seconds_is_cut_and_says_so(capsys, bounded):
    scene = DATA / "unshadowed.xml"
    assert main(["measure", "flux", str(scene), "--spp", str(HUGE), "--max-seconds", "2", "--json",
                 "--no-progress"]) == 0
    cap = capsys.readouterr()
    data = json.loads(cap.out)
    assert data["budget"]["asked_spp"] == HUGE and data["budget"]["spp"] < HUGE, data.get("budget")
    assert "planned work" in cap.err and "capped by --max-seconds 2" in cap.err


@pytest.mark.parametrize("value", ["0", "-1", "nan", "1e9"])
def test_a_bad_max_seconds_without_target_is_one_line(tmp_path, capsys, value):
    out = tmp_path / "r.exr"
    assert main(["render", str(SCENE), "-o", str(out), "--spp", "1", "--max-seconds", value, "--no-progress"]) == 2
    assert f"--max-seconds {value if value != '1e9' else '1e+09'}: allowed range" in one_line(capsys)
    assert not out.exists()


def test_passes_beyond_the_bound_are_one_line(tmp_path, capsys):
    out = tmp_path / "r.exr"
    assert main(["render", str(SCENE), "-o", str(out), "--spp", str(HUGE), "--passes", str(2**20 + 1),
                 "--no-progress"]) == 2
    assert f"--passes {2**20 + 1}: must be at most 1048576" in one_line(capsys)
    assert not out.exists()


def test_a_slow_first_probe_grows_by_two():
    """A fixed cost of 0.3 s per call (a measurement's set-up) and 1e-4 s per spp: the probes still
    separate the two (the estimate is the model's), and none of them is more than twice the one before."""
    run = FakeRun(o=0.3, c=1e-4)
    plan = targeting.plan_run(run, 10**7, 4, 0)
    assert plan.estimated_seconds == pytest.approx(run.seconds(10**7, 4), rel=1e-6)
    sizes = [n for n, _, _ in run.calls]
    assert all(b <= 2 * a for a, b in zip(sizes[1:], sizes[2:]) if b > a), sizes


def test_the_timing_probes_of_a_sampler_with_count_rules_print_no_mitsuba_warnings(tmp_path, capfd, monkeypatch):
    # 8 x 6 pixels x 87808 spp = 4.2e6 samples > UNPROBED_SAMPLES: the run is timed by probes first; their
    # small counts, which orthogonal rounds up, are not the user's run, so Mitsuba's rounding warning
    # must not reach the terminal (make render showed it three times).
    import contextlib

    from steradian.commands import render as render_command

    args = ["render", str(SCENE), "--spp", "87808", "--passes", "8", "--sampler-type", "orthogonal", "--no-progress"]
    assert 48 * 87808 > targeting.UNPROBED_SAMPLES
    assert main(args + ["-o", str(tmp_path / "a.exr")]) == 0
    assert "rounding to" not in "".join(capfd.readouterr())  # Mitsuba's logger writes to standard output
    # Control: with the probes' log level left alone, the warning does show, so the check can fail.
    monkeypatch.setattr(render_command, "_quiet_sampler_rounding", lambda probe: contextlib.nullcontext())
    assert main(args + ["-o", str(tmp_path / "b.exr")]) == 0
    assert "rounding to" in "".join(capfd.readouterr())

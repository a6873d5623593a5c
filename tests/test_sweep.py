"""compare/sweep.py, the one sweep runner: results in cell order on any executor, the costly cells
first, progress per cell, and the initializer refused where the executor's maker sets workers up.

The cells here are plain numbers and the cell function pure arithmetic (no Mitsuba): what is
checked is the runner's bookkeeping, which the stability atlas's tests exercise with Mitsuba
cells in spawned workers (tests/test_stability.py::test_sweep_runs_cells_in_worker_processes) and the
validation suite on two workers (tests/test_validation.py).
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import os
import threading

import pytest

from steradian.compare import sweep


def square(x: int) -> int:
    return x * x


def fail_on_three(x: int) -> int:
    if x == 3:
        raise ValueError("cell 3")
    return x


class Recording(cf.ThreadPoolExecutor):
    """A one-thread executor that records the order cells were submitted in."""

    def __init__(self):
        super().__init__(1)
        self.submitted = []
        self.lock = threading.Lock()

    def submit(self, fn, *args, **kwargs):
        with self.lock:
            self.submitted.append(args[0])
        return super().submit(fn, *args, **kwargs)


def test_results_come_back_in_cell_order_costly_cells_first():
    cells = [3, 1, 4, 1, 5, 9, 2, 6]
    seen = []
    with Recording() as ex:
        out = sweep.run_cells(cells, square, executor=ex, cost=lambda c: c,
                              progress=lambda done, total, r: seen.append((done, total, r)))
    assert out == [c * c for c in cells]
    assert ex.submitted == sorted(cells, reverse=True)  # the costly first
    assert [d for d, _, _ in seen] == list(range(1, len(cells) + 1)) and {t for _, t, _ in seen} == {len(cells)}
    assert sorted(r for _, _, r in seen) == sorted(out)


def test_a_thread_pool_gives_the_same_results_as_the_process_pool():
    """Any concurrent.futures executor: a four-thread pool (completion order varies) and the default
    spawned process pool (two workers, the function imported by name) give the same list."""
    cells = list(range(40))
    with cf.ThreadPoolExecutor(4) as ex:
        threads = sweep.run_cells(cells, square, executor=ex)
    processes = sweep.run_cells(cells, square, workers=2, initializer=os.getpid)
    assert threads == processes == [c * c for c in cells]


def test_bad_arguments_and_a_failing_cell_are_errors():
    with cf.ThreadPoolExecutor(1) as ex:
        with pytest.raises(ValueError, match="initializer applies to the default process pool only"):
            sweep.run_cells([1], square, executor=ex, initializer=print)
        with pytest.raises(ValueError, match="cell 3"):
            sweep.run_cells([1, 2, 3, 4], fail_on_three, executor=ex)
    with pytest.raises(ValueError, match="workers 0"):
        sweep.run_cells([1], square, workers=0)
    assert sweep.run_cells([], square) == []


def test_in_process_computes_each_cell_here_in_cell_order_and_reports_it_before_the_next():
    """IN_PROCESS (the studies' default): this process, the cells' own order (cost does not reorder
    them), progress after each cell and before the next is started."""
    events = []

    def cell(x):
        events.append(("cell", x, os.getpid()))
        return x * x

    out = sweep.run_cells([3, 1, 2], cell, executor=sweep.IN_PROCESS, cost=lambda c: c,
                          progress=lambda done, total, r: events.append(("done", done, total, r)))
    assert out == [9, 1, 4]
    me = os.getpid()
    assert events == [("cell", 3, me), ("done", 1, 3, 9), ("cell", 1, me), ("done", 2, 3, 1),
                      ("cell", 2, me), ("done", 3, 3, 4)]
    with pytest.raises(ValueError, match="cell 3"):
        sweep.run_cells([1, 2, 3, 4], fail_on_three, executor=sweep.IN_PROCESS)
    with pytest.raises(ValueError, match="initializer applies to the default process pool only"):
        sweep.run_cells([1], square, executor=sweep.IN_PROCESS, initializer=print)


def test_executor_for_is_the_one_given_else_this_process_unless_workers_are_asked_for():
    with cf.ThreadPoolExecutor(1) as ex:
        with sweep.executor_for("llvm_ad_rgb", workers=4, executor=ex) as chosen:
            assert chosen is ex
    with sweep.executor_for("llvm_ad_rgb") as chosen:
        assert chosen is sweep.IN_PROCESS
    with pytest.raises(ValueError, match="workers 0"):
        with sweep.executor_for("llvm_ad_rgb", workers=0):
            pass


def test_group_cells_splits_in_order_into_shrinking_groups_of_a_guided_share_of_the_cost_left():
    """Guided self-scheduling: consecutive groups covering every position once, in order; each group
    closes at the first cell that brings it to 1 / (factor x workers) of the cost still ungrouped, so
    the groups shrink and the last are single cells; far fewer tasks than cells."""
    costs = [1.0] * 630
    groups = sweep.group_cells(costs, workers=2, factor=4)
    assert [k for g in groups for k in g] == list(range(630))
    left = 630.0
    for g in groups[:-1]:
        share = left / 8
        assert len(g) - 1 < share <= len(g)  # the group closed at the first cell reaching its share
        left -= len(g)
    assert len(groups[0]) == 79 and all(len(g) == 1 for g in groups[-8:])
    assert [len(a) >= len(b) for a, b in zip(groups, groups[1:])] == [True] * (len(groups) - 1)
    # the count the docstring states: each group takes 1/8 of what is left, so about 8 ln(n / 8) groups
    # until a share is one cell, then the last 8 single cells
    assert len(groups) <= 8 * math.log(630 / 8) + 8
    uneven = sweep.group_cells([10.0, 1.0, 1.0, 1.0, 1.0, 1.0], workers=1, factor=2)
    # shares of the cost left (15, 5, 2, 1) / 2: 10 >= 7.5; 1+1 < 2.5 <= 1+1+1; 1 >= 1; 1 >= 0.5
    assert uneven == [[0], [1, 2, 3], [4], [5]]
    with pytest.raises(ValueError, match="workers 0"):
        sweep.group_cells([1.0], workers=0)


def test_grouped_cells_give_the_same_results_and_progress_per_cell_in_fewer_tasks():
    cells = list(range(200))
    seen = []
    with Recording() as ex:
        out = sweep.run_cells(cells, square, executor=ex, workers=2, grouped=True,
                              progress=lambda done, total, r: seen.append((done, total)))
    assert out == [c * c for c in cells]
    assert seen == [(d, 200) for d in range(1, 201)]
    assert len(ex.submitted) == len(sweep.group_cells([1.0] * 200, 2)) < 200  # a task per group, not per cell
    processes = sweep.run_cells(cells, square, workers=2, grouped=True)
    assert processes == out
    with cf.ThreadPoolExecutor(2) as ex:
        with pytest.raises(ValueError, match="cell 3"):  # a failing cell inside a group
            sweep.run_cells(list(range(50)), fail_on_three, executor=ex, workers=2, grouped=True)

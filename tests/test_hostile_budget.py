"""The work estimates of spacearm.budget against what a run really takes."""

from __future__ import annotations

import argparse
import tracemalloc

import pytest

from spacearm import budget
from spacearm.commands.simulate import write_timeseries
from spacearm.metrics import evaluate
from spacearm.scenarios import load_scenario, run


@pytest.mark.parametrize("dt, ts, log_every", [(1e-3, 1e-3, 1), (5e-4, 2e-3, 3)])
def test_the_counts_are_those_of_the_kernel(dt, ts, log_every):
    sc = load_scenario("paper")
    sc.dt, sc.sample_time, sc.log_every = dt, ts, log_every
    ctrl = sc.controller("ctc")
    ctrl = type(ctrl)(**{**ctrl.__dict__, "sample_time": ts})
    r = run(sc, ctrl, t_final=1.0, log_every=log_every)
    cost = budget.run_cost(1.0, dt, ts, log_every)
    assert r.t.size <= cost.logged <= r.t.size + 1
    assert cost.steps == cost.samples * round(ts / dt)


def test_the_memory_estimate_bounds_a_real_run(tmp_path):
    """tracemalloc sees numpy's allocations: a 50 s run at 1 kHz and its metrics
    stay within the estimate, and the estimate is not absurd (the CSV, written
    in chunks, adds a chunk)."""
    sc = load_scenario("paper")
    r = run(sc, "ctc", t_final=1.0)  # compile outside the measurement
    write_timeseries(tmp_path / "t.csv", r)
    tracemalloc.start()
    try:
        r = run(sc, "ctc", t_final=50.0)
        evaluate(r)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    estimate = budget.run_cost(50.0, sc.dt, sc.sample_time, sc.log_every).memory
    assert peak <= estimate <= 10 * peak, (peak, estimate)


@pytest.mark.parametrize("text, value", [("512M", 512 * 1024 ** 2), ("4G", 4 * 1024 ** 3),
                                         ("1.5GiB", int(1.5 * 1024 ** 3)), ("1000", 1000),
                                         ("1T", 1024 ** 4)])
def test_sizes(text, value):
    assert budget._size(text) == value


@pytest.mark.parametrize("text", ["0", "2T", "-1G", "lots", "1e400", "4 GB extra"])
def test_bad_sizes(text):
    with pytest.raises(argparse.ArgumentTypeError):
        budget._size(text)


def test_reproduce_counts_the_runs_it_makes():
    """The reproduction's estimate is built from the run definitions it executes:
    the run matrix here, the tuned run, the sweep and the re-test in the
    second process, one group per alternative of the sensitivity study, whose
    fixed number of alternatives the default limit admits (--max-steps bounds
    each alternative, not their sum) and a lower limit refuses."""
    from spacearm.commands import reproduce as rp
    from spacearm.experiments.runs import gas_specs, paper_specs, reading_specs, sweep_specs
    from spacearm.experiments.sensitivity import VALUES
    from spacearm.validation import SpacearmError

    scs = {role: load_scenario(role) for role in rp.OPTIONS}
    plan = rp.planned_runs(scs)
    # the run matrix with its NSMCTC runs again under the other readings (issue 21)
    n_matrix = len(paper_specs(scs)) + len(reading_specs(paper_specs(scs)))
    n_gas = len(gas_specs(readings=True))
    assert n_matrix > len(paper_specs(scs)) and n_gas > len(gas_specs())
    assert [len(g) for g in plan["main"]] == [n_matrix]
    assert [len(g) for g in plan["second"]] == [1 + len(sweep_specs(scs)) + n_gas]
    cost = rp.check_budget(scs, plan, budget.DEFAULT_MAX_STEPS, budget.DEFAULT_MAX_MEMORY)
    matrix = sum(budget.run_cost(scs[s.role].t_final, scs[s.role].dt,
                                 scs[s.role].sample_time).steps for s in paper_specs(scs))
    assert cost.steps > matrix
    no_cost = rp.planned_runs(scs, measure_cost=False)
    assert "tuning" not in no_cost and "second" not in no_cost
    assert [len(g) for g in no_cost["main"]] == [n_matrix + len(sweep_specs(scs)) + n_gas]

    sens = rp.planned_runs(scs, sensitivity=True)
    assert len(sens["sensitivity"]) == sum(len(alts) for _, alts in VALUES)
    total = rp.check_budget(scs, sens, budget.DEFAULT_MAX_STEPS, budget.DEFAULT_MAX_MEMORY)
    alternatives = [rp.work({"sensitivity": [g]}).steps for g in sens["sensitivity"]]
    assert total.steps == pytest.approx(cost.steps + sum(alternatives))
    assert total.steps > budget.DEFAULT_MAX_STEPS  # the sum is above the limit
    with pytest.raises(SpacearmError, match="--max-steps"):
        rp.check_budget(scs, sens, int(max(alternatives)) - 1, budget.DEFAULT_MAX_MEMORY)

"""The experiments as data agree with docs/method.md section 4 (the paper's settings)."""

import math

import pytest

from hsmc import control, systems
from hsmc.paper import experiments as E


def gains_of(experiment, label):
    run = next(r for r in experiment.runs if r.label == label)
    return control.get(run.controller, systems.get(experiment.system), **run.gains).gains, run


def test_initial_states_and_switching_times():
    assert E.get("fig3").x0 == (0.4, 0.2, -0.55, 0.2)
    assert E.get("fig5").x0 == E.get("fig7").x0 == E.get("fig9").x0 == (0.4, 0.3, -0.65, 0.31)
    assert E.get("fig11").x0 == (0.6, 0.3, -0.9, 0.3)
    assert E.get("fig14").x0 == pytest.approx((math.radians(10), 0, math.radians(10), 0))
    assert gains_of(E.get("fig6"), E.REF28)[0]["t_switch"] == 3.2
    assert gains_of(E.get("fig8"), E.REF28)[0]["t_switch"] == 1.9


def test_gains_are_the_papers():
    t1, _ = gains_of(E.get("fig3"), E.T1)
    assert (t1["k1"], t1["k2"], t1["k"], t1["eta"]) == (190, 19, 2.5, 0.1)
    assert (t1["alpha"], t1["c1"], t1["c2"]) == (0.619, 7.5676, 5.6899)
    t2, run = gains_of(E.get("fig5"), E.T2)
    # (51) in Theorem 2's names: c1 = 2, k1 = k2 = 2.5, eta1 = eta2 = 0.1, D1 = D2 = 0.5
    assert (t2["c_outer"], t2["k_outer"], t2["k"], t2["eta_outer"], t2["eta"]) == (
        2,
        2.5,
        2.5,
        0.1,
        0.1,
    )
    assert (t2["D1"], t2["D2"]) == (0.5, 0.5) and run.disturbance == "paper-sin:amplitude=0.5"
    fur, _ = gains_of(E.get("fig11"), E.T2)
    assert (fur["alpha"], fur["c1"], fur["c2"]) == (3.741, 2.6387, 6.7434)
    quad, _ = gains_of(E.get("fig14"), E.T1)
    assert (quad["alpha"], quad["c1"], quad["c2"], quad["eta"]) == (1, 5, 5, 2)
    assert E.get("fig14").control_period == pytest.approx(1 / E.QUADROTOR_RATE_HZ)


def test_fig9_sweeps_d2_under_both_disturbances():
    runs = E.get("fig9").runs
    assert {r.disturbance.split(":")[0] for r in runs} == {"paper-sin", "paper-varying"}
    assert sorted({r.gains["D2"] for r in runs}) == list(E.FIG9_D2)
    assert len(runs) == 2 * len(E.FIG9_D2)


def test_every_run_builds_and_the_figures_are_the_papers():
    for e in E.EXPERIMENTS:
        for r in e.runs:
            control.get(r.controller, systems.get(e.system), switch=r.switch, **r.gains)
        assert round(e.t_final / e.dt) * e.dt == pytest.approx(e.t_final)
    paper_figs = [int(f[3:]) for f in E.all_figures(paper_only=True)]
    assert paper_figs == [3, 4, 5, 6, 7, 8, 9, 11, 12, 14, 15]


def test_unknown_experiment_is_named():
    with pytest.raises(ValueError, match="unknown experiment 'fig13'.*fig14"):
        E.get("fig13")
    assert E.get("fig7-8") is E.get("fig8")
    short = E.get("fig5").shortened(2.0)
    assert short.t_final == 2.0 and E.get("fig5").t_final == 8.0


def test_the_compile_ahead_run_of_every_experiment_is_a_valid_horizon(monkeypatch):
    # warm_run is what a compile-ahead worker runs; its shortened horizon must be a whole
    # number of the experiment's sample periods (the quadrotor stand's 5 ms failed with
    # 10 plant steps of 1 ms, and its kernel was compiled afterwards, one at a time)
    from hsmc.paper import runner
    from hsmc.sim.simulate import steps

    seen = []

    def check(experiment, run):
        _, n_samples, _ = steps(experiment.t_final, experiment.dt, experiment.control_period)
        seen.append((experiment.key, n_samples))

    monkeypatch.setattr(runner, "simulate_run", check)
    for e in E.EXPERIMENTS:
        for r in e.runs:
            runner.warm_run(e, r)
    assert len(seen) == sum(len(e.runs) for e in E.EXPERIMENTS)
    assert {n for _, n in seen} == {10}

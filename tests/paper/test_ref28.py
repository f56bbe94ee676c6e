"""ref. [28]'s paper-faithful first phase: the collocated PFL of x1 (its closed form), its
speed from the baselines' tuning procedure, and the switch it leaves to the LQR stage."""

import math

import numpy as np
import pytest

from hsmc import control, sim, systems
from hsmc.control.baselines import switched
from hsmc.paper import experiments
from hsmc.tune import baselines as tuning


def test_collocated_first_phase_follows_its_closed_form():
    """Under the first phase alone x1'' = -lam^2 x1 - 2 lam x2 exactly (PFL, nominal):
    x1(t) = (x1(0) + (x2(0) + lam x1(0)) t) exp(-lam t), whatever the passive link does."""
    lam = 6.0
    plant = systems.get("pendubot")
    ctrl = control.get("switching", plant, **switched.collocated_gains(lam), t_switch=50.0)
    x0 = [0.4, 0.3, -0.65, 0.31]
    err = []
    for dt in (2e-4, 1e-4):
        traj = sim.simulate(plant, ctrl, x0, t_final=0.8, dt=dt)
        assert traj.ok and np.all(traj.S == 0.0)  # never switched
        t = traj.t
        closed = (x0[0] + (x0[1] + lam * x0[0]) * t) * np.exp(-lam * t)
        err.append(np.max(np.abs(traj.x[:, 0] - closed)))
    # the input held over each step: first order in dt, 2.2e-4 rad at 1e-4 s
    assert err[1] < 3e-4 and err[0] / err[1] == pytest.approx(2.0, rel=0.05)
    # and it is no stabilizer of the upright: the passive link falls meanwhile
    assert abs(traj.x[-1, 2]) > abs(x0[2]) + 0.1


def test_collocated_gains_reject_a_bad_speed():
    assert switched.collocated_gains(3.0) == dict(kp=9.0, kd=6.0, kq=0.0, kw=0.0)
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="speed lam must be > 0"):
            switched.collocated_gains(bad)


def test_figures_speed_is_what_the_tuning_procedure_measures():
    """The figures' lam = 6 candidate, scored as the tuning procedure scores it: it does not
    converge from both paper states, and balances half of the 64 box states (the grid's
    best, docs/reproduce.md)."""
    plant = systems.get("pendubot")
    cand = dict(lam=experiments.REF28_LAM, **experiments.REF28_WEIGHTS, t_switch=3.2)
    assert cand in tuning.GRIDS["switching-collocated"]
    gains = tuning.candidate_gains(plant, "switching-collocated", cand)
    assert gains == {**experiments.ref28_gains(), "t_switch": 3.2}
    ctrl = control.get("switching", plant, **gains)
    paper, box = tuning.states("pendubot")
    ok_p, _ = tuning.evaluate(plant, ctrl, paper)
    ok_b, _ = tuning.evaluate(plant, ctrl, box)
    assert not ok_p.all() and ok_b.mean() == 0.5


@pytest.mark.slow
def test_tuning_grid_ranks_the_figures_speed_first():
    rows = tuning.tune(systems.get("pendubot"), "switching-collocated")
    assert len(rows) == 63
    best = rows[0]["candidate"]
    assert best["lam"] == experiments.REF28_LAM
    assert {k: best[k] for k in experiments.REF28_WEIGHTS} == experiments.REF28_WEIGHTS

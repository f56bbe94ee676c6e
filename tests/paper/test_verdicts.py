"""The three-way verdicts on constructed cases (one per kind, each able to fail), and the
settling and chatter definition against an independent computation."""

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.stats import norm

from hsmc.paper import claims, experiments, verdicts
from hsmc.paper.experiments import REF28
from hsmc.paper.runner import run_experiment
from hsmc.paper.verdicts import BY_CONSTRUCTION, FAILS, HOLDS, UNDECIDED


def wilson(k, n):
    """The Wilson score interval written out (not scipy's)."""
    z, p = norm.ppf(0.975), k / n
    mid = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return mid - half, mid + half


@pytest.mark.parametrize(
    "margins, verdict, margin",
    [
        ([0.3, 0.01, 0.2], HOLDS, 0.01),  # every choice agrees: the weakest margin
        ([-0.3, -0.01, -0.2], FAILS, -0.01),
        ([0.3, -0.01, 0.2], UNDECIDED, -0.01),  # the choices disagree
        ([0.3, float("nan")], UNDECIDED, float("-inf")),  # a run that broke down counts against
    ],
)
def test_deterministic_verdict_needs_every_choice(margins, verdict, margin):
    assert verdicts.agreement(margins) == (verdict, margin)


@pytest.mark.parametrize(
    "k_low, k_high, verdict",
    [(700, 850, HOLDS), (850, 700, FAILS), (800, 830, UNDECIDED)],
)
def test_fraction_verdict_by_wilson_intervals(k_low, k_high, verdict):
    n = 3000
    lo_a, hi_a = wilson(k_low, n)
    lo_b, hi_b = wilson(k_high, n)
    v, m = verdicts.fraction_gap(k_low, n, k_high, n)
    assert v == verdict
    expected = {HOLDS: lo_b - hi_a, FAILS: hi_b - lo_a, UNDECIDED: (k_high - k_low) / n}[v]
    assert m == pytest.approx(expected, abs=1e-9)
    # 830 against 800 of 3000: a 1% difference inside both intervals' half-widths (1.6%)
    if v == UNDECIDED:
        assert hi_a > lo_b


def test_chain_of_steps():
    assert verdicts.chain([(HOLDS, 0.02), (HOLDS, 0.01)]) == (HOLDS, 0.01)
    assert verdicts.chain([(HOLDS, 0.02), (UNDECIDED, -0.004)]) == (UNDECIDED, -0.004)
    assert verdicts.chain([(UNDECIDED, 0.01), (FAILS, -0.003)]) == (FAILS, -0.003)


def fake_traj(amplitude=(0.0, 0.0, 0.0, 0.018), t_final=2.0, ok=True, settled_at=0.4):
    """x1..x4 settled by ``settled_at`` with a 50 Hz ripple of the given amplitudes."""
    t = np.linspace(0.0, t_final, 2001)
    x = np.zeros((t.size, 6))
    ripple = np.sin(2 * np.pi * 50 * t + 0.3)
    x[:, :4] = np.outer(ripple, amplitude)
    x[t < settled_at, :4] = 0.5
    return SimpleNamespace(t=t, x=x, ok=ok, settling_time=settled_at if ok else None)


def test_chatter_is_half_the_peak_to_peak_over_the_last_tenth():
    traj = fake_traj()
    amp = verdicts.chatter(traj)
    tail = traj.x[traj.t >= 1.8 - 1e-12, 3]
    assert amp[3] == pytest.approx((tail.max() - tail.min()) / 2, rel=1e-12)
    assert amp[3] == pytest.approx(0.018, rel=2e-3)
    st = verdicts.settling(traj)
    # the angles settled at 0.4 s, but x4 keeps chattering above 0.01: not settled
    assert st["settling_time"] == 0.4 and st["chattering"] == ["x4"] and not st["settled"]
    quiet = verdicts.settling(fake_traj(amplitude=(0.001, 0.009, 0.001, 0.009)))
    assert quiet["settled"] and quiet["chattering"] == []
    broken = verdicts.settling(fake_traj(ok=False))
    assert not broken["settled"] and all(math.isnan(a) for a in broken["chatter"])
    assert broken["chattering"] == [] and "broke down" in verdicts.describe(broken)


@pytest.fixture(scope="module")
def fig5_short():
    """Fig. 5 over 3.5 s at 1 ms: the paper-faithful ref. [28] and the holding variant."""
    e = replace(experiments.get("fig5-6").shortened(3.5), dt=1e-3)
    faithful = run_experiment(e)
    runs = tuple(
        replace(r, gains={"t_switch": 3.2, "eta_lyap": r.gains["eta_lyap"]})
        if r.label == REF28
        else r
        for r in e.runs
    )
    holding = run_experiment(replace(e, runs=runs))
    return faithful, holding


def test_a_jump_after_the_first_phase_settled_cannot_go_the_other_way(fig5_short):
    """The holding first phase (the controller's defaults) has settled before 3.2 s: the
    jump check is decided by construction and reported so; the collocated first phase has
    not (its passive link fell), and the same check is a test."""
    faithful, holding = fig5_short
    c = claims.switching_jump(holding)
    assert c.verdict == BY_CONSTRUCTION and "settled before the switch" in c.evidence
    r = holding.by_label(REF28)
    k = int(np.searchsorted(r.traj.t, 3.2))
    assert np.max(np.abs(r.traj.x[k - 1, :4])) < verdicts.TOL
    c = claims.switching_jump(faithful)
    assert c.verdict in (HOLDS, FAILS)
    r = faithful.by_label(REF28)
    k = int(np.searchsorted(r.traj.t, 3.2))
    assert abs(r.traj.x[k - 1, 2]) > 0.1  # x3 far from the upright at the switch
    jump = abs(r.traj.u[k] - r.traj.u[k - 1])
    peak2 = np.max(np.abs(faithful.by_label(experiments.T2).traj.u[:-1]))
    assert (c.verdict == HOLDS) == (jump / peak2 >= claims.JUMP_FACTOR)
    assert c.margin == pytest.approx(jump / peak2 / claims.JUMP_FACTOR - 1, rel=1e-9)


def test_a_claim_over_choices_that_disagree_is_undecided(fig5_short):
    """One claim over two 'choices' whose results go opposite ways: undecided, and the
    evidence names the choice against it."""
    faithful, holding = fig5_short
    a, b = verdicts.CHOICES[0], verdicts.CHOICES[3]

    def measure(res):
        away = abs(res.by_label(REF28).traj.x[-1, 2])
        return 0.05 - away, f"|x3(end)| = {away:.3g}"

    c = claims.decide("fig5", "s", "c", "", measure, [(a, faithful), (b, holding)])
    m_f, m_h = measure(faithful)[0], measure(holding)[0]
    assert m_f < 0 < m_h  # at 3.5 s the collocated run is still being caught, the other not
    assert c.verdict == UNDECIDED and c.margin == m_f
    assert "against the claim: " + a.name in c.evidence
    one = claims.decide("fig5", "s", "c", "", measure, [(a, holding)])
    assert one.verdict == (HOLDS if m_h > 0 else FAILS)


def test_settled_from_a_rate_sweep_ripple():
    """The rate sweep's ripple is a peak-to-peak: twice the chattering amplitude."""
    rip = [1e-4, 0.0199, 1e-4, 0.0201]
    assert verdicts.settled_from_ripple("finished", 0.7, rip) == "no: x4 chatter"
    assert verdicts.settled_from_ripple("finished", 0.7, rip[:3] + [0.0199]) == "yes"
    assert verdicts.settled_from_ripple("finished", None, [0.0] * 4) == "no: angles"
    assert verdicts.settled_from_ripple("diverged", None, None) == "no: diverged"

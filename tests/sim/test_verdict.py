"""A sample's verdict (``closed_loop.classify``, ``verdict``): a state that is not finite is
diverged whichever coordinate holds the NaN, and a NaN state is never reported as the law's
singular set; the same on the plain and the compiled paths, in ``simulate`` and in both
batch kernels."""

import math

import numpy as np
import pytest

from hsmc import control, systems
from hsmc.sim import disturbance as D
from hsmc.sim import simulate
from hsmc.sim.batch import run_batch
from hsmc.sim.compose import build
from hsmc.sim.kernel import CONVERGED, DIVERGED, FINISHED, SINGULAR, settings

PEND = systems.get("pendubot")
CTRL = control.get("pfl-smc", PEND)
PIECES = (PEND.affine_kernel, CTRL.spec.law, CTRL.spec.advance, D.builtin)
RUN = settings(1e-3, 1, 10, 1e-3, 100.0, 1e-2, True, (True, True))


@pytest.mark.parametrize("jit", [False, True], ids=["plain", "compiled"])
def test_a_nan_or_inf_in_any_coordinate_is_diverged_not_singular(jit):
    k = build(*PIECES, jit)
    for i in range(6):
        for bad in (math.nan, math.inf, -math.inf):
            x = [0.0] * 6
            x[i] = bad
            assert k.classify(*x, RUN) == DIVERGED, (i, bad)  # max() passed over a NaN
            assert k.verdict(2, *x, RUN) == (DIVERGED, 0), (i, bad)
    # a finite state: the law's singular set with its code, else classify's verdict
    assert k.verdict(1, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, RUN) == (SINGULAR, 1)
    assert k.verdict(2, 101.0, 0.0, 0.0, 0.0, 0.0, 0.0, RUN) == (SINGULAR, 2)
    assert k.verdict(0, 101.0, 0.0, 0.0, 0.0, 0.0, 0.0, RUN) == (DIVERGED, 0)
    assert k.verdict(0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, RUN) == (FINISHED, 0)
    assert k.verdict(0, 2 * math.pi, 0.0, 0.0, 0.0, 0.0, 0.0, RUN) == (CONVERGED, 0)


def test_an_overflowing_disturbance_diverges_on_every_path():
    """d1 = 1e308 overflows the state within the first period: ``simulate`` and the batch
    (in lanes and one case at a time) say diverged with no singular code."""
    dist = D.make("constant", d1=1e308, d2=0.0)
    x0 = [0.4, 0.2, -0.55, 0.2]
    tr = simulate(PEND, CTRL, x0, t_final=0.01, dt=1e-3, disturbance=dist)
    assert tr.status == "diverged" and "not finite" in tr.reason
    for vector in (True, False):
        b = run_batch(PEND, CTRL, np.array([x0, x0]), t_final=0.01, dt=1e-3,
                      disturbance=dist, vector=vector)  # fmt: skip
        assert b.status.tolist() == [DIVERGED] * 2 and b.code.tolist() == [0, 0], vector
        assert b.n_samples.tolist() == [len(tr.t)] * 2

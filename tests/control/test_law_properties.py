"""Property-based checks of both theorems' laws over random states and random gains."""

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from hsmc import control, systems
from hsmc.control.hierarchical import OK

SYSTEMS = {name: systems.get(name) for name in ("pendubot", "furuta")}
angle = st.floats(-1.0, 1.0)
rate = st.floats(-3.0, 3.0)
gain = st.floats(0.1, 50.0)
state = st.tuples(angle, rate, angle, rate, angle, rate)


@settings(max_examples=150, deadline=None)
@given(
    name=st.sampled_from(list(SYSTEMS)),
    x=state,
    alpha=st.floats(0.2, 5.0),
    c1=gain,
    c2=gain,
    k=gain,
    eta=st.floats(0.0, 5.0),
    k1=gain,
    k2=gain,
    eps=st.floats(0.01, 1.0),
)
def test_theorem1_error_and_surface_dynamics(name, x, alpha, c1, c2, k, eta, k1, k2, eps):
    plant = SYSTEMS[name]
    ctrl = control.get(
        "pfl-smc", plant, switch=f"sat:{eps}", alpha=alpha, c1=c1, c2=c2, k=k, eta=eta, k1=k1, k2=k2
    )
    u, zeta, _, S, code = ctrl(0.0, list(x))
    assume(code == OK)
    f1, f2, g1, g2 = plant.affine(x[:4])
    e, de = x[0] - x[4], x[1] - x[5]
    scale = 1.0 + abs(zeta) + abs(f1) + k1 * abs(e) + k2 * abs(de)
    assert (f1 + g1 * u) - zeta == pytest.approx(-k1 * e - k2 * de, abs=1e-9 * scale)
    # S' with x1d'' = zeta and x4' from the plant, if x1 tracked x1d exactly (x2' = zeta):
    # the reaching law holds for the inner loop's own prediction of x4'
    x4dot = f2 + g2 / g1 * (zeta - f1)
    dS = alpha * (c1 * x[3] + x4dot) + c2 * x[5] + zeta
    sw = min(max(S / eps, -1.0), 1.0)
    assert dS == pytest.approx(-k * S - eta * sw, abs=1e-9 * (1.0 + abs(dS) + k * abs(S)))


@settings(max_examples=150, deadline=None)
@given(
    name=st.sampled_from(list(SYSTEMS)),
    x=state,
    c_outer=gain,
    k_outer=gain,
    eta_outer=st.floats(0.0, 5.0),
    D1=st.floats(0.0, 2.0),
    D2=st.floats(0.0, 2.0),
    eps=st.floats(0.01, 1.0),
)
def test_theorem2_outer_reaching_law(name, x, c_outer, k_outer, eta_outer, D1, D2, eps):
    plant = SYSTEMS[name]
    ctrl = control.get(
        "smc-smc",
        plant,
        switch=f"sat:{eps}",
        c_outer=c_outer,
        k_outer=k_outer,
        eta_outer=eta_outer,
        D1=D1,
        D2=D2,
    )
    u, zeta, s, _, code = ctrl(0.0, list(x))
    assume(code == OK)
    f1, _, g1, _ = plant.affine(x[:4])
    ds = c_outer * (x[1] - x[5]) + (f1 + g1 * u) - zeta
    want = -k_outer * s - (eta_outer + D1) * min(max(s / eps, -1.0), 1.0)
    assert ds == pytest.approx(want, abs=1e-9 * (1.0 + abs(zeta) + abs(f1) + abs(want)))

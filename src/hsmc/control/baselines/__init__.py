"""Baselines the paper compares against (docs/method.md section 6), registered as controllers.

- ``lqr``: LQR on the linearization (python-control), optional Lyapunov redesign.
- ``switching``: ref. [28]'s switching controller, collocated PFL then LQR + redesign.
- ``classic-hsmc``: the aggregated hierarchical SMC of Wang et al. (2004).

Importing :mod:`hsmc.control` registers them (``control.get("switching", plant)``).
"""

from __future__ import annotations

from ..controller import LawSpec
from ..registry import register
from . import classic, lqr, switched

#: LQR weights Q = diag(q1..q4), R = r, and no redesign (eta_lyap = 0): plain LQR.
_LQR = dict(q1=10.0, q2=1.0, q3=10.0, q4=1.0, r=1.0, eta_lyap=0.0, eps_lyap=0.01)
_NO_REDESIGN = dict(eta_lyap=0.0, eps_lyap=0.01)

#: First phase: no passive-link feedback; the paper's switching time of Fig. 6.
_FIRST = dict(kp=190.0, kd=19.0, kq=0.0, kw=0.0, t_switch=3.2, v_switch=0.0)

# Pendubot and Furuta defaults: the best of each baseline's grid by one nominal metric
# (:mod:`hsmc.tune.baselines`, ``python -m hsmc.tune.baselines SYSTEM``), rounded; the
# quadrotor stand keeps the untuned values (its linearization is not stabilizable).
LQR_DEFAULTS = {
    "pendubot": dict(q1=10.0, q2=10.0, q3=100.0, q4=10.0, r=1.0, **_NO_REDESIGN),
    "furuta": dict(q1=100.0, q2=10.0, q3=100.0, q4=10.0, r=1.0, **_NO_REDESIGN),
    "quadrotor-stand": dict(_LQR),
    # any other plant: the untuned weights (the state's units differ, m or rad)
    "*": dict(_LQR),
}
#: The switching controller: first-phase eigenvalues -lam (1, 1.2, 1.4, 1.6) (lam = 6 for the
#: pendubot, 4 for the Furuta pendulum), LQR stage weights of its own grid (ties: when the
#: first phase has settled before the switch the stage never acts, and grid order decides).
SWITCHING_DEFAULTS = {
    "pendubot": dict(
        kp=-660.2,
        kd=-111.3,
        kq=-599.4,
        kw=-79.19,
        t_switch=3.2,
        v_switch=0.0,
        q1=1.0,
        q2=0.1,
        q3=1.0,
        q4=0.1,
        r=1.0,
        **_NO_REDESIGN,
    ),
    "furuta": dict(
        kp=175.8,
        kd=32.81,
        kq=70.14,
        kw=55.63,
        t_switch=3.2,
        v_switch=0.0,
        q1=1.0,
        q2=0.1,
        q3=1.0,
        q4=0.1,
        r=1.0,
        **_NO_REDESIGN,
    ),
    "quadrotor-stand": dict(_FIRST, **_LQR),
    "*": dict(_FIRST, **_LQR),
}
#: Classic HSMC: the paper gives no values; the best of its grid (see :mod:`.tuning`).
CLASSIC_DEFAULTS = {
    "pendubot": dict(alpha=1.5, c1=15.0, c2=20.0, k=15.0, eta=0.1),
    "furuta": dict(alpha=0.5, c1=10.0, c2=2.0, k=15.0, eta=0.1),
}

LQR = register(
    LawSpec(
        "lqr",
        "LQR on the linearization (python-control), Lyapunov redesign (Khalil 14.2)",
        lqr.law,
        lqr.PARAMETERS,
        positive=("r", "eps_lyap"),
        advance=lqr.advance_hold,
        prepare=lqr.prepare,
        defaults=LQR_DEFAULTS,
        uses_switch=False,
    )
)
SWITCHING = register(
    LawSpec(
        "switching",
        "ref. [28]: collocated PFL, switch to LQR + Lyapunov redesign",
        switched.law,
        switched.PARAMETERS,
        positive=("r", "eps_lyap"),
        signed=("kp", "kd", "kq", "kw"),
        advance=switched.advance_latch,
        prepare=switched.prepare,
        defaults=SWITCHING_DEFAULTS,
        uses_switch=False,
    )
)
CLASSIC = register(
    LawSpec(
        "classic-hsmc",
        "classic aggregated hierarchical SMC (Wang et al. 2004)",
        classic.law,
        classic.PARAMETERS,
        positive=("c1", "c2", "k"),
        signed=("alpha",),
        advance=lqr.advance_hold,
        defaults=CLASSIC_DEFAULTS,
        singular_codes={
            classic.SINGULAR_AGGREGATE: (
                "|alpha g1 + g2| below singular_tol |g1(0)| (u divides by it)"
            )
        },
    )
)

__all__ = ["CLASSIC", "LQR", "SWITCHING", "classic", "lqr", "switched"]

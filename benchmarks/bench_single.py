"""One trajectory: hsmc's compiled kernel against a plain-Python RK4 loop and SciPy.

The case (issue 2): a 10-s pendubot PFL-SMC run, sat switching (eps = 0.05), dt = 1e-3,
from the paper's x(0) = (0.4, 0.2, -0.55, 0.2). All three integrate the same equations: the
plain loop is hsmc's kernel uncompiled (``jit=False``), SciPy's ``solve_ivp`` (RK45) runs the
same law continuously in time. Printed: best-of-N wall times and their ratios. Run::

    python benchmarks/bench_single.py
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

from hsmc import control, sim, systems

X0 = [0.4, 0.2, -0.55, 0.2]


def best_of(fn, n):
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def scipy_rk45(plant, ctrl, rtol, atol):
    """SciPy's RK45 on the 6-state closed loop, the law evaluated continuously."""
    z0 = np.concatenate([X0, X0[:2]])
    return solve_ivp(
        sim.closed_loop_rhs(plant, ctrl),
        (0, 10),
        z0,
        method="RK45",
        rtol=rtol,
        atol=atol,
        t_eval=np.linspace(0, 10, 10_001),
    )


def main():
    plant = systems.get("pendubot")
    ctrl = control.get("pfl-smc", plant, switch="sat:0.05")
    kw = dict(t_final=10.0, dt=1e-3)
    t0 = time.perf_counter()
    sim.simulate(plant, ctrl, X0, **kw)
    compile_s = time.perf_counter() - t0
    t_jit, traj = best_of(lambda: sim.simulate(plant, ctrl, X0, **kw), 30)
    t_plain, plain = best_of(lambda: sim.simulate(plant, ctrl, X0, jit=False, **kw), 3)
    t_scipy, sol = best_of(lambda: scipy_rk45(plant, ctrl, 1e-8, 1e-10), 1)
    t_scipy_loose, _ = best_of(lambda: scipy_rk45(plant, ctrl, 1e-3, 1e-6), 1)
    gap = np.max(np.abs(sol.y.T - traj.x))
    print("10-s pendubot PFL-SMC, sat:0.05, dt = 1e-3 (10,000 RK4 steps)")
    print(f"  first call (numba compile + run)  {compile_s:9.3f} s")
    rows = [
        ("hsmc compiled kernel", t_jit),
        ("plain-Python RK4 (same code)", t_plain),
        ("scipy solve_ivp RK45 rtol=1e-8", t_scipy),
        ("scipy solve_ivp RK45 rtol=1e-3", t_scipy_loose),
    ]
    print(f"  {'path':34s} {'time [ms]':>10s} {'ratio to hsmc':>14s}")
    for name, t in rows:
        print(f"  {name:34s} {1e3 * t:10.3f} {t / t_jit:14.1f}")
    print(
        f"  status {traj.status}; plain path equal to {np.max(np.abs(plain.x - traj.x)):.1e};"
        f" max |RK4 (held u) - RK45 (continuous u)| = {gap:.1e}"
    )


if __name__ == "__main__":
    main()

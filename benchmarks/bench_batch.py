"""The batch engine against one-at-a-time integrators, the machine's DGEMM rate, ROA and a
streamed 10^6-case sweep.

The case (issue 5): a 10-s pendubot PFL-SMC run, sat switching (eps = 0.05), dt = 1e-3, from
10,000 initial states drawn uniformly (seed 0) within +-0.05 of the paper's
x(0) = (0.4, 0.2, -0.55, 0.2). Measured in one run, on this machine:

- hsmc batch in lanes (cases innermost, the law and RK4 vectorized across cases; what
  ``run_batch`` runs by default), stopping each case once converged (what ROA and sweeps
  do) and integrating the full 10 s, each the best of 5 runs; and the same batch one case
  at a time
  (``vector=False``, numba prange over cases: the engine before the lanes);
- hsmc single-trajectory path (``simulate``), the same cases one by one;
- SciPy ``solve_ivp`` (RK45; rtol 1e-6, atol 1e-9 and rtol 1e-8, atol 1e-10 as in
  benchmarks/bench_single.py) on the same closed loop, the law evaluated continuously in
  time, plain-Python right-hand side (``hsmc.sim.closed_loop_rhs``);
- python-control ``input_output_response`` on the same closed loop as a ``nlsys`` (it calls
  ``solve_ivp``; rtol 1e-6, atol 1e-9);
- DGEMM: NumPy ``matmul`` of two 2000 x 2000 float64 matrices, 2 n^3 flops, best of 5;
- flops per trajectory: operations counted in the source of one RK4 step and one law
  evaluation (see :func:`flops_per_step`), times the steps taken;
- a 201 x 201 pendubot ROA map (t_final 5 s, dt 1e-3);
- a 10^6-case Monte-Carlo sweep on a local Dask cluster streamed into Zarr, with the peak
  resident memory of the whole process tree (``--cases`` to change its size).

The targets of issue 12 are printed with their measured values (ratios against baselines
measured in the same run); the script never fails on them, so CI can run ``--quick`` and
print. The vector width is read from the compiled kernel's assembly (ymm: 4 doubles,
zmm: 8).

Run::

    python benchmarks/bench_batch.py [--quick] [--before SRC]

``--before SRC`` measures the lanes of another tree too (``SRC`` its ``src`` folder, e.g.
``git worktree add /tmp/before <commit>`` then ``--before /tmp/before/src``), in a
subprocess of the same run, and prints a before/after table: the same flop count, DGEMM
rate and SciPy time divide both.
"""

from __future__ import annotations

import argparse
import ast
import inspect
import shutil
import tempfile
import textwrap
import threading
import time

import numpy as np
from scipy.integrate import solve_ivp

from hsmc import control, systems
from hsmc.sim import closed_loop_rhs, simulate
from hsmc.sim.batch import run_batch

X0 = np.array([0.4, 0.2, -0.55, 0.2])
KW = dict(t_final=10.0, dt=1e-3)


def best_of(fn, n):
    times, out = [], None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def scipy_run(rhs, z0, rtol=1e-6, atol=1e-9):
    return solve_ivp(
        rhs, (0, 10), z0, method="RK45", rtol=rtol, atol=atol, t_eval=np.linspace(0, 10, 10_001)
    )


def python_control_run(rhs, z0):
    import control as ct

    sys = ct.nlsys(
        lambda t, x, u, params: np.asarray(rhs(t, x)), None, inputs=0, states=6, outputs=6
    )
    return ct.input_output_response(
        sys, np.linspace(0, 10, 10_001), 0.0, z0, solve_ivp_kwargs=dict(rtol=1e-6, atol=1e-9)
    )


def dgemm_rate(n=2000, repeat=5) -> float:
    """Flop/s of NumPy's matmul (BLAS DGEMM) on n x n float64 matrices."""
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal((n, n)), rng.standard_normal((n, n))
    a @ b
    t, _ = best_of(lambda: a @ b, repeat)
    return 2.0 * n**3 / t


class _Ops(ast.NodeVisitor):
    """Counts arithmetic: each + - * / ** and unary minus, each call of a math function
    (sin, cos, ...) and each comparison in min/max/abs as one operation."""

    MATH = {"sin", "cos", "tan", "exp", "sqrt", "tanh", "abs", "min", "max"}

    def __init__(self):
        self.n = 0

    def visit_BinOp(self, node):
        self.n += 1
        self.generic_visit(node)

    def visit_UnaryOp(self, node):
        self.n += isinstance(node.op, ast.USub)
        self.generic_visit(node)

    def visit_Call(self, node):
        name = getattr(node.func, "attr", getattr(node.func, "id", ""))
        self.n += name in self.MATH
        self.generic_visit(node)


def count_ops(fn_or_source) -> int:
    src = (
        fn_or_source
        if isinstance(fn_or_source, str)
        else textwrap.dedent(inspect.getsource(fn_or_source))
    )
    v = _Ops()
    v.visit(ast.parse(src))
    return v.n


def flops_per_step(plant, ctrl) -> tuple[int, int]:
    """``(per RK4 plant step, per controller sample)`` operation counts.

    RK4 step: 4 affine evaluations + 4 right-hand sides (6 ops: ``f + g u + d`` twice) + the
    stage arithmetic of ``closed_loop.rk4`` (counted in its source, ``rk4_after`` since the
    lanes reuse the first stage; a sin or cos counts as one operation, as it did before the
    kernels evaluated them as polynomials, and so does tanh). Sample: one affine + the law
    and its helpers + ``advance`` + ``classify`` and ``accumulate`` (about 40). The same count
    for every tree a run compares, so a fraction of DGEMM is a speed.
    """
    from hsmc.control import hierarchical, switching
    from hsmc.sim import closed_loop

    affine = count_ops(plant.affine_source)
    rk4_stages = count_ops(getattr(closed_loop, "rk4_after", closed_loop.rk4))
    step = 4 * (affine + 6) + rk4_stages
    law = (
        count_ops(ctrl.spec.law)
        + count_ops(hierarchical.inner_zeta)
        + count_ops(hierarchical.sliding_surface)
        + count_ops(hierarchical.singular_code)
        + count_ops(switching.switch)
        + count_ops(hierarchical.advance_desired)
        # g2 / g1, a helper of its own since the laws share one division by g1
        + (count_ops(hierarchical.ratio) if hasattr(hierarchical, "ratio") else 0)
    )
    return step, affine + law + 40


def memory_sampler():
    """Peak RSS [bytes] of this process and all its children, sampled every 50 ms."""
    import psutil

    me = psutil.Process()
    peak = [0]
    stop = threading.Event()

    def sample():
        while not stop.is_set():
            total = 0
            for p in [me, *me.children(recursive=True)]:
                try:
                    total += p.memory_info().rss
                except psutil.Error:
                    pass
            peak[0] = max(peak[0], total)
            time.sleep(0.05)

    th = threading.Thread(target=sample, daemon=True)
    th.start()
    return peak, lambda: (stop.set(), th.join())


def million_sweep(n_cases: int) -> dict:
    from hsmc.analysis.distributed import run_sweep
    from hsmc.analysis.sweep import SweepSpec, parse_axis

    axes = [
        parse_axis(a, True) for a in ("x1=-0.6:0.6", "x2=-0.3:0.3", "x3=-0.6:0.6", "x4=-0.3:0.3")
    ]
    spec = SweepSpec(
        "pendubot",
        "pfl-smc",
        axes=axes,
        samples=n_cases,
        seed=1,
        t_final=5.0,
        dt=1e-3,
        chunk=20_000,
    )
    path = tempfile.mkdtemp(prefix="hsmc-bench-") + "/sweep.zarr"
    peak, stop = memory_sampler()
    t0 = time.perf_counter()
    try:
        out = run_sweep(spec, path)
    finally:
        stop()
        shutil.rmtree(path.rsplit("/", 1)[0], ignore_errors=True)
    return {"seconds": time.perf_counter() - t0, "peak_rss": peak[0], **out}


def vector_width(plant, ctrl) -> str:
    """The widest packed-double registers in the lanes kernel's assembly (numba shows no
    assembly for code loaded from its cache: the kernel is compiled afresh here, uncached,
    and run on a few cases)."""
    import os
    import re

    from hsmc.sim import disturbance, kernel
    from hsmc.sim.batch import LANES, _run_lanes

    try:  # hsmc 0.3: build composes in hsmc.sim.compose (an older tree: in kernel)
        from hsmc.sim.compose import build
    except ImportError:
        build = kernel.build

    os.environ["HSMC_KERNEL_CACHE"] = "0"
    try:
        k = build.__wrapped__(plant.affine_kernel, ctrl.spec.law, ctrl.spec.advance,
                                     disturbance.make(None).kernel, True)  # fmt: skip
    finally:
        os.environ.pop("HSMC_KERNEL_CACHE")
    run = kernel.settings(1e-3, 1, 10, 1e-3, 1e2, 1e-2, False, plant.revolute)
    par = kernel.Params(*(tuple(map(float, v)) for v in (plant.p, ctrl.model.p,
                                                         ctrl.gains_vector, [])))  # fmt: skip
    x0 = np.tile(np.concatenate([X0, X0[:2]]), (LANES, 1))
    _run_lanes(k.run_batch_lanes, x0, run, par, np.inf, kernel.new_metrics(LANES),
               np.arange(LANES), 1)  # fmt: skip
    fn = k.run_batch_lanes
    asm = "".join(fn.inspect_asm(sig) for sig in fn.signatures)
    zmm = len(re.findall(r"v\w+pd\s+[^\n]*%zmm", asm))
    ymm = len(re.findall(r"v\w+pd\s+[^\n]*%ymm", asm))
    if zmm:
        return f"zmm (AVX-512, 8 doubles): {zmm} packed-double instructions, {ymm} on ymm"
    if ymm:
        return f"ymm (AVX2, 4 doubles): {ymm} packed-double instructions, none on zmm"
    return "scalar: no packed-double instructions on ymm or zmm"


def lanes_measure(plant, ctrl, x0) -> dict:
    """The lanes' own numbers (what ``--before`` measures on another tree too): the batch
    stopping once converged and over the full horizon (best of 5, as the DGEMM rate: on a
    shared machine a 1,000-case run of 0.1 s swings by 20%), the 201 x 201 ROA map
    (best of 2) and the vector width; samples visited, for the flop count."""
    from hsmc.analysis.roa import roa_grid

    run_batch(plant, ctrl, x0[:8], **KW)  # compile (or load from the kernel cache)
    t_stop, res = best_of(lambda: run_batch(plant, ctrl, x0, **KW), 5)
    t_full, full = best_of(lambda: run_batch(plant, ctrl, x0, stop_on_converge=False, **KW), 5)
    grid = {"x1": (-1, 1, 201), "x3": (-1, 1, 201)}
    roa_grid(plant, ctrl, {"x1": (-1, 1, 5), "x3": (-1, 1, 5)})
    t_roa, ds = best_of(lambda: roa_grid(plant, ctrl, grid), 2)
    return {
        "stop": t_stop / len(x0),
        "full": t_full / len(x0),
        "steps_stop": float(np.sum(res.n_samples - 1)),
        "steps_full": float(np.sum(full.n_samples - 1)),
        "converged": res.counts()["converged"],
        "roa": t_roa,
        "roa_converged": int((ds["status"] == 1).sum()),
        "width": vector_width(plant, ctrl),
        "final": full.final.tolist(),
    }


def before_measure(src: str, n_batch: int) -> dict:
    """:func:`lanes_measure` with the hsmc of another source tree (``src``, the folder that
    holds its ``hsmc`` package), in a subprocess, in this run."""
    import json
    import os
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": src}
    cmd = [sys.executable, __file__, "--lanes-json", str(n_batch)]
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def _cases(n_batch: int) -> np.ndarray:
    return X0 + np.random.default_rng(0).uniform(-0.05, 0.05, (n_batch, 4))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=1_000_000, help="size of the streamed sweep")
    ap.add_argument("--quick", action="store_true", help="1,000 batch cases, 10^5 sweep")
    ap.add_argument(
        "--before",
        metavar="SRC",
        help="also measure the lanes of another tree (its src folder, e.g. a git worktree of "
        "an older commit) in this run, for a before/after table",
    )
    ap.add_argument("--lanes-json", type=int, metavar="N", help=argparse.SUPPRESS)
    args = ap.parse_args()
    plant = systems.get("pendubot")
    ctrl = control.get("pfl-smc", plant, switch="sat:0.05")
    if args.lanes_json:  # the subprocess of --before
        import json

        print(json.dumps(lanes_measure(plant, ctrl, _cases(args.lanes_json))))
        return
    n_batch = 1_000 if args.quick else 10_000
    n_sweep = 100_000 if args.quick else args.cases
    x0 = _cases(n_batch)
    t0 = time.perf_counter()
    run_batch(plant, ctrl, x0[:8], **KW)  # compile (or load from the kernel cache)
    run_batch(plant, ctrl, x0[:8], vector=False, **KW)
    simulate(plant, ctrl, X0, **KW)
    t_compile = time.perf_counter() - t0

    lanes = lanes_measure(plant, ctrl, x0)
    before = before_measure(args.before, n_batch) if args.before else None
    n_one = n_batch // 4
    t_one, one = best_of(
        lambda: run_batch(plant, ctrl, x0[:n_one], stop_on_converge=False, vector=False, **KW), 2
    )
    gap = float(np.max(np.abs(one.final - np.asarray(lanes["final"])[:n_one])))
    n_single = 300
    t_single, _ = best_of(lambda: [simulate(plant, ctrl, x, **KW) for x in x0[:n_single]], 2)
    t_single_stop, _ = best_of(
        lambda: [simulate(plant, ctrl, x, stop_on_converge=True, **KW) for x in x0[:n_single]], 1
    )
    rhs = closed_loop_rhs(plant, ctrl)
    z0s = [np.concatenate([x, x[:2]]) for x in x0[:3]]
    t_scipy, _ = best_of(lambda: [scipy_run(rhs, z) for z in z0s], 1)
    t_scipy8, _ = best_of(lambda: [scipy_run(rhs, z, 1e-8, 1e-10) for z in z0s], 1)
    t_pyctl, _ = best_of(lambda: [python_control_run(rhs, z) for z in z0s[:1]], 1)

    per = {
        "batch (lanes), stop once converged": lanes["stop"],
        "batch (lanes), full 10 s": lanes["full"],
        "batch one case at a time, full 10 s": t_one / n_one,
        "single path simulate(), full 10 s": t_single / n_single,
        "single path, stop once converged": t_single_stop / n_single,
        "scipy solve_ivp RK45, rtol 1e-6": t_scipy / len(z0s),
        "scipy solve_ivp RK45, rtol 1e-8": t_scipy8 / len(z0s),
        "python-control input_output_response": t_pyctl,
    }
    full_ms = lanes["full"]
    print(
        f"10-s pendubot PFL-SMC, sat:0.05, dt = 1e-3; {n_batch:,} cases near the paper's x0 "
        f"({lanes['converged']:,} converged); {_threads()} numba threads; first calls "
        f"(compilation or the kernel cache) {t_compile:.1f} s"
    )
    print(f"  {'path':40s} {'ms / trajectory':>16s} {'x batch(full)':>14s}")
    for name, t in per.items():
        print(f"  {name:40s} {1e3 * t:16.4f} {t / full_ms:14.1f}")
    print(f"  lanes vs one case at a time: max |final state difference| = {gap:.1e}")

    step, sample = flops_per_step(plant, ctrl)
    peak = dgemm_rate()

    def rates(m):
        # flop/s over the full horizon and with early stop, by this tree's operation count
        return (m["steps_full"] * (step + sample) / (m["full"] * n_batch),
                m["steps_stop"] * (step + sample) / (m["stop"] * n_batch))  # fmt: skip

    rate_full, rate_stop = rates(lanes)
    print(
        f"  operations: {step} per RK4 step + {sample} per sample "
        f"-> {(step + sample) * 1e4:.3g} per full trajectory"
    )
    print(
        f"  DGEMM (numpy matmul 2000^3): {peak / 1e9:.2f} GFlop/s; batch achieves "
        f"{rate_full / 1e9:.2f} GFlop/s full ({rate_full / peak:.1%} of DGEMM), "
        f"{rate_stop / 1e9:.2f} GFlop/s with early stop ({rate_stop / peak:.1%})"
    )
    print(f"  vector width of the lanes kernel: {lanes['width']}")
    print(
        f"  201 x 201 ROA map (t_final 5 s): {lanes['roa']:.2f} s "
        f"({lanes['roa_converged']:,} converged cells)"
    )
    if before is not None:
        bgap = float(np.max(np.abs(np.asarray(before["final"]) - np.asarray(lanes["final"]))))
        rows = [("", "before", "after")]
        for name, key in (("batch, full 10 s [ms / case]", "full"),
                          ("batch, stop once converged [ms / case]", "stop")):  # fmt: skip
            rows.append((name, f"{1e3 * before[key]:.4f}", f"{1e3 * lanes[key]:.4f}"))
        rows.append(("SciPy RK45 rtol 1e-6 / batch (full)",
                     *(f"{per['scipy solve_ivp RK45, rtol 1e-6'] / m['full']:.1f}x"
                       for m in (before, lanes))))  # fmt: skip
        rows.append(("fraction of DGEMM (full horizon)",
                     *(f"{rates(m)[0] / peak:.1%}" for m in (before, lanes))))  # fmt: skip
        rows.append(("201 x 201 ROA map [s]", f"{before['roa']:.3f}", f"{lanes['roa']:.3f}"))
        rows.append(("vector width", before["width"].split(":")[0], lanes["width"].split(":")[0]))
        print(f"  before ({args.before}) and after (this tree), measured in this run:")
        for a, b, c in rows:
            print(f"    {a:40s} {b:>24s} {c:>24s}")
        print(f"    max |final state difference| before vs after: {bgap:.1e}")

    targets = [
        ("full 10-s trajectory [ms/case]", 1e3 * full_ms, "<=", 0.15),
        ("fraction of DGEMM", rate_full / peak, ">=", 0.25),
        ("x SciPy RK45 rtol 1e-6", per["scipy solve_ivp RK45, rtol 1e-6"] / full_ms, ">=", 80.0),
        ("201 x 201 ROA map [s]", lanes["roa"], "<=", 0.5),
    ]
    print(
        f"  issue 12 targets ({n_batch:,} cases; measured in this run; printed, never failed on):"
    )
    for name, value, op, goal in targets:
        met = value <= goal if op == "<=" else value >= goal
        print(f"    {name:32s} {value:10.4g}  target {op} {goal:g}  {'met' if met else 'NOT met'}")

    m = million_sweep(n_sweep)
    print(
        f"  {n_sweep:,}-case Monte-Carlo sweep, local Dask cluster -> Zarr: "
        f"{m['seconds']:.1f} s ({1e3 * m['seconds'] / n_sweep:.3f} ms/case), peak RSS of the "
        f"process tree {m['peak_rss'] / 2**30:.2f} GiB, converged fraction "
        f"{m['converged_fraction']:.4f} (Wilson 95% {m['wilson95'][0]:.4f}-"
        f"{m['wilson95'][1]:.4f})"
    )


def _threads() -> int:
    import numba

    return numba.get_num_threads()


if __name__ == "__main__":
    main()

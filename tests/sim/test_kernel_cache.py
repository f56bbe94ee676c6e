"""The ahead-of-time compiled loop: the same bits as numba's, and only what hsmc built."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from hsmc import control, systems
from hsmc.sim import compose, kernel_cache, simulate
from hsmc.sim.closed_loop import no_record
from hsmc.sim.disturbance import make
from hsmc.sim.estimators import Estimator
from hsmc.sim.imperfections import Imperfections
from hsmc.sim.kernel import (
    N_HW,
    Outcome,
    Params,
    kernel_affine,
    neutral_board,
    new_metrics,
    settings,
)

PEND = systems.get("pendubot")
CTRL = control.get("pfl-smc", PEND, switch="sat:0.05")
# the same law told the board's limit: the board's run goes to its horizon (1.5 s; CTRL
# alone winds up and diverges at 0.04 s)
TOLD = control.get("pfl-smc", PEND, switch="sat:0.05", u_max=3.0, anti_windup=True)
X0 = [0.4, 0.2, -0.55, 0.2]
# every stage of the board's pipeline, so that the flat arguments carry each field
# (per-angle counts, the Kalman filter's parameters, bias, PWM steps and the predictor too)
BOARD = Imperfections(noise_std=(1e-4, 1e-3, 1e-4, 1e-3), counts_per_rev=(4096, 2048),
                      velocity=Estimator("kalman", q_torque=0.1), delay=1, u_max=3.0, tau=2e-3,
                      seed=7, torque_noise_std=0.01, bias=(1e-4, 2e-3, -1e-4, -2e-3),
                      pwm_steps=255, predictor=True)  # fmt: skip
RUN = dict(t_final=1.5, dt=1e-3, control_period=2e-3, disturbance="paper-sin",
           imperfections=BOARD, record_every=3)  # fmt: skip


def _pieces(dist="paper-sin"):
    # the piece simulate builds with (every built-in disturbance is one)
    return (PEND.affine_kernel, CTRL.spec.law, CTRL.spec.advance, make(dist).piece)


def assert_an_exception_inside_is_raised_by_numbas_loop(loop, monkeypatch):
    """An exception inside a library's ``loop`` (numpy's refusal of a negative size: a delay
    line of -1 samples) is reported by numba's code and raised here by numba's own loop."""
    run = settings(1e-3, 1, 10, 1e-3, 100.0, 1e-2, False, (False, False))
    par = Params(PEND.p, PEND.p, CTRL.gains_vector, make("paper-sin").kernel_dp())
    out = Outcome(np.empty(6), np.empty(4), new_metrics(), np.zeros(N_HW))
    said = []  # what numba's code reports (stderr, through Python's unraisable hook)
    monkeypatch.setattr(sys, "unraisablehook", said.append)
    with pytest.raises(ValueError, match="negative dimensions"):
        loop(np.array([*X0, 0.4, 0.2]), 0, run, par, neutral_board()._replace(delay=-2), out,
             no_record())  # fmt: skip
    assert [type(u.exc_value) for u in said] == [ValueError]


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("HSMC_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(kernel_cache, "_LOADED", {})
    monkeypatch.setattr(kernel_cache, "BUILD_AOT", False)
    # numba's own route to the library (tests/sim/test_shipped_loops.py: the shipped IR's)
    monkeypatch.setattr(kernel_cache, "_shipped", lambda *pieces: None)
    return tmp_path / "kernels"


def test_the_ahead_of_time_loop_gives_numbas_bits(cache, monkeypatch, capfd):
    from hsmc.systems import mechanical

    monkeypatch.setattr(mechanical, "_SAID", set())
    assert kernel_cache.load_loop(*_pieces()) is None  # none built, none asked for
    monkeypatch.setattr(kernel_cache, "BUILD_AOT", True)
    capfd.readouterr()
    loop = kernel_cache.load_loop(*_pieces())  # from an empty cache: numba compiles too
    assert loop is not None, "the ahead-of-time library could not be built"
    err = capfd.readouterr().err
    notice = "hsmc: compiling the pendubot built-in laws kernel once, about "
    assert err.count(notice) == 1 and err.count("\n") == 1, err  # one line for both parts
    times = json.loads((cache / "compile-times.json").read_text())
    assert times["jit+aot"] > 0
    aot = simulate(PEND, TOLD, X0, **RUN)
    # numba's files of the loop it compiled on the way are vouched for: another process's
    # numba loop loads them instead of compiling again (issue 27)
    stem = kernel_cache._named(kernel_affine(PEND.affine_kernel), *_pieces()[1:])[1]
    files = kernel_cache._numba_files(cache, stem)
    assert files and set(kernel_cache._manifest(cache, stem)) == {f.name for f in files}
    monkeypatch.setattr(kernel_cache, "BUILD_AOT", False)
    monkeypatch.setattr(kernel_cache, "_LOADED", {})
    compose.build.cache_clear()  # the board's run built its pieces in this process already
    monkeypatch.setenv("HSMC_AOT", "0")
    jit = simulate(PEND, TOLD, X0, **RUN)  # numba's loop, from its disk cache
    module = kernel_cache._LOADED[stem]
    assert sum(module.loop.stats.cache_misses.values()) == 0
    assert sum(module.loop.stats.cache_hits.values()) == 1
    monkeypatch.delenv("HSMC_AOT")
    assert aot.status == jit.status and aot.reason == jit.reason
    for name in ("t", "x", "u", "y", "u_command", "s", "S", "actuator", "metrics_vector"):
        np.testing.assert_array_equal(getattr(aot, name), getattr(jit, name), err_msg=name)
    assert aot.summary() == jit.summary()
    # a process that only simulates never imports numba once the library exists
    code = (
        "import sys; from hsmc import control, sim, systems;"
        "p = systems.get('pendubot'); c = control.get('pfl-smc', p, switch='sat:0.05');"
        f"sim.simulate(p, c, {X0}, t_final=0.2, dt=1e-3, disturbance='paper-sin');"
        "print('numba' in sys.modules)"
    )
    env = {**os.environ, "HSMC_CACHE_DIR": str(cache.parent)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False"]
    assert_an_exception_inside_is_raised_by_numbas_loop(kernel_cache.load_loop(*_pieces()),
                                                        monkeypatch)  # fmt: skip
    # HSMC_AOT=0 turns it off
    monkeypatch.setenv("HSMC_AOT", "0")
    monkeypatch.setattr(kernel_cache, "_LOADED", {})
    assert kernel_cache.load_loop(*_pieces()) is None


def test_an_extension_hsmc_did_not_record_is_never_imported(cache, monkeypatch):
    stem = kernel_cache._named(kernel_affine(PEND.affine_kernel), *_pieces()[1:])[1]
    name, so, manifest = kernel_cache._aot_paths(stem)
    cache.mkdir(parents=True)
    # a planted "extension" that would exit if it were ever loaded, with no manifest ...
    so.write_bytes(b"\x7fELF not what hsmc built")
    assert kernel_cache.load_loop(*_pieces()) is None
    # ... or with a manifest that records other bytes
    manifest.write_text(json.dumps({so.name: "0" * 64}))
    assert kernel_cache.load_loop(*_pieces()) is None
    assert so.read_bytes() == b"\x7fELF not what hsmc built"  # not ours to delete


def test_a_failed_build_is_said_once_and_retried_when_the_toolchain_changes(
    cache, monkeypatch, capfd
):
    from hsmc.systems import mechanical

    calls = []

    def broken(*args):
        calls.append(args)
        raise OSError("no C compiler here")

    monkeypatch.setattr(mechanical, "_SAID", set())
    monkeypatch.setattr(kernel_cache, "BUILD_AOT", True)
    monkeypatch.setattr(kernel_cache, "_aot_build", broken)
    capfd.readouterr()
    assert kernel_cache.load_loop(*_pieces()) is None
    assert "the ahead-of-time loop could not be built (OSError: no C compiler here)" in (
        capfd.readouterr().err
    )
    stem = kernel_cache._named(kernel_affine(PEND.affine_kernel), *_pieces()[1:])[1]
    manifest = kernel_cache._aot_paths(stem)[2]
    record = json.loads(manifest.read_text())
    assert record == {"failed": "OSError: no C compiler here", "env": kernel_cache._build_env()}
    assert kernel_cache.load_loop(*_pieces()) is None
    assert len(calls) == 1  # the second process (or call) goes straight to numba's loop
    assert capfd.readouterr().err == ""  # and says nothing again
    # an upgrade of hsmc, numba or the compiler: tried again (issue 27: disabled for good)
    monkeypatch.setattr(kernel_cache, "_build_env", lambda: "another toolchain")
    assert kernel_cache.load_loop(*_pieces()) is None
    assert len(calls) == 2
    # a record of the old format (no "env") is retried too
    manifest.write_text(json.dumps({"failed": "OSError: old"}))
    assert kernel_cache.load_loop(*_pieces()) is None
    assert len(calls) == 3
    # and simulate still runs, on numba's loop
    assert simulate(PEND, CTRL, X0, t_final=0.05, dt=1e-3).status in ("finished", "converged")


def test_a_killed_builds_folder_is_removed_by_the_next_build(cache):
    cache.mkdir(parents=True)
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    killed = cache / f".hsmc_aot_0123_abc.{int(dead.stdout)}.x1y2"
    killed.mkdir()
    running = cache / f".hsmc_aot_0123_abc.{os.getpid()}.x1y2"
    running.mkdir()
    foreign = cache / ".hsmc_aot_notes"  # no pid in the name: not hsmc's build folder
    foreign.mkdir()
    kernel_cache._clean_stale_builds(cache)
    assert not killed.exists() and running.exists() and foreign.exists()


def test_seal_merges_what_two_processes_wrote(cache):
    """The manifest after two processes compiled the same module: both files recorded
    (before, the second seal replaced the first's record, or a verify removed the other's
    fresh files, and the next process compiled again)."""
    d = cache
    pyc = d / "__pycache__"
    pyc.mkdir(parents=True)
    stem = "hsmc_loop_test"
    (pyc / f"{stem}.loop-1.py311.nbi").write_bytes(b"index of A")

    class Entry:
        class stats:  # noqa: N801 (numba's attribute)
            cache_misses = {"sig": 1}

    class Module:
        __hsmc_cache__ = {"dir": d, "stem": stem, "sealed_misses": 0}

    for n in kernel_cache.ENTRIES:
        setattr(Module, n, Entry)
    kernel_cache.seal(Module)
    (pyc / f"{stem}.loop-1.py311.1.nbc").write_bytes(b"code of B")  # another process's file
    Module.__hsmc_cache__["sealed_misses"] = 0
    kernel_cache.seal(Module)
    known = kernel_cache._manifest(d, stem)
    assert set(known) == {f"{stem}.loop-1.py311.nbi", f"{stem}.loop-1.py311.1.nbc"}
    kernel_cache._verify(d, stem)  # both vouched for: both kept
    assert len(list(pyc.iterdir())) == 2


def _fail():
    raise RuntimeError("no compiler today")


def _simulate_briefly(system, law):
    """A job of compile_ahead (run in a worker process): a few steps of ``law``'s loop."""
    plant = systems.get(system)
    simulate(plant, control.get(law, plant), control.paper_x0(system, law), t_final=0.01,
             dt=1e-3)  # fmt: skip


@pytest.mark.slow  # two kernels compiled from an empty cache in two fresh processes
def test_compile_ahead_compiles_independent_kernels_in_workers_once(cache, monkeypatch, capfd):
    from hsmc.systems import mechanical

    monkeypatch.setattr(mechanical, "_SAID", set())
    compose.build.cache_clear()  # kernels built by earlier tests, from another cache
    piece = make("none").piece

    def job(system, law, fn=_simulate_briefly):
        spec = control.REGISTRY[law]
        pieces = (systems.get(system).affine_kernel, spec.law, spec.advance, piece)
        return pieces, fn, (system, law) if fn is _simulate_briefly else ()

    runs = [("pendubot", "pfl-smc"), ("furuta", "pfl-smc")]
    jobs = [job(*r) for r in runs]
    # a job that fails in its worker: said, and the worker's next job still runs
    broken = job("acrobot", "lqr", _fail)
    capfd.readouterr()
    # the same kernel asked twice (and another built-in law on the same system: the same
    # module of every built-in law): compiled once; two workers, however busy the machine is
    asked = [jobs[0], broken, jobs[1], jobs[0], job("pendubot", "smc-smc")]
    assert kernel_cache.compile_ahead(asked, workers=2) == 3
    err = capfd.readouterr().err
    assert err.count("\n") == 2, err
    want = "compiling 3 kernels once (pendubot built-in laws, acrobot built-in laws, furuta"
    assert want in err
    assert "compiling ahead failed for acrobot built-in laws: RuntimeError: no compiler" in err
    assert json.loads((cache / "compile-times.json").read_text())["ahead"] > 0
    for system, law in [*runs, ("pendubot", "smc-smc")]:  # compiled by a worker, vouched for
        _simulate_briefly(system, law)  # loaded here, not compiled
        spec = control.REGISTRY[law]
        affine = kernel_affine(systems.get(system).affine_kernel)
        stem = kernel_cache._named(affine, spec.law, spec.advance, piece)[1]
        loop = kernel_cache._LOADED[stem].loop
        assert sum(loop.stats.cache_misses.values()) == 0, system
        assert sum(loop.stats.cache_hits.values()) >= 1, system
    assert capfd.readouterr().err == ""  # no second notice: nothing compiled here
    assert kernel_cache.compile_ahead(jobs, workers=2) == 0  # all compiled: no workers


def test_one_kernel_compiles_in_the_background_beside_the_caller(cache, monkeypatch, capfd):
    from hsmc.systems import mechanical

    monkeypatch.setattr(mechanical, "_SAID", set())
    lqr = control.REGISTRY["lqr"]
    job = ((systems.get("acrobot").affine_kernel, lqr.law, lqr.advance, make("none").piece),
           _fail, ())  # fmt: skip
    # one kernel waited on at once: no worker, the caller compiles it as it goes
    assert kernel_cache.compile_ahead([job], workers=2) == 0
    capfd.readouterr()
    started = kernel_cache.start_compiling([job], workers=1, background=True)
    assert started.jobs == 1  # one worker beside the caller
    err = capfd.readouterr().err
    assert "compiling 1 kernel once (acrobot built-in laws) in the background, 1 at a time" in err
    assert started.wait() == 1
    err = capfd.readouterr().err
    assert "compiling ahead failed for acrobot built-in laws: RuntimeError: no compiler" in err
    # none when the caller leaves no CPU for it
    assert kernel_cache.start_compiling([job], workers=0, background=True).jobs == 0


def test_compile_ahead_workers_from_the_environment(cache, monkeypatch):
    piece = make("none").piece
    never = []
    lqr = control.REGISTRY["lqr"]
    jobs = [
        ((systems.get(n).affine_kernel, lqr.law, lqr.advance, piece), never.append, (n,))
        for n in ("pendubot", "furuta")
    ]  # fmt: skip
    monkeypatch.setenv("HSMC_COMPILE_WORKERS", "two")
    with pytest.raises(ValueError, match="HSMC_COMPILE_WORKERS must be a whole number.*'two'"):
        kernel_cache.compile_ahead(jobs)
    for off in ("0", "1"):  # fewer than two processes: the caller compiles as it goes
        monkeypatch.setenv("HSMC_COMPILE_WORKERS", off)
        assert kernel_cache.compile_ahead(jobs) == 0
    monkeypatch.setenv("HSMC_COMPILE_WORKERS", "2")
    monkeypatch.setenv("HSMC_KERNEL_CACHE", "0")  # no cache to compile into: nothing to do
    assert kernel_cache.compile_ahead(jobs) == 0
    assert never == [] and not (cache / "__pycache__").exists()


def test_idle_cpus_are_what_the_cpus_did_over_the_window(monkeypatch):
    # (idle, total) jiffies of all CPUs before and after the window
    monkeypatch.setattr(kernel_cache.os, "cpu_count", lambda: 4)
    monkeypatch.setattr(kernel_cache.os, "sched_getaffinity", lambda pid: {0, 1, 2, 3})
    for ticks, want in (
        ([(1000, 4000), (1400, 4400)], 4),  # all idle
        ([(1000, 4000), (1150, 4400)], 2),  # 1.5 of 4 idle: rounded
        ([(1000, 4000), (1000, 4400)], 1),  # all busy: at least this process's one
    ):
        seq = iter(ticks)
        monkeypatch.setattr(kernel_cache, "_cpu_ticks", lambda seq=seq: next(seq))
        assert kernel_cache._idle_cpus(window=0.0) == want
    # no /proc/stat: the 1-minute load average less this process
    monkeypatch.setattr(kernel_cache, "_cpu_ticks", lambda: None)
    monkeypatch.setattr(kernel_cache.os, "getloadavg", lambda: (2.0, 0.0, 0.0))
    assert kernel_cache._idle_cpus(window=0.0) == 3
    # the real file, where there is one: a count of this machine's CPUs
    monkeypatch.undo()
    assert 1 <= kernel_cache._idle_cpus(window=0.05) <= (os.cpu_count() or 1)


def test_the_module_of_every_built_in_law_runs_the_law_its_gains_mark():
    """Every built-in law through the one compiled module of the pendubot (its mark in the
    gains) gives the plain path's run of that law alone; gains without a mark meet no law:
    the loop answers NO_LAW_MARK, and simulate's reason names it."""
    from hsmc.sim.kernel import NO_LAW_MARK
    from hsmc.sim.simulate import singular_reason

    stems = set()
    for name, spec in control.REGISTRY.items():
        ctrl = control.get(name, PEND)
        x0 = control.paper_x0("pendubot", name)
        fast = simulate(PEND, ctrl, x0, t_final=0.5, dt=1e-3)
        plain = simulate(PEND, ctrl, x0, t_final=0.5, dt=1e-3, jit=False)
        np.testing.assert_allclose(fast.x, plain.x, rtol=0, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(fast.u, plain.u, rtol=0, atol=1e-10, err_msg=name)
        found = kernel_cache.law_set(spec.law, spec.advance)
        assert found is not None and found[0][found[1]] == (spec.law, spec.advance)
        stems.add(kernel_cache._named(kernel_affine(PEND.affine_kernel), spec.law,
                                      spec.advance, make("none").piece)[1])  # fmt: skip
    assert len(stems) == 1  # one module for them all
    k = compose.build(PEND.affine_kernel, CTRL.spec.law, CTRL.spec.advance, make("none").piece)
    run = settings(1e-3, 1, 10, 1e-3, 1e2, 1e-2, False, (True, True))
    out = Outcome(np.empty(6), np.empty(4), new_metrics(), np.zeros(N_HW))
    par = Params(PEND.p, PEND.p, CTRL.gains_vector, make("none").kernel_dp())
    z0 = np.array([*X0, X0[0], X0[1]])
    _, code, n, _ = k.loop(z0, 0, run, par, neutral_board(), out, k.module.no_record())
    assert code == NO_LAW_MARK and n == 1
    assert "without pfl-smc's mark" in singular_reason(CTRL, z0, code)


def test_a_law_of_ones_own_keeps_a_module_and_gains_of_its_own():
    """A law outside hsmc's registry is no member of the built-in set: its gains reach the
    kernel as they are, its module holds it alone (the template's gains-taking advance
    wrapped around its own), and the built-in laws' marks sit before the gains' tail, the
    entries every law reads from the end, which keep their places from the end."""
    from hsmc.control.hierarchical import N_TAIL, U_MAX

    def my_law(t, x1, x2, x3, x4, x5, x6, f1, f2, g1, g2, gains):
        return 0.0, 0.0, 0.0, 0.0, 0

    gv = CTRL.gains_vector
    assert kernel_cache.law_set(my_law, CTRL.spec.advance) is None
    np.testing.assert_array_equal(kernel_cache.kernel_gains(my_law, CTRL.spec.advance, gv), gv)
    marked = kernel_cache.kernel_gains(CTRL.spec.law, CTRL.spec.advance, np.stack([gv, gv]))
    assert marked.shape == (2, gv.size + 1)
    index = kernel_cache.law_set(CTRL.spec.law, CTRL.spec.advance)[1]
    np.testing.assert_array_equal(marked[:, -N_TAIL - 1], kernel_cache.LAW_MARK - index)
    np.testing.assert_array_equal(marked[:, U_MAX], gv[U_MAX])  # the tail, from the end
    for row in marked:  # the law's own entries, from the start
        np.testing.assert_array_equal(row[: gv.size - N_TAIL], gv[: gv.size - N_TAIL])
    lqr = control.REGISTRY["lqr"]
    text, _ = kernel_cache.generated_text(PEND.affine_kernel, lqr.law, lqr.advance,
                                          make("none").piece, lanes=True)  # fmt: skip
    assert "own_advance = _advance_0" in text and "_law_set" not in text

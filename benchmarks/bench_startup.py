"""Start-up of the ``hsmc`` command: whole processes, beside ``python -c "import numpy"``.

Each command runs as a fresh process ``--runs`` times (after one warm-up run, so the model
cache and numba's disk cache are filled: "second run"); printed are the median, min and max
wall time and the median's ratio to the numpy baseline measured in the same run. Targets
(issue 12.1): ``hsmc --help`` within 3x of the baseline, ``hsmc simulate pendubot --json``
within 5x, ``hsmc design pendubot --poles -7 -8 -9`` within 5x; and the first
``hsmc simulate`` after install (an empty cache: every kernel compiled) at most 2x what it
was before (compare with ``--src`` pointing at an older checkout's ``src``). Run::

    python benchmarks/bench_startup.py            # 7 runs each, 1 first run
    python benchmarks/bench_startup.py --runs 3 --markdown
    python benchmarks/bench_startup.py --src /path/to/old/checkout/src   # "before"
    python benchmarks/bench_startup.py --cold           # empty cache against warm (issue 24)
    python benchmarks/bench_startup.py --cold --full    # also benchmark --quick, reproduce
    python benchmarks/bench_startup.py --breakdown      # numba's cache, part by part
    python benchmarks/bench_startup.py --against OLD/src --match simulate --runs 3
                                        # first runs, before and after alternating
    python benchmarks/bench_startup.py --page           # the page: first view, ROA map
    python benchmarks/bench_startup.py --compile --runs 3  # one kernel's compilation
    python benchmarks/bench_startup.py --compile --against OLD/src --runs 5  # alternating

``--cold`` runs each command of :data:`COLD` from an empty ``HSMC_CACHE_DIR``, then again on
the cache it filled (warm), and prints wall and CPU seconds (the process and its children:
numba, the C compiler) beside ``python -c "import numpy"``, the compiled closed-loop modules
it left in the cache (``hsmc_loop_*``: one per system, law, advance and disturbance) with the
entry points numba compiled in them (its ``.nbi`` index files), and whether the one-line
compile notice was on stderr.

The ``hsmc`` of this interpreter's environment is used (``python -m hsmc.cli`` when no
script is installed), with the ``PYTHONPATH`` of this process.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: (label, argv after ``hsmc``, target ratio to the numpy baseline or None)
COMMANDS = [
    ("hsmc --help", ["--help"], 3.0),
    ("hsmc simulate pendubot --json", ["simulate", "pendubot", "--json"], 5.0),
    (
        "hsmc design pendubot --poles -7 -8 -9",
        ["design", "pendubot", "--poles", "-7", "-8", "-9"],
        5.0,
    ),
]


def hsmc_argv() -> list[str]:
    script = Path(sys.executable).with_name("hsmc")
    if script.exists():
        return [sys.executable, str(script)]
    found = shutil.which("hsmc")
    return [found] if found else [sys.executable, "-c", "from hsmc.cli import main; main()"]


#: The command of the first-run row: the main job, from an empty cache.
FIRST_RUN = (
    "first hsmc simulate pendubot --json (empty cache)",
    ["simulate", "pendubot", "--json"],
)


def wall(argv: list[str], env: dict | None = None) -> float:
    t0 = time.perf_counter()
    res = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    if res.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed (exit {res.returncode}): {res.stderr[-500:]}")
    return time.perf_counter() - t0


def measure(argv: list[str], runs: int, env: dict | None = None) -> list[float]:
    wall(argv, env)  # warm-up: caches filled, files in the page cache
    return [wall(argv, env) for _ in range(runs)]


def first_runs(argv: list[str], runs: int, env: dict) -> list[float]:
    """Wall times of ``argv``, each with a new, empty ``HSMC_CACHE_DIR``."""
    times = []
    for _ in range(runs):
        with tempfile.TemporaryDirectory(prefix="hsmc-first-run-") as tmp:
            times.append(wall(argv, {**env, "HSMC_CACHE_DIR": tmp}))
    return times


#: (label, argv after ``hsmc``, only with ``--full``): the first-run rows of issue 24.
COLD = [
    ("hsmc systems", ["systems"], False),
    ("hsmc simulate pendubot --json", ["simulate", "pendubot", "--json"], False),
    (
        "hsmc benchmark pendubot --quick",
        ["benchmark", "pendubot", "--quick", "--out", "{tmp}/b", "--no-progress"],
        True,
    ),  # fmt: skip
    ("hsmc reproduce --out DIR", ["reproduce", "--out", "{tmp}/r", "--no-progress"], True),
    (
        "hsmc reproduce --only fig3-4 --only fig5-6 --t-final 0.5",
        [
            "reproduce",
            "--only",
            "fig3-4",
            "--only",
            "fig5-6",
            "--t-final",
            "0.5",
            "--out",
            "{tmp}/r",
            "--no-progress",
        ],
        True,
    ),  # fmt: skip
    (
        "hsmc tune pendubot --budget 8",
        ["tune", "pendubot", "--budget", "8", "--out", "{tmp}/t", "--no-progress"],
        True,
    ),  # fmt: skip
]


def timed(argv: list[str], env: dict) -> tuple[float, float, str]:
    """Wall and CPU seconds (user + system, with the children it waited for) of one process,
    and its stderr."""
    import resource

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env,
                         text=True)  # fmt: skip
    wall_s = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if res.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed (exit {res.returncode}): {res.stderr[-500:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall_s, cpu, res.stderr


def kernels_in(cache: Path) -> tuple[int, int]:
    """Compiled closed-loop modules in a cache folder, and numba's compiled entry points in
    them (index files)."""
    folder = cache / "kernels"
    modules = len(list(folder.glob("hsmc_loop_*.py")))
    entries = len(list((folder / "__pycache__").glob("hsmc_loop_*.nbi")))
    return modules, entries


def cold_rows(hsmc: list[str], env: dict, full: bool) -> list[tuple]:
    """Each command of :data:`COLD` from an empty cache, then warm on the cache it filled."""
    rows = []
    for label, cmd, heavy in COLD:
        if heavy and not full:
            continue
        with tempfile.TemporaryDirectory(prefix="hsmc-cold-") as tmp:
            argv = hsmc + [c.replace("{tmp}", tmp) for c in cmd]
            run_env = {**env, "HSMC_CACHE_DIR": str(Path(tmp) / "cache")}
            cold = timed(argv, run_env)
            for out in ("b", "r", "t"):
                shutil.rmtree(Path(tmp) / out, ignore_errors=True)
            warm = timed(argv, run_env)
            counts = kernels_in(Path(tmp) / "cache")
            notice = "compiling" in cold[2]
        rows.append((label, cold, warm, counts, notice))
    return rows


def _alternate(items, runs: int, env: dict, against: Path | None, measure) -> list:
    """``(label, tree, [(wall, CPU, load)...])``: ``measure(item, run_env, tmp)`` (wall and
    CPU seconds) of each ``(label, item)``, ``runs`` times a tree, each from a new empty
    cache; ``against``'s tree ("before") and this one ("after") alternating so that both
    see the same load, or this tree alone ("this") without it."""
    trees = (("before", against), ("after", None)) if against else (("this", None),)
    found: dict = {}
    for label, item in items:
        for _ in range(runs):
            for tree, src in trees:
                run_env = dict(env)
                if src is not None:
                    path = [str(src.resolve()), env.get("PYTHONPATH", "")]
                    run_env["PYTHONPATH"] = os.pathsep.join(path)
                with tempfile.TemporaryDirectory(prefix="hsmc-cold-") as tmp:
                    run_env["HSMC_CACHE_DIR"] = str(Path(tmp) / "cache")
                    load = os.getloadavg()[0]
                    wall_s, cpu = measure(item, run_env, tmp)
                found.setdefault((label, tree), []).append((wall_s, cpu, load))
    return [(label, tree, times) for (label, tree), times in found.items()]


def alternating_rows(hsmc, env: dict, against: Path, runs: int, match: str | None) -> list:
    """:func:`_alternate` of each command of :data:`COLD` (those whose label holds
    ``match``), this tree's and ``against``'s."""
    items = [(label, cmd) for label, cmd, _heavy in COLD if not match or match in label]

    def measure(cmd, run_env, tmp):
        return timed(hsmc + [c.replace("{tmp}", tmp) for c in cmd], run_env)[:2]

    return _alternate(items, runs, env, against, measure)


def print_alternating(rows, markdown: bool, title: str | None = "first runs") -> None:
    def med(values):
        return f"{statistics.median(values):.2f} ({min(values):.2f}-{max(values):.2f})"

    header = ("command", "tree", "cold wall [s]", "cold CPU [s]", "load")
    lines = [(label, tree, med([t[0] for t in times]), med([t[1] for t in times]),
              med([t[2] for t in times])) for label, tree, times in rows]  # fmt: skip
    if title is not None:
        print(f"{title}, each from a new empty cache, the two trees alternating: medians (range)")
    _table(header, lines, markdown)


#: A warm ``simulate`` on numba's loop (``HSMC_AOT=0``) taken apart in one fresh process:
#: what numba's cache costs a process that the ahead-of-time library does not (issue 24).
_BREAKDOWN = """
import json, os, resource, sys, time
def now():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return time.perf_counter(), r.ru_utime + r.ru_stime
marks = [("start", *now())]
def mark(label):
    marks.append((label, *now()))
import numpy
mark("import numpy")
from hsmc import control, systems
from hsmc.sim import compose, simulate
from hsmc.sim import disturbance
mark("import hsmc (systems, control, sim)")
plant = systems.get("pendubot")
ctrl = control.get("pfl-smc", plant)
pieces = (plant.affine_kernel, ctrl.spec.law, ctrl.spec.advance, disturbance.make("none").piece)
mark("the model card and the law")
import numba
mark("import numba")
k = compose.build(*pieces)
mark("the cached module: text checked, executed (its dispatchers)")
from numba.core.registry import cpu_target
cpu_target.target_context.refresh()
mark("numba's target context (its typing and lowering registries)")
x0 = list(control.paper_x0("pendubot", "pfl-smc"))
simulate(plant, ctrl, x0, t_final=1e-3, dt=1e-3)
mark("first call: loop loaded from numba's cache (index, unpickle, link)")
simulate(plant, ctrl, x0)
mark("a whole 10-s simulate, loaded")
assert sum(k.loop.stats.cache_misses.values()) == 0, "numba compiled: the cache was not warm"
print(json.dumps(marks))
"""


def breakdown(env: dict) -> list[tuple[str, float, float]]:
    """``(part, wall s, CPU s)`` of :data:`_BREAKDOWN` run in a fresh process with
    ``HSMC_AOT=0`` on a warm cache (filled first by one ``hsmc simulate`` with it off)."""
    run_env = {**env, "HSMC_AOT": "0"}
    timed(hsmc_argv() + ["simulate", "pendubot", "--json"], run_env)  # the cache filled
    out = subprocess.run([sys.executable, "-c", _BREAKDOWN], capture_output=True, text=True,
                         env=run_env)  # fmt: skip
    if out.returncode != 0:
        raise SystemExit(f"the breakdown failed: {out.stderr[-800:]}")
    marks = json.loads(out.stdout.splitlines()[-1])
    return [(b[0], b[1] - a[1], b[2] - a[2]) for a, b in zip(marks[:-1], marks[1:], strict=True)]


#: One kernel compiled from an empty cache in a fresh process, numba's JIT only (no
#: ahead-of-time library): what ``simulate`` compiles, what a small batch one case at a time
#: does (``benchmark --quick``'s blocks), or a batch in lanes (ROA maps).
_COMPILE = """
import json, resource, sys, time
import numpy as np
from hsmc import control, systems
from hsmc.sim import simulate
from hsmc.sim.batch import run_batch
plant = systems.get("pendubot")
ctrl = control.get("pfl-smc", plant)
x0 = list(control.paper_x0("pendubot", "pfl-smc"))
def cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime
t0, c0 = time.perf_counter(), cpu()
if sys.argv[1] == "simulate":
    simulate(plant, ctrl, x0, t_final=0.01, dt=1e-3)
else:
    run_batch(plant, ctrl, np.array([x0] * 4), t_final=0.01, dt=1e-3,
              vector=sys.argv[1] == "lanes")
print(json.dumps([time.perf_counter() - t0, cpu() - c0]))
"""
#: The kernels :data:`_COMPILE` compiles, with their labels.
COMPILE_KERNELS = (
    ("simulate", "simulate pendubot pfl-smc"),
    ("small-batch", "run_batch, 4 cases one at a time"),
    ("lanes", "run_batch, 4 cases in lanes"),
)


def compile_rows(env: dict, against: Path | None, runs: int) -> list:
    """:func:`_alternate` of one kernel's compilation (:data:`_COMPILE`) in a fresh process,
    numba's JIT alone (``HSMC_AOT=0``): this tree's, and ``against``'s when given."""

    def measure(kernel, run_env, tmp):
        out = subprocess.run([sys.executable, "-c", _COMPILE, kernel], env=run_env,
                             capture_output=True, text=True)  # fmt: skip
        if out.returncode != 0:
            raise SystemExit(f"compiling {kernel} failed: {out.stderr[-800:]}")
        return tuple(json.loads(out.stdout.splitlines()[-1]))

    items = [(label, kernel) for kernel, label in COMPILE_KERNELS]
    return _alternate(items, runs, {**env, "HSMC_AOT": "0"}, against, measure)


def page_times(env: dict, loads: int = 3) -> list[tuple[str, float]]:
    """The tuning page on a warm cache: ``hsmc app`` started (until it listens), then in
    headless Chromium (:func:`hsmc.app.browser.chromium`) new sessions, the browser's cache
    filled by the first: seconds from the request to the first run shown, to its design
    checks shown, and from the ROA button to the server's first map shown (the default
    41 x 41)."""
    import socket

    from hsmc.app.browser import chromium, first_view

    hsmc = hsmc_argv()
    timed(hsmc + ["warmup", "pendubot", "--controller", "pfl-smc"], env)  # a warm cache
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    t0 = time.perf_counter()
    proc = subprocess.Popen(hsmc + ["app", "--port", str(port)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    rows = []
    try:
        while True:
            with socket.socket() as sock:
                if sock.connect_ex(("127.0.0.1", port)) == 0:
                    break
            if proc.poll() is not None or time.perf_counter() - t0 > 300:
                raise SystemExit("hsmc app did not start")
            time.sleep(0.1)
        rows.append(("hsmc app: listening", time.perf_counter() - t0))
        url = f"http://127.0.0.1:{port}/"
        with chromium() as browser:
            context = browser.new_context(viewport={"width": 1500, "height": 1250})
            for k in range(loads + 1):
                page = context.new_page()
                first, checks = first_view(page, url, 300_000)
                if k:  # the first load fills the browser's cache
                    rows.append((f"first view, session {k}: first run shown", first))
                    rows.append((f"first view, session {k}: its checks shown", checks))
                if k == loads:
                    start = time.perf_counter()
                    page.locator(".roa-button button").click()
                    page.locator(".roa-note .roa-done").wait_for(timeout=300_000)
                    rows.append(
                        ("the server's first ROA map (41 x 41)", time.perf_counter() - start)
                    )
                page.close()
            context.close()
    finally:
        proc.terminate()
        proc.wait(10)
    return rows


def print_cold(rows, base, markdown: bool) -> None:
    header = ("command", "cold wall [s]", "cold CPU [s]", "x numpy", "warm wall [s]",
              "warm CPU [s]", "x numpy", "cold / warm", "kernels (entries)", "notice")  # fmt: skip
    lines = [("python -c 'import numpy'", f"{base[0]:.2f}", f"{base[1]:.2f}", "1", "", "", "",
              "", "", "")]  # fmt: skip
    for label, cold, warm, (mods, entries), notice in rows:
        lines.append((
            label, f"{cold[0]:.2f}", f"{cold[1]:.2f}", f"{cold[0] / base[0]:.1f}",
            f"{warm[0]:.2f}", f"{warm[1]:.2f}", f"{warm[0] / base[0]:.1f}",
            f"{cold[0] / warm[0]:.2f}", f"{mods} ({entries})", "yes" if notice else "no",
        ))  # fmt: skip
    print("first run (empty HSMC_CACHE_DIR) and second run (warm), whole processes; CPU: user +")
    print("system of the process and its children")
    _table(header, lines, markdown)


def _table(header, lines, markdown: bool) -> None:
    if markdown:
        print("| " + " | ".join(header) + " |")
        print("|---|" + "---:|" * (len(header) - 1))
        for row in lines:
            print("| " + " | ".join(row) + " |")
        return
    widths = [max(len(r[i]) for r in [header, *lines]) for i in range(len(header))]
    for row in [header, *lines]:
        print("  ".join(c.ljust(w) if i == 0 else c.rjust(w)
                        for i, (c, w) in enumerate(zip(row, widths, strict=True))))  # fmt: skip


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7, help="runs per command (default 7)")
    ap.add_argument("--markdown", action="store_true", help="print a Markdown table")
    ap.add_argument(
        "--first-runs",
        type=int,
        default=1,
        help="runs of the first-run row, each from an empty cache (default 1; 0: none)",
    )
    ap.add_argument(
        "--src",
        type=Path,
        default=None,
        help="run hsmc from this source folder (an older checkout's src: 'before')",
    )
    ap.add_argument(
        "--cold",
        action="store_true",
        help="only the first-run table: each command from an empty cache, then warm",
    )
    ap.add_argument(
        "--breakdown",
        action="store_true",
        help="only a warm simulate on numba's loop (HSMC_AOT=0), part by part",
    )
    ap.add_argument(
        "--against",
        type=Path,
        default=None,
        help="first runs of the --cold commands (--match picks them), --runs each, with this "
        "source folder's hsmc (an older checkout's src: 'before') and this tree's alternating",
    )
    ap.add_argument("--match", default=None, help="with --against: the commands whose label "
                    "holds this text (e.g. 'simulate')")  # fmt: skip
    ap.add_argument(
        "--page",
        action="store_true",
        help="only the tuning page on a warm cache: first view, first ROA map (Chromium)",
    )
    ap.add_argument("--compile", action="store_true",
                    help="only one kernel's compilation in a fresh process (numba's JIT, empty "
                    "cache), --runs each; with --against, the two trees alternating")  # fmt: skip
    ap.add_argument("--full", action="store_true",
                    help="with --cold: also hsmc benchmark pendubot --quick and hsmc reproduce "
                    "(minutes)")  # fmt: skip
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error(f"--runs must be >= 1, got {args.runs}")
    if args.first_runs < 0:
        ap.error(f"--first-runs must be >= 0, got {args.first_runs}")
    env = dict(os.environ)
    # Python's default: modules' bytecode cached in __pycache__ (a sandbox that sets
    # PYTHONDONTWRITEBYTECODE would otherwise compile hsmc's sources in every process)
    no_pyc = env.pop("PYTHONDONTWRITEBYTECODE", None) is not None
    if args.src is not None:
        if not (args.src / "hsmc" / "__init__.py").is_file():
            ap.error(f"--src {args.src} holds no hsmc package (expected {args.src}/hsmc)")
        env["PYTHONPATH"] = os.pathsep.join([str(args.src.resolve()), env.get("PYTHONPATH", "")])
    if args.page:
        lines = [(label, f"{t:.2f}") for label, t in page_times(env)]
        print("the tuning page, warm cache, headless Chromium (wall seconds)")
        _table(("step", "wall [s]"), lines, args.markdown)
        return
    if args.breakdown:
        rows = breakdown(env)
        lines = [(label, f"{w:.3f}", f"{c:.3f}") for label, w, c in rows]
        lines.append(("total", f"{sum(r[1] for r in rows):.3f}", f"{sum(r[2] for r in rows):.3f}"))
        print("a warm simulate on numba's loop (HSMC_AOT=0), one fresh process, part by part")
        _table(("part", "wall [s]", "CPU [s]"), lines, args.markdown)
        return
    if args.against is not None:
        if not (args.against / "hsmc" / "__init__.py").is_file():
            ap.error(f"--against {args.against} holds no hsmc package")
        if args.compile:
            rows = compile_rows(env, args.against, args.runs)
            title = "one kernel compiled in a fresh process (numba's JIT: HSMC_AOT=0)"
        else:
            rows = alternating_rows(hsmc_argv(), env, args.against, args.runs, args.match)
            title = "first runs"
        print_alternating(rows, args.markdown, title)
        return
    if args.compile:
        print("one kernel compiled in a fresh process (numba's JIT: HSMC_AOT=0), each from a "
              "new empty cache: medians (range)")  # fmt: skip
        print_alternating(compile_rows(env, None, args.runs), args.markdown, None)
        return
    if args.cold:
        numpy_argv = [sys.executable, "-c", "import numpy"]
        timed(numpy_argv, env)
        base = min((timed(numpy_argv, env)[:2] for _ in range(3)), key=lambda t: t[0])
        print_cold(cold_rows(hsmc_argv(), env, args.full), base, args.markdown)
        return
    base = measure([sys.executable, "-c", "import numpy"], args.runs, env)
    rows = [("python -c 'import numpy'", base, None)]
    hsmc = hsmc_argv()
    for label, cmd, target in COMMANDS:
        rows.append((label, measure(hsmc + cmd, args.runs, env), target))
    if args.first_runs:
        rows.append((FIRST_RUN[0], first_runs(hsmc + FIRST_RUN[1], args.first_runs, env), None))
    ref = statistics.median(base)
    header = ("command", "median [s]", "min [s]", "max [s]", "x numpy", "target")
    lines = []
    for label, times, target in rows:
        med = statistics.median(times)
        ratio = med / ref
        verdict = (
            ""
            if target is None
            else (f"<= {target:g}x " + ("met" if ratio <= target else "MISSED"))
        )
        lines.append(
            (label, f"{med:.3f}", f"{min(times):.3f}", f"{max(times):.3f}", f"{ratio:.2f}", verdict)
        )
    src = f", hsmc from {args.src}" if args.src else ""
    src += ", PYTHONDONTWRITEBYTECODE unset for them (Python's default)" if no_pyc else ""
    print(f"start-up, {args.runs} runs each after one warm-up (whole processes){src}")
    if args.markdown:
        print("| " + " | ".join(header) + " |")
        print("|---|" + "---:|" * (len(header) - 1))
        for row in lines:
            print("| " + " | ".join(row) + " |")
    else:
        widths = [max(len(r[i]) for r in [header, *lines]) for i in range(len(header))]
        for row in [header, *lines]:
            print(
                "  ".join(
                    c.ljust(w) if i == 0 else c.rjust(w)
                    for i, (c, w) in enumerate(zip(row, widths, strict=True))
                )
            )


if __name__ == "__main__":
    main()

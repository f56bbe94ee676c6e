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

The ``hsmc`` of this interpreter's environment is used (``python -m hsmc.cli`` when no
script is installed), with the ``PYTHONPATH`` of this process.
"""

from __future__ import annotations

import argparse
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

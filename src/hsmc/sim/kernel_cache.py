"""Compiled closed loops cached on disk across processes, verified before use.

numba cannot cache closures, so each (system, law, advance, disturbance) combination gets
a generated, importable module, shared where a run-time entry tells the pieces apart: the
simulation paths pass every built-in disturbance as one piece
(:func:`hsmc.sim.disturbance.builtin`, its kind an entry of ``dp``), and one module holds
every built-in law (:func:`law_set`, the law's mark an entry of the gains:
:func:`kernel_gains`), so a system and a disturbance piece are one module for them all
(the lanes kernel excepted: a module of one law, ``lanes=True``). The text: the closed-loop
template (:mod:`hsmc.sim.closed_loop`, verbatim), then the system's generated affine form,
imports of the law(s), advance(s) and disturbance functions from their modules, the law's
dispatcher, and their compilation with ``numba.njit(cache=True)`` for the entry points
(``loop``, ``run_batch``). numba stores the
machine code beside the module (``__pycache__``), so a second process loads it instead of
compiling.

Keyed, invalidated, verified:

- The module's name is ``hsmc_loop_<key>`` with ``key`` a SHA-256 over the generated text
  and the source of every module its code comes from (the law's and the disturbance's
  modules, ``hsmc.control``, ``hsmc.sim.kernel``) and the numba, NumPy and Python
  versions: a change to any of them is another module, compiled afresh.
- Before a module is imported, its file must be byte for byte the text hsmc generates now
  (else it is rewritten); numba's files for it must match the SHA-256 recorded in its
  manifest when hsmc wrote them (else they are removed and compiled again). Nothing from
  the cache is run or unpickled unless it is what hsmc wrote. The manifest protects
  against corruption and against edits by anything that does not also rewrite the
  manifest; a process that can rewrite files as the user can also run code as the user.

Location: ``$HSMC_CACHE_DIR/kernels`` (default ``~/.cache/hsmc/kernels``). A read-only
or missing cache only costs the compilation time: :func:`load` returns None and the caller
compiles for the process. ``HSMC_KERNEL_CACHE=0`` turns the cache off.

Ahead of time: :func:`load_loop` gives ``loop`` from a shared library built from the same
module's ``loop`` (:mod:`.native_loop`: numba's ``cfunc`` IR compiled by llvmlite; one per
key, ``hsmc_aot_<key>_<cpu>.so``), so a process that only simulates never imports numba;
it is opened only when its SHA-256 equals the one recorded when hsmc built it. For a
built-in system that IR ships in the package (:mod:`.shipped_loops`): a first run builds
the library from it in about 0.4 s, numba compiling nothing.
"""

from __future__ import annotations

import ast
import ctypes
import hashlib
import importlib.util
import inspect
import json
import math
import os
import platform
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from .. import control
from ..control.hierarchical import N_TAIL
from ..jit import numba as load_numba
from ..systems.mechanical import (
    AFFINE_NAMES,
    _cache_dir,
    release_file,
    say_once,
    write_cache_file,
)
from . import native_loop, shipped_loops
from .kernel import (
    ENTRIES,
    NJIT_OPTIONS,
    PIECE_OPTIONS,
    PIECES,
    Board,
    Outcome,
    Params,
    Record,
    Settings,
    kernel_affine,
)

_LOADED: dict = {}
#: Set while an ahead-of-time build runs: its notice covers numba's part too.
_QUIET = False


def cache_dir() -> Path:
    return _cache_dir() / "kernels"


def _importable(fn) -> tuple[str, str] | None:
    """``(module, name)`` when ``fn`` is what ``from module import name`` gives."""
    mod, name = getattr(fn, "__module__", None), getattr(fn, "__qualname__", "")
    if not mod or "." in name or "<" in name or mod == "__main__":
        return None
    m = sys.modules.get(mod)
    if m is None or getattr(m, name, None) is not fn:
        return None
    return mod, name


def _source_file(module: str) -> bytes:
    path = getattr(sys.modules[module], "__file__", None)
    return Path(path).read_bytes() if path else b""


def law_set(law, advance) -> tuple[tuple, int] | None:
    """``(pairs, index)``: every built-in law with its internal-state update (``(law,
    advance)`` of each controller hsmc registers itself, in the order of their names) and
    the place of ``(law, advance)`` among them; None for a law of one's own. One kernel
    module of a system and disturbance holds them all, the law chosen at run time by its
    index: a command that runs several laws compiles once (``hsmc reproduce``, ``hsmc
    benchmark``), not once a law."""
    specs = sorted(
        (s for s in control.REGISTRY.values() if s.law.__module__.startswith("hsmc.control.")),
        key=lambda s: s.name,
    )
    pairs = tuple(dict.fromkeys((s.law, s.advance) for s in specs))
    return (pairs, pairs.index((law, advance))) if (law, advance) in pairs else None


def kernel_gains(law, advance, gains) -> np.ndarray:
    """The gains vector a compiled kernel takes for this law: ``gains`` with the law's mark
    ``LAW_MARK - index`` (its index among the built-in laws, :func:`law_set`) inserted
    before the tail that every built-in law's vector ends with
    (:data:`hsmc.control.hierarchical.N_TAIL` entries, read from the end), where the
    module's dispatcher reads it: a law reads its own entries from the start and the tail
    from the end, so the plain path and a module of one law pass over it. ``gains``
    itself for a law of one's own. ``gains`` (n_g,) or (n, n_g)."""
    found = law_set(law, advance)
    gains = np.asarray(gains, dtype=np.float64)
    if found is None:
        return gains
    mark = np.full(gains.shape[:-1] + (1,), LAW_MARK - found[1])
    return np.concatenate([gains[..., :-N_TAIL], mark, gains[..., -N_TAIL:]], axis=-1)


#: The marks of the built-in laws, the gains' entry before their tail (:func:`kernel_gains`):
#: far from any gain, so gains without one meet no law but the dispatcher's refusal
#: (``NO_LAW_MARK``).
LAW_MARK = -1.0e6


def _set_dispatch(n: int) -> list[str]:
    """The module's ``law`` and ``advance`` over the ``n`` built-in laws imported as
    ``_law_<i>`` and ``_advance_<i>``: the one whose mark (:func:`kernel_gains`) is the
    gains vector's entry before its tail (a run-time branch a sample, not a compilation a
    law); no mark, the law answers the code ``NO_LAW_MARK`` (the run stops and says so)."""
    lines = []
    for name, args, none in (
        ("law", "t, x1, x2, x3, x4, x5, x6, f1, f2, g1, g2, gains",
         "math.nan, 0.0, math.nan, math.nan, NO_LAW_MARK"),
        ("advance", "x5, x6, zeta, h", "x5, x6"),
    ):  # fmt: skip
        lines += [f"def _{name}_set({args}{', gains' if name == 'advance' else ''}):",
                  f"    k = gains[len(gains) - {N_TAIL + 1}]"]  # fmt: skip
        for i in range(n):
            lines += [f"    if k == {LAW_MARK - i!r}:", f"        return _{name}_{i}({args})"]
        lines += [f"    return {none}", "", ""]
    return lines


def generated_text(affine, law, advance, disturbance, lanes: bool = False):
    """The module text for these pieces and the modules whose source determines it, or None
    when a piece cannot be imported by name (then the caller compiles for the process).

    A built-in law (:func:`law_set`) gets the module of every built-in law on this system
    and disturbance, its index a run-time entry of the gains (:func:`kernel_gains`), except
    with ``lanes``: the lanes kernel vectorizes across cases only over one law (a branch in
    its lane loops keeps it scalar: 2.9 times slower), so its module holds that law alone."""
    affine_src = getattr(affine, "__hsmc_source__", None)
    found = None if lanes else law_set(law, advance)
    pairs = found[0] if found else ((law, advance),)
    refs = [_importable(f) for pair in pairs for f in pair] + [_importable(disturbance)]
    if affine_src is None or any(r is None for r in refs):
        return None
    import hsmc.sim.closed_loop as template

    lines = [
        inspect.getsource(template).rstrip(),
        "",
        "",
        "# ---- generated by hsmc.sim.kernel_cache: the pieces and their compilation ----",
        "import math  # noqa: E402",
        "",
        "from hsmc.jit import numba as _load_numba  # noqa: E402",
        "import numpy  # noqa: E402",
        "",
        "_numba = _load_numba()  # with hsmc's helpers registered",
    ]
    for i in range(len(pairs)):
        for (mod, name), kind in zip(refs[2 * i : 2 * i + 2], ("law", "advance"), strict=True):
            lines.append(f"from {mod} import {name} as _{kind}_fn_{i}  # noqa: E402")
    mod, name = refs[-1]
    lines.append(f"from {mod} import {name} as _disturbance_fn  # noqa: E402")
    lines += ["", "", affine_src.replace("def affine(", "def _affine_fn(", 1).rstrip(), ""]
    lines += [
        f"_OPTIONS = {NJIT_OPTIONS!r}",
        f"_PIECE = {PIECE_OPTIONS!r}",
        "affine = _numba.njit(**_PIECE)(_affine_fn)",
        "disturbance = _numba.njit(**_PIECE)(_disturbance_fn)",
        "prange = _numba.prange",
    ]
    for i in range(len(pairs)):
        lines += [f"_law_{i} = _numba.njit(**_PIECE)(_law_fn_{i})",
                  f"_advance_{i} = _numba.njit(**_PIECE)(_advance_fn_{i})"]  # fmt: skip
    if found:
        lines += ["from hsmc.sim.kernel import NO_LAW_MARK  # noqa: E402", "", ""]
        lines += _set_dispatch(len(pairs))
        lines += ["law = _numba.njit(**_PIECE)(_law_set)",
                  "advance = _numba.njit(**_PIECE)(_advance_set)"]  # fmt: skip
    else:
        # the template's advance_one: the law's own update, without the gains
        lines += ["law = _law_0", "own_advance = _advance_0",
                  "advance = _numba.njit(**_PIECE)(advance_one)"]  # fmt: skip
    lines += [f"{n} = _numba.njit(**_PIECE)({n})" for n in PIECES]
    lines += [f"{n} = _numba.njit(cache=True, **_OPTIONS)({n})" for n in ENTRIES[:-1]]
    lines.append("run_batch = _numba.njit(cache=True, parallel=True, **_OPTIONS)(run_batch)")
    modules = sorted(
        {r[0] for r in refs}
        | {"hsmc.jit", "hsmc.sim.kernel", "hsmc.sim.kmath", "hsmc.sim.estimators"}
    )
    return "\n".join(lines) + "\n", modules


def source_key(text: str, modules) -> str:
    """A SHA-256 over a module's generated ``text`` and the sources its code comes from:
    ``modules`` (:func:`generated_text`) and all of ``hsmc.control``."""
    h = hashlib.sha256(text.encode())
    for name in modules:
        h.update(name.encode() + b"\0" + _source_file(name))
    # helpers of every law live in hsmc.control: its whole source is part of the key
    control_dir = Path(__file__).resolve().parent.parent / "control"
    for path in sorted(control_dir.rglob("*.py")):
        h.update(str(path.relative_to(control_dir)).encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def library_key(text: str, modules) -> str:
    """The key of the ahead-of-time library's code, by which the shipped IR is looked up
    (:mod:`.shipped_loops`): :func:`source_key` and the text of the library's entry point
    (``loop_flat``, ``loop_c``)."""
    h = hashlib.sha256(source_key(text, modules).encode())
    h.update(_FLAT_SOURCE.encode() + b"\0" + _c_entry()[0].encode())
    return h.hexdigest()


def key_of(text: str, modules) -> str:
    """The cached module's key: :func:`source_key` and the numba, NumPy and Python versions
    (numba's cache files depend on them all)."""
    h = hashlib.sha256(source_key(text, modules).encode())
    h.update(release_file("numba", "_version.py") + b"\0")  # numba's version, not imported
    for v in (np.__version__, sys.version, platform.machine()):
        h.update(v.encode() + b"\0")
    return h.hexdigest()[:32]


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _numba_files(directory: Path, stem: str) -> list[Path]:
    pyc = directory / "__pycache__"
    return sorted(pyc.glob(f"{stem}.*")) if pyc.is_dir() else []


class _Lock:
    """An exclusive ``flock`` on ``DIR/STEM.lock`` for the manifest's read-check-write: two
    processes that compiled the same kernel at once each record their files in turn instead
    of one's manifest replacing the other's (issue 27: the manifest was missing after such a
    race, and the next process compiled again). No lock where ``fcntl`` is missing."""

    def __init__(self, directory: Path, stem: str):
        self.path, self.fd = directory / f"{stem}.lock", None

    def __enter__(self):
        try:
            import fcntl

            self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o600)
            fcntl.flock(self.fd, fcntl.LOCK_EX)
        except (ImportError, OSError):
            if self.fd is not None:
                os.close(self.fd)
            self.fd = None
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            os.close(self.fd)  # closing releases the lock
        return False


def _manifest(directory: Path, stem: str) -> dict:
    try:
        known = json.loads((directory / f"{stem}.manifest.json").read_text())
    except (OSError, ValueError):
        return {}
    return known if isinstance(known, dict) else {}


def _verify(directory: Path, stem: str) -> None:
    """Remove numba files of ``stem`` that the manifest does not vouch for."""
    with _Lock(directory, stem):
        known = _manifest(directory, stem)
        for path in _numba_files(directory, stem):
            if known.get(path.name) != _digest(path):
                path.unlink(missing_ok=True)


def seal(module) -> None:
    """Record the SHA-256 of the numba files of ``module`` after it compiled something
    (called by ``simulate`` and ``run_batch`` after a run; cheap when nothing changed)."""
    info = getattr(module, "__hsmc_cache__", None)
    if info is None:
        return
    misses = sum(sum(getattr(module, n).stats.cache_misses.values()) for n in ENTRIES)
    if misses == info["sealed_misses"]:
        return
    directory, stem = info["dir"], info["stem"]
    with _Lock(directory, stem):
        # what is on disk now, this process's files and any another one wrote meanwhile
        # (numba writes each file atomically): merged, not replaced
        files = {p.name: _digest(p) for p in _numba_files(directory, stem)}
        if write_cache_file(directory / f"{stem}.manifest.json", files):
            info["sealed_misses"] = misses
    since = info.pop("compiling_since", None)
    if since is not None:  # the first compilation of this module, timed for the next notice
        _record_time("jit", time.perf_counter() - since)


# -- saying what is compiled ---------------------------------------------------------------
#: Seconds a first compilation is said to take before one was timed on this machine: a
#: module's ``loop`` took 8.5 s of CPU, a lanes module 6.7 s, the ahead-of-time build about
#: 11 s on a 2-core AMD EPYC (``python benchmarks/bench_startup.py --compile``), rounded up;
#: the library from the shipped IR 0.4 s.
_FIRST_GUESS = 12.0
_FIRST_GUESS_SHIPPED = 1.0


def _label(affine, law, disturbance, advance=None, lanes: bool = False) -> str:
    """``"pendubot pfl-smc"`` (``"... with the paper-sin disturbance"``; ``"pendubot
    built-in laws"`` for the module of every built-in law, :func:`law_set`): the system's
    name (:data:`.mechanical.AFFINE_NAMES`) and the law's, for the compile notice."""
    system = next(
        (n for f, n in list(AFFINE_NAMES.items()) if f is affine or kernel_affine(f) is affine),
        "a user system's",
    )
    name = next((spec.name for spec in control.REGISTRY.values() if spec.law is law), None)
    if name is None:
        name = getattr(law, "__module__", "law").rsplit(".", 1)[-1].replace("_", "-")
    if not lanes and law_set(law, advance) is not None:
        name = "built-in laws"
    elif lanes:
        name += " lanes"
    dist = getattr(disturbance, "__name__", "").strip("_").replace("_", "-")
    # ``builtin`` is every built-in disturbance at once (its kind is a run-time argument)
    named = dist and dist not in ("none", "builtin")
    return f"{system} {name}" + (f" ({dist} disturbance)" if named else "")


def _times_file() -> Path:
    return cache_dir() / "compile-times.json"


def _guess(kind: str) -> float:
    """Seconds the last compilation of this kind took here (``"jit"``, ``"aot"``,
    ``"jit+aot"``, ``"shipped"``, ``"ahead"``)."""
    try:
        value = json.loads(_times_file().read_text()).get(kind)
        if value and 0 < float(value) < 3600:
            return float(value)
    except (OSError, ValueError, TypeError, AttributeError):
        pass
    return _FIRST_GUESS_SHIPPED if kind == "shipped" else _FIRST_GUESS


def _record_time(kind: str, seconds: float) -> None:
    try:
        known = json.loads(_times_file().read_text())
        known = known if isinstance(known, dict) else {}
    except (OSError, ValueError):
        known = {}
    known[kind] = round(seconds, 1)
    write_cache_file(_times_file(), known)


def _seconds(guess: float) -> str:
    """``"about N s"``'s N s, 1 s at the least (a build of 0.4 s is not "0 s")."""
    return f"{max(1, round(guess))} s"


def _notice(what: str, kind: str) -> None:
    how = " from its shipped IR" if kind == "shipped" else ""
    about = _seconds(_guess(kind))
    say_once(f"compiling the {what} kernel once{how}, about {about} ({cache_dir()})")


def _named(affine, law, advance, disturbance, lanes: bool = False) -> tuple[str, str] | None:
    """``(text, stem)`` of the cached module for these pieces, or None when the cache is off
    or a piece cannot be imported by name."""
    if os.environ.get("HSMC_KERNEL_CACHE", "1") == "0":
        return None
    gen = generated_text(affine, law, advance, disturbance, lanes)
    if gen is None:
        return None
    text, modules = gen
    return text, f"hsmc_loop_{key_of(text, modules)}"


def load(affine, law, advance, disturbance, lanes: bool = False):
    """The compiled closed-loop module for these pieces (from the disk cache, written there
    first if needed), or None when they cannot be cached (a piece not importable by name,
    the cache off or not writable). A built-in law's is the module of every built-in law
    (:func:`generated_text`; ``lanes``: of that law alone, for the lanes kernel)."""
    named = _named(affine, law, advance, disturbance, lanes)
    if named is None:
        return None
    text, stem = named
    if stem in _LOADED:
        return _LOADED[stem]
    directory = cache_dir()
    path = directory / f"{stem}.py"
    try:
        directory.mkdir(parents=True, exist_ok=True)
        if not path.is_file() or path.read_bytes() != text.encode():
            # atomic: a concurrent process never imports half a file
            if not write_cache_file(path, text):
                return None
            for stale in _numba_files(directory, stem):
                stale.unlink(missing_ok=True)
        _verify(directory, stem)
        if path.read_bytes() != text.encode():  # changed between the write and the import
            return None
    except OSError:
        return None
    spec = importlib.util.spec_from_file_location(stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[stem] = module  # numba's cache locates functions through their module
    # run the text generated above (equal to the file, which numba's cache is keyed on),
    # not whatever the file holds by now
    exec(compile(text, str(path), "exec"), module.__dict__)  # noqa: S102
    module.__hsmc_cache__ = {"dir": directory, "stem": stem, "sealed_misses": 0}
    if not _numba_files(directory, stem):  # nothing compiled yet: the first call compiles
        if not _QUIET:
            _notice(_label(affine, law, disturbance, advance, lanes), "jit")
        module.__hsmc_cache__["compiling_since"] = time.perf_counter()
    _LOADED[stem] = module
    return module


# -- the ahead-of-time compiled loop -----------------------------------------------------------
#: Build the ahead-of-time module when it is missing (the CLI sets this; a library process
#: that already has numba loaded gains little from it and only uses one that exists).
BUILD_AOT = False
# loop(x0, case, run, par, board, out, rec) with its records as flat arrays (see _flat_args):
# the kind of each argument of ``loop_flat``, in order (a float64 or int64 vector, an int64,
# a C-contiguous float64 matrix)
_FLAT_KINDS = (
    "f8[::1]", "i8", "f8[::1]", "i8[::1]", "f8[::1]", "f8[::1]", "f8[::1]", "f8[::1]",
    "f8[::1]", "i8[::1]", "f8[::1]", "f8[::1]", "f8[::1]",
    "f8[::1]", "f8[::1]", "f8[::1]", "f8[::1]", "i8[::1]", "f8[::1]", "f8[:, ::1]", "f8[:, ::1]",
    "f8[::1]", "f8[::1]", "f8[::1]", "f8[::1]", "i8[::1]",
)  # fmt: skip
_FLAT_SOURCE = """
def loop_flat(x0, case, run_f, run_i, plant, model, gains, dp, board_f, board_i, noise_std,
              bias, est_par, final, seen, m, hw, rec_i, T, X, Y, U, Uc, s, S, res):
    run = Settings(run_f[0], run_i[0], run_i[1], run_f[1], run_f[2], run_f[3], run_i[2] != 0,
                   run_f[4], run_f[5])
    board = Board(board_f[0], board_f[1], board_i[0], est_par, board_i[1], board_f[2],
                  board_f[3], board_f[4], noise_std, bias, board_f[5], board_i[2], board_i[3],
                  board_i[4] != 0)
    rec = Record(rec_i[0] != 0, rec_i[1], T, X, Y, U, Uc, s, S)
    status, code, n, r = loop(x0, case, run, Params(plant, model, gains, dp), board,
                              Outcome(final, seen, m, hw), rec)
    res[0], res[1], res[2], res[3] = status, code, n, r
"""
_FLAT_NAMES = tuple(a.arg for a in ast.parse(_FLAT_SOURCE).body[0].args.args)
#: ``res[0]`` before the call: still there after it, the loop raised (numba's cfunc reports
#: the exception on stderr and returns)
_RAISED = -(2**62)


def _c_entry() -> tuple[str, list[str]]:
    """``(source, kinds)`` of ``loop_c``, the C entry point over ``loop_flat``: each vector
    as (pointer, length), a matrix as (pointer, rows, columns); the kind of each of its
    parameters is ``"f8*"`` or ``"i8*"`` (a pointer) or ``"i8"``."""
    params, call, kinds = [], [], []
    for i, kind in enumerate(_FLAT_KINDS):
        if kind == "i8":
            params.append(f"a{i}")
            call.append(f"a{i}")
            kinds.append("i8")
            continue
        dims = [f"n{i}", f"m{i}"] if kind.startswith("f8[:,") else [f"n{i}"]
        params += [f"p{i}", *dims]
        call.append(f"carray(p{i}, ({', '.join(dims)},))")
        kinds += [kind[:2] + "*"] + ["i8"] * len(dims)
    return f"def loop_c({', '.join(params)}):\n    loop_flat({', '.join(call)})\n", kinds


def _c_args(flat) -> list:
    """The arguments of ``loop_c`` for ``loop_flat``'s: each array's address and shape, after
    checking it is what the kind says (a wrong one would be read out of bounds)."""
    args = []
    for i, (kind, a) in enumerate(zip(_FLAT_KINDS, flat, strict=True)):
        if kind == "i8":
            args.append(int(a))
            continue
        dtype, ndim = (np.float64 if kind[0] == "f" else np.int64), kind.count(",") + 1
        if not (isinstance(a, np.ndarray) and a.dtype == dtype and a.ndim == ndim
                and a.flags.c_contiguous and a.flags.writeable):  # fmt: skip
            raise ValueError(
                f"{_FLAT_NAMES[i]} must be a writable C-contiguous {kind} array of the loop"
            )
        args += [a.ctypes.data, *a.shape]
    return args


def _flat_args(x0, case, run, par, board, out, rec) -> tuple:
    """The arguments of ``loop_flat``: inputs copied to fresh float64 (or int64) vectors,
    outputs the caller's own arrays (written in place: :func:`_c_args` checks them)."""

    def vec(v, dtype=np.float64):
        return np.array(v, dtype=dtype).reshape(-1)

    run_f = vec([run.dt, run.conv_tol, run.div_bound, run.settle_tol, run.wrap1, run.wrap3])
    run_i = vec([run.n_sub, run.n_samples, run.stop_on_converge], np.int64)
    board_f = vec([board.quantum, board.quantum3, board.u_max, board.u_step, board.tau,
                   board.torque_std])  # fmt: skip
    board_i = vec([board.estimator, board.delay, board.seed_lo, board.seed_hi, board.predict],
                  np.int64)  # fmt: skip
    return (
        vec(x0), int(case), run_f, run_i, *(vec(v) for v in par), board_f, board_i,
        vec(board.noise_std), vec(board.bias), vec(board.est_par), *out,
        vec([rec.on, rec.every], np.int64), *rec[2:],
    )  # fmt: skip


def _c_compiler() -> str | None:
    """The C compiler Python's extensions are built with, when it is installed."""
    import sysconfig

    return shutil.which((sysconfig.get_config_var("CC") or "cc").split()[0])


def _cpu_id() -> str:
    """A digest of this CPU's model and instruction-set flags: the library is compiled for
    the host CPU (FMA, AVX-512 ...), so a cache shared by other machines keeps one per CPU."""
    text = platform.machine() + platform.processor()
    try:
        with open("/proc/cpuinfo") as f:
            lines = [ln for ln in f.read(1 << 16).splitlines() if ":" in ln]
        text += "".join(ln for ln in lines if ln.split(":")[0].strip() in ("model name", "flags"))[
            :8192
        ]
    except OSError:
        pass
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _build_env() -> str:
    """What a failed build depends on: hsmc's version, numba's and llvmlite's, and the C
    compiler (its path, size and time): a build that failed is tried again when one of them
    changes."""
    from .. import __version__

    cc = _c_compiler()
    try:
        st = os.stat(cc) if cc else None
    except OSError:
        st = None
    text = f"{__version__}\0{cc}\0{st and (st.st_size, st.st_mtime_ns)}\0".encode()
    for package in ("numba", "llvmlite"):
        text += release_file(package, "_version.py") + b"\0"
    return hashlib.sha256(text).hexdigest()[:16]


def _clean_stale_builds(directory: Path) -> None:
    """Remove the build folders of killed builds (``.hsmc_aot_*.PID.*``: a process that is
    no longer running)."""
    for tmp in directory.glob(".hsmc_aot_*"):
        parts = tmp.name.split(".")
        pid = int(parts[2]) if len(parts) > 3 and parts[2].isdigit() else None
        if pid is None or pid == os.getpid():
            continue
        try:
            os.kill(pid, 0)
            continue  # still building
        except ProcessLookupError:
            pass
        except OSError:
            continue  # someone else's process: not ours to judge
        shutil.rmtree(tmp, ignore_errors=True)


def _aot_paths(stem: str) -> tuple[str, Path, Path]:
    name = stem.replace("hsmc_loop_", "hsmc_aot_", 1) + "_" + _cpu_id()
    directory = cache_dir()
    return name, directory / f"{name}.so", directory / f"{name}.aot.json"


def loop_cfunc(affine, law, advance, disturbance, name: str):
    """``loop_c``: a numba ``cfunc`` over ``loop_flat`` over the cached module's ``loop`` of
    these pieces (compiled here), the entry point of the ahead-of-time library."""
    module = load(affine, law, advance, disturbance)
    if module is None:
        raise OSError("the kernel cache is not usable")
    nb = load_numba()
    scope = dict(Settings=Settings, Board=Board, Record=Record, Params=Params, Outcome=Outcome,
                 loop=module.loop, carray=nb.carray)  # fmt: skip
    exec(compile(_FLAT_SOURCE, f"<{name}>", "exec"), scope)  # noqa: S102 (hsmc's own text)
    # inlined into loop_c by numba (not a library of its own: one optimization and code
    # generation of the whole loop fewer)
    scope["loop_flat"] = nb.njit(inline="always", **NJIT_OPTIONS)(scope["loop_flat"])
    text, kinds = _c_entry()
    exec(compile(text, f"<{name}>", "exec"), scope)  # noqa: S102 (hsmc's own text)
    types = nb.types
    of = {"f8*": types.CPointer(types.float64), "i8*": types.CPointer(types.int64),
          "i8": types.int64}  # fmt: skip
    return nb.cfunc(types.void(*(of[k] for k in kinds)), **NJIT_OPTIONS)(scope["loop_c"])


def _shipped(affine, law, advance, disturbance) -> tuple[str, str, str] | None:
    """``(ir, entry, label)`` of these pieces' loop shipped in the package
    (:mod:`.shipped_loops`), or None."""
    gen = generated_text(affine, law, advance, disturbance)
    return None if gen is None else shipped_loops.find(library_key(*gen))


def _aot_build(affine, law, advance, disturbance, name: str, so: Path, manifest: Path,
               shipped: tuple[str, str, str] | None) -> None:  # fmt: skip
    """Build the shared library ``so`` (:func:`.native_loop.build_library`) from the
    ``shipped`` IR for this CPU, else from ``loop_c`` (:func:`loop_cfunc`) as numba compiles
    it here, and record its SHA-256 and the runtime functions it calls in ``manifest``."""
    import tempfile

    module = None
    if shipped is not None:
        ir, entry, _ = shipped
        target = native_loop.host_target()
    else:
        module = load(affine, law, advance, disturbance)
        ir, entry = native_loop.cfunc_ir(loop_cfunc(affine, law, advance, disturbance, name))
        target = native_loop.numba_target()
    _clean_stale_builds(so.parent)
    # the builder's pid in the name: a killed build's folder is removed by the next build
    with tempfile.TemporaryDirectory(dir=so.parent, prefix=f".{name}.{os.getpid()}.") as tmp:
        built = Path(tmp) / so.name
        runtime = native_loop.build_library(ir, entry, built, _c_compiler(), Path(tmp), target)
        digest = _digest(built)
        built.replace(so)  # atomic: a concurrent process sees the old file or the whole new one
    if module is not None:
        # numba compiled and cached ``loop`` on the way: vouch for its files (unsealed, the
        # next process that loads the module would remove them and compile again: issue 27)
        seal(module)
    made = {so.name: digest, "runtime": runtime, "from": "numba" if module else "shipped"}
    if not write_cache_file(manifest, made):
        raise OSError(f"cannot write {manifest}")


def load_loop(affine, law, advance, disturbance, by_numba: bool = True):
    """``loop(x0, case, run, par, board, out, rec)`` from the ahead-of-time compiled library
    of these pieces: a shared library that needs neither numba nor compilation at run time
    (a whole ``hsmc simulate`` then costs about what importing NumPy does). Built first when
    missing and :data:`BUILD_AOT` is set (:func:`_aot_build`, a C compiler to link); the
    library is opened only when its SHA-256 equals the one hsmc recorded after building it
    (with the runtime functions it calls, :mod:`.native_loop`). None when
    there is none (the caller compiles ``loop`` with numba instead), so this is only ever a
    faster way to the same numbers: the same text, compiled by the same LLVM, without
    fast-math (tests/sim/test_kernel_cache.py checks the bits). An exception inside the
    library is said on stderr by numba's code, and numba's loop then runs the same inputs and
    raises it. ``by_numba=False``: built only from the shipped IR (:mod:`.shipped_loops`),
    not by numba (which compiles the whole loop once more for it: the batch engine, whose
    cases run numba's loop as well). ``HSMC_AOT=0`` turns it off;
    a build that failed is said once on stderr and recorded (``"failed"``, why, and the
    digest of :func:`_build_env`): not retried on every run, but retried once hsmc, numba
    or the C compiler changes.

    ``affine`` as ``build`` takes it (``MechanicalSystem.affine_kernel``)."""
    if os.environ.get("HSMC_AOT", "1") == "0":
        return None
    affine = kernel_affine(affine)
    named = _named(affine, law, advance, disturbance)
    if named is None:
        return None
    stem = named[1]
    if ("aot", stem) in _LOADED:
        return _LOADED["aot", stem]
    name, so, manifest = _aot_paths(stem)
    recorded = _recorded(manifest)
    fresh = so.is_file() and recorded.get(so.name) == _digest(so)
    if not fresh:
        if not BUILD_AOT or _c_compiler() is None:
            return None
        env = _build_env()
        # a build that failed here (a compiler error, say) is not tried again on every run,
        # only once what it depends on has changed
        if "failed" in recorded and recorded.get("env") == env:
            return None
        global _QUIET
        shipped = _shipped(affine, law, advance, disturbance)
        if shipped is None and not by_numba:
            return None
        if shipped is not None:
            kind = "shipped"  # numba's part done already, where the package was made
        else:
            kind = "jit+aot" if not _numba_files(cache_dir(), stem) else "aot"
        _notice(_label(affine, law, disturbance, advance), kind)
        t0, _QUIET = time.perf_counter(), True  # one notice for the build and its numba part
        try:
            so.parent.mkdir(parents=True, exist_ok=True)
            _aot_build(affine, law, advance, disturbance, name, so, manifest, shipped)
            _record_time(kind, time.perf_counter() - t0)
        except Exception as e:  # noqa: BLE001 (no llvmlite, a linker error: numba's loop runs)
            why = f"{type(e).__name__}: {e}"[:2000]
            write_cache_file(manifest, {"failed": why, "env": env})
            say_once(
                f"the ahead-of-time loop could not be built ({why.splitlines()[0][:200]}); "
                "numba's compiled loop runs instead (the same numbers), and the build is "
                "tried again when hsmc, numba or the C compiler changes"
            )
            return None
        finally:
            _QUIET = False
        recorded = _recorded(manifest)
    runtime = recorded.get("runtime")
    if not (isinstance(runtime, list) and all(isinstance(r, str) for r in runtime)):
        return None
    of = {"f8*": ctypes.c_void_p, "i8*": ctypes.c_void_p, "i8": ctypes.c_int64}
    try:
        fn = native_loop.open_library(so, runtime, [of[k] for k in _c_entry()[1]])
    except (OSError, ImportError, ValueError) as e:  # another numba's runtime, say
        say_once(f"the ahead-of-time loop could not be opened ({e}); numba's loop runs instead")
        return None

    def loop(x0, case, run, par, board, out, rec):
        res = np.full(4, _RAISED, np.int64)
        # the arrays held until the call returns: it gets their addresses only (freed
        # before it, their memory was another thread's next array: wrong numbers)
        flat = (*_flat_args(x0, case, run, par, board, out, rec), res)
        fn(*_c_args(flat))
        if res[0] == _RAISED:  # it raised: numba's loop raises the exception itself
            module = load(affine, law, advance, disturbance)
            if module is None:
                raise RuntimeError("the ahead-of-time loop raised an exception (on stderr)")
            return module.loop(x0, case, run, par, board, out, rec)
        return int(res[0]), int(res[1]), int(res[2]), int(res[3])

    _LOADED["aot", stem] = loop
    return loop


def _recorded(manifest: Path) -> dict:
    """What hsmc recorded about an ahead-of-time library (``{}`` when nothing readable)."""
    try:
        recorded = json.loads(manifest.read_text())
    except (OSError, ValueError):
        return {}
    return recorded if isinstance(recorded, dict) else {}


# -- compiling ahead, in parallel --------------------------------------------------------------
#: Set in the worker processes of :func:`compile_ahead`: the parent says the one notice.
_WORKER = False


#: How a worker says that one of its jobs failed (a line on its stderr).
_FAILED = "hsmc-compile-ahead-failed: "


def _worker_main() -> None:
    """A worker of :func:`compile_ahead` (``python -c``): runs the pickled jobs
    ``[(label, fn, args), ...]`` read from stdin one after another in this one process
    (numba compiles the helpers they share once), quietly (the parent said what is
    compiled); a job that fails is said on stderr and the next one runs."""
    import pickle

    global _WORKER, _QUIET
    _WORKER = _QUIET = True
    failed = False
    for label, fn, args in pickle.load(sys.stdin.buffer):
        try:
            fn(*args)
        except Exception as e:  # noqa: BLE001 (said to the parent; its kernel compiles there)
            failed = True
            why = f"{type(e).__name__}: {e}".splitlines()[0][:200]
            sys.stderr.write(f"{_FAILED}{label}: {why}\n")
    raise SystemExit(1 if failed else 0)


def _run_worker(jobs: list, env: dict) -> list[str]:
    """Run one worker process on ``jobs`` (``(label, fn, args)``); why each failed job
    failed (empty: all compiled)."""
    import pickle
    import subprocess

    code = "from hsmc.sim.kernel_cache import _worker_main; _worker_main()"
    labels = ", ".join(label for label, _, _ in jobs)
    try:
        res = subprocess.run([sys.executable, "-c", code], input=pickle.dumps(jobs), env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)  # fmt: skip
    except OSError as e:
        return [f"{labels}: {e}"]
    lines = res.stderr.decode(errors="replace").strip().splitlines()
    said = [ln[len(_FAILED) :] for ln in lines if ln.startswith(_FAILED)]
    if res.returncode == 0 or said:
        return said
    return [f"{labels}: exit {res.returncode}, {(lines[-1:] or ['no message'])[0][:200]}"]


def _cpu_ticks() -> tuple[int, int] | None:
    """``(idle, total)`` jiffies of all CPUs since boot (Linux's ``/proc/stat``), or None."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
    except OSError:
        return None
    if not fields or fields[0] != "cpu" or not all(v.isdigit() for v in fields[1:]):
        return None
    ticks = [int(v) for v in fields[1:]]
    return ticks[3] + (ticks[4] if len(ticks) > 4 else 0), sum(ticks[:8])


def _idle_cpus(window: float = 0.25) -> int:
    """The CPUs this process may use that are idle now: the idle share of all CPUs over
    ``window`` seconds (``/proc/stat``), else the CPUs less the 1-minute load average less
    this process. Compiling in parallel on CPUs that other work keeps busy only adds CPU
    time (3 kernels at a load of 2.5 on 2 cores, ``bench_startup.py --against``: 27 s of CPU
    and 27 s wall one after another, 41 s and 36 s two at a time); the load average alone
    still counted the previous command a minute after it ended, so commands run one after
    another compiled one module at a time."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count() or 1
    total = os.cpu_count() or cpus
    first = _cpu_ticks()
    if first is not None:
        time.sleep(window)
        last = _cpu_ticks()
        if last is not None and last[1] > first[1]:
            idle = total * (last[0] - first[0]) / (last[1] - first[1])
            return max(1, min(cpus, int(idle + 0.5)))
    try:
        busy = max(0.0, os.getloadavg()[0] - 1.0)
    except (AttributeError, OSError):
        busy = 0.0
    return max(1, int(cpus - busy + 0.5))


class Compiling:
    """Worker processes compiling kernels into the cache (:func:`start_compiling`);
    :meth:`wait` for them before running what they compile."""

    def __init__(self, todo=(), groups=(), env=None, rounds: int = 1):
        """``todo``: the jobs; ``groups``: each worker's share of them; ``env``: the
        workers' environment; ``rounds``: jobs a worker runs one after another. Without
        ``groups``: nothing to wait for."""
        self.jobs, self._rounds, self._t0 = len(todo), rounds, time.perf_counter()
        self._pool = None
        if groups:
            # here, not at the top: a command that compiles nothing never imports it
            import concurrent.futures

            # threads that wait on processes
            self._pool = concurrent.futures.ThreadPoolExecutor(len(groups))
            self._futures = [self._pool.submit(_run_worker, g, env) for g in groups]

    def wait(self) -> int:
        """Wait for the workers; the jobs they ran (0: none started). A job that failed is
        said on stderr and only leaves its kernel to be compiled by the caller."""
        if self._pool is None:
            return 0
        failed = [why for f in self._futures for why in f.result()]
        self._pool.shutdown()
        self._pool = None
        if len(failed) < self.jobs:  # seconds per round of kernels, for the next notice
            _record_time("ahead", (time.perf_counter() - self._t0) / self._rounds)
        if failed:
            say_once(f"compiling ahead failed for {'; '.join(failed)}: compiled as they run")
        return self.jobs


def start_compiling(jobs, workers: int | None = None, background: bool = False) -> Compiling:
    """Start compiling the kernels of independent jobs into the cache at once, in worker
    processes (numba compiles under a lock per process: threads would take turns), for the
    caller to run them from the cache after :meth:`Compiling.wait`.

    Parameters
    ----------
    jobs : list of (pieces, fn, args)
        ``pieces``: ``(affine, law, advance, disturbance)`` of the kernel a job compiles,
        with ``True`` after them for the module of the lanes kernel
        (:func:`hsmc.sim.compose.build_lanes`; jobs whose kernel is compiled already, or
        whose loop is built from the shipped IR (:data:`BUILD_AOT`, :mod:`.shipped_loops`),
        are left out; named in the notice as the module is, ``"pendubot built-in laws"``:
        :func:`_label`); ``fn(*args)``: an importable function and picklable
        arguments that a fresh process runs to compile what the caller will need (a small
        run of the same code path, with the same types).
    workers : int, optional
        Processes at once (default: ``$HSMC_COMPILE_WORKERS``, else the idle CPUs,
        :func:`_idle_cpus`, one fewer with ``background``; at most one per job).
    background : bool
        The caller works on meanwhile (one job is then worth a worker: it compiles beside
        the caller's work); else it waits at once (two jobs and two workers at least, or
        none start: the caller compiles as it goes).

    Returns
    -------
    Compiling
        Its ``jobs``: the jobs started in workers (0: too few kernels to compile or idle
        CPUs, the cache off, or inside a worker already). One line on stderr says what is
        compiled and about how long it takes. Each worker process runs its share of the
        jobs one after another.
    """
    least = 1 if background else 2
    if _WORKER or os.environ.get("HSMC_KERNEL_CACHE", "1") == "0":
        return Compiling()
    todo, seen = [], set()
    for (affine, *rest), fn, args in jobs:
        affine = kernel_affine(affine)
        named = _named(affine, *rest)
        if named is None or named[1] in seen or _numba_files(cache_dir(), named[1]):
            continue  # not cacheable, asked already, or compiled
        seen.add(named[1])
        law, advance, disturbance, *lanes = rest
        if not lanes and BUILD_AOT and _shipped(affine, law, advance, disturbance):
            continue  # its library is built from the shipped IR, numba compiles none of it
        todo.append((_label(affine, law, disturbance, advance, *lanes), fn, args))
    if len(todo) < least:
        return Compiling()
    if workers is None:
        told = os.environ.get("HSMC_COMPILE_WORKERS", "").strip()
        try:
            workers = int(told) if told else _idle_cpus() - background
        except ValueError:
            raise ValueError(
                f"HSMC_COMPILE_WORKERS must be a whole number of processes, got {told!r}"
            ) from None
    n = min(len(todo), workers)
    if n < least:
        return Compiling()
    rounds = math.ceil(len(todo) / n)  # the jobs of a worker, one after another
    labels = ", ".join(label for label, _, _ in todo)
    where = " in the background" if background else ""
    say_once(
        f"compiling {len(todo)} kernel{'s' * (len(todo) > 1)} once ({labels}){where}, {n} at "
        f"a time, about {_seconds(_guess('ahead') * rounds)} ({cache_dir()})"
    )
    # fresh interpreters (``python -c``: not forked, which can hang a process with numba's
    # threads and LLVM, and not multiprocessing's spawn, which imports the caller's
    # ``__main__`` again) that find what this process finds
    path = [p for p in sys.path if p]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(path)}
    # one process per worker with its share of the jobs (not one per job: each process
    # compiles the helpers all kernels share again, a third more CPU for benchmark's five)
    return Compiling(todo, [todo[w::n] for w in range(n)], env, rounds)


def compile_ahead(jobs, workers: int | None = None) -> int:
    """:func:`start_compiling` and wait: the jobs run in workers (0: the caller compiles
    as it goes)."""
    return start_compiling(jobs, workers).wait()

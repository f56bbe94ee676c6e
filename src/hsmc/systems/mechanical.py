"""A 2-DOF mechanical system ``D(q) q'' + C(q, q') q' + G(q) = B u`` and its affine form (2).

The affine form ``x2' = f1 + g1 u``, ``x4' = f2 + g2 u`` is derived once, symbolically, and
turned into the source of one Python function. That single function is the plain-Python
path (it runs on scalars and, through NumPy broadcasting, on arrays of states) and, compiled
by numba, the path used inside every fast simulation kernel.
"""

from __future__ import annotations

import copy
import hashlib
import math
import os
import threading
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cache, cached_property
from pathlib import Path

import numpy as np

#: Names of the state symbols ``X`` of the affine form (2), shared by every system.
STATE_NAMES = ("x1", "x2", "x3", "x4")


@cache
def state_symbols() -> tuple:
    """The sympy symbols ``x1..x4`` (:data:`X`), made on first use: importing this module
    does not load sympy (a system read from its model card never needs it)."""
    import sympy as sp

    return sp.symbols(" ".join(STATE_NAMES), real=True)


def __getattr__(name):
    # X, the state symbols: made (with sympy) when first asked for
    if name == "X":
        return state_symbols()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: Format tag of the model cache files (JSON expression trees, :mod:`.exprjson`).
CACHE_FORMAT = "hsmc-affine-v2"
#: Format tag of the Jacobian cache files.
JACOBIAN_FORMAT = "hsmc-jacobian-v1"


def _cache_dir() -> Path:
    return Path(os.environ.get("HSMC_CACHE_DIR", Path.home() / ".cache" / "hsmc"))


@cache
def release_file(package: str, filename: str) -> bytes:
    """A package's version file (``sympy/release.py``, ``numba/_version.py``), read without
    importing the package: part of the keys of what that package derived or compiled."""
    import importlib.util

    spec = importlib.util.find_spec(package)
    try:
        return (Path(spec.origin).parent / filename).read_bytes()
    except (AttributeError, TypeError, OSError):
        return b"unknown"


def sympy_release() -> bytes:
    """sympy's release file: part of the key of what sympy derived and printed (another
    sympy may print another source)."""
    return release_file("sympy", "release.py")


def write_cache_file(path: Path, doc: dict | str) -> bool:
    """Write a cache file atomically, ``doc`` as JSON or a text as it is (a concurrent reader
    never sees half a file); False when the folder is not writable (that only costs the
    derivation or compilation next time)."""
    import json

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(doc if isinstance(doc, str) else json.dumps(doc), encoding="utf-8")
        tmp.replace(path)
    except OSError:
        return False
    return True


_SAID: set = set()


def say_once(message: str) -> None:
    """One line ``hsmc: message`` on stderr, at most once per process for each message: what
    a cache or a compilation did that costs time or was refused (never a silent rebuild)."""
    import sys

    if message in _SAID:
        return
    _SAID.add(message)
    try:
        sys.stderr.write(f"hsmc: {message}\n")
        sys.stderr.flush()
    except (OSError, ValueError):  # a closed stderr: nothing to tell
        pass


def check_points(n: int) -> tuple[np.ndarray, np.random.Generator]:
    """``n`` states at which a cached model is compared with its definition, drawn afresh
    (from the OS's entropy) on every call: a file cannot be made to agree only at the points
    it will be checked at. Half within one unit of the equilibrium, half within three (a
    term that vanishes near the origin is checked where a run from far away goes). Returns
    the states, shape (n, 4), and the generator (for parameter values drawn with them)."""
    rng = np.random.default_rng()
    scale = np.where(np.arange(n) % 2 == 0, 1.0, 3.0)[:, None]
    return rng.uniform(-1.0, 1.0, (n, 4)) * scale, rng


#: Largest cache or card file read (bytes): checked before reading.
MAX_CACHE_FILE = 8 << 20


def read_cache_text(path: Path) -> str | None:
    """The text of a cache file when it is a regular file of at most :data:`MAX_CACHE_FILE`
    bytes in UTF-8 (:func:`hsmc.files.read_text`: checked before reading, no FIFO, device or
    symlink to one), else None; a file that exists but is refused is said once."""
    from ..files import FileRefused, read_text

    try:
        return read_text(path, "cache file", MAX_CACHE_FILE)
    except FileRefused as e:
        if os.path.lexists(path):
            say_once(f"{e}: not used")
        return None


def _no_strings(value, what):
    """Refuse text among matrix entries: sympy would evaluate it as Python."""
    if isinstance(value, str | bytes):
        raise ValueError(
            f"{what} has the string entry {value!r}: give sympy expressions or numbers "
            "(strings are never evaluated)"
        )
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, list | tuple):
        for v in value:
            _no_strings(v, what)


def _as_matrix(value, shape, what):
    import sympy as sp

    _no_strings(value, what)
    m = sp.Matrix(value)
    if m.shape != shape:
        raise ValueError(f"{what} must have shape {shape}, got {m.shape}")
    return m


def python_source(name: str, args: Sequence[str], exprs: Sequence, params) -> str:
    """Source of a function ``name(*args, p)`` returning ``exprs`` (a tuple).

    ``params`` are the parameter symbols, read from the vector ``p`` in that order. The
    expressions go through common-subexpression elimination; functions are printed as
    ``np.sin`` etc. so the same function works on floats, on arrays and under numba.
    """
    import sympy as sp
    from sympy.printing.numpy import NumPyPrinter

    printer = NumPyPrinter({"fully_qualified_modules": True, "inline": True})
    subs, reduced = sp.cse(list(exprs), symbols=sp.numbered_symbols("_c"), optimizations="basic")
    lines = [f"def {name}({', '.join(args)}, p):"]
    lines += [f"    {s.name} = p[{i}]" for i, s in enumerate(params)]
    lines += [f"    {lhs} = {printer.doprint(rhs)}" for lhs, rhs in subs]
    lines.append(f"    return ({', '.join(printer.doprint(e) for e in reduced)},)")
    return "\n".join(lines) + "\n"


#: Each system's plain-Python ``affine`` -> the system's name (weakly held): what a compile
#: notice calls the kernel it compiles (``hsmc.sim.kernel_cache``).
AFFINE_NAMES = weakref.WeakKeyDictionary()


def compile_source(source: str, name: str):
    """Execute generated source and return the plain-Python function it defines."""
    namespace: dict = {"np": np, "numpy": np, "math": math}
    exec(compile(source, f"<hsmc generated {name}>", "exec"), namespace)  # noqa: S102
    fn = namespace[name]
    fn.__hsmc_source__ = source
    return fn


def affine_matches(trees, D, h, B, i, params, p0, n: int = 6, rtol: float = 1e-8) -> bool:
    """Whether the trees of ``(f1, f2, g1, g2)`` equal ``D^-1 (-h)`` and ``D^-1 B``, solved
    numerically, at ``n`` random states (:func:`check_points`, drawn afresh in each call)
    and parameter values near ``p0`` (every tree evaluated by :func:`.exprjson.evaluate`: no
    code is generated).

    Parameters
    ----------
    trees : list of 4 trees
        ``(f1, f2, g1, g2)`` in ``x1..x4`` and the parameters.
    D, h, B : lists of 4, 2, 2 trees
        ``D(q)`` row by row, ``C(q, q') q' + G(q)`` and ``B``, in the state symbols.
    i : int
        Index in ``(q1, q2)`` of the coordinate ``x1`` (``MechanicalSystem.outer``).
    params : sequence of str
        The parameter names, in the order of ``p0``.
    """
    from .exprjson import evaluate

    points, rng = check_points(n)
    p0 = np.asarray(p0, dtype=float)
    params = list(params)
    names = STATE_NAMES
    for x in points:
        values = dict(zip(names, x, strict=True))
        # near the nominal values; a zero one (e.g. a rotor speed) away from zero, so a
        # term it multiplies is checked too
        p = np.where(p0 != 0, p0 * rng.uniform(0.8, 1.2, p0.shape), rng.uniform(0.5, 1.5))
        values.update(zip(params, p, strict=True))
        try:
            Dn = np.array([evaluate(t, values) for t in D]).reshape(2, 2)
            hn = np.array([evaluate(t, values) for t in h])
            Bn = np.array([evaluate(t, values) for t in B])
            f = np.linalg.solve(Dn, -hn)
            g = np.linalg.solve(Dn, Bn)
            got = np.array([evaluate(t, values) for t in trees])
        except (np.linalg.LinAlgError, ValueError, ZeroDivisionError, OverflowError):
            return False
        want = np.array([f[i], f[1 - i], g[i], g[1 - i]])
        if not np.allclose(got, want, rtol=rtol, atol=rtol * (1 + np.max(np.abs(want)))):
            return False
    return True


#: The fields a system read from its card builds on first use (they need sympy).
_SYMBOLIC = ("q", "dq", "D", "C", "G", "B", "potential")
_MATERIALIZING = threading.RLock()


@dataclass(eq=False)
class MechanicalSystem:
    """A 2-DOF underactuated mechanical system with one scalar input.

    Parameters
    ----------
    name : str
        Identifier, e.g. ``"pendubot"``.
    q : tuple of 2 sympy.Symbol
        Generalized coordinates ``(q1, q2)`` used in ``D``, ``C``, ``G``.
    dq : tuple of 2 sympy.Symbol
        Their velocities ``(q1', q2')`` used in ``C``.
    D : sympy.Matrix, shape (2, 2)
        Inertia matrix ``D(q)``, symmetric positive definite.
    C : sympy.Matrix, shape (2, 2)
        Coriolis/centrifugal matrix ``C(q, q')``.
    G : sympy.Matrix, shape (2, 1)
        Gravity vector ``G(q)``.
    B : sequence of 2 numbers or sympy expressions
        Input direction: ``D q'' + C q' + G = B u``. Never inferred.
    params : mapping of str to float
        Named physical parameters (the sympy symbols of these names in ``D, C, G, B``) and
        their nominal values, in the order of the parameter vector ``p``.
    equilibrium : tuple of 2 floats
        The value of ``q`` at the equilibrium to stabilize; the state measures the offset
        from it (pendubot: ``q1 = pi/2`` upright).
    x1 : {"q1", "q2"}
        Which coordinate is the outer-loop coordinate ``x1`` (the method needs ``g1 != 0``).
    description : str
        One line for listings.
    units : mapping of str to str
        Units of the parameters, for listings.
    revolute : tuple of 2 bool
        Whether ``(q1, q2)`` are revolute (an angle: the state ``2 pi`` away is the same
        configuration, so a run at rest there is ``converged``) or not (a position).
        Default ``(True, True)``.
    coordinate_names : tuple of 2 str
        Names of ``(q1, q2)`` for plots, tables and axes (e.g. ``("x", "theta")``).
    coordinate_units : tuple of 2 str
        ``"rad"`` or ``"m"`` for ``(q1, q2)``; velocities are per second.
    potential : sympy.Expr, optional
        Potential energy ``V(q)`` [J] (gravity, springs), for :meth:`energy`.
    physical : mapping of str to float
        The physical parameters the lumped ``params`` were computed from (empty when the
        parameters are themselves physical or were given lumped).
    conventions : str
        Coordinates, signs and the actuator, in words (``hsmc systems`` prints it).
    source : str
        Where the default parameter values come from.

    Notes
    -----
    State order everywhere: ``x = (x1, x2, x3, x4)`` with ``x1`` the chosen coordinate's
    offset from the equilibrium, ``x2 = x1'``, ``x3`` the other offset, ``x4 = x3'``
    (units per :attr:`state_units`: rad, rad/s for angles, m, m/s for translations).
    """

    name: str
    q: tuple
    dq: tuple
    D: object  # sympy.Matrix (annotations name no sympy type: this module loads without it)
    C: object
    G: object
    B: object
    params: Mapping[str, float]
    equilibrium: tuple = (0.0, 0.0)
    x1: str = "q1"
    description: str = ""
    units: Mapping[str, str] = field(default_factory=dict)
    revolute: tuple = (True, True)
    coordinate_names: tuple = ("q1", "q2")
    coordinate_units: tuple = ("rad", "rad")
    potential: object = None
    physical: Mapping[str, float] = field(default_factory=dict)
    conventions: str = ""
    source: str = ""

    def __post_init__(self):
        rev = tuple(self.revolute)
        if len(rev) != 2 or not all(isinstance(v, bool | np.bool_) for v in rev):
            raise ValueError(f"revolute must be 2 booleans for (q1, q2), got {self.revolute!r}")
        self.revolute = tuple(bool(v) for v in rev)
        self.D = _as_matrix(self.D, (2, 2), "D")
        self.C = _as_matrix(self.C, (2, 2), "C")
        self.G = _as_matrix(self.G, (2, 1), "G").reshape(2, 1)
        self.B = _as_matrix(self.B, (2, 1), "B").reshape(2, 1)
        if self.x1 not in ("q1", "q2"):
            raise ValueError(f"x1 must be 'q1' or 'q2', got {self.x1!r}")
        self.params = {str(k): float(v) for k, v in self.params.items()}
        for k, v in self.params.items():
            if not math.isfinite(v):
                raise ValueError(f"parameter {k}={v} of {self.name} is not finite")
        free = (
            (self.D.free_symbols | self.C.free_symbols | self.G.free_symbols | self.B.free_symbols)
            - set(self.q)
            - set(self.dq)
        )
        unknown = sorted(str(s) for s in free if str(s) not in self.params)
        if unknown:
            raise ValueError(f"symbols {unknown} of {self.name} have no value in params")
        if len(self.equilibrium) != 2:
            raise ValueError(f"equilibrium must have 2 entries, got {self.equilibrium!r}")
        self.coordinate_names = tuple(str(n) for n in self.coordinate_names)
        self.coordinate_units = tuple(str(u) for u in self.coordinate_units)
        if len(self.coordinate_names) != 2 or len(set(self.coordinate_names)) != 2:
            raise ValueError(
                f"coordinate_names must be 2 distinct names, got {self.coordinate_names!r}"
            )
        bad = [u for u in self.coordinate_units if u not in ("rad", "m")]
        if len(self.coordinate_units) != 2 or bad:
            raise ValueError(
                f"coordinate_units must be 2 of 'rad', 'm', got {self.coordinate_units!r}"
            )
        self.physical = {str(k): float(v) for k, v in self.physical.items()}
        if self.potential is not None:
            import sympy as sp

            self.potential = sp.sympify(self.potential)

    # -- a system read from its model card (:mod:`.card`): sympy only when asked for ------
    def __getattr__(self, name):
        # only reached for an attribute the instance lacks: the symbolic fields of a system
        # read from its card, built (with sympy) by its builder on first use
        if name in _SYMBOLIC and "_build" in self.__dict__:
            self._materialize()
            return self.__dict__[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def _materialize(self) -> None:
        """Build the symbolic fields of a system read from its card (no-op otherwise)."""
        with _MATERIALIZING:  # threads of one process may ask at once
            build = self.__dict__.get("_build")
            if build is None:
                return
            full = build()
            for name in _SYMBOLIC:
                self.__dict__[name] = getattr(full, name)
            del self.__dict__["_build"]

    @property
    def model_key(self) -> str:
        """SHA-256 naming this model's derivation in the caches: the model card's key for a
        built-in system (its builder's source), else :meth:`_cache_key` (its matrices)."""
        key = self.__dict__.get("_model_key")
        if key is None:  # the matrices do not change: their digest is kept
            key = self.__dict__["_model_key"] = self._cache_key()
        return key

    @property
    def input_entries(self) -> tuple:
        """``B`` as 2 floats when it is constant (it is for every built-in system), else the
        sympy entries."""
        if "_B_values" in self.__dict__:
            return self._B_values
        return tuple(float(b) if b.is_number else b for b in self.B)

    # -- coordinates ------------------------------------------------------------------
    @property
    def outer(self) -> int:
        """Index in ``(q1, q2)`` of the outer-loop coordinate ``x1`` (0 or 1)."""
        return 0 if self.x1 == "q1" else 1

    def _by_state(self, pair) -> tuple:
        i = self.outer
        return (pair[i], pair[1 - i])

    @property
    def state_names(self) -> tuple:
        """Names of ``x1..x4``: the coordinates' names and their rates (``"theta'"``)."""
        a, b = self._by_state(self.coordinate_names)
        return (a, a + "'", b, b + "'")

    @property
    def state_units(self) -> tuple:
        """Units of ``x1..x4``, e.g. ``("m", "m/s", "rad", "rad/s")``."""
        a, b = self._by_state(self.coordinate_units)
        return (a, a + "/s", b, b + "/s")

    @property
    def state_labels(self) -> tuple:
        """Axis labels of ``x1..x4``: ``"x1 = x [m]"``."""
        return tuple(
            f"x{i + 1} = {n} [{u}]"
            for i, (n, u) in enumerate(zip(self.state_names, self.state_units, strict=True))
        )

    @property
    def input_unit(self) -> str:
        """Unit of ``u``: ``"N"`` for a force on a translation, ``"N m"`` for a torque."""
        on = [u for b, u in zip(self.input_entries, self.coordinate_units, strict=True) if b != 0]
        return "N" if on and all(u == "m" for u in on) else "N m"

    @property
    def revolute_state(self) -> tuple:
        """:attr:`revolute` for ``(x1, x3)``."""
        return self._by_state(self.revolute)

    def state_index(self, name: str) -> int:
        """Index 0..3 in ``x1..x4`` of a state named ``"x1"``..``"x4"``, a coordinate's name
        (its position) or the name with ``'`` (its rate).

        Raises
        ------
        ValueError
            For any other name, listing those accepted.
        """
        names = {f"x{i + 1}": i for i in range(4)}
        names.update({n: i for i, n in enumerate(self.state_names)})
        key = str(name).strip()
        if key not in names:
            raise ValueError(f"unknown state {name!r} of {self.name}; accepted: {', '.join(names)}")
        return names[key]

    # -- symbolic ---------------------------------------------------------------------
    @cached_property
    def param_symbols(self) -> tuple:
        """The parameter symbols in the order of the parameter vector ``p``."""
        import sympy as sp

        return tuple(sp.Symbol(k, real=True) for k in self.params)

    def _to_state(self):
        """Substitution from (q, q') and the parameter names to the state symbols x1..x4."""
        import sympy as sp

        x1, x2, x3, x4 = state_symbols()
        i = 0 if self.x1 == "q1" else 1
        q_eq = [sp.nsimplify(v, [sp.pi]) for v in self.equilibrium]
        sub = {}
        sub[self.q[i]] = x1 + q_eq[i]
        sub[self.q[1 - i]] = x3 + q_eq[1 - i]
        sub[self.dq[i]] = x2
        sub[self.dq[1 - i]] = x4
        for s in (
            self.D.free_symbols | self.C.free_symbols | self.G.free_symbols | self.B.free_symbols
        ):
            if s.name in self.params and s not in sub:
                sub[s] = sp.Symbol(s.name, real=True)
        return sub, i

    @cached_property
    def affine_exprs(self) -> tuple:
        """``(f1, f2, g1, g2)`` of (2) as sympy expressions in x1..x4 and the parameters.

        ``f = D^-1 (-C q' - G)``, ``g = D^-1 B``, reordered so that index 1 is ``x1``.
        The simplified result is kept in a disk cache keyed by the SHA-256 of the model's
        definition (``$HSMC_CACHE_DIR``, default ``~/.cache/hsmc``): the derivation takes
        seconds. The cache holds JSON expression trees, parsed over an allow-list of node
        types (:mod:`.exprjson`), never evaluated; a file that is not hsmc's, is for another
        model, or disagrees numerically with ``D, C, G, B`` is ignored and re-derived.
        """
        trees = self.__dict__.get("_affine_trees")
        if trees is not None:  # read from the model card (:mod:`.card`), checked there
            from .exprjson import from_tree

            symbols = {s.name: s for s in (*state_symbols(), *self.param_symbols)}
            return tuple(from_tree(t, symbols) for t in trees)
        key = self._cache_key()
        path = _cache_dir() / f"affine-{key[:24]}.json"
        exprs = self._read_affine_cache(path, key)
        if exprs is not None:
            return exprs
        exprs = self._derive_affine()
        self._write_affine_cache(path, key, exprs)
        return exprs

    # -- the model cache: JSON trees parsed over an allow-list, checked, never evaluated ---
    def _cache_key(self) -> str:
        """SHA-256 of everything the derivation depends on (not the parameter values)."""
        import sympy as sp

        return hashlib.sha256(
            sp.srepr(
                (
                    self.D,
                    self.C,
                    self.G,
                    self.B,
                    self.q,
                    self.dq,
                    tuple(self.equilibrium),
                    self.x1,
                    tuple(self.params),
                )
            ).encode()
        ).hexdigest()

    def _read_affine_cache(self, path: Path, key: str):
        """The cached ``(f1, f2, g1, g2)`` when the file is hsmc's, for this model (``key``),
        parses over the allow-list of :mod:`.exprjson`, and agrees numerically with ``D, C,
        G, B`` at a few states and parameter values; otherwise None (derive again)."""
        from ..files import loads
        from .exprjson import MAX_DEPTH, from_tree

        text = read_cache_text(path)
        if text is None:
            return None
        why = "it is not hsmc's JSON"
        try:  # bounded nesting and numbers: hsmc.files
            doc = loads(text, f"model cache {str(path)!r}", MAX_DEPTH + 8)
            if isinstance(doc, dict) and doc.get("format") != CACHE_FORMAT:
                return None  # another hsmc's format: replaced without a word
            why = "it is for another model"
            if doc.get("key") != key or not isinstance(doc.get("exprs"), list):
                raise ValueError
            why = "it records other parameters than the model's"
            if doc.get("params") != list(self.params):
                raise ValueError
            why = "its trees are not the model's form"
            symbols = {s.name: s for s in (*state_symbols(), *self.param_symbols)}
            exprs = tuple(from_tree(t, symbols) for t in doc["exprs"])
            why = f"it disagrees with {self.name}'s D, C, G, B at random states"
            if len(exprs) != 4 or not self._affine_matches_model(doc["exprs"]):
                raise ValueError
        except (ValueError, TypeError, KeyError, RecursionError, AttributeError):
            say_once(f"the model cache file {path} is not used ({why}): derived again")
            return None
        return exprs

    def _write_affine_cache(self, path: Path, key: str, exprs) -> None:
        from .exprjson import to_tree

        try:
            doc = {
                "format": CACHE_FORMAT,
                "key": key,
                "params": list(self.params),
                "exprs": [to_tree(e) for e in exprs],
            }
        except ValueError:
            return  # a node outside the allow-list: not cached, derived each time
        write_cache_file(path, doc)

    def _affine_matches_model(self, trees, n: int = 6, rtol: float = 1e-8) -> bool:
        """The cached trees equal ``D^-1 (-C q' - G)`` and ``D^-1 B``, solved numerically
        from the model's own matrices, at ``n`` random states and parameter values drawn
        afresh (both sides evaluated by :func:`.exprjson.evaluate`: no code is generated)."""
        import sympy as sp

        from .exprjson import to_tree

        sub, i = self._to_state()
        dq = sp.Matrix([self.dq[0], self.dq[1]]).subs(sub)
        try:
            D = [to_tree(e) for e in self.D.subs(sub)]
            h = [to_tree(e) for e in self.C.subs(sub) * dq + self.G.subs(sub)]
            B = [to_tree(e) for e in self.B.subs(sub)]
        except ValueError:
            return False  # a model outside the allow-list is never read from the cache
        return affine_matches(trees, D, h, B, i, self.params, self.p, n, rtol)

    def _derive_affine(self) -> tuple:
        import sympy as sp

        sub, i = self._to_state()
        D = self.D.subs(sub)
        det = sp.simplify(D.det())
        Dinv_num = D.adjugate()
        dq = sp.Matrix([self.dq[0], self.dq[1]]).subs(sub)
        f = Dinv_num * (-self.C.subs(sub) * dq - self.G.subs(sub))
        g = Dinv_num * self.B.subs(sub)
        f = [sp.simplify(sp.expand_trig(e) / det) for e in f]
        g = [sp.simplify(e / det) for e in g]
        return (f[i], f[1 - i], g[i], g[1 - i])

    # -- numeric ----------------------------------------------------------------------
    @cached_property
    def affine_source(self) -> str:
        """Python source of ``affine(x1, x2, x3, x4, p) -> (f1, f2, g1, g2)``."""
        return python_source(
            "affine", ["x1", "x2", "x3", "x4"], self.affine_exprs, self.param_symbols
        )

    @cached_property
    def affine_kernel(self):
        """Plain-Python ``affine(x1, x2, x3, x4, p)``; numba compiles this same function."""
        fn = compile_source(self.affine_source, "affine")
        AFFINE_NAMES[fn] = self.name
        return fn

    @property
    def p(self) -> np.ndarray:
        """Parameter vector, shape (n_params,), in the order of ``params``."""
        return np.array(list(self.params.values()), dtype=float)

    def param_vector(self, overrides: Mapping[str, float] | None = None) -> np.ndarray:
        """Parameter vector with some entries replaced (for plant-model mismatch).

        Raises
        ------
        ValueError
            If an override names no parameter of this system.
        """
        values = dict(self.params)
        for k, v in (overrides or {}).items():
            if k not in values:
                raise ValueError(
                    f"unknown parameter {k!r} for {self.name}; accepted: {list(values)}"
                )
            values[k] = float(v)
        return np.array(list(values.values()), dtype=float)

    def with_params(self, **overrides: float) -> MechanicalSystem:
        """A copy of this system with other nominal parameter values."""
        p = dict(zip(self.params, self.param_vector(overrides), strict=True))
        if "_build" in self.__dict__:  # read from its card: stays so (no sympy)
            new = copy.copy(self)
            new.__dict__.update(params={k: float(v) for k, v in p.items()}, physical={})
            for k, v in new.params.items():
                if not math.isfinite(v):
                    raise ValueError(f"parameter {k}={v} of {self.name} is not finite")
            return new
        new = replace(self, params=p, physical={})
        if "_model_key" in self.__dict__:
            new.__dict__["_model_key"] = self._model_key
        # the symbolic derivation does not depend on the values: share it
        for attr in ("affine_exprs", "affine_source", "affine_kernel"):
            if attr in self.__dict__:
                new.__dict__[attr] = self.__dict__[attr]
        return new

    def affine(self, x, p: np.ndarray | None = None):
        """Evaluate the affine form (2).

        Parameters
        ----------
        x : array_like, shape (4,) or (N, 4)
            State ``(x1, x2, x3, x4)`` [rad, rad/s, rad, rad/s].
        p : ndarray, optional
            Parameter vector (default: this system's values).

        Returns
        -------
        f1, f2, g1, g2 : float or ndarray of shape (N,)
        """
        x = np.asarray(x, dtype=float)
        if x.shape[-1:] != (4,) or x.ndim not in (1, 2):
            raise ValueError(f"x must have shape (4,) or (N, 4), got {x.shape}")
        p = self.p if p is None else np.asarray(p, dtype=float)
        out = self.affine_kernel(x[..., 0], x[..., 1], x[..., 2], x[..., 3], p)
        if x.ndim == 1:
            return tuple(float(v) for v in out)
        # constant entries (e.g. g1 = 1/Ixx) come back as scalars: give them the batch shape
        return tuple(np.full(x.shape[0], v) if np.ndim(v) == 0 else np.asarray(v) for v in out)

    def dynamics(self, x, u: float = 0.0, p: np.ndarray | None = None) -> np.ndarray:
        """``x'`` of the plant for a state of shape (4,) or (N, 4) and input ``u``."""
        f1, f2, g1, g2 = self.affine(x, p)
        x = np.asarray(x, dtype=float)
        return np.stack([x[..., 1], f1 + g1 * u, x[..., 3], f2 + g2 * u], axis=-1)

    # -- the linearization: the exact Jacobian of the affine form, kept on disk ----------
    @cached_property
    def jacobian_trees(self) -> tuple:
        """``d(f1, f2, g1, g2)/d(x1..x4)`` as 16 JSON expression trees (:mod:`.exprjson`) in
        the state and the parameter names, row by row (function, then state).

        A built-in system's come with its model card (:mod:`.card`, checked there). Any other
        model's are derived by sympy from :attr:`affine_exprs` once and kept in
        ``$HSMC_CACHE_DIR/jacobian-KEY.json`` (the key: the model's definition); a file is
        used only when it is this format, for this key, parses over the allow-list and agrees
        with central differences of :meth:`affine` at seeded states.
        """
        from ..files import CACHE_BYTES, read_json
        from .exprjson import MAX_DEPTH

        key = self.model_key
        path = _cache_dir() / f"jacobian-{key[:24]}.json"
        try:  # a regular file of bounded size and nesting (not a FIFO or /dev/zero)
            doc = read_json(path, "Jacobian cache", CACHE_BYTES, MAX_DEPTH + 8)
            if isinstance(doc, dict) and doc.get("format") == JACOBIAN_FORMAT:
                trees = doc.get("trees") if doc.get("key") == key else None
                if self._jacobian_matches(trees):
                    return tuple(trees)
        except (OSError, ValueError, UnicodeDecodeError, TypeError, KeyError, RecursionError):
            pass
        trees = self._derive_jacobian()
        write_cache_file(path, {"format": JACOBIAN_FORMAT, "key": key, "trees": list(trees)})
        return trees

    def _derive_jacobian(self) -> tuple:
        """:attr:`jacobian_trees` derived by sympy now (what a model card ships)."""
        import sympy as sp

        from .exprjson import to_tree

        J = sp.Matrix(self.affine_exprs).jacobian(state_symbols())
        return tuple(to_tree(e) for e in J)

    def jacobian(self, x, p: np.ndarray | None = None) -> np.ndarray:
        """``d(f1, f2, g1, g2)/d(x1..x4)`` at state ``x`` (4,), shape (4, 4) (row: function,
        column: state), from :attr:`jacobian_trees` (no sympy once cached)."""
        return self._jacobian_at(self.jacobian_trees, x, p)

    def _jacobian_at(self, trees, x, p=None) -> np.ndarray:
        from .exprjson import evaluate

        values = dict(zip(STATE_NAMES, map(float, x), strict=True))
        values.update(zip(self.params, map(float, self.p if p is None else p), strict=True))
        return np.array([evaluate(t, values) for t in trees]).reshape(4, 4)

    def _jacobian_matches(self, trees, n: int = 2, h: float = 1e-6) -> bool:
        from .exprjson import validate

        if not isinstance(trees, list) or len(trees) != 16:
            return False
        names = {*STATE_NAMES, *self.params}
        for t in trees:
            validate(t, names)
        rng = np.random.default_rng(4)
        for _ in range(n):
            x = rng.uniform(-1.0, 1.0, 4)
            J = self._jacobian_at(trees, x)
            fd = np.array(
                [
                    (np.array(self.affine(x + h * e)) - np.array(self.affine(x - h * e))) / (2 * h)
                    for e in np.eye(4)
                ]
            ).T
            if not np.allclose(J, fd, rtol=1e-5, atol=1e-5 * (1 + np.abs(fd).max())):
                return False
        return True

    def linearization(
        self, x=None, u: float = 0.0, *, p: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` of ``dx' = A dx + B du`` at the state ``x`` and input ``u`` (default the
        equilibrium ``x = 0``, ``u = 0``), state order ``[x1, x2, x3, x4]``.

        Parameters
        ----------
        x : array_like, shape (4,), optional
            Operating state [rad, rad/s, rad, rad/s]; default 0.
        u : float
            Operating input [input unit].
        p : ndarray, optional
            Parameter vector (default the system's).

        Returns
        -------
        A : ndarray, shape (4, 4)
            Jacobian of ``(x2, f1 + g1 u, x4, f2 + g2 u)`` with respect to ``x``.
        B : ndarray, shape (4, 1)
            ``(0, g1(x), 0, g2(x))``.
        """
        x = np.zeros(4) if x is None else np.asarray(x, dtype=float)
        if x.shape != (4,) or not np.all(np.isfinite(x)) or not np.isfinite(u):
            raise ValueError(f"x must be 4 finite numbers and u finite, got x={x.tolist()}, u={u}")
        p = self.p if p is None else np.asarray(p, dtype=float)
        try:
            J = self.jacobian(x, p)
        except (ValueError, TypeError, ZeroDivisionError, NotImplementedError) as e:
            raise ValueError(f"the linearization of {self.name} cannot be derived: {e}") from e
        u = float(u)
        A = np.zeros((4, 4))
        A[0, 1] = A[2, 3] = 1.0
        A[1], A[3] = J[0] + u * J[2], J[1] + u * J[3]
        _, _, g1, g2 = self.affine(x, p)
        return A, np.array([[0.0], [g1], [0.0], [g2]])

    def linearize(
        self, x=None, u: float = 0.0, *, p: np.ndarray | None = None, name: str | None = None
    ):
        """The exact linearization (:meth:`linearization`) at state ``x`` (default the
        equilibrium) and input ``u`` as a ``control.StateSpace``: ``y = x`` (C = I, D = 0),
        states and outputs ``x1..x4``, input ``u``; named ``name`` (default the system's)."""
        import control as ct

        A, B = self.linearization(x, u, p=p)
        names = list(STATE_NAMES)
        return ct.ss(
            A,
            B,
            np.eye(4),
            np.zeros((4, 1)),
            states=names,
            inputs=["u"],
            outputs=names,
            name=name or self.name,
        )

    def inertia(self, x, p: np.ndarray | None = None) -> np.ndarray:
        """``D(q)`` at state ``x`` of shape (4,), as a (2, 2) array."""
        import sympy as sp

        sub, _ = self._to_state()
        D = sp.lambdify([state_symbols(), self.param_symbols], self.D.subs(sub), "numpy")
        return np.asarray(D(np.asarray(x, float), self.p if p is None else p), float)

    def energy(self, x, p: np.ndarray | None = None) -> float:
        """Total energy ``1/2 q'^T D q' + V(q)`` [J] at state ``x`` of shape (4,).

        Raises
        ------
        ValueError
            If the system has no :attr:`potential`.
        """
        self._materialize()
        if self.potential is None:
            raise ValueError(f"{self.name} has no potential energy to evaluate")
        import sympy as sp

        sub, i = self._to_state()
        dq = sp.Matrix(self.dq).subs(sub)
        expr = (dq.T * self.D.subs(sub) * dq)[0] / 2 + self.potential.subs(sub)
        E = sp.lambdify([state_symbols(), self.param_symbols], expr, "numpy")
        return float(E(np.asarray(x, float), self.p if p is None else p))

    def summary(self) -> dict:
        """Name, description, parameters with units, equilibrium, input direction,
        coordinates with their units, conventions and the source of the values."""
        return {
            "name": self.name,
            "description": self.description,
            "params": dict(self.params),
            "units": dict(self.units),
            "physical": dict(self.physical),
            "equilibrium": [float(v) for v in self.equilibrium],
            "x1": self.x1,
            "B": list(self.__dict__.get("_B_text") or [str(b) for b in self.B]),
            "coordinate_names": list(self.coordinate_names),
            "coordinate_units": list(self.coordinate_units),
            "revolute": list(self.revolute),
            "state": [
                {"name": f"x{i + 1}", "coordinate": n, "unit": u}
                for i, (n, u) in enumerate(zip(self.state_names, self.state_units, strict=True))
            ],
            "conventions": self.conventions,
            "source": self.source,
        }

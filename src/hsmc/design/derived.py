"""The symbolic results of a design, derived by sympy once per system and parameter values and
kept on disk: a later ``hsmc design`` evaluates them without sympy.

What is kept (``$HSMC_CACHE_DIR/design-KEY.json``, default ``~/.cache/hsmc``), as JSON
expression trees of :mod:`hsmc.systems.exprjson`:

- ``entries``: ``a1, a2, a3`` of (10) and ``den0 = alpha g2(0)/g1(0) + 1``, rational
  functions of ``alpha, c1, c2`` with exact rational coefficients (:mod:`.reduced`), evaluated
  exactly with :class:`fractions.Fraction`;
- ``basis``: the lex Groebner basis of the placement equations (:mod:`.placement`) with the
  desired coefficients ``P2, P1, P0`` of (37) left as parameters (computed over the field of
  rational functions in them), each coefficient a quotient of trees in ``P2, P1, P0``;
- ``singular``: the numerators of ``alpha g2 + g1`` and ``g1`` over a common denominator,
  expanded into monomials with their rational coefficients (``[c0, c1]``: ``c0 + alpha c1``),
  and that denominator: which state variables each singular set depends on
  (:mod:`.singular`).

The results of each built-in system at its nominal parameter values ship in the package
(``hsmc/design/cards/NAME.json``, pinned by SHA-256 in :mod:`.card_pins`, keyed as the cache
is but without sympy's release), written by ``python -m hsmc.design.shipped --write`` and
checked by ``--check`` (CI): a first ``hsmc design pendubot`` imports no sympy either.

The key is the SHA-256 of the system's model key, its parameter values, sympy's release and
the source of the modules that derive these. A file is used only when it is this format,
for this key, parses over the allow-list, and agrees numerically with the system's own
affine form: ``a1..a3`` with central differences of the reduced dynamics at seeded random
designs, the monomials with
``alpha g2 + g1`` times the denominator, and the basis's placements at seeded poles with
``a1..a3``. Otherwise everything is derived again (with sympy) and the file rewritten;
nothing read is evaluated as code.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from fractions import Fraction
from functools import cache
from pathlib import Path

import numpy as np

from ..files import CACHE_BYTES, loads, read_json
from ..systems import as_system
from ..systems.exprjson import MAX_DEPTH, evaluate, evaluate_exact, to_tree, validate
from ..systems.mechanical import STATE_NAMES, _cache_dir, sympy_release, write_cache_file
from . import basis, card_pins, reduced
from .basis import DESIRED_NAMES, _solve_specialized, _specialize, desired_coefficients
from .reduced import DESIGN_NAMES, characteristic_coefficients, manifold_state, reduced_rate

#: Format tag of the design cache files.
DESIGN_FORMAT = "hsmc-design-v1"
#: Generators of the placement basis, in lex order (``t`` the Rabinowitsch variable).
GENERATORS = ("t", *DESIGN_NAMES)
#: The modules whose source determines the derived results.
_SOURCES = ("derived.py", "reduced.py", "basis.py")


@dataclass(frozen=True)
class Derived:
    """The derived results of one system with its parameter values (see the module
    docstring), as validated JSON trees."""

    entries: tuple | None
    basis: dict
    singular: dict | None
    #: Part name -> why sympy could not derive it (e.g. ``g1`` vanishing at the origin).
    missing: dict

    def need(self, part: str, what: str, name: str):
        """The part, or a ValueError naming what cannot be computed for system ``name``."""
        value = getattr(self, part)
        if value is None:
            raise ValueError(f"{what} of {name} cannot be derived: {self.missing[part]}")
        return value

    def entry_values(self, design: dict) -> tuple:
        """``(a1, a2, a3, den0)`` exactly for ``design`` (``alpha, c1, c2`` as Fractions);
        ``a_i`` None where ``den0 == 0``."""
        den0 = evaluate_exact(self.entries[3], design)
        if den0 == 0:
            return (None, None, None, den0)
        return tuple(evaluate_exact(t, design) for t in self.entries[:3]) + (den0,)


@cache
def _code_digest(shipped: bool = False) -> bytes:
    """SHA-256 of the deriving code and (not for a shipped file) sympy's release (read once
    per process)."""
    h = hashlib.sha256(b"shipped" if shipped else sympy_release())
    here = Path(__file__).resolve().parent
    for file in _SOURCES:
        h.update(file.encode() + b"\0" + (here / file).read_bytes() + b"\0")
    return h.digest()


def key_of(system, *, shipped: bool = False) -> str:
    """SHA-256 of the model, its parameter values, sympy's release and the deriving code
    (``shipped``: the key of a shipped file, without sympy's release)."""
    digest = _code_digest(shipped)
    h = hashlib.sha256(f"{DESIGN_FORMAT}\0{system.model_key}\0".encode() + digest)
    for k, v in system.params.items():
        h.update(f"{k}={float(v)!r}\0".encode())
    return h.hexdigest()


#: Where the shipped results of the built-in systems are (package data).
CARDS_DIR = Path(__file__).resolve().parent / "cards"


def _shipped(system) -> Derived | None:
    """The shipped results of a built-in system at its nominal values when the file is the
    pinned one, for this key, and passes the numeric checks; else None."""
    pin = card_pins.PINS.get(system.name)
    path = CARDS_DIR / f"{system.name}.json"
    if pin is None or not path.is_file():
        return None
    try:
        data = path.read_bytes() if path.stat().st_size <= 8 << 20 else b""
    except OSError:
        return None
    if hashlib.sha256(data).hexdigest() != pin:
        return None
    try:
        doc = loads(data.decode("utf-8"), f"design card {str(path)!r}", MAX_DEPTH + 8)
    except (ValueError, UnicodeDecodeError):
        return None
    if not isinstance(doc, dict) or doc.get("key") != key_of(system, shipped=True):
        return None  # another model, other values, or the deriving code changed
    return _from_doc(doc, system)


_MEMORY: dict = {}


def derived(system) -> Derived:
    """The derived results of ``system`` (its parameter values): from memory, from the
    design cache when it checks out, or derived with sympy (and cached)."""
    key = key_of(system)
    if key in _MEMORY:
        return _MEMORY[key]
    result = _shipped(system)
    if result is not None:
        _MEMORY[key] = result
        return result
    path = _cache_dir() / f"design-{key[:24]}.json"
    result = _read(path, key, system)
    if result is None:
        doc = _derive(system)
        result = _from_doc(doc, system)
        if result is None:  # the derivation disagrees with its own check: a bug
            raise RuntimeError(f"derived design results of {system.name} fail their check")
        write_cache_file(path, {"format": DESIGN_FORMAT, "key": key, **doc})
    _MEMORY[key] = result
    return result


# -- evaluating: the exact entries of (10) -----------------------------------------------
def entries(system, alpha, c1, c2) -> tuple:
    """``(a1, ..., a6)`` of (10), exact rationals (:class:`fractions.Fraction`) for the given
    design, from the design cache (:mod:`.derived`: no sympy once derived).

    Raises
    ------
    ValueError
        If ``alpha g2/g1 + 1`` vanishes at the origin (``zeta`` is undefined there), or a
        value is not finite.
    """
    system = as_system(system)
    design = dict(
        zip(DESIGN_NAMES, (reduced.exact(alpha), reduced.exact(c1), reduced.exact(c2)), strict=True)
    )
    result = derived(system)
    result.need("entries", "A_nominal (10)", system.name)
    a1, a2, a3, den0 = result.entry_values(design)
    if den0 == 0:
        raise ValueError(
            f"alpha = {alpha} puts the origin on the singular set of {system.name}: "
            "alpha g2/g1 + 1 = 0 there, zeta (6) is undefined"
        )
    al, k1, k2 = design["alpha"], design["c1"], design["c2"]
    return (a1, a2, a3, -al * k1, -al, -k2)


def reduced_jacobian(system, alpha: float, c1: float, c2: float) -> np.ndarray:
    """``A_nominal`` of (10) for a design, evaluated exactly then rounded to floats.

    Parameters
    ----------
    system : MechanicalSystem or str
        Or a built-in system's name (:func:`hsmc.systems.as_system`).
        Evaluated on its nominal parameter values.
    alpha, c1, c2 : float
        Inner-loop constants (Theorem 1 names; Theorem 2's ``alpha, c2, c3``).

    Returns
    -------
    ndarray, shape (3, 3)
        Jacobian of the reduced dynamics in the coordinates ``(x3, x4, x5)``.
    """
    system = as_system(system)
    a1, a2, a3, a4, a5, a6 = (float(v) for v in entries(system, alpha, c1, c2))
    return np.array([[0.0, 1.0, 0.0], [a1, a2, a3], [a4, a5, a6]])


# -- reading: validated trees, checked numerically ----------------------------------------
def _read(path: Path, key: str, system) -> Derived | None:
    try:  # a regular file of bounded size and nesting (not a FIFO or /dev/zero)
        doc = read_json(path, "design cache", CACHE_BYTES, MAX_DEPTH + 8)
    except ValueError:
        return None
    if not isinstance(doc, dict) or doc.get("format") != DESIGN_FORMAT or doc.get("key") != key:
        return None
    return _from_doc(doc, system)


def _from_doc(doc: dict, system) -> Derived | None:
    try:
        return _checked(doc, system)
    except (ValueError, TypeError, KeyError, IndexError, AttributeError, RecursionError,
            ArithmeticError):  # fmt: skip
        return None


def _trees(trees, n: int, names) -> tuple:
    """``n`` expression trees, each validated over ``names`` (ValueError otherwise)."""
    trees = tuple(trees)
    if len(trees) != n:
        raise ValueError(f"{len(trees)} expression trees, expected {n}")
    for t in trees:
        validate(t, names)
    return trees


def _checked(doc: dict, system) -> Derived | None:
    design_names = set(DESIGN_NAMES)
    state_names = {*STATE_NAMES, *system.params}
    missing = {k: str(v) for k, v in dict(doc["missing"]).items()}
    if not set(missing) <= {"entries", "singular"}:
        return None
    entries = None if "entries" in missing else _trees(doc["entries"], 4, design_names)
    singular = None if "singular" in missing else _singular(doc["singular"], state_names)
    basis = _basis(doc["basis"]) if entries is not None else {"status": "unavailable"}
    result = Derived(entries, basis, singular, missing)
    checks = (
        (entries, lambda: _entries_match(result, system) and _basis_matches(result)),
        (singular, lambda: _singular_matches(result, system)),
    )
    if not all(part is None or check() for part, check in checks):
        return None
    return result


def _basis(doc) -> dict:
    """``{"status": "ok", "polys": [[(exponents, num_tree, den_tree), ...], ...]}`` or a
    status ``"inconsistent"`` / ``"positive-dimensional"`` with no polynomials."""
    status = doc["status"]
    if status in ("inconsistent", "positive-dimensional", "unavailable"):
        return {"status": status, "polys": []}
    if status != "ok":
        raise ValueError(f"unknown basis status {status!r}")
    names = set(DESIRED_NAMES)
    polys = []
    for poly in doc["polys"]:
        terms = []
        for exps, num, den in poly:
            exps = tuple(int(e) for e in exps)
            if len(exps) != 4 or min(exps) < 0 or max(exps) > 64:
                raise ValueError("bad monomial")
            validate(num, names)
            validate(den, names)
            terms.append((exps, num, den))
        if not terms:
            raise ValueError("empty polynomial")
        polys.append(terms)
    return {"status": "ok", "polys": polys}


def _singular(doc, state_names) -> dict:
    out = {}
    for field in ("den", "g1"):
        d = doc[field]
        validate(d["denominator"], state_names)
        monomials = []
        for tree, c0, c1 in d["monomials"]:
            validate(tree, state_names)
            monomials.append((tree, Fraction(str(c0)), Fraction(str(c1))))
        out[field] = {"denominator": d["denominator"], "monomials": monomials}
    return out


def _rng_design(rng) -> dict:
    return dict(zip(DESIGN_NAMES, rng.uniform(0.3, 3.0, 3), strict=True))


def _entries_match(result: Derived, system, n: int = 3, h: float = 1e-6) -> bool:
    """``a1..a3`` and ``den0`` against central differences of the reduced dynamics, evaluated
    with the system's own ``affine``, at seeded random designs."""
    rng = np.random.default_rng(2)
    for _ in range(n):
        d = _rng_design(rng)
        al, k1, k2 = d["alpha"], d["c1"], d["c2"]
        exact = {k: Fraction(v) for k, v in d.items()}
        got = result.entry_values(exact)
        if got[3] == 0:
            continue

        try:
            want = [
                (_reduced_at(system, h * e, al, k1, k2) - _reduced_at(system, -h * e, al, k1, k2))
                / (2 * h)
                for e in np.eye(3)
            ]
            _, _, g1, g2 = system.affine(np.zeros(4))
            den0 = al * g2 / g1 + 1
        except ZeroDivisionError:
            continue  # the reduced dynamics are not defined here: nothing to compare
        if not np.all(np.isfinite([*want, den0])):
            continue  # the reduced dynamics are not defined here: nothing to compare
        scale = 1 + max(abs(v) for v in want)
        if not np.allclose([float(v) for v in got[:3]], want, rtol=1e-5, atol=1e-5 * scale):
            return False
        if not np.isclose(float(got[3]), den0, rtol=1e-9, atol=1e-12):
            return False
    return True


def _reduced_at(system, y, alpha, c1, c2) -> float:
    """``F`` of (10) at ``(x3, x4, x5) = y`` on the manifold, with the system's ``affine``."""
    x1, x2, x3, x4 = manifold_state(*y, alpha, c1, c2)
    f1, f2, g1, g2 = system.affine([x1, x2, x3, x4])
    return reduced_rate(f1, f2, g1, g2, x4, x2, alpha, c1, c2)


def _singular_matches(result: Derived, system, n: int = 3) -> bool:
    rng = np.random.default_rng(5)
    for _ in range(n):
        x = rng.uniform(-1.0, 1.0, 4)
        alpha = float(rng.uniform(0.3, 3.0))
        _, _, g1, g2 = system.affine(x)
        values = dict(zip(STATE_NAMES, x, strict=True)) | dict(
            zip(system.params, system.p, strict=True)
        )
        for field, want in (("den", alpha * g2 + g1), ("g1", g1)):
            s = result.singular[field]
            num = sum(
                (float(c0) + alpha * float(c1)) * evaluate(t, values)
                for t, c0, c1 in s["monomials"]
            )
            den = evaluate(s["denominator"], values)
            if not np.isclose(num, want * den, rtol=1e-8, atol=1e-10 * (1 + abs(want * den))):
                return False
    return True


def _basis_matches(result: Derived, n: int = 2) -> bool:
    """At seeded random real poles, every point the basis gives places them: the exact
    coefficients of (37) at the point (from the checked ``entries``) are the poles'."""

    if result.basis["status"] != "ok":
        return True  # nothing specialized from it: such poles go to sympy
    rng = np.random.default_rng(6)
    for _ in range(n):
        poles = [-round(float(v), 3) for v in rng.uniform(1.0, 12.0, 3)]
        want = desired_coefficients(poles)
        polys = _specialize(result.basis, want)
        points = None if polys is None else _solve_specialized(polys)
        for point in points or []:
            design = {k: Fraction(v) for k, v in zip(DESIGN_NAMES, point, strict=True)}
            a1, a2, a3, den0 = result.entry_values(design)
            if den0 == 0:
                return False
            al, k1, k2 = design["alpha"], design["c1"], design["c2"]
            got = characteristic_coefficients((a1, a2, a3, -al * k1, -al, -k2))
            scale = 1 + max(abs(w) for w in want)
            if any(abs(g - w) > 1e-8 * scale for g, w in zip(got, want, strict=True)):
                return False
    return True


# -- deriving (sympy) ----------------------------------------------------------------------
def _derive(system) -> dict:
    """Everything of the module docstring, derived by sympy, as JSON-ready trees."""
    import sympy as sp

    def entries():
        return [to_tree(sp.sympify(e)) for e in reduced._entries_for(system)]

    doc: dict = {"missing": {}}
    # each part on its own: a system whose g1 vanishes at the origin has no A_nominal but
    # still a linearization
    for part, derive in (
        ("entries", entries),
        ("singular", lambda: _derive_singular(system)),
    ):
        try:
            doc[part] = derive()
        except (ValueError, TypeError, ZeroDivisionError, NotImplementedError) as e:
            doc["missing"][part] = f"{type(e).__name__}: {e}"
    doc["basis"] = {"status": "unavailable"}
    if "entries" not in doc["missing"]:
        try:
            doc["basis"] = basis.parametric_basis(system)
        except (ValueError, TypeError, NotImplementedError, sp.PolynomialError):
            pass  # every placement then goes to sympy directly (place_exact)
    return doc


def _derive_singular(system) -> dict:
    import sympy as sp

    f1, f2, g1, g2 = system.affine_exprs
    A = sp.Dummy("alpha")
    out = {}
    for field, expr in (("den", A * g2 + g1), ("g1", g1)):
        num, den = sp.fraction(sp.together(expr))
        poly = sp.Poly(sp.expand(num), A)
        terms: dict = {}
        for (k,), coeff in poly.terms():
            for term in sp.Add.make_args(sp.expand(coeff)):
                c, rest = term.as_coeff_Mul()
                pair = terms.setdefault(rest, [sp.Integer(0), sp.Integer(0)])
                pair[k] += c
        monomials = []
        for rest, (c0, c1) in terms.items():
            if c0 == 0 and c1 == 0:
                continue
            if not (c0.is_Rational and c1.is_Rational):
                raise ValueError("a monomial coefficient that is not rational")
            monomials.append([to_tree(rest), str(c0), str(c1)])
        out[field] = {"denominator": to_tree(den), "monomials": monomials}
    return out

"""The model card of a built-in system: all that ``systems.get(name)`` returns, kept on disk
so that a later process has the system without sympy.

A card (``$HSMC_CACHE_DIR/card-NAME-KEY.json``, default ``~/.cache/hsmc``) holds the
system's description (parameters, units, coordinates, conventions), its affine form (2) as
JSON expression trees (:mod:`.exprjson`), the trees of ``D``, ``C q' + G`` and ``B`` it was
solved from, and the Python source of ``affine`` that sympy printed from it. It is keyed by
the SHA-256 of sympy's release and the source of the modules that build the system (a change
to a model makes a new card) and is read only when

- it is valid JSON of this format, for this system and key;
- every tree parses over the allow-list of :mod:`.exprjson`;
- the affine trees equal ``D^-1 (-C q' - G)`` and ``D^-1 B`` solved from the card's own
  matrices, at seeded random states and parameter values;
- the source parses to a function of the one shape hsmc prints (assignments of arithmetic on
  ``x1..x4``, ``p[i]`` and NumPy's elementary functions, and a tuple returned: checked node
  by node on the syntax tree before it is compiled) and agrees with the affine trees.

Otherwise the system is built again with sympy and the card rewritten. Nothing in a card
runs beyond that arithmetic; a card cannot, though, be authenticated against someone who can
write the cache folder and rewrites all of it consistently (the same holds for the model
cache of :mod:`.mechanical`).
"""

from __future__ import annotations

import ast
import hashlib
import json
from pathlib import Path

import numpy as np

from .exprjson import FUNCTIONS, evaluate, to_tree, validate
from .mechanical import (
    STATE_NAMES,
    MechanicalSystem,
    _cache_dir,
    affine_matches,
    compile_source,
    sympy_release,
    write_cache_file,
)

#: Format tag of the card files.
CARD_FORMAT = "hsmc-card-v1"

#: The modules whose source determines a built-in system's card.
_SOURCES = ("builtin.py", "lagrangian.py", "mechanical.py", "exprjson.py", "card.py")

#: Description fields of :class:`MechanicalSystem` kept as they are (JSON values).
_PLAIN = (
    "name",
    "x1",
    "description",
    "units",
    "revolute",
    "coordinate_names",
    "coordinate_units",
    "physical",
    "conventions",
    "source",
)

#: NumPy names the printed source may use (``numpy.sin`` ...), the printer's spelling of
#: :data:`.exprjson.FUNCTIONS`, and the constants.
_NUMPY = {
    "sin",
    "cos",
    "tan",
    "exp",
    "log",
    "abs",
    "absolute",
    "sign",
    "sinh",
    "cosh",
    "tanh",
    "arcsin",
    "arccos",
    "arctan",
    "arctan2",
    "sqrt",
    "pi",
    "e",
}
assert len(FUNCTIONS) <= len(_NUMPY)


def card_key(name: str) -> str:
    """SHA-256 of the card format, the system's name, sympy's release and the source of the
    modules that build it."""
    h = hashlib.sha256(f"{CARD_FORMAT}\0{name}\0".encode() + sympy_release() + b"\0")
    here = Path(__file__).resolve().parent
    for file in _SOURCES:
        h.update(file.encode() + b"\0" + (here / file).read_bytes() + b"\0")
    return h.hexdigest()


def card_path(name: str, key: str) -> Path:
    return _cache_dir() / f"card-{name}-{key[:24]}.json"


# -- writing -------------------------------------------------------------------------------
def write_card(system: MechanicalSystem, key: str) -> bool:
    """Write the card of a freshly built ``system`` (derives its affine form if needed);
    False when it cannot be written (a model outside the allow-list, a read-only folder)."""
    import sympy as sp

    sub, i = system._to_state()
    dq = sp.Matrix([system.dq[0], system.dq[1]]).subs(sub)
    try:
        B_values = [float(b) for b in system.B]
        doc = {
            "format": CARD_FORMAT,
            "key": key,
            **{f: getattr(system, f) for f in _PLAIN},
            "params": dict(system.params),
            "equilibrium": [float(v) for v in system.equilibrium],
            "B_text": [str(b) for b in system.B],
            "B_values": B_values,
            "affine": [to_tree(e) for e in system.affine_exprs],
            "D": [to_tree(e) for e in system.D.subs(sub)],
            "h": [to_tree(e) for e in system.C.subs(sub) * dq + system.G.subs(sub)],
            "B": [to_tree(e) for e in system.B.subs(sub)],
            "outer": i,
            "affine_source": system.affine_source,
        }
    except (TypeError, ValueError):
        return False  # B not constant, or a node outside the allow-list: no card
    return write_cache_file(card_path(system.name, key), doc)


# -- reading -------------------------------------------------------------------------------
def read_card(name: str, key: str, build) -> MechanicalSystem | None:
    """The system of a valid card (see the module docstring), or None.

    ``build`` makes the full system (with sympy) if its symbolic fields are asked for.
    """
    try:
        doc = json.loads(card_path(name, key).read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    try:
        return _from_doc(doc, name, key, build)
    except (ValueError, TypeError, KeyError, AttributeError, IndexError, RecursionError):
        return None


def _from_doc(doc, name, key, build) -> MechanicalSystem | None:
    if not isinstance(doc, dict) or doc.get("format") != CARD_FORMAT or doc.get("key") != key:
        return None
    if doc.get("name") != name:
        return None
    params = {str(k): float(v) for k, v in dict(doc["params"]).items()}
    names = {*STATE_NAMES, *params}
    trees = {k: list(doc[k]) for k in ("affine", "D", "h", "B")}
    if [len(trees[k]) for k in ("affine", "D", "h", "B")] != [4, 4, 2, 2]:
        return None
    for group in trees.values():
        for t in group:
            validate(t, names)
    i = int(doc["outer"])
    B_values = tuple(float(v) for v in doc["B_values"])
    B_text = tuple(str(v) for v in doc["B_text"])
    if i not in (0, 1) or len(B_values) != 2 or len(B_text) != 2:
        return None
    p0 = np.array(list(params.values()))
    if not affine_matches(trees["affine"], trees["D"], trees["h"], trees["B"], i, params, p0):
        return None
    bvals = [evaluate(t, dict.fromkeys(names, 0.5)) for t in trees["B"]]
    if bvals != list(B_values):  # B is constant: its trees are its values
        return None
    source = doc["affine_source"]
    if not isinstance(source, str) or not _is_affine_source(source, params):
        return None
    kernel = compile_source(source, "affine")
    if not _source_matches(kernel, trees["affine"], params, p0):
        return None
    system = MechanicalSystem.__new__(MechanicalSystem)
    plain = _description(doc)
    if plain is None or not all(np.isfinite(list(params.values()))):
        return None
    equilibrium = tuple(float(v) for v in doc["equilibrium"])
    if len(equilibrium) != 2 or not all(np.isfinite(equilibrium)):
        return None
    system.__dict__.update(
        plain,
        params=params,
        equilibrium=equilibrium,
        _build=build,
        _model_key=key,
        _affine_trees=trees["affine"],
        _D_trees=trees["D"],
        _B_values=B_values,
        _B_text=B_text,
        affine_source=source,
        affine_kernel=kernel,
    )
    if system.x1 not in ("q1", "q2") or system.outer != i:
        return None
    return system


def _description(doc) -> dict | None:
    """The description fields of a card, of the types ``MechanicalSystem`` checks; None for
    anything else."""
    plain = {f: doc[f] for f in _PLAIN}
    texts = ("name", "x1", "description", "conventions", "source")
    if not all(isinstance(plain[f], str) for f in texts) or plain["x1"] not in ("q1", "q2"):
        return None
    for f in ("revolute", "coordinate_names", "coordinate_units"):
        if not (isinstance(plain[f], list) and len(plain[f]) == 2):
            return None
        plain[f] = tuple(plain[f])
    if not all(isinstance(v, bool) for v in plain["revolute"]):
        return None
    names, units = plain["coordinate_names"], plain["coordinate_units"]
    if not all(isinstance(v, str) for v in names) or names[0] == names[1]:
        return None
    if not all(u in ("rad", "m") for u in units):
        return None
    if not all(isinstance(k, str) and isinstance(v, str) for k, v in plain["units"].items()):
        return None
    plain["physical"] = {str(k): float(v) for k, v in plain["physical"].items()}
    return plain


def _is_affine_source(source: str, params) -> bool:
    """Whether ``source`` is ``def affine(x1, x2, x3, x4, p):`` made of assignments of
    arithmetic and a returned tuple, over an allow-list of syntax nodes and names (the
    shape :func:`.mechanical.python_source` prints). Parsing runs nothing."""
    try:
        module = ast.parse(source, mode="exec")
    except (SyntaxError, ValueError):
        return False
    if len(module.body) != 1 or not isinstance(module.body[0], ast.FunctionDef):
        return False
    fn = module.body[0]
    a = fn.args
    if (
        fn.name != "affine"
        or fn.decorator_list
        or fn.returns is not None
        or a.posonlyargs
        or a.kwonlyargs
        or a.vararg
        or a.kwarg
        or a.defaults
        or [arg.arg for arg in a.args] != [*STATE_NAMES, "p"]
        or any(arg.annotation is not None for arg in a.args)
        or not fn.body
    ):
        return False
    known = {*STATE_NAMES, "p"}
    for k, stmt in enumerate(fn.body):
        last = k == len(fn.body) - 1
        if last:
            if not (isinstance(stmt, ast.Return) and isinstance(stmt.value, ast.Tuple)):
                return False
            if len(stmt.value.elts) != 4 or not all(_is_arith(e, known) for e in stmt.value.elts):
                return False
            continue
        if not (isinstance(stmt, ast.Assign) and len(stmt.targets) == 1):
            return False
        target = stmt.targets[0]
        if not isinstance(target, ast.Name) or target.id in known or target.id == "numpy":
            return False
        value = stmt.value
        is_param = (
            isinstance(value, ast.Subscript)
            and isinstance(value.value, ast.Name)
            and value.value.id == "p"
            and isinstance(value.slice, ast.Constant)
            and type(value.slice.value) is int
            and 0 <= value.slice.value < len(params)
        )
        if not (is_param or _is_arith(value, known)):
            return False
        if not (target.id.startswith("_c") or target.id in params):
            return False
        known.add(target.id)
    return True


_BINARY = (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow)
_UNARY = (ast.USub, ast.UAdd)


def _is_arith(node, known) -> bool:
    """Arithmetic on known names, numbers and ``numpy.<function>(...)`` only."""
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
        # a small numeric exponent only: no power towers that take forever to evaluate
        return _is_arith(node.left, known) and _is_exponent(node.right)
    if isinstance(node, ast.BinOp):
        return (
            isinstance(node.op, _BINARY)
            and _is_arith(node.left, known)
            and _is_arith(node.right, known)
        )
    if isinstance(node, ast.UnaryOp):
        return isinstance(node.op, _UNARY) and _is_arith(node.operand, known)
    if isinstance(node, ast.Constant):
        return type(node.value) in (int, float)
    if isinstance(node, ast.Name):
        return isinstance(node.ctx, ast.Load) and node.id in known and node.id != "p"
    if isinstance(node, ast.Attribute):
        return _is_numpy(node) and node.attr in ("pi", "e")
    if isinstance(node, ast.Call):
        return (
            isinstance(node.func, ast.Attribute)
            and _is_numpy(node.func)
            and node.func.attr not in ("pi", "e")
            and not node.keywords
            and bool(node.args)
            and all(_is_arith(a, known) for a in node.args)
        )
    return False


def _is_exponent(node) -> bool:
    """A number of magnitude at most 64, possibly signed, or a quotient of two."""
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, _UNARY):
        return _is_exponent(node.operand)
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
        return _is_exponent(node.left) and _is_exponent(node.right)
    return (
        isinstance(node, ast.Constant)
        and type(node.value) in (int, float)
        and abs(node.value) <= 64
    )


def _is_numpy(node: ast.Attribute) -> bool:
    return (
        isinstance(node.value, ast.Name)
        and node.value.id == "numpy"
        and isinstance(node.ctx, ast.Load)
        and node.attr in _NUMPY
    )


def _source_matches(kernel, trees, params, p0, n: int = 4, rtol: float = 1e-9) -> bool:
    """The compiled source agrees with the affine trees at seeded random points."""
    rng = np.random.default_rng(1)
    for _ in range(n):
        x = rng.uniform(-1.0, 1.0, 4)
        p = np.where(p0 != 0, p0 * rng.uniform(0.8, 1.2, p0.shape), rng.uniform(0.5, 1.5))
        values = dict(zip(STATE_NAMES, x, strict=True)) | dict(zip(params, p, strict=True))
        try:
            want = np.array([evaluate(t, values) for t in trees])
            with np.errstate(all="raise"):
                got = np.array([float(v) for v in kernel(*x, p)])
        except (ValueError, ZeroDivisionError, OverflowError, FloatingPointError, TypeError):
            return False
        if got.shape != (4,) or not np.allclose(got, want, rtol=rtol, atol=rtol):
            return False
    return True

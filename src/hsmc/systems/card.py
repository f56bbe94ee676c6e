"""The model card of a built-in system: all that ``systems.get(name)`` returns, shipped
inside the package so that no process derives a built-in system with sympy.

A card (``hsmc/systems/cards/NAME.json``) holds the system's description (parameters, units,
coordinates, conventions), its affine form (2) as JSON expression trees (:mod:`.exprjson`),
the trees of ``D``, ``C q' + G`` and ``B`` it was solved from, and the Python source of
``affine`` that sympy printed from it. The cards are written by::

    python -m hsmc.systems.card --write    # derive every built-in system with sympy
    python -m hsmc.systems.card --check    # CI: the shipped cards are the current ones

``--check`` derives each system again and compares it with its card (description exactly,
the trees and the source numerically at random states: another sympy may print another but
equal source); it exits 1 naming the stale cards. A card is keyed by the SHA-256 of its
format, the system's name and the source of the modules that define the models
(``builtin.py``, ``lagrangian.py``), and pinned: :mod:`.card_pins` records each file's
SHA-256 when ``--write`` made it. A card is used only when

- its bytes have the pinned SHA-256 and its key is the current sources' one;
- every tree parses over the allow-list of :mod:`.exprjson`;
- the affine trees equal ``D^-1 (-C q' - G)`` and ``D^-1 B`` solved from the card's own
  matrices, at random states and parameter values drawn afresh in each process;
- the source parses to a function of the one shape hsmc prints (assignments of arithmetic on
  ``x1..x4``, ``p[i]`` and NumPy's elementary functions, and a tuple returned: checked node
  by node on the syntax tree before it is compiled) and agrees with the affine trees at
  fresh random states.

Otherwise (a source tree whose models changed since ``--write``, an edited file) one line on
stderr says why and the system is built with sympy, its affine form from the model cache of
:mod:`.mechanical` (keyed by the definition's SHA-256 and checked against it). Nothing in a
card runs beyond that arithmetic.
"""

from __future__ import annotations

import ast
import hashlib
import json
from pathlib import Path

import numpy as np

from .exprjson import FUNCTIONS, evaluate, to_tree, validate
from .mechanical import (
    AFFINE_NAMES,
    MAX_CACHE_FILE,
    STATE_NAMES,
    MechanicalSystem,
    affine_matches,
    check_points,
    compile_source,
)

#: Format tag of the card files.
CARD_FORMAT = "hsmc-card-v2"

#: The modules whose source defines the built-in models (a change there makes the shipped
#: cards stale until ``--write``).
_SOURCES = ("builtin.py", "lagrangian.py")

#: Where the shipped cards are (package data).
CARDS_DIR = Path(__file__).resolve().parent / "cards"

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
    """SHA-256 of the card format, the system's name and the source of the modules that
    define the built-in models."""
    h = hashlib.sha256(f"{CARD_FORMAT}\0{name}\0".encode())
    here = Path(__file__).resolve().parent
    for file in _SOURCES:
        h.update(file.encode() + b"\0" + (here / file).read_bytes() + b"\0")
    return h.hexdigest()


def card_file(name: str) -> Path:
    """The shipped card of the built-in system ``name``."""
    return CARDS_DIR / f"{name}.json"


# -- writing (sympy) -----------------------------------------------------------------------
def card_doc(system: MechanicalSystem, key: str) -> dict:
    """The card of a freshly built ``system`` (derives its affine form if needed).

    Raises
    ------
    ValueError
        For a model a card cannot hold (``B`` not constant, a node outside the allow-list).
    """
    import sympy as sp

    sub, i = system._to_state()
    dq = sp.Matrix([system.dq[0], system.dq[1]]).subs(sub)
    try:
        return {
            "format": CARD_FORMAT,
            "key": key,
            **{f: getattr(system, f) for f in _PLAIN},
            "params": dict(system.params),
            "equilibrium": [float(v) for v in system.equilibrium],
            "B_text": [str(b) for b in system.B],
            "B_values": [float(b) for b in system.B],
            "affine": [to_tree(e) for e in system.affine_exprs],
            "jacobian": list(system._derive_jacobian()),
            "D": [to_tree(e) for e in system.D.subs(sub)],
            "h": [to_tree(e) for e in system.C.subs(sub) * dq + system.G.subs(sub)],
            "B": [to_tree(e) for e in system.B.subs(sub)],
            "outer": i,
            "affine_source": system.affine_source,
        }
    except TypeError as e:
        raise ValueError(f"{system.name} cannot be kept as a card: {e}") from e


def card_text(doc: dict) -> str:
    """The file text of a card (keys in the order written: ``params`` in the order of the
    parameter vector ``p``)."""
    return json.dumps(doc, indent=0) + "\n"


def derive(name: str) -> MechanicalSystem:
    """The built-in system ``name`` derived with sympy now (no model cache read)."""
    from . import BUILTIN

    system = BUILTIN[name]()
    system.__dict__["affine_exprs"] = system._derive_affine()
    return system


# -- reading -------------------------------------------------------------------------------
def pinned_digest(name: str) -> str | None:
    from .card_pins import PINS

    return PINS.get(name)


def read_card(name: str, build) -> tuple[MechanicalSystem | None, str]:
    """The system of the shipped card of ``name`` when it checks out (see the module
    docstring), else None; and why not (``""`` when read).

    ``build`` makes the full system (with sympy) if its symbolic fields are asked for.
    """
    path = card_file(name)
    try:
        if path.stat().st_size > MAX_CACHE_FILE:
            return None, f"{path} is over {MAX_CACHE_FILE} bytes"
        data = path.read_bytes()
    except OSError as e:
        return None, f"no card ({e.strerror}: {path})"
    pin = pinned_digest(name)
    if pin is None:
        return None, "no SHA-256 pinned for it in hsmc.systems.card_pins"
    if hashlib.sha256(data).hexdigest() != pin:
        return None, f"{path} is not the file its pinned SHA-256 names (edited?)"
    try:
        doc = json.loads(data.decode("utf-8"))
    except (ValueError, UnicodeDecodeError):
        return None, f"{path} is not JSON"
    if not isinstance(doc, dict) or doc.get("key") != card_key(name):
        return None, (
            "it was made from another builtin.py or lagrangian.py "
            "(python -m hsmc.systems.card --write makes the current cards)"
        )
    try:
        system = _from_doc(doc, name, doc["key"], build)
    except (ValueError, TypeError, KeyError, AttributeError, IndexError, RecursionError):
        system = None
    if system is None:
        return None, f"{path} fails its check against its own D, C q' + G, B"
    return system, ""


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
    AFFINE_NAMES[kernel] = name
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
    # the Jacobian (the linearization's), checked against central differences of the affine form
    jac = doc.get("jacobian")
    if not system._jacobian_matches(jac):
        return None
    system.__dict__["jacobian_trees"] = tuple(jac)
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


def _source_matches(kernel, trees, params, p0, n: int = 6, rtol: float = 1e-9) -> bool:
    """The compiled source agrees with the affine trees at random states and parameter
    values drawn afresh (:func:`.mechanical.check_points`)."""
    points, rng = check_points(n)
    for x in points:
        p = np.where(p0 != 0, p0 * rng.uniform(0.8, 1.2, p0.shape), rng.uniform(0.5, 1.5))
        values = dict(zip(STATE_NAMES, x, strict=True)) | dict(zip(params, p, strict=True))
        try:
            want = np.array([evaluate(t, values) for t in trees])
            with np.errstate(all="raise"):
                got = np.array([float(v) for v in kernel(*x, p)])
        except (ValueError, ZeroDivisionError, OverflowError, FloatingPointError, TypeError):
            return False
        scale = 1 + np.max(np.abs(want))
        if got.shape != (4,) or not np.allclose(got, want, rtol=rtol, atol=rtol * scale):
            return False
    return True


# -- the command: write the shipped cards, or check they are current -------------------------
_PINS_HEADER = '''"""SHA-256 of each shipped model card (``hsmc/systems/cards/NAME.json``),
written by ``python -m hsmc.systems.card --write``: a card whose bytes differ is not used."""

PINS = {
'''


def _same_model(card: MechanicalSystem, fresh: MechanicalSystem, n: int = 16) -> str:
    """``""`` when ``card`` is ``fresh`` (description exactly, the affine form, ``D`` and
    ``B`` numerically at random states), else what differs."""
    if card.summary() != fresh.summary():
        diff = [k for k, v in fresh.summary().items() if card.summary().get(k) != v]
        return f"description fields {diff} differ"
    if tuple(card.input_entries) != tuple(float(b) for b in fresh.B):
        return "B differs"
    points, _ = check_points(n)
    got = np.array(card.affine(points))
    want = np.array(fresh.affine(points))
    if not np.allclose(got, want, rtol=1e-10, atol=1e-10 * (1 + np.abs(want).max())):
        return "the affine form differs"
    from .checks import inertia_on_grid

    if not np.allclose(inertia_on_grid(card), inertia_on_grid(fresh), rtol=1e-12, atol=1e-14):
        return "D differs"
    return ""


def _load(name: str) -> tuple[MechanicalSystem | None, str]:
    from . import BUILTIN

    return read_card(name, BUILTIN[name])


def write_cards(names=None) -> list[str]:
    """Derive the built-in systems with sympy and write their cards and :mod:`.card_pins`
    (a card that is still current is kept as it is); the names of the cards written."""
    from . import BUILTIN, card_pins

    names = list(BUILTIN) if names is None else list(names)
    pins = dict(card_pins.PINS)
    CARDS_DIR.mkdir(parents=True, exist_ok=True)
    written = []
    for name in names:
        fresh = derive(name)
        old, _ = _load(name)
        if old is not None and not _same_model(old, fresh):
            continue
        text = card_text(card_doc(fresh, card_key(name)))
        card_file(name).write_text(text, encoding="utf-8")
        pins[name] = hashlib.sha256(text.encode("utf-8")).hexdigest()
        written.append(name)
    pins = {k: pins[k] for k in sorted(pins) if k in BUILTIN}
    body = "".join(f'    "{k}": "{v}",\n' for k, v in pins.items())
    (Path(__file__).resolve().parent / "card_pins.py").write_text(
        _PINS_HEADER + body + "}\n", encoding="utf-8"
    )
    return written


def check_cards(names=None) -> dict[str, str]:
    """Each built-in system's shipped card against a fresh sympy derivation: name -> what is
    wrong (empty when every card is current)."""
    from . import BUILTIN

    bad = {}
    for name in list(BUILTIN) if names is None else names:
        card, why = _load(name)
        if card is None:
            bad[name] = why
            continue
        why = _same_model(card, derive(name))
        if why:
            bad[name] = why
    return bad


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(
        prog="python -m hsmc.systems.card",
        description="Write the built-in systems' shipped model cards, or check them.",
    )
    what = ap.add_mutually_exclusive_group(required=True)
    what.add_argument("--write", action="store_true", help="derive with sympy and write")
    what.add_argument("--check", action="store_true", help="exit 1 when a card is stale")
    ap.add_argument("names", nargs="*", help="systems (default: every built-in one)")
    args = ap.parse_args(argv)
    from . import BUILTIN

    unknown = [n for n in args.names if n not in BUILTIN]
    if unknown:
        ap.error(f"unknown systems {unknown}; accepted: {list(BUILTIN)}")
    names = args.names or None
    if args.write:
        written = write_cards(names)
        print(f"wrote {len(written)} cards: {', '.join(written) or 'none (all current)'}")
        return 0
    bad = check_cards(names)
    for name, why in bad.items():
        print(f"stale card {name}: {why}")
    if bad:
        print("run: python -m hsmc.systems.card --write")
        return 1
    print(f"the {len(names or BUILTIN)} shipped model cards are current")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

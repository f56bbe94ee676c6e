"""Sympy expressions as JSON trees, read back by a parser over an allow-list: nothing read
from disk is ever evaluated as code (the model cache of :mod:`.mechanical`).

A tree is a JSON list ``[kind, *arguments]``:

=================  ==============================================  ======================
kind               arguments                                       sympy
=================  ==============================================  ======================
``"sym"``          name (one of the names the reader allows)       ``Symbol(name, real)``
``"int"``          decimal string                                  ``Integer``
``"rat"``          numerator, denominator (decimal strings)        ``Rational``
``"float"``        ``repr`` of a Python float                      ``Float``
``"pi"``, ``"E"``  none                                            ``pi``, ``E``
``"add"``          trees                                           ``Add``
``"mul"``          trees                                           ``Mul``
``"pow"``          base, exponent                                  ``Pow``
a function name    trees (``FUNCTIONS``)                           ``sin`` ...
=================  ==============================================  ======================

Anything else, a symbol outside the allowed names, or a tree deeper than ``MAX_DEPTH`` is a
``ValueError``: the caller derives the expressions again.
"""

from __future__ import annotations

import math

#: Functions a tree may call (sympy names).
FUNCTIONS = (
    "sin",
    "cos",
    "tan",
    "exp",
    "log",
    "Abs",
    "sign",
    "sinh",
    "cosh",
    "tanh",
    "asin",
    "acos",
    "atan",
    "atan2",
)
#: Deepest nesting accepted (a guard against a crafted file exhausting the stack).
MAX_DEPTH = 200


def to_tree(expr):
    """A sympy expression as a JSON-ready tree; ValueError for a node outside the
    allow-list (the expression is then not cached)."""
    import sympy as sp

    if expr.is_Symbol:
        return ["sym", expr.name]
    if expr.is_Integer:
        return ["int", str(int(expr))]
    if expr.is_Rational:
        return ["rat", str(int(expr.p)), str(int(expr.q))]
    if expr.is_Float:
        return ["float", repr(float(expr))]
    if expr is sp.pi:
        return ["pi"]
    if expr is sp.E:
        return ["E"]
    if expr.is_Add:
        return ["add", *(to_tree(a) for a in expr.args)]
    if expr.is_Mul:
        return ["mul", *(to_tree(a) for a in expr.args)]
    if expr.is_Pow:
        return ["pow", to_tree(expr.base), to_tree(expr.exp)]
    name = type(expr).__name__
    if expr.is_Function and name in FUNCTIONS:
        return [name, *(to_tree(a) for a in expr.args)]
    raise ValueError(f"cannot store a {name} node")


def from_tree(tree, symbols: dict, depth: int = 0):
    """The sympy expression of ``tree``; ``symbols`` maps each allowed name to its Symbol.

    Raises
    ------
    ValueError
        For anything that is not a well-formed tree of allowed nodes.
    """
    import sympy as sp

    if depth > MAX_DEPTH:
        raise ValueError("expression tree too deep")
    if not (isinstance(tree, list) and tree and isinstance(tree[0], str)):
        raise ValueError(f"not an expression node: {str(tree)[:60]!r}")
    kind, args = tree[0], tree[1:]

    def strings(n):
        if len(args) != n or not all(isinstance(a, str) for a in args):
            raise ValueError(f"node {kind!r} needs {n} strings")
        return args

    if kind == "sym":
        (name,) = strings(1)
        if name not in symbols:
            raise ValueError(f"symbol {name!r} is not one of {sorted(symbols)}")
        return symbols[name]
    if kind == "int":
        (text,) = strings(1)
        return sp.Integer(_integer(text))
    if kind == "rat":
        p, q = strings(2)
        return sp.Rational(_integer(p), _integer(q))
    if kind == "float":
        (text,) = strings(1)
        value = float(text)
        if not math.isfinite(value):
            raise ValueError(f"float {text!r} is not finite")
        return sp.Float(value)
    if kind in ("pi", "E"):
        strings(0)
        return sp.pi if kind == "pi" else sp.E
    children = [from_tree(a, symbols, depth + 1) for a in args]
    if kind == "add" and children:
        return sp.Add(*children)
    if kind == "mul" and children:
        return sp.Mul(*children)
    if kind == "pow" and len(children) == 2:
        return sp.Pow(*children)
    if kind in FUNCTIONS and children:
        return getattr(sp, kind)(*children)
    raise ValueError(f"node {kind!r} with {len(children)} arguments is not allowed")


def validate(tree, names, depth: int = 0) -> None:
    """Check that ``tree`` is a well-formed tree of allowed nodes whose symbols are among
    ``names``, without building anything (no sympy): what a cache reader calls before it
    evaluates a tree.

    Raises
    ------
    ValueError
        As :func:`from_tree` does.
    """
    if depth > MAX_DEPTH:
        raise ValueError("expression tree too deep")
    if not (isinstance(tree, list) and tree and isinstance(tree[0], str)):
        raise ValueError(f"not an expression node: {str(tree)[:60]!r}")
    kind, args = tree[0], tree[1:]
    if kind in ("sym", "int", "rat", "float", "pi", "E"):
        n = {"sym": 1, "int": 1, "rat": 2, "float": 1}.get(kind, 0)
        if len(args) != n or not all(isinstance(a, str) for a in args):
            raise ValueError(f"node {kind!r} needs {n} strings")
        if kind == "sym" and args[0] not in names:
            raise ValueError(f"symbol {args[0]!r} is not one of {sorted(names)}")
        if kind in ("int", "rat"):
            for a in args:
                _integer(a)
            if kind == "rat" and _integer(args[1]) == 0:
                raise ValueError("rational with a zero denominator")
        if kind == "float" and not math.isfinite(float(args[0])):
            raise ValueError(f"float {args[0]!r} is not finite")
        return
    ok = (kind in ("add", "mul") or kind in FUNCTIONS) and args
    if not (ok or (kind == "pow" and len(args) == 2)):
        raise ValueError(f"node {kind!r} with {len(args)} arguments is not allowed")
    for a in args:
        validate(a, names, depth + 1)


def free_names(tree) -> set:
    """The symbol names a (well-formed) tree uses."""
    if tree[0] == "sym":
        return {tree[1]}
    if tree[0] in ("int", "rat", "float", "pi", "E"):
        return set()
    return set().union(*(free_names(a) for a in tree[1:]))


def evaluate_exact(tree, values: dict, depth: int = 0):
    """The exact value of a rational tree (numbers, symbols, sums, products, integer
    powers) with :class:`fractions.Fraction` ``values`` for its symbols: the rational
    functions of the design cache evaluated without sympy and without round-off.

    Raises
    ------
    ValueError
        For a float, a constant such as ``pi``, a function or a non-integer power.
    ZeroDivisionError
        Where a denominator vanishes.
    """
    from fractions import Fraction

    if depth > MAX_DEPTH:
        raise ValueError("expression tree too deep")
    kind, args = tree[0], tree[1:]
    if kind == "sym":
        return values[args[0]]
    if kind == "int":
        return Fraction(_integer(args[0]))
    if kind == "rat":
        return Fraction(_integer(args[0]), _integer(args[1]))
    if kind == "add":
        return sum((evaluate_exact(a, values, depth + 1) for a in args), Fraction(0))
    if kind == "mul":
        return math.prod((evaluate_exact(a, values, depth + 1) for a in args), start=Fraction(1))
    if kind == "pow" and args[1][0] == "int" and abs(_integer(args[1][1])) <= 64:
        return evaluate_exact(args[0], values, depth + 1) ** _integer(args[1][1])
    raise ValueError(f"node {kind!r} is not a rational operation")


def _integer(text: str) -> int:
    """A decimal integer string (digits and an optional sign, at most 4000 digits)."""
    body = text[1:] if text[:1] == "-" else text
    if not (body.isdigit() and body.isascii() and len(body) <= 4000):
        raise ValueError(f"{text[:40]!r} is not a decimal integer")
    return int(text)


def evaluate(tree, values: dict, depth: int = 0) -> float:
    """The value of a (well-formed) tree with ``values`` for its symbols, in floats with
    :mod:`math`: an interpreter of the allow-list, so checking a cached tree runs no code."""
    if depth > MAX_DEPTH:
        raise ValueError("expression tree too deep")
    kind, args = tree[0], tree[1:]
    if kind == "sym":
        return float(values[args[0]])
    if kind == "int":
        return float(_integer(args[0]))
    if kind == "rat":
        return _integer(args[0]) / _integer(args[1])
    if kind == "float":
        return float(args[0])
    if kind == "pi":
        return math.pi
    if kind == "E":
        return math.e
    xs = [evaluate(a, values, depth + 1) for a in args]
    if kind == "add":
        return math.fsum(xs)
    if kind == "mul":
        return math.prod(xs)
    if kind == "pow":
        out = xs[0] ** xs[1]
        if isinstance(out, complex):
            raise ValueError("complex power")
        return out
    if kind in _MATH:
        return _MATH[kind](*xs)
    raise ValueError(f"node {kind!r} is not allowed")


_MATH = {
    "sin": math.sin,
    "cos": math.cos,
    "tan": math.tan,
    "exp": math.exp,
    "log": math.log,
    "Abs": abs,
    "sign": lambda v: math.copysign(1.0, v) if v else 0.0,
    "sinh": math.sinh,
    "cosh": math.cosh,
    "tanh": math.tanh,
    "asin": math.asin,
    "acos": math.acos,
    "atan": math.atan,
    "atan2": math.atan2,
}

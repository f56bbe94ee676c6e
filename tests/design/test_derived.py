"""The design cache (hsmc.design.derived): the cached path gives the numbers sympy derives
(here by sympy in the test, independently), a tampered file is detected and derived again,
and a warm ``hsmc design`` loads neither sympy nor scipy.optimize nor python-control."""

import json
import math
import os
import subprocess
import sys
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp

from hsmc import design, systems
from hsmc.design import derived as D
from hsmc.design.placement import place_exact
from hsmc.design.singular import DEN, G1, _depends_on, _roots_1d
from hsmc.systems.mechanical import state_symbols

NAMES = ["pendubot", "furuta", "acrobot", "cart-pole", "tora"]
DESIGNS = [(0.619, 7.5676, 5.6899), (2.5, 1.5, 8.0), (0.3, 12.0, 0.7)]


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    """An empty cache folder, no derived results in memory, none shipped (the cache's
    path; tests/design/test_shipped_design.py tests the shipped one)."""
    monkeypatch.setenv("HSMC_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(D, "_MEMORY", {})
    monkeypatch.setattr(D, "CARDS_DIR", tmp_path / "none-shipped")
    return tmp_path / "cache"


def _sympy_entries(system, alpha, c1, c2):
    """a1..a3 of (10) by sympy from the affine form, written out here (docs/method.md
    section 2): F = w + r zeta* on S = 0, e = 0, differentiated at the origin."""
    x1, x2, x3, x4 = state_symbols()
    x5 = sp.Symbol("x5")
    values = {
        s: sp.Rational(repr(float(v))) for s, v in zip(system.param_symbols, system.p, strict=True)
    }
    a, k1, k2 = (sp.Rational(repr(float(v))) for v in (alpha, c1, c2))
    f1, f2, g1, g2 = (e.subs(values) for e in system.affine_exprs)
    x6 = -a * k1 * x3 - a * x4 - k2 * x5
    r, w = g2 / g1, f2 - g2 / g1 * f1
    zeta = (-a * k1 * x4 - a * w - k2 * x6) / (a * r + 1)
    F = (w + r * zeta).subs({x1: x5, x2: x6}, simultaneous=True)
    at0 = {x3: 0, x4: 0, x5: 0}
    return [sp.nsimplify(sp.simplify(sp.diff(F, v).subs(at0))) for v in (x3, x4, x5)]


@pytest.mark.parametrize("name", NAMES)
def test_entries_are_the_sympy_derivation_exactly(fresh_cache, name):
    system = systems.get(name)
    for k, design_ in enumerate(DESIGNS):
        if k == 1:  # the second design from the file the first one wrote
            D._MEMORY.clear()
        got = design.entries(system, *design_)
        assert all(isinstance(v, Fraction) for v in got)
        want = _sympy_entries(system, *design_)
        assert [sp.Rational(v.numerator, v.denominator) for v in got[:3]] == want
        al, k1, k2 = (Fraction(repr(v)) for v in design_)
        assert got[3:] == (-al * k1, -al, -k2)
    assert len(list(fresh_cache.glob("design-*.json"))) == 1


POLES = [(-7, -8, -9), (-6, -5 + 2j, -5 - 2j), (-3.3, -4.4, -12.1), (-7, -7, -8), (-2, -30, -31)]


@pytest.mark.parametrize("name", NAMES)
def test_placement_is_the_exact_one(name):
    system = systems.get(name)
    for poles in POLES:
        try:
            want = place_exact(system, poles)
        except ValueError as e:
            with pytest.raises(ValueError, match=str(e)[:30]):
                design.place(system, poles)
            continue
        got = design.place(system, poles)
        assert len(got) == len(want)
        for g, w in zip(got, want, strict=True):
            assert g.positive == w.positive
            np.testing.assert_allclose([g.alpha, g.c1, g.c2], [w.alpha, w.c1, w.c2], rtol=1e-12)
            np.testing.assert_allclose(g.eigenvalues, w.eigenvalues, rtol=1e-9, atol=1e-6)
            # and independently: numpy's eigenvalues of A_nominal at the design
            eig = np.sort_complex(np.linalg.eigvals(design.reduced_jacobian(system, *_d(g))))
            np.testing.assert_allclose(eig, np.sort_complex(np.array(poles, complex)), atol=1e-5)


def _d(p):
    return p.alpha, p.c1, p.c2


def test_eigenvalues_of_repeated_and_near_repeated_roots():
    # (l + 7)^2 (l + 8): exact double root; a nudge splits it into a close conjugate pair
    def a_of(b, c, d):  # a3 = 1, a5 = a6 = 0: p2 = -a2, p1 = -a1, p0 = -a4
        return (-c, -b, Fraction(1), -d, Fraction(0), Fraction(0))

    eig = design.eigenvalues(a_of(Fraction(22), Fraction(161), Fraction(392)))
    assert eig.tolist() == [-8, -7, -7]
    assert design.eigenvalues(a_of(Fraction(21), Fraction(147), Fraction(343))).tolist() == [-7] * 3
    l = sp.Symbol("l")
    p = (l + 7) ** 2 * (l + 8) + sp.Rational(1, 10**12)
    b, c, d = (Fraction(int(v.p), int(v.q)) for v in sp.Poly(p, l).all_coeffs()[1:])
    a = a_of(b, c, d)
    want = sorted((complex(r) for r in sp.Poly(p, l).nroots(n=30)), key=lambda z: (z.real, z.imag))
    np.testing.assert_allclose(design.eigenvalues(a), want, rtol=1e-14)


@pytest.mark.parametrize("name", NAMES)
def test_linearization_is_the_sympy_jacobian(name):
    system = systems.get(name)
    X = state_symbols()
    f1, f2, g1, g2 = system.affine_exprs
    rng = np.random.default_rng(1)
    for _ in range(2):
        x, u = rng.uniform(-0.5, 0.5, 4), float(rng.uniform(-1, 1))
        rhs = sp.Matrix([X[1], f1 + g1 * u, X[3], f2 + g2 * u])
        at = dict(zip(X, x, strict=True)) | dict(zip(system.param_symbols, system.p, strict=True))
        want_A = np.array(rhs.jacobian(X).subs(at).evalf(), dtype=float)
        A, B = design.linearization(system, x=x, u=u)
        np.testing.assert_allclose(A, want_A, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(B[[1, 3], 0], [float(g1.subs(at)), float(g2.subs(at))])


def _sympy_depends_on(system, alpha, which, whole=False):
    f1, f2, g1, g2 = system.affine_exprs
    expr = g1 if which == G1 else sp.Rational(repr(alpha)) * g2 + g1
    num, _ = sp.fraction(sp.together(expr))
    return [str(s) for s in state_symbols() if s in (expr if whole else num).free_symbols]


@pytest.mark.parametrize("name", systems.names())
def test_singular_set_dependence_is_the_sympy_one(name):
    system = systems.get(name)
    for alpha in (0.619, 3.741, 0.0, 1.5):
        for which in (DEN, G1):
            for whole in (False, True):
                assert _depends_on(system, alpha, which, whole) == _sympy_depends_on(
                    system, alpha, which, whole
                ), (alpha, which, whole)


def test_roots_along_a_coordinate_are_brents():
    from scipy.optimize import brentq

    from hsmc.design.singular import _fields

    for name, alpha, k, var in (("pendubot", 0.619, 0, "x3"), ("furuta", 3.741, 0, "x1")):
        system = systems.get(name)
        roots = _roots_1d(system, alpha, k, var)
        assert roots

        def f(s, system=system, alpha=alpha, k=k, var=var):
            x1, x3 = (s, 0.0) if var == "x1" else (0.0, s)
            return float(_fields(system, alpha, x1, x3)[k])

        for r in roots:
            want = brentq(f, r - 1e-3, r + 1e-3, xtol=1e-15)
            assert abs(r - want) <= 1e-13


def _coupled(bend):
    """A two-link model whose g1 = -b/det vanishes on the curve b(q) = 0 of both
    coordinates: D = [[2, b], [b, 2]], b = cos(q1 + 2 q2 + bend sin q1) / 2, B = (0, 1)."""
    from hsmc.systems import MechanicalSystem

    q1, q2, dq1, dq2, k = sp.symbols("q1 q2 dq1 dq2 k", real=True)
    b = sp.cos(q1 + 2 * q2 + bend * sp.sin(q1)) / 2
    return MechanicalSystem(
        f"coupled-{bend}", (q1, q2), (dq1, dq2), [[2, b], [b, 2]], [[0, 0], [0, 0]],
        [k * q1, k * q2], [0, 1], {"k": 1.0},
    )  # fmt: skip


def test_foot_point_on_a_straight_set_is_the_projection():
    system = _coupled(0)
    for x0 in ([0.3, 0.0, 0.4, 0.0], [-0.5, 0.2, 0.9, 0.0], [1.2, 0.0, -0.7, 0.1]):
        near = design.nearest_singular(system, 0.8, x0)[1]  # g1 = 0: x1 + 2 x3 = pi/2 + k pi
        c = x0[0] + 2 * x0[2] - math.pi / 2
        want = min(abs(c - j * math.pi) for j in range(-3, 4)) / math.sqrt(5)
        assert near.distance == pytest.approx(want, abs=1e-12)


def test_foot_point_on_a_curve_is_the_constrained_minimum():
    """The nearest point of a curved set against scipy's constrained minimization of the
    distance, started elsewhere on the curve."""
    from scipy.optimize import minimize

    from hsmc.design.singular import _fields

    system = _coupled(0.6)
    for x0 in ([0.3, 0.0, 0.4, 0.0], [-0.5, 0.1, 0.9, 0.0], [1.2, 0.0, -0.7, 0.0]):
        near = design.nearest_singular(system, 0.8, x0)[1]
        p = np.array([x0[0], x0[2]])

        def field(q, x0=x0):
            return float(_fields(system, 0.8, q[0], q[1], x0[1], x0[3])[1])

        res = minimize(
            lambda q, p=p: np.sum((q - p) ** 2),
            np.array(near.point) + [0.05, -0.05],
            constraints=[{"type": "eq", "fun": field}],
            method="SLSQP",
            options={"ftol": 1e-15, "maxiter": 200},
        )
        assert abs(field(near.point)) < 1e-9
        assert near.distance == pytest.approx(math.dist(res.x, p), abs=1e-7)


# -- tampering --------------------------------------------------------------------------
def _bump(tree):
    """The tree with its first number changed (a different value)."""
    if tree[0] in ("int", "float"):
        return ["rat", str(int(float(tree[1])) * 3 + 7), "5"]
    if tree[0] == "rat":
        return ["rat", str(int(tree[1]) * 3 + 7), tree[2]]
    for i, a in enumerate(tree[1:], 1):
        if isinstance(a, list) and (new := _bump(a)) is not None:
            return [*tree[:i], new, *tree[i + 1 :]]
    return None


@pytest.mark.parametrize(
    "part", ["entries", "jacobian", "singular", "basis", "truncated", "payload"]
)
def test_tampered_design_cache_is_detected_and_derived_again(fresh_cache, tmp_path, part):
    system = systems.get("pendubot")
    system.__dict__.pop("jacobian_trees", None)  # derived into this fresh cache
    want_a = design.entries(system, 0.619, 7.5676, 5.6899)
    want_place = design.place(system, [-7, -8, -9])
    want_lin = design.linearization(system)
    # the Jacobian lives in the system's own cache file (hsmc.systems), the rest in the design's
    pattern = "jacobian-*.json" if part in ("jacobian", "truncated") else "design-*.json"
    (path,) = fresh_cache.glob(pattern)
    doc = json.loads(path.read_text())
    sentinel = tmp_path / "pwned"
    if part == "entries":
        doc["entries"][0] = _bump(doc["entries"][0])
    elif part == "jacobian":
        doc["trees"][4] = _bump(doc["trees"][4]) or ["int", "3"]
    elif part == "singular":
        doc["singular"]["den"]["monomials"][0][1] = "12345"
    elif part == "basis":
        term = doc["basis"]["polys"][-1][0]
        term[1] = _bump(term[1])
    elif part == "truncated":  # 15 of the Jacobian's 16 entries
        doc["trees"] = doc["trees"][:15]
    else:
        doc["entries"][0] = ["__import__", f"os.system('touch {sentinel}')"]
    path.write_text(json.dumps(doc))
    tampered = path.read_text()
    D._MEMORY.clear()
    system.__dict__.pop("jacobian_trees", None)  # read the file again
    assert design.entries(system, 0.619, 7.5676, 5.6899) == want_a
    np.testing.assert_array_equal(design.linearization(system)[0], want_lin[0])
    got = design.place(system, [-7, -8, -9])
    assert [_d(p) for p in got] == [_d(p) for p in want_place]
    assert not sentinel.exists()
    assert path.read_text() != tampered  # derived again and rewritten


def test_a_warm_design_command_loads_no_sympy_scipy_optimize_or_control(tmp_path):
    """Run ``hsmc design pendubot --poles -7 -8 -9`` twice in fresh processes on one cache
    folder; each reports (at exit) which heavy modules it imported: none, the first run
    too (the shipped results); a ``--param`` change derives (with sympy) once."""

    def wrapper(*extra):
        return (
            "import atexit, sys\n"
            "heavy = ('sympy', 'scipy.optimize', 'control', 'mpmath')\n"
            "atexit.register(lambda: print('LOADED', [m for m in heavy if m in sys.modules],"
            " file=sys.stderr))\n"
            f"sys.argv = ['hsmc', 'design', 'pendubot', '--poles', '-7', '-8', '-9', *{extra}]\n"
            "from hsmc.cli import main\n"
            "main()\n"
        )

    env = {**os.environ, "HSMC_CACHE_DIR": str(tmp_path / "cache")}

    def run(*extra):
        return subprocess.run([sys.executable, "-c", wrapper(*extra)], capture_output=True,
                              text=True, env=env, timeout=300)  # fmt: skip

    runs = [run() for _ in range(2)]
    for r in runs:
        assert r.returncode == 0, r.stderr
    assert runs[0].stdout == runs[1].stdout
    assert "alpha = 0.619039" in runs[1].stdout
    for r in runs:
        loaded = [line for line in r.stderr.splitlines() if line.startswith("LOADED")]
        assert loaded == ["LOADED []"], r.stderr
    other = [run("--param", "theta1=0.035") for _ in range(2)]
    assert "'sympy'" in other[0].stderr  # derived (the check can see imports) ...
    assert "LOADED []" in other[1].stderr  # ... and cached

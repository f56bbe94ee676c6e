"""(26) against eigenvalues, (45) and max mu2 against perturbed matrices, the quadrotor."""

import numpy as np
import pytest

from hsmc.design import check, reduced_jacobian


def hurwitz_under(A, mu):
    """A_nominal with a1 -> a1 + delta Hurwitz for delta = -mu and +mu (the worst cases)."""
    ok = True
    for delta in (-mu, mu):
        B = A.copy()
        B[1, 0] += delta
        ok &= bool(np.all(np.linalg.eigvals(B).real < 0))
    return ok


def test_routh_hurwitz_agrees_with_eigenvalues_on_random_designs(pendubot, furuta):
    rng = np.random.default_rng(12)
    seen = {True: 0, False: 0}
    for system in (pendubot, furuta):
        for _ in range(40):
            alpha, c1, c2 = rng.uniform(0.05, 6.0), rng.uniform(-2.0, 12.0), rng.uniform(-2.0, 12.0)
            d = check(system, alpha, c1, c2)
            eig = np.linalg.eigvals(reduced_jacobian(system, alpha, c1, c2))
            assert d.hurwitz == bool(np.all(eig.real < 0))
            assert d.hurwitz == all(c.passed for c in d.routh_hurwitz)
            np.testing.assert_allclose(
                np.sort_complex(d.eigenvalues), np.sort_complex(eig), rtol=1e-9, atol=1e-9
            )
            seen[d.hurwitz] += 1
    assert seen[True] > 5 and seen[False] > 5  # both outcomes exercised


def test_paper_pendubot_design_passes_26_with_values(pendubot):
    d = check(pendubot, 0.619, 7.5676, 5.6899)
    assert d.hurwitz and [c.passed for c in d.routh_hurwitz] == [True] * 4
    a1, a2, a3, a4, a5, a6 = d.a
    values = [
        a2 + a6,
        a2 * a6 - a3 * a5 - a1,
        a1 * a6 - a3 * a4,
        (a2 + a6) * (-a2 * a6 + a3 * a5 + a1) - a1 * a6 + a3 * a4,
    ]
    np.testing.assert_allclose([c.value for c in d.routh_hurwitz], values, rtol=1e-12)
    # (37): the coefficients are the elementary symmetric functions of the eigenvalues
    e = d.eigenvalues.real
    np.testing.assert_allclose(
        values[:3], [e.sum(), e[0] * e[1] + e[0] * e[2] + e[1] * e[2], -e.prod()], rtol=1e-9
    )


@pytest.mark.parametrize("design", [(0.619, 7.5676, 5.6899), (0.886, 5.12, 4.6), (0.66, 7.8, 5.9)])
def test_max_mu2_is_the_robustness_margin_of_perturbed_matrices(pendubot, design):
    d = check(pendubot, *design)
    A = reduced_jacobian(pendubot, *design)
    m = d.max_mu2
    assert m is not None and m > 0
    assert hurwitz_under(A, 0.999 * m) and not hurwitz_under(A, 1.001 * m)
    # bisection on the eigenvalues, independent of (45)
    lo, hi = 0.0, 10 * m
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if hurwitz_under(A, mid) else (lo, mid)
    assert lo == pytest.approx(m, rel=1e-9)
    assert all(c.passed for c in check(pendubot, *design, mu2=0.99 * m).robust)
    assert not all(c.passed for c in check(pendubot, *design, mu2=1.01 * m).robust)


def test_quadrotor_paper_design_is_not_hurwitz(quadrotor):
    d = check(quadrotor, 1.0, 5.0, 5.0)
    np.testing.assert_allclose(np.sort(d.eigenvalues.real), [-5, 0, 0], atol=1e-12)
    assert not d.hurwitz and d.max_mu2 is None
    assert [c.passed for c in d.routh_hurwitz] == [True, False, False, False]
    assert [c.value for c in d.routh_hurwitz][1:] == [0.0, 0.0, 0.0]
    assert any("not Hurwitz" in f for f in d.failures)
    js = d.to_dict()
    assert js["eigenvalues"][0] == [-5.0, 0.0] and js["hurwitz"] is False


def test_bad_mu2_is_rejected(pendubot):
    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="mu2"):
            check(pendubot, 0.619, 7.5676, 5.6899, mu2=bad)

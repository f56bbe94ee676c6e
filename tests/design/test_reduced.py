"""The exact Jacobian of the reduced dynamics (10) against the simulation code itself."""

from fractions import Fraction

import numpy as np
import pytest
from design_helpers import closed_loop_field, fd_jacobian, pfl

from hsmc import control, systems
from hsmc.design import characteristic_coefficients, entries, reduced_jacobian

PAPER = {
    "pendubot": (0.619, 7.5676, 5.6899),
    "furuta": (3.741, 2.6387, 6.7434),
    "quadrotor-stand": (1.0, 5.0, 5.0),
}
OTHER = [(0.9, 3.0, 2.0), (2.5, 1.5, 8.0), (0.3, 12.0, 0.7)]


def reduced_fd(system, alpha, c1, c2, h=1e-6):
    """Jacobian of (x3, x4, x5) -> (x3', x4', x5') of the full closed loop restricted to
    S = 0, e = 0, e' = 0: states z = (x5, x6, x3, x4, x5, x6), x6 from S = 0."""
    field = closed_loop_field(system, pfl(system, alpha=alpha, c1=c1, c2=c2))

    def reduced(y):
        x3, x4, x5 = y
        x6 = -alpha * c1 * x3 - alpha * x4 - c2 * x5
        dz = field(np.array([x5, x6, x3, x4, x5, x6]))
        return dz[[2, 3, 4]]

    return fd_jacobian(reduced, np.zeros(3), h)


@pytest.mark.parametrize("name", list(PAPER))
@pytest.mark.parametrize("which", ["paper", 0, 1, 2])
def test_symbolic_jacobian_matches_finite_differences_of_the_closed_loop(name, which):
    system = systems.get(name)
    design = PAPER[name] if which == "paper" else OTHER[which]
    A = reduced_jacobian(system, *design)
    A_fd = reduced_fd(system, *design)
    assert A[0].tolist() == [0.0, 1.0, 0.0]
    np.testing.assert_allclose(A[2], [-design[0] * design[1], -design[0], -design[2]], rtol=1e-15)
    np.testing.assert_allclose(A_fd, A, rtol=1e-6, atol=1e-6 * np.abs(A).max())


@pytest.mark.parametrize("name", ["pendubot", "furuta"])
def test_full_closed_loop_spectrum_is_reduced_plus_outer_plus_reaching(name):
    """Linearized 6-state closed loop of Theorem 1: eig(A_nominal), the roots of
    l^2 + k2 l + k1 (outer loop (5)) and -(k + eta/eps) (S' = -k S - eta sat(S/eps))."""
    system = systems.get(name)
    alpha, c1, c2 = PAPER[name]
    ctrl = control.get("pfl-smc", system, switch="sat:0.5", k=2.5, eta=0.1, k1=30.0, k2=11.0)
    J = fd_jacobian(closed_loop_field(system, ctrl), np.zeros(6), 1e-6)
    expected = np.concatenate(
        [
            np.linalg.eigvals(reduced_jacobian(system, alpha, c1, c2)),
            np.roots([1.0, 11.0, 30.0]),
            [-(2.5 + 0.1 / 0.5)],
        ]
    )
    got = np.sort_complex(np.linalg.eigvals(J))
    np.testing.assert_allclose(got, np.sort_complex(expected), rtol=1e-5, atol=1e-5)


def test_paper_pendubot_eigenvalues_to_four_decimals(pendubot):
    eig = np.sort(np.linalg.eigvals(reduced_jacobian(pendubot, 0.619, 7.5676, 5.6899)).real)
    np.testing.assert_allclose(eig, [-9.0158, -7.9998, -6.9942], atol=5e-5)


def test_entries_are_exact_rationals_and_match_formula_37(furuta):
    a = entries(furuta, 3.741, 2.6387, 6.7434)
    assert all(isinstance(v, Fraction) for v in a)
    p2, p1, p0 = characteristic_coefficients(a)
    A = reduced_jacobian(furuta, 3.741, 2.6387, 6.7434)
    np.testing.assert_allclose(np.poly(A)[1:], [float(p2), float(p1), float(p0)], rtol=1e-12)


def test_origin_on_the_singular_set_is_an_error():
    # theta2 = theta3: alpha g2/g1 + 1 = 1 - alpha (t2 + t3)/t2 vanishes at alpha = 1/2
    system = systems.get("pendubot", theta2=0.01, theta3=0.01)
    with pytest.raises(ValueError, match="singular set"):
        reduced_jacobian(system, 0.5, 5.0, 5.0)
    with pytest.raises(ValueError, match="finite"):
        reduced_jacobian(system, float("nan"), 5.0, 5.0)

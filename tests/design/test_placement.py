"""Placement against numpy.poly of the placed matrix; the outer loops against the linearized
closed loop of the simulation code."""

import numpy as np
import pytest
from design_helpers import closed_loop_field, fd_jacobian

from hsmc import control, systems
from hsmc.design import outer_pfl_gains, outer_smc_gains, place, reduced_jacobian

POLE_SETS = [
    [-7, -8, -9],
    [-1, -2, -3],
    [-4 + 2j, -4 - 2j, -10],
    [-20, -30, -40],
    [-2.5, -6 + 1j, -6 - 1j],
]


@pytest.mark.parametrize("name", ["pendubot", "furuta"])
@pytest.mark.parametrize("poles", POLE_SETS, ids=str)
def test_placed_matrix_has_the_requested_characteristic_polynomial(name, poles):
    system = systems.get(name)
    solutions = place(system, poles)
    assert solutions
    for s in solutions:
        A = reduced_jacobian(system, s.alpha, s.c1, s.c2)
        np.testing.assert_allclose(np.poly(A), np.real(np.poly(poles)), rtol=1e-9, atol=1e-9)
        assert s.positive == (s.alpha > 0 and s.c1 > 0 and s.c2 > 0)


def test_paper_designs_are_the_placements_at_7_8_9(pendubot, furuta):
    (p,) = place(pendubot, [-7, -8, -9])
    assert p.positive
    assert (round(p.alpha, 4), round(p.c1, 4), round(p.c2, 4)) == (0.6190, 7.5676, 5.6899)
    (f,) = place(furuta, [-7, -8, -9])
    assert (round(f.alpha, 4), round(f.c1, 4), round(f.c2, 4)) == (3.7410, 2.6387, 6.7434)


def test_unstable_poles_place_only_with_non_positive_parameters(pendubot):
    solutions = place(pendubot, [1, 2, 3])
    assert solutions and not any(s.positive for s in solutions)
    np.testing.assert_allclose(np.sort(solutions[0].eigenvalues.real), [1, 2, 3], atol=1e-8)


@pytest.mark.parametrize("r", [0.0, 40.0])
def test_quadrotor_stand_cannot_be_placed_and_says_why(r):
    with pytest.raises(ValueError, match="eigenvalue 0 for every design"):
        place(systems.get("quadrotor-stand", r=r), [-7, -8, -9])


@pytest.mark.parametrize(
    "poles, match",
    [
        ([-1, -2], "exactly 3"),
        ([-1 + 1j, -2, -3], "no conjugate"),
        (["x", -1, -2], "numbers"),
        ([float("inf"), -1, -2], "finite"),
    ],
)
def test_malformed_poles_are_rejected(pendubot, poles, match):
    with pytest.raises(ValueError, match=match):
        place(pendubot, poles)


def test_outer_gains_of_theorem_1_match_numpy_poly():
    for poles in ([-3, -5], [-9.5 + 9.987492177719089j, -9.5 - 9.987492177719089j]):
        k1, k2 = outer_pfl_gains(poles)
        np.testing.assert_allclose([1, k2, k1], np.real(np.poly(poles)), rtol=1e-12)
    assert outer_pfl_gains([-9.5 + 9.987492177719089j, -9.5 - 9.987492177719089j]) == pytest.approx(
        (190.0, 19.0)
    )
    with pytest.raises(ValueError, match="negative real parts"):
        outer_pfl_gains([1, -2])
    with pytest.raises(ValueError, match="real poles"):
        outer_smc_gains([-1 + 1j, -1 - 1j])


@pytest.mark.parametrize("ctrl_name, outer", [("pfl-smc", [-6, -11]), ("smc-smc", [-3, -7])])
def test_outer_gains_give_those_poles_in_the_linearized_closed_loop(pendubot, ctrl_name, outer):
    """The full 6-state closed loop of the simulation code, linearized by finite differences,
    has the requested outer-loop poles besides eig(A_nominal) and the inner reaching pole."""
    (d,) = place(pendubot, [-7, -8, -9])
    gains = dict(alpha=d.alpha, c1=d.c1, c2=d.c2, k=4.0, eta=0.0)
    if ctrl_name == "pfl-smc":
        k1, k2 = outer_pfl_gains(outer)
        gains.update(k1=k1, k2=k2)
    else:
        c_outer, k_outer = outer_smc_gains(outer)
        gains.update(c_outer=c_outer, k_outer=k_outer, eta_outer=0.0, D1=0.0, D2=0.0)
    ctrl = control.get(ctrl_name, pendubot, switch="sat:0.1", **gains)
    J = fd_jacobian(closed_loop_field(pendubot, ctrl), np.zeros(6), 1e-6)
    expected = np.sort_complex(np.array([-7, -8, -9, *outer, -4.0], dtype=complex))
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(J)), expected, atol=1e-5)

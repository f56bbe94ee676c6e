"""The estimators of hsmc.sim.estimators against independent references."""

import math

import numpy as np
import pytest
from scipy import linalg, signal

from hsmc import systems
from hsmc.sim import estimators as es

H = 1e-3


def rates(kind, par, y, h=H, u=None, w=(0.0, 0.0)):
    """The estimates of ``estimate`` (the kernel's function, plain) over the samples ``y``
    (n, 2: the two angles); u the input sent before each sample."""
    E = np.zeros(es.N_EST_STATE)
    u = np.zeros(len(y)) if u is None else u
    return np.array(
        [
            es.estimate(kind, par, E, k, y[k, 0], 0.0, y[k, 1], 0.0, u[k], h, *w)
            for k in range(len(y))
        ]
    )


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("fc", [5.0, 50.0, 300.0])
def test_lowpass_is_scipy_butterworth(order, fc):
    b, a = signal.butter(order, fc, fs=1 / H)
    c = es.lowpass(order, fc, H)
    np.testing.assert_allclose(c[: order + 1], b, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(c[3 : 3 + order], a[1:], rtol=1e-12, atol=1e-15)
    # the -3 dB point is the cutoff
    _, resp = signal.freqz(b, a, worN=[fc], fs=1 / H)
    assert abs(resp[0]) == pytest.approx(1 / math.sqrt(2), rel=1e-9)


@pytest.mark.parametrize("order", [1, 2])
def test_filtered_difference_is_lfilter_of_the_difference(order):
    rng = np.random.default_rng(3)
    t = np.arange(0, 0.5, H)
    y = np.stack([np.sin(7 * t) + 1e-3 * rng.standard_normal(t.size), 0.2 * t], axis=1)
    par = np.zeros(es.N_EST_PAR)
    par[:5] = es.lowpass(order, 40.0, H)
    out = rates(es.EST_FILTERED, par, y)
    b, a = signal.butter(order, 40.0, fs=1 / H)
    d = np.vstack([np.zeros((1, 2)), np.diff(y, axis=0) / H])
    ref = signal.lfilter(b, a, d, axis=0)
    np.testing.assert_allclose(out[:, 1], ref[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(out[:, 3], ref[:, 1], rtol=0, atol=1e-12)
    # gain 1 at 0 Hz: a ramp's slope at steady state
    assert out[-1, 3] == pytest.approx(0.2, rel=1e-9)
    np.testing.assert_array_equal(out[:, [0, 2]], y)


def test_raw_difference():
    y = np.stack([np.arange(5.0) ** 2, -np.arange(5.0)], axis=1)
    out = rates(es.EST_DIFFERENCE, np.zeros(es.N_EST_PAR), y, h=0.5)
    np.testing.assert_array_equal(out[:, 1], [0, 2, 6, 10, 14])
    np.testing.assert_array_equal(out[:, 3], [0, -2, -2, -2, -2])


@pytest.mark.parametrize("order", [1, 2])
def test_levant_is_exact_on_polynomials(order):
    # on the exact derivatives of a polynomial of degree <= order, it stays on them; the
    # sign of a rounding error is a full correction, so the numbers are dyadic (exact)
    a, b, c, h = 0.375, -1.75, (2.5 if order == 2 else 0.0), 2.0**-10
    t = np.arange(2000) * h
    f, df, ddf = a + b * t + 0.5 * c * t**2, b + c * t, c + 0 * t
    z = [a, b, c]
    for k in range(t.size):
        if order == 1:
            v, z[0], z[1] = es.levant1(z[0], z[1], f[k], 100.0, h)
        else:
            v, z[0], z[1], z[2] = es.levant2(z[0], z[1], z[2], f[k], 100.0, h)
        assert v == df[k]
    n = t.size * h
    assert z[0] == a + b * n + 0.5 * c * n * n
    assert z[order] == (b if order == 1 else ddf[-1])


@pytest.mark.parametrize(("order", "L", "rate_const"), [(1, 8.0, 5.0), (2, 16.0, 7.0)])
def test_levant_accuracy_scales_as_promised(order, L, rate_const):
    # f = sin(2 t): |f''| <= 4, |f'''| <= 8, below L; started at rest, away from f'(0) = 2
    errs = []
    for h in (2e-3, 1e-3, 5e-4):
        t = np.arange(0, 5.0, h)
        y = np.stack([np.sin(2 * t), 0 * t], axis=1)
        par = np.zeros(es.N_EST_PAR)
        par[:2] = order, L
        out = rates(es.EST_LEVANT, par, y, h=h)
        tail = t > 2.5
        err = np.max(np.abs(out[tail, 1] - 2 * np.cos(2 * t[tail])))
        # O(L h) for order 1, O(L h^2) for order 2, with the stated constants
        assert err <= rate_const * L * h**order
        errs.append(err)
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all(ratios > 2**order * 0.7) and np.all(ratios < 2**order * 1.3), ratios


@pytest.fixture(scope="module")
def pendubot():
    return systems.get("pendubot")


def test_kalman_gain_is_the_riccati_solution(pendubot):
    from hsmc.design.linear import linearization

    q, r = 0.05, (1e-3, 2e-3)
    Ad, Bd, M = es.kalman_gain(pendubot, H, q, r)
    A, B = linearization(pendubot)
    # ZOH by the matrix exponential of the augmented matrix
    big = linalg.expm(np.block([[A, B], [np.zeros((1, 5))]]) * H)
    np.testing.assert_allclose(Ad, big[:4, :4], rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(Bd, big[:4, 4:], rtol=1e-10, atol=1e-15)
    C, R = es.C_ANGLES, np.diag(np.square(r))
    P = linalg.solve_discrete_are(Ad.T, C.T, q**2 * Bd @ Bd.T, R)
    np.testing.assert_allclose(M, P @ C.T @ np.linalg.inv(C @ P @ C.T + R), rtol=1e-6, atol=1e-12)


def test_kalman_filter_runs_the_reference_filter_and_its_covariance(pendubot):
    q, r = 0.05, 1e-3
    est = es.Estimator("kalman", q_torque=q, r=r)
    par = est.parameters(H, pendubot)
    Ad, Bd, M = par[:16].reshape(4, 4), par[16:20].reshape(4, 1), par[20:28].reshape(4, 2)
    # a second simulation: the linear plant, noise on its input and its angles, stabilized
    # by an LQR gain on the true state (so it stays near the upright)
    import control as ct

    K, _, _ = ct.dlqr(Ad, Bd, np.eye(4), np.eye(1))
    rng = np.random.default_rng(7)
    n = 20000
    x, u_prev = np.array([0.01, 0.0, -0.01, 0.0]), 0.0
    E = np.zeros(es.N_EST_STATE)
    xr = None
    errs, diffs = [], []
    for k in range(n):
        y = x[[0, 2]] + r * rng.standard_normal(2)
        got = es.estimate(es.EST_KALMAN, par, E, k, y[0], 0.0, y[1], 0.0, u_prev, H, 0.0, 0.0)
        if xr is None:
            xr = np.array([y[0], 0.0, y[1], 0.0])
        else:
            xm = Ad @ xr + Bd[:, 0] * u_prev
            xr = xm + M @ (y - es.C_ANGLES @ xm)
        diffs.append(np.max(np.abs(np.array(got) - xr)))
        errs.append(x - np.array(got))
        u = float(-(K @ x)[0])
        x = Ad @ x + Bd[:, 0] * (u + q * rng.standard_normal())
        u_prev = u
    assert max(diffs) < 1e-12
    C, R = es.C_ANGLES, np.diag([r * r, r * r])
    P = linalg.solve_discrete_are(Ad.T, C.T, q**2 * Bd @ Bd.T, R)
    Pf = (np.eye(4) - M @ C) @ P  # the filtered error's covariance
    cov = np.cov(np.array(errs[1000:]).T)
    np.testing.assert_allclose(np.diag(cov), np.diag(Pf), rtol=0.1)


def test_luenberger_places_the_error_poles(pendubot):
    poles = (0.9, 0.91, 0.92, 0.93)
    Ad, _, M = es.luenberger_gain(pendubot, H, poles)
    eig = np.sort(np.linalg.eigvals((np.eye(4) - M @ es.C_ANGLES) @ Ad).real)
    np.testing.assert_allclose(eig, poles, rtol=1e-7)


def test_kalman_model_is_about_the_nearest_upright(pendubot):
    par = es.Estimator("kalman").parameters(H, pendubot, (1e-3, 1e-3))
    y = np.array([[0.01, -0.02]] * 50)
    a = rates(es.EST_KALMAN, par, y, w=(2 * np.pi, 2 * np.pi))
    b = rates(es.EST_KALMAN, par, y + 2 * np.pi, w=(2 * np.pi, 2 * np.pi))
    np.testing.assert_allclose(b - a, np.tile([2 * np.pi, 0, 2 * np.pi, 0], (50, 1)), atol=1e-9)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"kind": "median"}, "estimator must be one of"),
        ({"kind": "filtered", "order": 3}, "order must be 1 or 2"),
        ({"kind": "filtered", "cutoff_hz": -1.0}, "cutoff_hz must be a positive"),
        ({"kind": "levant", "L": math.nan}, "L must be a positive"),
        ({"kind": "kalman", "r": (1e-3, 0.0)}, "r must be one or 2 positive"),
        ({"kind": "luenberger", "poles": (0.5, 0.5, 0.5, 1.2)}, "inside the unit circle"),
    ],
)
def test_bad_parameters_are_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        es.Estimator(**kw)


def test_cutoff_above_nyquist_is_refused():
    with pytest.raises(ValueError, match=r"below the Nyquist frequency.*got 600"):
        es.Estimator("filtered", cutoff_hz=600.0).parameters(H)

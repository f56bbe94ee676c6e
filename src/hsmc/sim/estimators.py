"""State estimators of the sampled loop: one source for the plain path, the compiled loop and C.

The controller reads the angles ``x1, x3`` (an encoder's counts, an IMU's attitude) and must
estimate the rates ``x2, x4``. Each estimator is a few plain scalar functions marked with
:func:`hsmc.jit.register_jitable` (as the laws' helpers are): the same source runs in plain
Python, inside the compiled closed loop (:mod:`hsmc.sim.closed_loop`, which calls
:func:`estimate` once a sample) and can be printed to C later. The kind is a run-time
integer of the kernel's ``Board`` record, so one compiled loop runs every estimator.

Kinds (``EST_*``), all at the controller's sample time ``h``:

``measured`` (0)
    The rates are measured (with the board's noise): nothing is estimated.
``difference`` (1)
    The raw backward difference ``(y_k - y_{k-1}) / h`` (0 at the first sample).
``filtered`` (2)
    That difference through a Butterworth low-pass of order 1 or 2 with its cutoff ``fc``
    [Hz], discretized by the bilinear (Tustin) transform with the cutoff pre-warped,
    ``Omega = tan(pi fc h)``: the digital filter's -3 dB point is exactly ``fc`` and its
    gain at 0 Hz is 1 (a ramp's slope comes through unchanged at steady state). The same
    coefficients as ``scipy.signal.butter(order, fc, fs=1/h)``; direct form II transposed.
``levant`` (3)
    Levant's robust exact differentiator of order 1 or 2 with the bound ``L`` on the
    angle's derivative of order ``order + 1`` [rad/s^2 or rad/s^3], in recursive form with
    the homogeneous gains ``1.5 L^(1/2), 1.1 L`` (order 1) and ``2 L^(1/3), 1.5 L^(1/2),
    1.1 L`` (order 2; Levant 2003's sequence 1.1, 1.5, 2, ...). Discretized explicitly with
    the Taylor term of the highest derivative (Livne and Levant 2014):
    ``z0 += h v0 + h^2/2 z2``, ``z1 += h v1``, ``z2 += h v2`` (order 2), which makes the
    discrete differentiator exact on polynomials of degree <= order once on them (the
    exact derivatives are a fixed point, without the Taylor term order 2 would miss
    ``h^2 f''/2`` a step). The accuracy it promises for a signal whose ``(order+1)``-th
    derivative is bounded by ``L``, sampled every ``h``: ``|z0 - f| = O(L h^2)`` and
    ``|z1 - f'| = O(L h)`` for order 1 (``O(L h^3), O(L h^2), O(L h)`` for order 2): the
    homogeneous scaling of the differentiator (time by ``h``, ``f`` by ``L h^2``).
    The rate estimate is ``z1``; the angle passed on is the measurement itself.
``kalman`` (4) / ``luenberger`` (4, other gain)
    A steady-state observer of the linearization at the upright, zero-order-hold discretized
    at ``h`` (``x_{k+1} = Ad x_k + Bd u_k``, ``y = (x1, x3)``), driven by the input already
    sent: predict ``x- = Ad x + Bd u_{k-1}``, correct ``x = x- + M (y_k - C x-)``. ``M`` is
    the filter gain ``Ad^-1 L`` of python-control's predictor gain ``L``: ``control.dlqe``
    (process noise entering with the input, std ``q_torque`` per sample; measurement std
    ``r`` per angle, default one count's uniform rounding error ``q / sqrt(12)``) or
    ``control.place`` (the error's poles, ``eig((I - M C) Ad) = poles``). The linear model
    is about the nearest equivalent upright (2 pi k away in a revolute angle).

Layouts. ``par`` (``N_EST_PAR`` floats): filtered ``b0, b1, b2, a1, a2``; levant
``order, L``; kalman ``Ad`` (16, row-major), ``Bd`` (4), ``M`` (8, 4 x 2 row-major). The
state ``E`` (``N_EST_STATE`` floats, zeros at the start): difference the last angles;
filtered the last angles and each channel's two filter states; levant each channel's
``z0, z1, z2``; kalman the estimate ``x1..x4``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..jit import register_jitable
from .kernel import N_EST_PAR, offset

EST_MEASURED, EST_DIFFERENCE, EST_FILTERED, EST_LEVANT, EST_KALMAN = 0, 1, 2, 3, 4
#: Estimator names and their kinds (``luenberger`` runs the Kalman filter's equations).
KINDS = {
    "measured": EST_MEASURED,
    "difference": EST_DIFFERENCE,
    "filtered": EST_FILTERED,
    "levant": EST_LEVANT,
    "kalman": EST_KALMAN,
    "luenberger": EST_KALMAN,
}
#: Length of an estimator's state (``E``); its parameters: ``N_EST_PAR`` (kernel.Board).
N_EST_STATE = 8

#: Homogeneous gains of Levant's differentiator, highest derivative's last.
LEVANT_GAINS = {1: (1.5, 1.1), 2: (2.0, 1.5, 1.1)}


# -- the run-time functions (plain scalars: plain Python, the compiled loop, C) ------------
@register_jitable
def signed_power(e, a):
    """``|e|^a sign(e)`` (0 at 0: the exact derivatives stay a fixed point)."""
    m = abs(e) ** a
    return m if e > 0.0 else (-m if e < 0.0 else 0.0)


@register_jitable
def biquad(d, z1, z2, b0, b1, b2, a1, a2):
    """One sample of ``(b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)`` in direct form II
    transposed: ``(output, z1, z2)``."""
    v = b0 * d + z1
    return v, b1 * d - a1 * v + z2, b2 * d - a2 * v


@register_jitable
def levant1(z0, z1, f, L, h):
    """Levant's first-order differentiator: the state ``(z0, z1)`` predicted for this sample
    and the sample ``f``; returns ``(z1, z0', z1')``: the rate estimate at this sample and
    the state predicted for the next (explicit Euler, gains ``1.5 L^(1/2), 1.1 L``)."""
    e = z0 - f
    v0 = -1.5 * math.sqrt(L) * signed_power(e, 0.5) + z1
    v1 = -1.1 * L * signed_power(e, 0.0)
    return z1, z0 + h * v0, z1 + h * v1


@register_jitable
def levant2(z0, z1, z2, f, L, h):
    """Levant's second-order differentiator, as :func:`levant1`: returns
    ``(z1, z0', z1', z2')`` (explicit Euler with the Taylor term ``h^2/2 z2`` on ``z0``,
    gains ``2 L^(1/3), 1.5 L^(1/2), 1.1 L``)."""
    e = z0 - f
    v0 = -2.0 * L ** (1.0 / 3.0) * signed_power(e, 2.0 / 3.0) + z1
    v1 = -1.5 * math.sqrt(L) * signed_power(z1 - v0, 0.5) + z2
    v2 = -1.1 * L * signed_power(z2 - v1, 0.0)
    return z1, z0 + h * v0 + 0.5 * h * h * z2, z1 + h * v1, z2 + h * v2


@register_jitable
def kalman(E, par, y1, y3, u, w1, w3):
    """The observer's sample: ``E[0:4]`` (the last estimate) predicted with the input ``u``
    sent over the last period and corrected by the angles ``y1, y3``; written back to
    ``E[0:4]``. ``w1, w3``: 2 pi for a revolute angle (the model is about the nearest
    equivalent upright), else 0."""
    c1 = E[0] - offset(E[0], w1)
    c3 = E[2] - offset(E[2], w3)
    d0, d1, d2, d3 = E[0] - c1, E[1], E[2] - c3, E[3]
    p0 = par[0] * d0 + par[1] * d1 + par[2] * d2 + par[3] * d3 + par[16] * u
    p1 = par[4] * d0 + par[5] * d1 + par[6] * d2 + par[7] * d3 + par[17] * u
    p2 = par[8] * d0 + par[9] * d1 + par[10] * d2 + par[11] * d3 + par[18] * u
    p3 = par[12] * d0 + par[13] * d1 + par[14] * d2 + par[15] * d3 + par[19] * u
    i1, i3 = y1 - c1 - p0, y3 - c3 - p2
    E[0] = c1 + p0 + par[20] * i1 + par[21] * i3
    E[1] = p1 + par[22] * i1 + par[23] * i3
    E[2] = c3 + p2 + par[24] * i1 + par[25] * i3
    E[3] = p3 + par[26] * i1 + par[27] * i3


@register_jitable
def estimate(kind, par, E, k, y1, y2, y3, y4, u, h, w1, w3):
    """The state the law sees at sample ``k`` from the measured ``y1..y4`` (``y2, y4`` are
    used by ``measured`` only), the input ``u`` sent over the last period, the sample
    time ``h`` and the wraps ``w1, w3`` (see :func:`kalman`); updates the estimator state
    ``E``. Returns ``(x1, x2, x3, x4)``."""
    if kind == EST_MEASURED:
        return y1, y2, y3, y4
    first = k == 0
    if kind == EST_DIFFERENCE:
        v1 = (y1 - E[0]) / h if not first else 0.0
        v3 = (y3 - E[1]) / h if not first else 0.0
        E[0], E[1] = y1, y3
        return y1, v1, y3, v3
    if kind == EST_FILTERED:
        d1 = (y1 - E[0]) / h if not first else 0.0
        d3 = (y3 - E[1]) / h if not first else 0.0
        E[0], E[1] = y1, y3
        v1, E[2], E[3] = biquad(d1, E[2], E[3], par[0], par[1], par[2], par[3], par[4])
        v3, E[4], E[5] = biquad(d3, E[4], E[5], par[0], par[1], par[2], par[3], par[4])
        return y1, v1, y3, v3
    if kind == EST_LEVANT:
        if first:  # start on the sample, at rest
            E[0], E[1], E[2], E[3], E[4], E[5] = y1, 0.0, 0.0, y3, 0.0, 0.0
        L = par[1]
        if par[0] == 1.0:
            v1, E[0], E[1] = levant1(E[0], E[1], y1, L, h)
            v3, E[3], E[4] = levant1(E[3], E[4], y3, L, h)
        else:
            v1, E[0], E[1], E[2] = levant2(E[0], E[1], E[2], y1, L, h)
            v3, E[3], E[4], E[5] = levant2(E[3], E[4], E[5], y3, L, h)
        return y1, v1, y3, v3
    # EST_KALMAN
    if first:  # start on the measured angles, at rest
        E[0], E[1], E[2], E[3] = y1, 0.0, y3, 0.0
    else:
        kalman(E, par, y1, y3, u, w1, w3)
    return E[0], E[1], E[2], E[3]


# -- design (plain Python, once per run) ----------------------------------------------------
def lowpass(order: int, cutoff_hz: float, h: float) -> tuple[float, float, float, float, float]:
    """``(b0, b1, b2, a1, a2)`` of the Butterworth low-pass of ``order`` (1 or 2) with its
    -3 dB point at ``cutoff_hz`` for the sample time ``h`` (bilinear transform, cutoff
    pre-warped; equal to ``scipy.signal.butter(order, cutoff_hz, fs=1/h)``)."""
    nyquist = 0.5 / h
    if not (math.isfinite(cutoff_hz) and 0.0 < cutoff_hz < nyquist):
        raise ValueError(
            f"cutoff_hz must be in (0, {nyquist:g}) Hz (below the Nyquist frequency of the "
            f"controller rate {1 / h:g} Hz), got {cutoff_hz!r}"
        )
    w = math.tan(math.pi * cutoff_hz * h)
    if order == 1:
        n = 1.0 + w
        return w / n, w / n, 0.0, (w - 1.0) / n, 0.0
    if order == 2:
        r2 = math.sqrt(2.0)
        n = 1.0 + r2 * w + w * w
        b0 = w * w / n
        return b0, 2.0 * b0, b0, 2.0 * (w * w - 1.0) / n, (1.0 - r2 * w + w * w) / n
    raise ValueError(f"the filter's order must be 1 or 2, got {order!r}")


def discretized(model, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Ad, Bd)``: the linearization of ``model`` at the upright, zero-order hold at ``h``
    (python-control's ``c2d``)."""
    import control as ct

    from ..design.linear import linearization

    A, B = linearization(model)
    d = ct.c2d(ct.ss(A, B, np.eye(4), np.zeros((4, 1))), h, method="zoh")
    return np.asarray(d.A, float), np.asarray(d.B, float)


#: Output matrix of the observer: the two angles.
C_ANGLES = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])


def kalman_gain(model, h: float, q_torque: float, r) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Ad, Bd, M)``: the steady-state Kalman filter's gain ``M`` (4 x 2, the filter form
    ``x = x- + M (y - C x-)``) from ``control.dlqe(Ad, Bd, C, q_torque^2, diag(r^2))``,
    whose predictor gain is ``Ad M``."""
    import control as ct

    Ad, Bd = discretized(model, h)
    r = np.broadcast_to(np.asarray(r, float), (2,))
    Lp, _, _ = ct.dlqe(Ad, Bd, C_ANGLES, np.array([[q_torque**2]]), np.diag(r**2))
    return Ad, Bd, np.linalg.solve(Ad, np.asarray(Lp, float))


def luenberger_gain(model, h: float, poles) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Ad, Bd, M)`` with ``eig((I - M C) Ad) = poles`` (4 discrete poles inside the unit
    circle), from ``control.place(Ad^T, C^T, poles)``: the predictor gain is ``Ad M``."""
    import control as ct

    Ad, Bd = discretized(model, h)
    Lp = np.asarray(ct.place(Ad.T, C_ANGLES.T, list(poles)), float).T
    return Ad, Bd, np.linalg.solve(Ad, Lp)


@dataclass(frozen=True)
class Estimator:
    """An estimator and its parameters (module docstring), checked on construction.

    Parameters
    ----------
    kind : str
        One of ``KINDS``.
    order : int
        ``filtered``: the low-pass order (1 or 2); ``levant``: the differentiator's (1, 2).
    cutoff_hz : float
        ``filtered``: the low-pass cutoff [Hz] (below the controller's Nyquist frequency).
    L : float
        ``levant``: bound on the angle's derivative of order ``order + 1``, > 0.
    q_torque : float
        ``kalman``: std of the torque disturbance per sample [input unit], > 0.
    r : float or 2 floats, optional
        ``kalman``: measurement std of x1, x3 [rad]; default one count's rounding error
        ``q / sqrt(12)`` (at least 1e-6 rad).
    poles : 4 floats
        ``luenberger``: the estimation error's discrete poles, ``|p| < 1``.
    """

    kind: str = "measured"
    order: int = 2
    cutoff_hz: float = 50.0
    L: float = 50.0
    q_torque: float = 0.05
    r: float | tuple | None = None
    poles: tuple = (0.8, 0.81, 0.82, 0.83)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"estimator must be one of {tuple(KINDS)}, got {self.kind!r}")
        if self.kind in ("filtered", "levant") and self.order not in (1, 2):
            raise ValueError(
                f"the {self.kind} estimator's order must be 1 or 2, got {self.order!r}"
            )
        checks = {"filtered": ("cutoff_hz",), "levant": ("L",), "kalman": ("q_torque",)}
        for name in checks.get(self.kind, ()):
            v = getattr(self, name)
            if isinstance(v, bool) or not (
                isinstance(v, int | float) and math.isfinite(v) and v > 0
            ):
                raise ValueError(
                    f"the {self.kind} estimator's {name} must be a positive finite number, "
                    f"got {v!r}"
                )
        if self.kind == "kalman" and self.r is not None:
            r = np.asarray(self.r, float)
            if r.size not in (1, 2) or not np.all(np.isfinite(r)) or np.any(r <= 0):
                raise ValueError(
                    "the kalman estimator's r must be one or 2 positive finite numbers [rad], "
                    f"got {self.r!r}"
                )
            r = float(r) if r.size == 1 else tuple(float(v) for v in r)
            object.__setattr__(self, "r", r)
        if self.kind == "luenberger":
            p = np.asarray(self.poles, complex)
            if p.shape != (4,) or not np.all(np.abs(p) < 1):
                raise ValueError(
                    "the luenberger estimator's poles must be 4 numbers inside the unit circle, "
                    f"got {self.poles!r}"
                )
            object.__setattr__(
                self,
                "poles",
                tuple(complex(v) if complex(v).imag else float(complex(v).real) for v in p),
            )

    @property
    def code(self) -> int:
        """The kernel's kind (``EST_*``)."""
        return KINDS[self.kind]

    def parameters(self, h: float, model=None, quantum=(0.0, 0.0)) -> np.ndarray:
        """The kernel's ``par`` vector (``N_EST_PAR``) for the sample time ``h``; the
        observers need the controller's ``model`` and the encoder steps ``quantum``
        [rad] of x1, x3 (the default measurement std)."""
        par = np.zeros(N_EST_PAR)
        if self.kind == "filtered":
            par[:5] = lowpass(int(self.order), float(self.cutoff_hz), h)
        elif self.kind == "levant":
            par[0], par[1] = float(self.order), float(self.L)
        elif self.code == EST_KALMAN:
            if model is None:
                raise ValueError(f"the {self.kind} estimator needs the controller's model")
            if self.kind == "kalman":
                r = self.r
                if r is None:
                    r = tuple(max(q / math.sqrt(12.0), 1e-6) for q in quantum)
                Ad, Bd, M = kalman_gain(model, h, float(self.q_torque), r)
            else:
                Ad, Bd, M = luenberger_gain(model, h, self.poles)
            par[:16], par[16:20], par[20:28] = Ad.ravel(), Bd.ravel(), M.ravel()
        return par

    def describe(self) -> dict:
        """The kind and the parameters it uses."""
        used = {
            "filtered": ("order", "cutoff_hz"),
            "levant": ("order", "L"),
            "kalman": ("q_torque", "r"),
            "luenberger": ("poles",),
        }.get(self.kind, ())
        out = {"kind": self.kind}
        for n in used:
            v = getattr(self, n)
            out[n] = (
                [str(x) if isinstance(x, complex) else x for x in v] if isinstance(v, tuple) else v
            )
        return out

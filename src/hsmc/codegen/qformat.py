"""The fixed-point number format of ``--fixed`` and its error bounds.

A value ``v`` is an ``int32_t`` ``V`` with ``v ~ V 2^-f`` (:class:`Fx`: its C expression, its
format ``f``, the interval of the exact value and the bound on ``|V 2^-f - exact|``);
:func:`q_format` gives the finest format a bound allows. :class:`FixedBounds` collects the
bounds :func:`hsmc.codegen.fixed.program` derives for the law's outputs, as the generated
header states them and the tests assert them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

#: Largest magnitude of a stored value: one unit below INT32_MAX, so a value plus its
#: rounding never wraps.
LIMIT = 2**31 - 2
#: Default range of zeta (the desired acceleration of x1 [rad/s^2]) in ``--fixed``: beyond
#: what the paper's runs need (about 75 with Theorem 1, 510 with Theorem 2), so that its
#: format keeps 18 fractional bits; a larger value returns HSMC_FIXED_RANGE.
ZETA_MAX = 4096.0
#: The extra runs of :func:`program` that give the parts of :class:`FixedBounds`.
BOUND_RUNS = ({"div_err": 0.0}, {"div_err": 1.0}, {"sign_err": 1.0})
#: Relative rounding of one float operation (round to nearest, 24-bit mantissa).
FLT_U = 2.0**-24


@dataclass(frozen=True)
class Fx:
    """A fixed-point value: C expression ``c`` (an ``int32_t``) with ``f`` fractional bits,
    the interval ``[lo, hi]`` of the exact value and the bound ``err`` on
    ``|c 2^-f - exact|``. ``sign``: a switching value in {-1, 0, 1} (an ``int8_t``)."""

    c: str
    f: int
    lo: float
    hi: float
    err: float
    sign: bool = False

    @property
    def m(self) -> float:
        return max(abs(self.lo), abs(self.hi))


def q_format(bound: float) -> int:
    """The most fractional bits ``f`` with ``bound 2^f <= LIMIT``."""
    if not (math.isfinite(bound) and bound >= 0):
        raise ValueError(f"fixed point: unbounded value (bound {bound})")
    if bound == 0:
        return 30
    f = math.floor(math.log2(LIMIT / bound))
    while bound * 2.0**f > LIMIT:
        f -= 1
    while bound * 2.0 ** (f + 1) <= LIMIT:
        f += 1
    return f


def mul_iv(a, b):
    p = [a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]]
    return min(p), max(p)


def c_int(v: int) -> str:
    return f"((int32_t){int(v)}L)"


def pow2(c: float):
    """k when ``|c| = 2^k`` exactly, else None."""
    m, e = math.frexp(abs(c))
    return e - 1 if m == 0.5 else None


#: Bound of ``|hsmc_mulhi(a, b) - a b / 2^32|`` in units of the result.
MULHI_ERR = 5


@dataclass
class FixedBounds:
    """Bounds on ``|fixed - exact|`` (exact: real arithmetic on the same float inputs and
    internal state; the Python law in float64 is within ~1e-12 relative of it).

    Attributes
    ----------
    u, zeta, s, S : float
        Over the whole accepted box (the divisor at its guard), outside the dead band.
    u_band : float
        The same for u at a sample where a switching argument is inside its dead band
        (there the fixed sgn is 0 where the exact one is +-1).
    dead_band : list of float
        Each switching argument's band half-width [its unit] as the C applies it: ``sgn`` is
        0 where the computed argument is within it. It is the argument's error bound
        (``dead_band_bound``) rounded up to a whole unit of its Q format
        (``dead_band_units``): outside it the sign is the exact one.
    dead_band_bound : list of float
        The error bounds the bands are made from.
    dead_band_units : list of tuple
        ``(n, f)``: each band is ``n 2^-f``, the integer the C compares against.
    zeta_num, zeta_den : float
        The error bounds of zeta's numerator and divisor (0 for a law whose zeta divides by
        nothing: its error is then ``zeta``): at a state, zeta's error is at most
        ``(zeta_num + |zeta| zeta_den) / |den| + zeta_rel |zeta| + zeta_units 2^-zeta_f``
        (:meth:`zeta_at`).
    zeta_f : int
        zeta's fractional bits.
    zeta_rel, zeta_units : float
        zeta's error relative to ``|zeta|`` beyond the divisor's (the float division's three
        roundings, 3.0001 2^-24; with the reciprocal table, the table's relative error
        where it is used) and its final roundings in units of ``2^-zeta_f``.
    u0, u_per_zeta : float
        u's error with an exact zeta, and its growth per unit of zeta's error (for a zeta
        error of at most 1): ``u0 + u_per_zeta zeta_err`` (:meth:`u_at`).
    x5, x6 : float
        One step of the internal-state update with an exact zeta, before its float
        rounding (:meth:`update_at` adds zeta's error).
    windup : float or None
        With the anti-windup (the law told the limit): the bound on the corrected zeta,
        ``zeta + g1 (clamp(u) - u)``, over the whole box (``zeta`` and :meth:`zeta_at`
        are then the law's zeta before the correction, which is what it is where u is
        within the limit); None without. u's bounds hold for the clamped u too (the clamp
        is 1-Lipschitz).
    """

    u: float
    zeta: float
    s: float
    S: float
    u_band: float
    dead_band: list
    zeta_num: float
    zeta_den: float
    zeta_f: int
    u0: float
    u_per_zeta: float
    x5: float
    x6: float
    dead_band_bound: list = field(default_factory=list)
    dead_band_units: list = field(default_factory=list)
    windup: float | None = None
    zeta_rel: float = 3.0001 * FLT_U
    zeta_units: float = 1.0

    def zeta_at(self, zeta, den):
        """zeta's error bound at a state where the law gives ``zeta`` with divisor ``den``
        (the computed values; arrays broadcast)."""
        import numpy as np

        zeta, den = np.abs(zeta), np.abs(den)
        if self.zeta_num == 0.0:  # zeta without a division: its bound over the box
            return np.full(np.broadcast(zeta, den).shape, self.zeta)
        return (
            (self.zeta_num + zeta * self.zeta_den) / den
            + self.zeta_rel * zeta
            + self.zeta_units * 2.0**-self.zeta_f
        )

    def update_at(self, zeta_err, h):
        """Error bounds of one step's ``(x5, x6)`` over h [s] when zeta is off by
        ``zeta_err`` (x5 = x5 + h x6 + h^2/2 zeta, x6 = x6 + h zeta)."""
        return self.x5 + h * h / 2 * zeta_err, self.x6 + h * zeta_err

    def u_at(self, zeta, den, in_band=False):
        """u's error bound at such a state (``in_band``: a switching argument inside its
        dead band, where the switching term adds ``u_band - u``)."""
        e = self.u0 + self.u_per_zeta * self.zeta_at(zeta, den)
        return e + (self.u_band - self.u) * in_band


def bounds(prog, runs) -> FixedBounds:
    """:class:`FixedBounds` from :func:`program`'s result and its :data:`BOUND_RUNS`."""
    exact_q, unit_q, band = runs
    o = prog["fx"]
    divs = [d for d in prog["div"] if d["zeta"]]  # zeta's; others are bounded over the box
    if len(divs) > 1:
        raise ValueError("fixed point: one division of zeta per law")
    (div,) = divs or [{"num_err": 0.0, "den_err": 0.0, "f": o["zeta"].f}]
    return FixedBounds(
        u=o["u"].err,
        zeta=o["zeta_law"].err,
        s=o["s"].err,
        S=o["S"].err,
        u_band=band["fx"]["u"].err,
        dead_band=[int(b.c) * 2.0**-b.f for b in prog["bands"]],
        zeta_num=div["num_err"],
        zeta_den=div["den_err"],
        zeta_f=div["f"],
        u0=exact_q["fx"]["u"].err,
        u_per_zeta=unit_q["fx"]["u"].err - exact_q["fx"]["u"].err,
        x5=exact_q["fx"]["x5"].err,
        x6=exact_q["fx"]["x6"].err,
        dead_band_bound=[b.err for b in prog["bands"]],
        dead_band_units=[(int(b.c), b.f) for b in prog["bands"]],
        windup=o["zeta"].err if o["zeta"] is not o["zeta_law"] else None,
        zeta_rel=div.get("rel", 3.0001 * FLT_U),
        zeta_units=div.get("units", 1.0),
    )

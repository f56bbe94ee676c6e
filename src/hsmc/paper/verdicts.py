"""Three-way verdicts with their margins, and the settling and chatter of a recorded run.

A claim of the paper is decided as one of :data:`VERDICTS`:

- ``holds`` / ``does not hold``: every measurement agrees, outside its uncertainty;
- ``undecided``: the difference is inside the measurement's uncertainty: for a fraction
  the 95% Wilson intervals overlap; for a deterministic metric the choices the paper
  leaves open (:data:`CHOICES`) disagree;
- ``cannot go the other way``: a check that the setup decides by construction (e.g. a jump
  at a switch taken after the state had already settled), reported, not counted as a test.

Each verdict carries a signed ``margin`` in the claim's favour (positive: for the claim).

Settling and chatter (docs/method.md, "Settling and chatter", the one definition): the
**settling time** is the first sample after which the angles ``x1, x3`` stay within
:data:`TOL` of the equilibrium reached to the end (:attr:`hsmc.sim.Trajectory.settling_time`);
the **chattering amplitude** of a coordinate is half its peak-to-peak over the last
:data:`WINDOW` of the run. A run is settled in a coordinate when that amplitude is at most
:data:`TOL` (rad, rad/s); it is settled when its angles settle and every coordinate is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

HOLDS, FAILS, UNDECIDED, BY_CONSTRUCTION = (
    "holds",
    "does not hold",
    "undecided",
    "cannot go the other way",
)
#: Every verdict a claim can get.
VERDICTS = (HOLDS, FAILS, UNDECIDED, BY_CONSTRUCTION)

#: Band of settling and of chatter [rad, rad/s]: the trajectories' ``settle_tol``.
TOL = 1e-2
#: Chatter window: the last tenth of the run.
WINDOW = 0.1


@dataclass(frozen=True)
class Choice:
    """One way of filling in what the paper leaves open.

    Attributes
    ----------
    dt : float
        RK4 step [s] (the law is evaluated once per step and held: zero-order hold).
    dx1d0 : float or None
        ``x1d'(0) = x6(0)``: None for ``x2(0)`` (no initial tracking error), else the value.
    """

    dt: float
    dx1d0: float | None = None

    @property
    def name(self) -> str:
        init = "x1d'(0) = x2(0)" if self.dx1d0 is None else f"x1d'(0) = {self.dx1d0:g}"
        return f"dt {self.dt:g}, {init}"


#: The choices every deterministic claim is decided over; the first is the figures'.
#: ``x1d(0) = x1(0)`` in all (with ``x1d(0) = 0`` Theorem 1 is singular within 0.09 s,
#: reported among the facts); the law at every RK4 stage is not among them: the kernel
#: holds the input over each step (docs/reproduce.md).
CHOICES = tuple(Choice(dt, d) for d in (None, 0.0) for dt in (1e-4, 5e-4, 1e-3))


def agreement(margins) -> tuple[str, float]:
    """Verdict of a deterministic claim from its signed margins, one per choice: ``holds``
    if all are > 0, ``does not hold`` if all are < 0 (or not a number: the run broke
    down), else ``undecided``; the margin returned is the one nearest to deciding against
    the verdict (for ``undecided``, the one furthest against the claim)."""
    m = np.asarray(margins, dtype=float)
    if m.size == 0:
        raise ValueError("agreement needs at least one margin")
    m = np.where(np.isfinite(m), m, -np.inf)
    if np.all(m > 0):
        return HOLDS, float(np.min(m))
    if np.all(m < 0):
        return FAILS, float(np.max(m))
    return UNDECIDED, float(np.min(m))


def fraction_gap(k_low: int, n_low: int, k_high: int, n_high: int) -> tuple[str, float]:
    """Verdict that fraction ``k_high / n_high`` is above ``k_low / n_low``, from their 95%
    Wilson intervals: ``holds`` if the intervals are disjoint that way, ``does not hold``
    if disjoint the other way, ``undecided`` if they overlap. The margin is the gap
    ``low(high) - high(low)`` when it holds, ``-(low(low) - high(high))`` when it does not,
    and the signed difference of the fractions when undecided."""
    from ..analysis.stats import wilson_interval

    lo_a, hi_a = wilson_interval(int(k_low), int(n_low))
    lo_b, hi_b = wilson_interval(int(k_high), int(n_high))
    if lo_b > hi_a:
        return HOLDS, lo_b - hi_a
    if hi_b < lo_a:
        return FAILS, hi_b - lo_a
    return UNDECIDED, k_high / n_high - k_low / n_low


def chain(verdicts: list[tuple[str, float]]) -> tuple[str, float]:
    """Verdict of a claim made of steps (a monotone trend): ``holds`` if every step holds,
    ``does not hold`` if one step does not, else ``undecided``; the margin of the step that
    decided it (the weakest holding step, the strongest failing one, the undecided step
    furthest against the claim)."""
    if not verdicts:
        raise ValueError("chain needs at least one step")
    fails = [m for v, m in verdicts if v == FAILS]
    if fails:
        return FAILS, min(fails)
    if all(v == HOLDS for v, _ in verdicts):
        return HOLDS, min(m for _, m in verdicts)
    return UNDECIDED, min(m for v, m in verdicts if v == UNDECIDED)


def chatter(traj, window: float = WINDOW) -> list[float]:
    """Chattering amplitude of ``x1..x4``: half the peak-to-peak over the last ``window``
    (fraction) of the recorded run [rad, rad/s]; NaN for a run that broke down."""
    if not traj.ok:
        return [float("nan")] * 4
    t = traj.t
    tail = traj.x[t >= t[-1] - window * (t[-1] - t[0]) - 1e-12, :4]
    return [float(v) for v in 0.5 * (tail.max(axis=0) - tail.min(axis=0))]


def settling(traj, tol: float = TOL) -> dict:
    """The settling and chatter of a run: ``settling_time`` (angles, [s] or None),
    ``chatter`` (4 amplitudes), ``chattering`` (names of the coordinates above ``tol``; none
    for a run that broke down) and ``settled`` (angles settled and no coordinate
    chattering)."""
    ts = traj.settling_time if traj.ok else None
    amp = chatter(traj)
    above = [f"x{i + 1}" for i, a in enumerate(amp) if a > tol]
    return {
        "settling_time": ts,
        "chatter": amp,
        "chattering": above,
        "settled": ts is not None and not above,
    }


def settled_from_ripple(status: str, settling_time, ripple, tol: float = TOL) -> str:
    """The settled verdict of a rate-sweep row (``hsmc.sim.hardware.rate_sweep``): its
    ``ripple`` is the peak-to-peak of x1..x4 over the sweep's final window [rad, rad/s], so
    the chattering amplitude is half of it. Returns ``"yes"``, ``"no: x2, x4 chatter"``,
    ``"no: angles"`` (not settled) or ``"no: STATUS"`` for a run that broke down."""
    if status not in ("converged", "finished") or ripple is None:
        return f"no: {status}"
    above = [f"x{i + 1}" for i, r in enumerate(ripple) if r / 2 > tol]
    if above:
        return f"no: {', '.join(above)} chatter"
    return "yes" if settling_time is not None else "no: angles"


def describe(st: dict, tol: float = TOL) -> str:
    """One line: ``angles settled at 0.41 s; chatter amplitude x1..x4 = ...; x4 chatter
    above 0.01`` (or that the run broke down)."""
    if all(np.isnan(st["chatter"])):
        return "the run broke down: no settling, no chatter"
    ts = (
        "angles not settled"
        if st["settling_time"] is None
        else (f"angles settled at {st['settling_time']:.3g} s")
    )
    amp = ", ".join(f"{a:.2g}" for a in st["chatter"])
    tail = f"; {', '.join(st['chattering'])} chatter above {tol:g}" if st["chattering"] else ""
    return f"{ts}; chatter amplitude x1..x4 = {amp}{tail}"

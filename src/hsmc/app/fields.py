"""The tuning page's fields as typed, turned into the library's objects or per-field errors.

The page keeps every field as the text (or number) the user entered in a :class:`Fields`;
:func:`build` turns them into a :class:`Setup` (system, controller, initial state, the
simulation's options) through the same library calls the CLI makes, so a bad value gets the
library's own message (the one ``hsmc simulate`` prints), keyed by the field it belongs to.
No Panel here: the page (``page.py``) is a view of these functions and tests call them
directly.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from functools import lru_cache

from .. import control, design, systems
from ..control.controller import parse_singular_policy
from ..sim import check_x0
from ..sim import disturbance as disturbances
from ..sim.board import load
from ..sim.imperfections import from_options
from ..sim.simulate import steps

#: How the inner loop is given: eigenvalues of A_nominal (10) placed, or (alpha, c1, c2).
INNER_MODES = ("poles", "alpha, c1, c2")
INNER_GAINS = ("alpha", "c1", "c2")
SWITCH_KINDS = ("sgn", "sat", "tanh")
VELOCITY = ("measured", "difference")
IMPERFECTION_FIELDS = (
    "noise", "counts_per_rev", "velocity", "delay", "u_max", "tau", "seed", "torque_noise"
)  # fmt: skip


@dataclass(frozen=True)
class Fields:
    """Everything the page lets a user set, as entered (text for typed fields).

    Attributes
    ----------
    system, controller : str
        Names as ``hsmc simulate`` takes them.
    inner : {"poles", "alpha, c1, c2"}
        Whether ``alpha, c1, c2`` come from placing ``poles`` or from ``gains``.
    poles : tuple of 3 float
        Wanted eigenvalues of ``A_nominal`` (10) (real).
    gains : dict
        Gain name -> text, for every parameter of the controller.
    switch, eps : str
        Switching function (``sgn``, ``sat``, ``tanh``) and its boundary layer.
    mu2 : str
        Bound on ``|d d2/d x3|`` for the robust conditions (45).
    disturbance, disturbance_params : str
        A disturbance name and its ``k=v,k=v`` parameters (the CLI's ``NAME:k=v``).
    x0 : tuple of 4 str
        Initial plant state ``[x1, x2, x3, x4]`` [rad, rad/s, rad, rad/s].
    t_final, dt, control_period : str
        Horizon [s], RK4 step [s], controller period [s] (empty: ``dt``).
    noise, counts_per_rev, velocity, delay, u_max, tau, seed, torque_noise : str
        The board's imperfections (:class:`hsmc.sim.imperfections.Imperfections`), as the
        CLI's ``--noise`` (one or 4 comma-separated), ``--counts-per-rev`` (empty: exact),
        ``--velocity``, ``--delay`` [samples], ``--u-max`` (the torque limit; empty: none),
        ``--tau`` [s], ``--seed``, ``--torque-noise`` [input unit].
    anti_windup : bool
        Whether the law is told the torque limit (``u_max`` or the board's) and conditions
        its desired trajectory on it: on by default, as the CLI's ``--u-max`` and
        ``--board`` (docs/hardware.md, "One meaning of --u-max"); off: the actuator alone
        saturates (``--no-anti-windup``). Without any limit there is nothing to tell and it
        does nothing (the page greys the box out, :func:`limit_given`).
    singular_policy : str
        ``stop`` (the paper's law) or ``bound:DELTA`` (``--singular-policy``).
    board : str
        A board preset (:func:`hsmc.sim.board.presets`, the CLI's ``--board``), or empty for
        none: the board sets the sensors, the estimator, the rate and the actuator, so the
        imperfection fields and ``control_period`` must then keep their defaults, and the
        law is told the board's limit (with the anti-windup, unless ``anti_windup`` is off)
        as ``hsmc simulate --board`` does.
    """

    system: str = "pendubot"
    controller: str = "pfl-smc"
    inner: str = "poles"
    poles: tuple = (-7.0, -8.0, -9.0)
    gains: dict = field(default_factory=dict)
    switch: str = "sat"
    eps: str = "0.05"
    mu2: str = "0"
    disturbance: str = "none"
    disturbance_params: str = ""
    x0: tuple = ("0.4", "0.2", "-0.55", "0.2")
    t_final: str = "10"
    dt: str = "1e-4"
    control_period: str = ""
    noise: str = "0"
    counts_per_rev: str = ""
    velocity: str = "measured"
    delay: str = "0"
    u_max: str = ""
    tau: str = "0"
    seed: str = "0"
    torque_noise: str = "0"
    anti_windup: bool = True
    singular_policy: str = "stop"
    board: str = ""


def defaults(system: str = "pendubot", controller: str = "pfl-smc", base: Fields | None = None):
    """``base`` (default: a fresh :class:`Fields`) with the gains and the initial state of
    ``controller`` on ``system`` (hsmc's defaults, the paper's where it gives them)."""
    spec = control.REGISTRY[controller]
    gains = dict(spec.defaults.get(system, {}))
    x0 = control.paper_x0(system, controller)
    out = replace(
        base or Fields(),
        system=system,
        controller=controller,
        gains={k: _fmt(gains[k]) if k in gains else "" for k in spec.parameters},
        x0=tuple(_fmt(v) for v in x0),
    )
    if not spec.uses_switch:
        out = replace(out, switch="sgn")
    return out


def _fmt(v: float) -> str:
    return f"{float(v):.6g}"


class Invalid(ValueError):
    """Some fields are bad: ``errors`` maps each field's key to the message for it.

    Keys: the :class:`Fields` attribute names, ``"gain:NAME"`` for a gain, ``"x0:I"`` for one
    coordinate of the initial state.
    """

    def __init__(self, errors: dict):
        self.errors = dict(errors)
        super().__init__("; ".join(f"{k}: {v}" for k, v in self.errors.items()))


@dataclass
class Setup:
    """A valid page: the library's objects for one run.

    Attributes
    ----------
    system : MechanicalSystem
    controller : Controller
    x0 : ndarray, shape (4,)
    options : dict
        Keyword arguments of :func:`hsmc.sim.simulate` (``t_final``, ``dt``,
        ``control_period``, ``disturbance``, ``imperfections``, ``board``: a
        :class:`hsmc.sim.board.BoardRecord` or None).
    mu2 : float
    inner : tuple of 3 float or None
        ``(alpha, c1, c2)`` when the controller has the paper's inner loop.
    placements : list of Placement
        Every real solution of the placement (poles mode), the chosen one first.
    """

    system: object
    controller: object
    x0: object
    options: dict
    mu2: float = 0.0
    inner: tuple | None = None
    placements: list = field(default_factory=list)


def number(key: str, text, *, integer: bool = False) -> float:
    """``text`` as a finite number (an int with ``integer``), or a ValueError naming it."""
    s = str(text).strip()
    try:
        v = float(s)
    except ValueError:
        raise ValueError(f"{key} = {s!r} is not a number") from None
    if not math.isfinite(v):
        raise ValueError(f"{key} = {s!r}: the value must be finite")
    if integer:
        if v != int(v):
            raise ValueError(f"{key} = {s!r} must be a whole number")
        return int(v)
    return v


def build(f: Fields) -> Setup:
    """The library's objects for the page's fields.

    Raises
    ------
    Invalid
        With one message per bad field (every field is checked, not only the first bad one).
    """
    errors: dict[str, str] = {}

    def attempt(key, fn):
        try:
            return fn()
        except ValueError as e:
            errors.setdefault(key, str(e))
            return None

    system = attempt("system", lambda: systems.get(f.system))
    if system is None:
        raise Invalid(errors)
    spec = control.REGISTRY.get(f.controller)
    if spec is None:
        errors["controller"] = f"unknown controller {f.controller!r}; accepted: {control.names()}"
        raise Invalid(errors)

    gains = {}
    for name in spec.parameters:
        text = f.gains.get(name, "")
        if name in INNER_GAINS and f.inner == "poles":
            continue  # placed below
        if str(text).strip() == "":
            continue  # the controller's default (or its error naming what is missing)
        v = attempt(f"gain:{name}", lambda n=name, t=text: number(n, t))
        if v is not None:
            gains[name] = v

    placements = []
    has_inner = all(k in spec.parameters for k in INNER_GAINS)
    if has_inner and f.inner == "poles":
        placements = attempt("poles", lambda: place(system, f.poles)) or []
        if placements:
            gains.update(alpha=placements[0].alpha, c1=placements[0].c1, c2=placements[0].c2)

    switch = "sgn" if f.switch == "sgn" else f"{f.switch}:{str(f.eps).strip()}"
    if spec.uses_switch and attempt("eps", lambda: control.Switch.parse(switch)) is None:
        switch = "sgn"  # still check the gains below
    if not spec.uses_switch:
        switch = "sgn"
    mu2 = attempt("mu2", lambda: _nonnegative("mu2", f.mu2))
    x0 = []
    for i, text in enumerate(f.x0):
        x0.append(attempt(f"x0:{i}", lambda i=i, t=text: number(f"x{i + 1}", t)))
    t_final = attempt("t_final", lambda: number("t_final", f.t_final))
    dt = attempt("dt", lambda: number("dt", f.dt))
    period = None
    if str(f.control_period).strip():
        period = attempt("control_period", lambda: number("control_period", f.control_period))
    board = _board(f, attempt)
    grid = None
    if None not in (t_final, dt) and not errors.get("control_period"):
        rate = period if board is None else board.period
        grid = attempt("dt" if board is not None else "t_final", lambda: steps(t_final, dt, rate))
    dist_text = f.disturbance + (f":{f.disturbance_params}" if f.disturbance_params.strip() else "")
    dist = attempt("disturbance_params", lambda: disturbances.parse(dist_text))
    imp = _imperfections(f, attempt, errors)
    if board is not None:
        imp = None  # the board's pipeline (refused above beside the fields that set one)
    if imp is not None and grid is not None and imp.delay > grid[1]:
        # sized before anything is allocated: a delay line longer than the run is no board
        errors["delay"] = (
            f"delay = {imp.delay} samples is longer than the run ({grid[1]} samples of "
            f"{grid[2]:g} s): at most {grid[1]}"
        )
        imp = None

    law_options = _law_options(f, spec, imp, attempt, board)
    controller = None
    if not any(k.startswith("gain:") or k in ("poles", "singular_policy") for k in errors):
        controller = attempt(
            "controller",
            lambda: control.get(f.controller, system, switch=switch, **gains, **law_options),
        )
        if controller is None:
            _route_gain_error(errors, spec.parameters, f.inner)
    if None not in x0:
        attempt("x0:0", lambda: check_x0(x0))
    if errors:
        raise Invalid(errors)
    inner = tuple(controller.gains[k] for k in INNER_GAINS) if has_inner else None
    if inner is not None and f.inner != "poles":
        # the design checks raise for a design with the equilibrium on the singular set
        attempt("gain:alpha", lambda: design.check(system, *inner, mu2))
        if errors:
            raise Invalid(errors)
    options = dict(t_final=t_final, dt=dt, control_period=period, disturbance=dist,
                   imperfections=imp, board=board)  # fmt: skip
    return Setup(system, controller, check_x0(x0), options, mu2, inner, placements)


def _nonnegative(key, text) -> float:
    v = number(key, text)
    if v < 0:
        raise ValueError(f"{key} must be a finite number >= 0, got {v:g}")
    return v


def place(system, poles) -> list:
    """Placements of ``poles`` (10), positive ones first; a ValueError when none is positive."""
    wanted = design.check_poles(list(poles), 3, stable=True)
    placements = _placements(system, tuple(wanted))
    good = [p for p in placements if p.positive]
    if not good:
        found = "; ".join(f"alpha={p.alpha:.6g}, c1={p.c1:.6g}, c2={p.c2:.6g}" for p in placements)
        raise ValueError(
            f"no placement of {[f'{complex(p).real:g}' for p in wanted]} on {system.name} has "
            f"positive alpha, c1, c2; real solutions: {found or 'none'}"
        )
    return good + [p for p in placements if not p.positive]  # a new list: the cache's stays


@lru_cache(maxsize=512)
def _placements(system, poles: tuple) -> tuple:
    """``hsmc.design.place`` (an exact Groebner solve, the slowest step of a refresh),
    remembered per system object (``systems.get`` returns one per name) and poles: a slider
    moved back and forth reuses it. A ValueError is not remembered."""
    return tuple(design.place(system, list(poles)))


def _imperfections(f: Fields, attempt, errors: dict):
    """The board's imperfections, each field checked alone by the library (so every bad
    one gets its own message), then all together; None when none is asked for."""
    text = {k: str(getattr(f, k)).strip() for k in IMPERFECTION_FIELDS}
    values = {"velocity": text["velocity"]}
    for key in IMPERFECTION_FIELDS:
        if key == "velocity":
            continue
        if not text[key] and key in ("noise", "counts_per_rev", "u_max"):
            values[key] = None  # not asked for
            continue
        whole = key in ("counts_per_rev", "delay", "seed")
        value = text[key] if key == "noise" else attempt(key, lambda k=key, w=whole: number(
            k, text[k], integer=w))  # fmt: skip
        if key not in errors:
            values[key] = value
            attempt(key, lambda k=key, v=value: from_options(**{k: v}))
    attempt("velocity", lambda: from_options(velocity=values["velocity"]))
    if any(k in errors for k in IMPERFECTION_FIELDS):
        return None
    return from_options(**values)


def _board(f: Fields, attempt):
    """The board preset chosen (None for none), or None with the error on ``board``: an
    unknown name, or fields the board sets changed from their defaults (as ``hsmc simulate
    --board`` refuses the options it sets)."""
    name = str(f.board).strip()
    if not name:
        return None
    blank = Fields()
    clash = [k for k in ("control_period", *IMPERFECTION_FIELDS) if k != "seed"
             and str(getattr(f, k)).strip() != str(getattr(blank, k))]  # fmt: skip
    if clash:
        return attempt("board", lambda: _raise(
            f"board {name!r} sets the sensors, the estimator, the rate and the actuator: "
            f"clear {', '.join(clash)} (or choose no board)"))  # fmt: skip
    rec = attempt("board", lambda: load(name))
    seed = str(f.seed).strip()
    if rec is not None and seed not in ("", "0"):
        # another draw of the board's noise, as the CLI's --seed
        value = attempt("seed", lambda: number("seed", seed, integer=True))
        rec = None if value is None else replace(rec, seed=value)
    return rec


def limit_given(f: Fields) -> bool:
    """Whether the fields give a torque limit the law could be told: ``u_max`` typed, or a
    board whose actuator has one (what the anti-windup box acts on)."""
    if str(f.u_max).strip():
        return True
    name = str(f.board).strip()
    if not name:
        return False
    try:
        return load(name).u_max is not None
    except ValueError:
        return False  # the board's own error is shown on its field


def _law_options(f: Fields, spec, imp, attempt, board=None) -> dict:
    """The controller's own options, as ``hsmc simulate`` sets them: the actuator's limit
    (``u_max``, or the board's) saturates the law and, with ``anti_windup`` (the default,
    the CLI's), the law is told it and conditions zeta on it; without a limit there is
    nothing to tell."""
    if not spec.limits:
        return {}
    policy = str(f.singular_policy).strip() or "stop"
    attempt("singular_policy", lambda: parse_singular_policy(policy))
    out = {"singular_policy": policy}
    limit = board.u_max if board is not None else None if imp is None else imp.u_max
    if limit is not None and f.anti_windup:
        out.update(u_max=limit, anti_windup=True)
    return out


def _raise(message):
    raise ValueError(message)


def _route_gain_error(errors: dict, names, inner_mode) -> None:
    """Move the controller's message to the field it names, if it names one."""
    message = errors.get("controller", "")
    m = re.search(r"\bgain (\w+)", message)
    if m and m.group(1) in names:
        inner = m.group(1) in INNER_GAINS and inner_mode == "poles"
        errors["poles" if inner else f"gain:{m.group(1)}"] = errors.pop("controller")
    elif message.startswith("singular policy"):
        errors["singular_policy"] = errors.pop("controller")
    elif message.startswith(("u_max", "anti_windup")):
        errors["u_max"] = errors.pop("controller")

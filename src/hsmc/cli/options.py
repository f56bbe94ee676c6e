"""Options and arguments shared by the ``hsmc`` commands: one spelling, one help text.

Every command module imports its common options from here (``Annotated`` aliases for typer),
so ``--x0``, ``--param``, ``--switch`` ... read the same everywhere. The accepted names are
written out here (importing the registries would load numba and sympy for ``--help``);
``tests/cli/test_options.py`` checks them against ``hsmc.control.names()``,
``hsmc.systems.names()``, ``hsmc.sim.disturbance.NAMED`` and ``hsmc.sim.estimators.KINDS``:
add a new name here too.
"""

from __future__ import annotations

from typing import Annotated

import typer

from ..inputs import seed_value

#: Built-in systems (``hsmc.systems.names()``).
SYSTEMS = (
    "pendubot",
    "furuta",
    "quadrotor-stand",
    "acrobot",
    "cart-pole",
    "inertia-wheel",
    "tora",
    "crane",
)
#: Controllers (``hsmc.control.names()``).
CONTROLLERS = ("pfl-smc", "smc-smc", "lqr", "switching", "classic-hsmc")
#: Controllers with a switching function (``LawSpec.uses_switch``); the others take none.
SWITCHED_CONTROLLERS = ("pfl-smc", "smc-smc", "classic-hsmc")
#: Forms of the switching function (``hsmc.control.Switch.parse``).
SWITCH_FORMS = "sgn | sat:EPS | tanh:EPS"
#: Named disturbances and their parameters (``hsmc.sim.disturbance.NAMED``).
DISTURBANCES = {
    "none": (),
    "paper-sin": ("amplitude",),
    "paper-varying": ("amplitude", "frequency"),
    "constant": ("d1", "d2"),
    "pulses": ("width", "time", "a1", "a2"),
}
#: Estimators of the rates x2, x4 (``hsmc.sim.estimators.KINDS``: what a board's
#: ``[estimator] kind`` and ``--velocity`` accept).
ESTIMATORS = ("measured", "difference", "filtered", "levant", "kalman", "luenberger")


def _names(names) -> str:
    return " | ".join(names)


def _disturbance_help() -> str:
    forms = ", ".join(
        name + (":" + ",".join(f"{p}=V" for p in params) if params else "")
        for name, params in DISTURBANCES.items()
    )
    return (
        f"disturbance d1, d2 added to the plant's accelerations x2', x4' (the paper's (4)): "
        f"{forms} (parameters optional) [rad/s^2, m/s^2 for a position coordinate]"
    )


SystemArg = Annotated[str, typer.Argument(help=f"the system: {_names(SYSTEMS)}")]
ControllerOpt = Annotated[
    str | None,
    typer.Option(
        metavar="NAME",
        help=f"the controller: {_names(CONTROLLERS)} (default pfl-smc, or the --gains file's)",
    ),
]
SwitchOpt = Annotated[
    str | None,
    typer.Option(
        metavar="SWITCH",
        help=f"switching function of {', '.join(SWITCHED_CONTROLLERS)}: {SWITCH_FORMS} "
        "(EPS: boundary layer width) [default: sgn; roa and sweep: sat:0.05; none for "
        "lqr and switching]",
    ),
]
DisturbanceOpt = Annotated[str, typer.Option(metavar="NAME[:K=V,...]", help=_disturbance_help())]
ParamOpt = Annotated[
    list[str] | None,
    typer.Option(metavar="NAME=VALUE", help="a gain or a system parameter (repeatable)"),
]
X0Opt = Annotated[
    tuple[float, float, float, float] | None,
    typer.Option(
        metavar="X1 X2 X3 X4",
        help="initial plant state, four numbers separated by spaces [rad, rad/s, rad, rad/s] "
        "(default: the paper's)",
    ),
]
TFinalOpt = Annotated[float, typer.Option(help="horizon [s]")]
DtOpt = Annotated[float, typer.Option(help="fixed RK4 step [s]")]
ControlPeriodOpt = Annotated[
    float | None,
    typer.Option(help="sampled-data: controller period [s], a multiple of dt (default dt)"),
]


def checked_seed(value: int) -> int:
    """``--seed`` through the one seed validator (:func:`hsmc.inputs.seed_value`), refused
    (exit 2) before the command starts."""
    try:
        return seed_value(value)
    except ValueError as e:
        raise typer.BadParameter(str(e)) from None


SeedOpt = Annotated[
    int, typer.Option(help="seed of the random draws (numpy default_rng)", callback=checked_seed)
]
JsonOpt = Annotated[bool, typer.Option("--json", help="print one JSON object")]
PlotOpt = Annotated[
    str | None, typer.Option(help="write a plot to this file (.png, .svg, .pdf)", metavar="FILE")
]
ProgressOpt = Annotated[bool, typer.Option(help="progress bar on stderr")]
OverwriteOpt = Annotated[
    bool,
    typer.Option(help="replace existing output files (without it an existing file is refused)"),
]

# The board's imperfections (hsmc.sim.hardware), shared by simulate, rate-sweep and codegen.
NoiseOpt = Annotated[
    str | None,
    typer.Option(
        help="measurement noise std: one value or X1,X2,X3,X4 [rad, rad/s, rad, rad/s] (seeded)"
    ),
]
CountsOpt = Annotated[
    int | None,
    typer.Option(help="encoder counts per revolution of the angles x1, x3 (quantization)"),
]
VelocityOpt = Annotated[
    str,
    typer.Option(
        help=f"estimator of the rates x2, x4: {_names(ESTIMATORS)} (measured: the rates as "
        "sensed; the others from the measured angles, with their default parameters: "
        "set them in a --board file's [estimator]; docs/hardware.md)"
    ),
]
DelayOpt = Annotated[int, typer.Option(help="measurement delay [controller samples]")]
#: The one meaning of ``--u-max`` in every command (simulate, roa, rate-sweep, tune, codegen;
#: docs/hardware.md, "One meaning of --u-max"): the actuator saturates at it (codegen: the C
#: clamps there) and the law is told it, its anti-windup acting (``LimitAntiWindupOpt``
#: turns that off); :func:`hsmc.cli.setup.law_limit` builds the law's options from both.
UMaxOpt = Annotated[
    float | None,
    typer.Option(
        "--u-max",
        help="the actuator's limit |u| <= U_MAX [input unit: N m for a torque]: the actuator "
        "saturates there (codegen: the C clamps there) and the law is told it, its "
        "anti-windup acting (laws without a "
        "limit of their own, lqr and switching: the actuator alone); see --no-anti-windup",
    ),
]
TauOpt = Annotated[float, typer.Option(help="first-order actuator lag time constant [s]")]
NoiseSeedOpt = Annotated[
    int, typer.Option("--seed", help="seed of the measurement noise", callback=checked_seed)
]
PlantParamOpt = Annotated[
    list[str] | None,
    typer.Option(
        metavar="NAME=VALUE", help="true plant parameter differing from the model (repeatable)"
    ),
]

__all__ = [
    "CONTROLLERS",
    "DISTURBANCES",
    "SWITCHED_CONTROLLERS",
    "SWITCH_FORMS",
    "SYSTEMS",
    "ControlPeriodOpt",
    "ControllerOpt",
    "CountsOpt",
    "DelayOpt",
    "DisturbanceOpt",
    "ESTIMATORS",
    "DtOpt",
    "JsonOpt",
    "LimitAntiWindupOpt",
    "NoiseOpt",
    "NoiseSeedOpt",
    "OverwriteOpt",
    "ParamOpt",
    "PlantParamOpt",
    "PlotOpt",
    "ProgressOpt",
    "SeedOpt",
    "SwitchOpt",
    "SystemArg",
    "TFinalOpt",
    "TauOpt",
    "UMaxOpt",
    "VelocityOpt",
    "X0Opt",
    "checked_seed",
]

#: The law's singular policy and gains file (simulate, roa, tune, codegen, benchmark).
SingularPolicyOpt = Annotated[
    str | None,
    typer.Option(
        help="stop (the paper's law, default) | bound:DELTA (zeta's divisor kept at "
        "|alpha g2/g1 + 1| >= DELTA; docs/design.md)"
    ),
]
GainsOpt = Annotated[
    str | None,
    typer.Option(
        "--gains",
        help="gains FILE (JSON, as `hsmc tune --out` writes): controller, switch, gains and the "
        "plant they were made for (another plant is refused)",
    ),
]
#: The anti-windup beside ``UMaxOpt`` (simulate, roa, rate-sweep, tune, codegen): on by
#: default, so that a limit given is a limit the law knows.
LimitAntiWindupOpt = Annotated[
    bool,
    typer.Option(
        "--anti-windup/--no-anti-windup",
        help="with --u-max or a --board's limit: the law is told the limit and conditions its "
        "desired trajectory on the saturated input (docs/design.md); --no-anti-windup: the "
        "law is not told, the actuator alone saturates",
    ),
]

"""The registry of controllers: every kind ``get`` and the CLI know, by name (Theorems 1 and
2 here; the baselines register themselves in :mod:`.baselines`)."""

from __future__ import annotations

from ..design.defaults import DEFAULTS
from ..systems import as_system
from . import pfl_smc, smc_smc
from .controller import Controller, LawSpec

REGISTRY: dict[str, LawSpec] = {}


def _defaults_for(name):
    return {sysname: gains for (ctrl, sysname), (gains, _, _) in DEFAULTS.items() if ctrl == name}


def register(spec: LawSpec) -> LawSpec:
    """Add a kind of controller (by ``spec.name``) to those ``get`` and the CLI know."""
    REGISTRY[spec.name] = spec
    return spec


register(
    LawSpec(
        "pfl-smc",
        "Theorem 1: PFL-SMC (nominal)",
        pfl_smc.law,
        pfl_smc.PARAMETERS,
        positive=("alpha", "c1", "c2", "k", "k1", "k2"),
        defaults=_defaults_for("pfl-smc"),
        limits=True,
    )
)
register(
    LawSpec(
        "smc-smc",
        "Theorem 2: SMC-SMC (robust)",
        smc_smc.law,
        smc_smc.PARAMETERS,
        positive=("alpha", "c1", "c2", "k", "c_outer", "k_outer"),
        defaults=_defaults_for("smc-smc"),
        limits=True,
    )
)


def names() -> list[str]:
    """Names of the known controllers."""
    return list(REGISTRY)


def get(name: str, system, switch="sgn", singular_tol: float = 1e-3, **gains) -> Controller:
    """A controller by name for a system model; unspecified gains take the defaults.

    ``gains`` may also hold the options ``u_max``, ``anti_windup`` and ``singular_policy``
    of :class:`Controller`."""
    if name not in REGISTRY:
        raise ValueError(f"unknown controller {name!r}; accepted: {names()}")
    system = as_system(system)
    return Controller(REGISTRY[name], system, switch=switch, singular_tol=singular_tol, **gains)

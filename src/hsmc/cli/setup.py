"""What several commands build from their options: system and controller from names,
the board's imperfections, the plant-parameter check, and the singular-set report of a run.

Below every command module (``simulate``, ``roa``, ``codegen``, ``rate-sweep`` ... import it;
it imports none of them). hsmc's packages are imported inside the functions.
"""

from __future__ import annotations

from ._app import fail, warn
from .options import SWITCHED_CONTROLLERS


def switch_or_default(controller_name: str, switch: str | None, default: str = "sgn") -> str:
    """``switch`` as given, or the command's default for a controller with a switching
    function and ``"sgn"`` (none) for one without: a default never makes a choice fail."""
    if switch is not None:
        return switch
    return default if controller_name in SWITCHED_CONTROLLERS else "sgn"


def split_params(system_name: str, controller_name: str, params: dict):
    """``params`` split into ``(system parameters, gains)``; ValueError for a name that is
    neither, listing what is accepted."""
    from .. import control, systems

    accepted = systems.parameter_names(system_name)  # lumped, then physical ones
    if controller_name not in control.names():
        raise ValueError(f"unknown controller {controller_name!r}; accepted: {control.names()}")
    spec = control.REGISTRY[controller_name]
    sys_params = {k: v for k, v in params.items() if k in accepted}
    gains = {k: v for k, v in params.items() if k in spec.parameters}
    unknown = sorted(set(params) - set(sys_params) - set(gains))
    if unknown:
        raise ValueError(
            f"unknown --param {unknown} for {system_name} with {controller_name}; accepted: "
            f"gains {list(spec.parameters)}, system parameters {accepted}"
        )
    return sys_params, gains


def build_setup(
    system_name: str,
    controller_name: str | None,
    params: dict,
    switch: str | None,
    singular_tol: float = 1e-3,
    *,
    gains_file: str | None = None,
    default_switch: str = "sgn",
    **options,
):
    """System and controller from CLI names; ``params`` may hold gains and system parameters.

    ``gains_file`` (``--gains FILE``, :func:`hsmc.control.gains_file.load_gains`) gives the
    controller, switch, gains and options; the command line's ``--param`` and options given
    (not None / False) override it. ``options``: ``u_max``, ``anti_windup``,
    ``singular_policy`` of :class:`hsmc.control.Controller`. A missing controller is
    ``pfl-smc``; a missing switch :func:`switch_or_default` with ``default_switch``. The
    system's changed parameters are checked (:func:`hsmc.systems.checks.check_physical`).

    The plant's parameters a gains file records must be the system's (after ``--param``):
    other parameters are refused (exit 2, both named), or only warned about when the
    differing ones were given by ``--param`` (the user asked for that plant).

    Returns ``(system, controller)`` or exits 2 with a clear error.
    """
    from .. import control, systems
    from ..systems.checks import check_physical

    try:
        from_file: dict = {}
        file_params = None
        if gains_file is not None:
            from ..control.gains_file import read_gains

            file_system, file_params, file_ctrl, file_switch, from_file = read_gains(gains_file)
            if file_system != system_name:
                raise ValueError(
                    f"--gains {gains_file} is for system {file_system!r}, not {system_name!r}"
                )
            if controller_name not in (None, file_ctrl):
                raise ValueError(
                    f"--gains {gains_file} is for controller {file_ctrl!r}, "
                    f"not --controller {controller_name!r}"
                )
            controller_name, switch = file_ctrl, switch or file_switch
        controller_name = controller_name or "pfl-smc"
        sys_params, gains = split_params(system_name, controller_name, params)
        spec = control.REGISTRY[controller_name]
        merged = {**from_file, **gains}
        merged.setdefault("singular_tol", singular_tol)
        merged.update({k: v for k, v in options.items() if v not in (None, False)})
        if not spec.limits and "u_max" in options:
            merged.pop("u_max", None)  # the board's limit alone (the law has none of its own)
            if options.get("u_max") is not None:  # nor an anti-windup to act with it
                merged.pop("anti_windup", None)
        system = systems.get(system_name, **sys_params)
        if sys_params:
            check_physical(system)
        if file_params is not None:
            _same_plant(gains_file, file_params, system, sys_params)
        ctrl = control.get(
            controller_name,
            system,
            switch=switch_or_default(controller_name, switch, default_switch),
            **merged,
        )
    except ValueError as e:
        fail(str(e))
    return system, ctrl


def _same_plant(gains_file, file_params: dict, system, given: dict) -> None:
    """Refuse (ValueError) a gains file made for other plant parameters than ``system``'s;
    only warn when every differing one was given on the command line (``given``)."""
    import math

    names = sorted(set(file_params) | set(system.params))
    differ = [
        k
        for k in names
        if k not in file_params
        or k not in system.params
        or not math.isclose(file_params[k], system.params[k], rel_tol=1e-12, abs_tol=0.0)
    ]
    if not differ:
        return

    def show(params):
        return ", ".join(f"{k}={params[k]:g}" if k in params else f"{k} absent" for k in differ)

    text = (
        f"--gains {gains_file} was made for {system.name} with {show(file_params)}; "
        f"this plant {system.name} has {show(system.params)}"
    )
    if all(k in given for k in differ):
        warn(text + " (as --param asks)")
        return
    raise ValueError(
        text + ": give --param NAME=VALUE for the plant the gains were made for, or gains "
        "made for this plant"
    )


def law_limit(u_max: float | None, anti_windup: bool, *, asked: bool = False) -> dict:
    """The options of :func:`build_setup` that tell the law the actuator's limit: the one
    meaning of ``--u-max`` (docs/hardware.md): ``{"u_max": U, "anti_windup": True}`` with a
    limit and the anti-windup on (the default), else the law is not told (``None, False``).

    ``asked``: ``--anti-windup`` was given on the command line; without any limit that is
    refused (exit 2) rather than ignored."""
    if u_max is None:
        if anti_windup and asked:
            fail(
                "--anti-windup needs an actuator limit: give --u-max U [input unit] or a "
                "--board whose [actuator] has u_max"
            )
        return {"u_max": None, "anti_windup": False}
    if not anti_windup:
        return {"u_max": None, "anti_windup": False}
    return {"u_max": float(u_max), "anti_windup": True}


#: What a board record sets, in the refusal of an option given beside ``--board``.
BOARD_SETS = "the sensors, the estimator, the rate and the actuator"


def board_record(board, clash=(), sets: str = BOARD_SETS):
    """The record of ``--board`` (a preset's name or a file; None without one), or exit 2:
    options the board sets given beside it (``clash``: their flags), or a bad board. The
    one reader of ``--board`` for every command."""
    if board is None:
        return None
    if clash:
        fail(f"--board {board} sets {sets}: give {', '.join(clash)} in the board file instead")
    # here, not at the top: importing hsmc.sim loads the engine (NumPy and the kernels'
    # modules), which `hsmc --help` and the commands without a board do not need
    from ..sim.board import load

    try:
        return load(board)
    except ValueError as e:
        fail(f"--board: {e}")


def given_on_command_line(ctx, name: str) -> bool:
    """Whether option ``name`` of the running command was typed (not its default)."""
    source = ctx.get_parameter_source(name) if ctx is not None else None
    return getattr(source, "name", None) == "COMMANDLINE"


def check_workers(workers: int | None) -> None:
    """``--workers`` of a local Dask cluster, one process each: refused (exit 2) outside
    ``[1, 4 x this machine's cores]`` before any process starts (more only slows the run)."""
    import os

    most = 4 * (os.cpu_count() or 1)
    if workers is not None and not 1 <= workers <= most:
        fail(
            f"--workers must be in [1, {most}] (4 processes per core of this machine, one "
            f"process each), got {workers}"
        )


def check_plant_params(system, plant_params: dict) -> dict:
    """The true plant (``--plant-param``) checked as :func:`build_setup` checks the model;
    returns its lumped parameters to run: those given, or (the pendubot's and Furuta's
    physical ones, all of them, as ``--param`` takes them) the lumped ones they map to."""
    from .. import systems
    from ..systems.checks import check_physical

    if not plant_params:
        return plant_params
    try:
        phys = systems.PHYSICAL.get(system.name)
        if phys is not None and set(plant_params) & (set(phys.units) - set(system.params)):
            true = systems.get(system.name, **plant_params)  # the map and its checks
            plant_params = dict(true.params)
        check_physical(system.with_params(**plant_params))
    except ValueError as e:
        fail(f"--plant-param: {e}")
    return plant_params


def imperfections(noise, counts_per_rev, velocity, delay, u_max, tau, seed):
    """The CLI's imperfection options as ``Imperfections`` (None: none asked), or exit 2."""
    from ..sim import hardware

    try:
        return hardware.from_options(noise, counts_per_rev, velocity, delay, u_max, tau, seed)
    except ValueError as e:
        fail(str(e))


def closest_approach(system, controller, traj, margin: float = 0.2) -> dict | None:
    """How close a run came to the law's singular sets, measured on the states it reached.

    The two divisors ``alpha g2/g1 + 1`` and ``g1`` are evaluated on every recorded state;
    at the sample where each is smallest relative to its value at the equilibrium, the
    distance in the ``(x1, x3)`` plane [rad] to that set is computed
    (:func:`hsmc.design.singular.nearest_singular`, searched within ``margin``).

    Returns
    -------
    dict or None
        ``set``, ``distance`` [rad] (``inf``: farther than ``margin``), ``t`` [s], ``state``
        (x1..x4 there); None for a law without ``alpha`` (no such sets).
    """
    import numpy as np

    from ..design.singular import nearest_singular, singular_terms

    alpha = controller.gains.get("alpha")
    if alpha is None:
        return None
    x = np.asarray(traj.x[:, :4], float)
    x = x[np.all(np.isfinite(x), axis=1)]
    if not len(x):
        return None
    den, g1 = singular_terms(system, alpha, x)
    den0, g10 = singular_terms(system, alpha, np.zeros(4))
    candidates = set()
    for values, ref in ((den, den0), (g1, g10)):
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.abs(np.asarray(values, float) / (ref if ref else 1.0))
        rel = np.where(np.isfinite(rel), rel, np.inf)
        candidates.add(int(np.argmin(rel)))
    best = None
    for k in sorted(candidates):  # often one sample for both divisors: searched once
        for point in nearest_singular(system, alpha, x[k], window=margin, n=41):
            if best is None or point.distance < best[0].distance:
                best = (point, k)
    point, k = best
    return {
        "set": point.set,
        "distance": point.distance,
        "t": float(traj.t[: len(traj.x)][k]) if len(x) == len(traj.t) else None,
        "state": [float(v) for v in x[k]],
    }


#: A run that comes closer than this [rad, in (x1, x3)] to a singular set is warned about;
#: :func:`closest_approach` searches within ``SEARCH`` of the states reached.
WARN_MARGIN, SEARCH = 0.05, 0.2


def warn_singular_approach(system, controller, traj) -> dict | None:
    """Warn when the run itself came within :data:`WARN_MARGIN` of a singular set (from the
    states it reached, not from its initial state alone); a run that ended singular says so
    in its reason instead. Returns :func:`closest_approach` (searched within ``SEARCH``)."""
    near = closest_approach(system, controller, traj, SEARCH)
    if near is not None and near["distance"] < WARN_MARGIN and traj.status != "singular":
        when = "" if near["t"] is None else f" at t = {near['t']:.3g} s"
        warn(
            f"the run came within {near['distance']:.3g} rad (in x1, x3) of the singular set "
            f"{near['set']}{when}, state {[round(v, 4) for v in near['state']]}: the law's "
            "gain grows without bound there"
        )
    return near


def build_loops_ahead() -> None:
    """Let this command build the ahead-of-time loop where it is missing
    (:data:`hsmc.sim.kernel_cache.BUILD_AOT`): a command is a fresh process, which the
    library spares numba (built once: from the shipped IR in about half a second for a
    built-in system, :mod:`hsmc.sim.shipped_loops`, else by numba beside its own compile)."""
    # here, not at the top: the engine's modules, which `hsmc --help` does not need
    from ..sim import kernel_cache

    kernel_cache.BUILD_AOT = True

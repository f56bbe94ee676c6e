"""A controller's gains as a JSON file: what ``hsmc tune --out`` writes and ``--gains FILE`` reads.

The file is parsed as JSON (never evaluated) and validated: a known controller, names it
takes, finite numbers. Layout (``format`` and ``version`` identify it)::

    {"format": "hsmc-gains", "version": 1, "system": "pendubot",
     "params": {"theta1": 0.034, ..., "g": 9.81}, "controller": "pfl-smc",
     "switch": "sat:0.05",
     "gains": {"alpha": 0.619, ..., "u_max": 2.6, "anti_windup": true,
               "singular_policy": "stop", "singular_tol": 0.001},
     "note": {...}}

``gains`` holds the law's parameters (the names ``--param`` takes) and the controller's
options (``u_max``, ``anti_windup``, ``singular_policy``, ``singular_tol``), so that
``control.get(controller, system, switch=switch, **gains)`` rebuilds the controller.
``params`` are the parameters of the plant the gains were made for (the controller's
model): ``--gains`` on a plant with other parameters is refused (a file written before
``params`` was recorded has none, and is taken for any plant of its system).

The file is read by :func:`hsmc.files.read_json` (a regular file of at most 1 MB, bounded
nesting, no overflowing numbers) and every number by :func:`hsmc.inputs.param_value`, the
validator of ``--param``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import NamedTuple

from ..files import FileRefused, read_json
from ..inputs import param_value

FORMAT, VERSION = "hsmc-gains", 1
#: Controller options a gains file may hold beside the law's parameters.
OPTIONS = ("u_max", "anti_windup", "singular_policy", "singular_tol")


def gains_dict(controller) -> dict:
    """The law's parameters and the non-default options of ``controller``."""
    out = dict(controller.gains)
    opts = controller.options
    if opts["u_max"] is not None:
        out["u_max"] = opts["u_max"]
    if opts["anti_windup"]:
        out["anti_windup"] = True
    if opts["singular_policy"] != "stop":
        out["singular_policy"] = opts["singular_policy"]
    if opts["singular_tol"] != 1e-3:
        out["singular_tol"] = opts["singular_tol"]
    return out


def save_gains(path, controller, *, note: dict | None = None) -> Path:
    """Write ``controller``'s system, law, switch and gains to ``path`` (JSON).

    Parameters
    ----------
    path : str or Path
        The file; an existing file is replaced only if it is an hsmc gains file.
    controller : Controller
    note : dict, optional
        Free JSON-serializable information kept under ``"note"`` (e.g. the objective).

    Returns
    -------
    Path
    """
    path = Path(path)
    if path.exists():
        if not path.is_file() or not _is_gains_file(path):
            raise ValueError(f"{path} exists and is not an hsmc gains file; not overwriting it")
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "system": controller.model.name,
        "params": {k: float(v) for k, v in controller.model.params.items()},
        "controller": controller.name,
        "switch": str(controller.switch),
        "gains": gains_dict(controller),
    }
    if note:
        doc["note"] = note
    path.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    return path


def _is_gains_file(path: Path) -> bool:
    try:
        doc = read_json(path, "gains file")
    except FileRefused:
        return False
    return isinstance(doc, dict) and doc.get("format") == FORMAT


class GainsFile(NamedTuple):
    """What a gains file holds (:func:`read_gains`)."""

    #: The system's name.
    system: str
    #: The plant's parameters the gains were made for (None: not recorded, an older file).
    params: dict | None
    #: The controller's name.
    controller: str
    #: ``"sgn"``, ``"sat:EPS"`` or ``"tanh:EPS"``.
    switch: str
    #: Law parameter -> float, and the options present (``u_max`` float, ``anti_windup``
    #: bool, ``singular_policy`` str, ``singular_tol`` float).
    gains: dict


def load_gains(path) -> tuple[str, str, str, dict]:
    """Read a gains file: ``(system_name, controller_name, switch, gains)`` of
    :func:`read_gains`."""
    f = read_gains(path)
    return f.system, f.controller, f.switch, f.gains


def read_gains(path) -> GainsFile:
    """Read and validate a gains file.

    Returns
    -------
    GainsFile

    Raises
    ------
    ValueError
        Naming the file and what is wrong: not a regular file, too large, not JSON, not an
        hsmc gains file, an unknown controller or gain name, a value that is not a finite
        number within :data:`hsmc.inputs.MAX_PARAM`.
    """
    from . import REGISTRY

    path = Path(path)
    try:
        doc = read_json(path, "gains file")
    except FileRefused as e:
        raise ValueError(str(e)) from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ValueError(f'gains file {path}: not an hsmc gains file (no "format": "{FORMAT}")')
    if doc.get("version") != VERSION:
        raise ValueError(
            f"gains file {path}: version {doc.get('version')!r}, this hsmc reads {VERSION}"
        )
    for key in ("system", "controller", "switch"):
        if not isinstance(doc.get(key), str):
            raise ValueError(f"gains file {path}: {key!r} must be a string")
    name = doc["controller"]
    if name not in REGISTRY:
        raise ValueError(
            f"gains file {path}: unknown controller {name!r}; accepted: {list(REGISTRY)}"
        )
    raw = doc.get("gains")
    if not isinstance(raw, dict):
        raise ValueError(f"gains file {path}: 'gains' must be an object of name -> value")
    params = REGISTRY[name].parameters
    unknown = sorted(set(raw) - set(params) - set(OPTIONS))
    if unknown:
        raise ValueError(
            f"gains file {path}: unknown name(s) {unknown} for {name}; accepted: "
            f"{list(params)} and the options {list(OPTIONS)}"
        )
    gains: dict = {}
    for k, v in raw.items():
        if k == "anti_windup":
            if not isinstance(v, bool):
                raise ValueError(f"gains file {path}: anti_windup must be true or false, got {v!r}")
        elif k == "singular_policy":
            if not isinstance(v, str):
                raise ValueError(f"gains file {path}: singular_policy must be a string, got {v!r}")
        elif isinstance(v, bool) or not isinstance(v, int | float):
            raise ValueError(f"gains file {path}: {k} = {v!r} is not a finite number")
        else:
            v = param_value(v, f"gains file {path}: {k}")
        gains[k] = v
    params = doc.get("params")
    if params is not None:
        if not isinstance(params, dict) or not all(isinstance(k, str) for k in params):
            raise ValueError(f"gains file {path}: 'params' must be an object of name -> value")
        params = {k: param_value(v, f"gains file {path}: params.{k}") for k, v in params.items()}
    return GainsFile(doc["system"], params, name, doc["switch"], gains)

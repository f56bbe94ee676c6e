"""The built-in systems' shipped design results: written with sympy, or checked (CI).

The files ``hsmc/design/cards/NAME.json`` and their SHA-256 pins in :mod:`.card_pins` are
what :mod:`.derived` loads for a built-in system at its nominal values. Run::

    python -m hsmc.design.shipped --write   # derive every built-in system with sympy, write
    python -m hsmc.design.shipped --check   # exit 1 naming each one that is stale

A command of its own (not in :mod:`.derived`, which ``hsmc.design`` imports): run as
``__main__`` it is not a second copy of a module the package already holds, and editing it
does not change the key of the results (the deriving code's source is part of it).
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

from .. import systems
from . import card_pins
from .derived import CARDS_DIR, DESIGN_FORMAT, _derive, _from_doc, _shipped, key_of

_COMMAND = "python -m hsmc.design.shipped"


def write_cards(names=None) -> list[str]:
    """Derive every built-in system's results at its nominal values with sympy and write
    them and :mod:`.card_pins`; the names written."""
    CARDS_DIR.mkdir(parents=True, exist_ok=True)
    pins, written = {}, []
    for name in names or systems.names():
        system = systems.get(name)
        doc = {"format": DESIGN_FORMAT, "key": key_of(system, shipped=True), **_derive(system)}
        if _from_doc(doc, system) is None:
            raise RuntimeError(f"derived design results of {name} fail their check")
        text = json.dumps(doc) + "\n"
        (CARDS_DIR / f"{name}.json").write_text(text, encoding="utf-8")
        pins[name] = hashlib.sha256(text.encode("utf-8")).hexdigest()
        written.append(name)
    pins = {**card_pins.PINS, **pins}
    card_pins.PINS.update(pins)  # this process loads what it wrote
    body = "".join(f'    "{k}": "{pins[k]}",\n' for k in sorted(pins))
    Path(card_pins.__file__).write_text(
        '"""SHA-256 of each built-in system\'s shipped design results '
        f"(``hsmc/design/cards/NAME.json``),\nwritten by ``{_COMMAND} "
        '--write``: a file whose bytes differ is not used."""\n\nPINS = {\n' + body + "}\n",
        encoding="utf-8",
    )
    return written


def check_cards(names=None) -> dict[str, str]:
    """Built-in system -> why its shipped results are not used (empty: all current)."""
    bad = {}
    for name in names or systems.names():
        if _shipped(systems.get(name)) is None:
            bad[name] = "missing, not the pinned file, stale, or failing its numeric check"
    return bad


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog=_COMMAND,
        description="Write the built-in systems' shipped design results, or check them.",
    )
    what = ap.add_mutually_exclusive_group(required=True)
    what.add_argument("--write", action="store_true", help="derive with sympy and write")
    what.add_argument("--check", action="store_true", help="exit 1 when one is stale")
    args = ap.parse_args(argv)
    if args.write:
        print(f"wrote the design results of {', '.join(write_cards())}")
        return 0
    bad = check_cards()
    for name, why in bad.items():
        print(f"stale design results of {name}: {why}")
    if bad:
        print(f"run: {_COMMAND} --write")
        return 1
    print("the shipped design results are current")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

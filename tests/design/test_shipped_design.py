"""The built-in systems' design results at their nominal values ship in the package: a first
design needs no sympy, a changed file is not used, and CI's check passes."""

import hashlib
import json
import os
import shutil
import subprocess
import sys

from hsmc import systems
from hsmc.design import card_pins, derived, shipped


def test_every_built_in_system_has_current_pinned_results():
    assert set(card_pins.PINS) == set(systems.names())
    assert shipped.check_cards() == {}
    for name in systems.names():
        data = (derived.CARDS_DIR / f"{name}.json").read_bytes()
        assert hashlib.sha256(data).hexdigest() == card_pins.PINS[name]


def test_first_design_from_an_empty_cache_imports_no_sympy(tmp_path):
    code = (
        "import sys; from hsmc import systems; from hsmc.design import linear, derived;"
        "s = systems.get('pendubot'); r = derived.derived(s);"
        "print(r.missing, sorted(m for m in ('sympy', 'scipy.optimize') if m in sys.modules))"
    )
    env = {**os.environ, "HSMC_CACHE_DIR": str(tmp_path / "empty")}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split("\n")[0] == "{} []"
    assert not (tmp_path / "empty").exists()


def test_a_changed_file_or_other_values_are_derived(tmp_path, monkeypatch):
    folder = tmp_path / "cards"
    shutil.copytree(derived.CARDS_DIR, folder)
    monkeypatch.setattr(derived, "CARDS_DIR", folder)
    monkeypatch.setenv("HSMC_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(derived, "_MEMORY", {})
    pend = systems.get("pendubot")
    good = derived._shipped(pend)
    assert good is not None
    doc = json.loads((folder / "pendubot.json").read_text())
    doc["entries"][0] = ["float", "1.5"]  # a wrong entry
    text = json.dumps(doc) + "\n"
    (folder / "pendubot.json").write_text(text)
    assert derived._shipped(pend) is None  # not the pinned file
    monkeypatch.setitem(card_pins.PINS, "pendubot", hashlib.sha256(text.encode()).hexdigest())
    assert derived._shipped(pend) is None  # re-pinned: the numeric check refuses it
    # another parameter value: not the shipped results (derived, then cached)
    other = pend.with_params(theta1=0.04)
    assert derived._shipped(other) is None
    assert derived.derived(pend).entries == good.entries  # derived again: the same trees

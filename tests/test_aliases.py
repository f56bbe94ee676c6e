"""hsmc 0.2's module paths still import in 0.3, each with a DeprecationWarning, as the module
that replaced it (docs/architecture.md, "Layers")."""

import importlib
import sys

import pytest

MOVED = {
    "hsmc.control.interop": "hsmc.interop",
    "hsmc.control.runtime": "hsmc.runtime",
    "hsmc.control.defaults": "hsmc.design.defaults",
    "hsmc.control.baselines.tuning": "hsmc.tune.baselines",
    "hsmc.design.tune": "hsmc.tune.search",
}


@pytest.mark.parametrize("old, new", MOVED.items())
def test_old_path_is_the_new_module_with_a_warning(old, new, monkeypatch):
    monkeypatch.delitem(sys.modules, old, raising=False)
    with pytest.warns(DeprecationWarning, match=f"{old} moved to {new}"):
        module = importlib.import_module(old)
    assert module is importlib.import_module(new)


def test_no_hsmc_module_imports_an_old_path():
    """The aliases exist for users' code only: a process that imports every other hsmc
    module (the CLI's, the paper's, the adapters') has loaded none of them."""
    import subprocess

    code = (
        "import importlib, pkgutil, sys, hsmc\n"
        f"old = {sorted(MOVED)!r}\n"
        "for m in pkgutil.walk_packages(hsmc.__path__, 'hsmc.'):\n"
        "    if m.name not in old:\n"
        "        importlib.import_module(m.name)\n"
        "print(sorted(set(old) & set(sys.modules)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"

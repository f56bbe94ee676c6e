"""A lean install: the core dependencies of pyproject.toml and its extras; a command whose
extra is missing names the extra and exits 2 (a missing package simulated by a ``None`` in
``sys.modules``, what Python's import system treats as not importable)."""

import sys
import tomllib
from pathlib import Path

import pytest
from typer.testing import CliRunner

from hsmc.cli import _app, app

ROOT = Path(__file__).resolve().parents[2]
runner = CliRunner()


def _names(requirements) -> set:
    out = set()
    for r in requirements:
        name = r.split(";")[0]
        for sep in "<>=![ ":
            name = name.split(sep)[0]
        out.add(name.strip().lower())
    return out


def test_core_and_extras_are_the_documented_ones():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    core = _names(meta["dependencies"])
    # llvmlite: numba's compiler, which the ahead-of-time loop uses directly
    assert core == {"numpy", "scipy", "sympy", "numba", "llvmlite", "matplotlib", "xarray",
                    "typer", "rich", "control", "cma"}  # fmt: skip
    extras = {k: _names(v) for k, v in meta["optional-dependencies"].items()}
    assert extras["app"] == {"panel"}
    assert extras["dask"] == {"dask", "zarr"} and "distributed" in str(
        meta["optional-dependencies"]["dask"]
    )
    assert extras["gym"] == {"gymnasium"}
    assert meta["optional-dependencies"]["all"] == ["hsmc[app,dask,gym]"]
    assert "hsmc[all]" in meta["optional-dependencies"]["dev"]
    # every extra's modules are what the CLI checks for
    assert set(_app.EXTRAS) == {"app", "dask", "gym"}


CASES = [
    (["app", "--port", "0"], "panel", "app"),
    (["sweep", "pendubot", "--out", "s.zarr", "--axis", "x1=-0.1:0.1:2"], "distributed", "dask"),
    (["sweep", "pendubot", "--out", "s.zarr", "--scheduler", "serial"], "zarr", "dask"),
    (["tune", "pendubot", "--scheduler", "local", "--budget", "4"], "dask", "dask"),
]


@pytest.mark.parametrize(("argv", "module", "extra"), CASES, ids=lambda v: str(v)[:30])
def test_missing_extra_is_named_with_exit_2(monkeypatch, tmp_path, argv, module, extra):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setitem(sys.modules, module, None)  # as if not installed
    res = runner.invoke(app, argv)
    assert res.exit_code == 2, res.output
    text = " ".join(res.output.split())
    assert f"needs {module}" in text and f"pip install 'hsmc[{extra}]'" in text, text
    assert not (tmp_path / "s.zarr").exists()  # refused before anything was written


def test_installed_extra_is_found():
    assert _app._installed("numpy") and not _app._installed("hsmc_no_such_module")

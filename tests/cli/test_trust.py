"""Issue 11, rerun: each numbered defect's command, with the refusal or safe behaviour.

Short horizons and tiny grids: each test runs in seconds.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from hsmc.cli import app

runner = CliRunner()


def run(*args):
    result = runner.invoke(app, [str(a) for a in args])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.output
    return result


def one_line(text: str) -> str:
    return " ".join(text.split())


SWEEP = ("sweep", "pendubot", "--axis", "x1=-0.5:0.5:5", "--t-final", "0.5")
SERIAL = ("--scheduler", "serial", "--no-progress", "--json")


# -- 11.1: --overwrite never deletes a folder hsmc did not create -----------------------------
def test_overwrite_refuses_a_users_folder(tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    (d / "thesis.tex").write_text("x")
    res = run(*SWEEP, "--out", d, "--overwrite", *SERIAL)
    assert res.exit_code == 2
    assert "not an hsmc sweep store" in one_line(res.stderr)
    assert (d / "thesis.tex").read_text() == "x"
    assert sorted(os.listdir(d)) == ["thesis.tex"]


def test_overwrite_replaces_an_hsmc_store_but_not_a_file_put_inside_it(tmp_path):
    store = tmp_path / "s.zarr"
    first = run(*SWEEP, "--out", store, *SERIAL)
    assert first.exit_code == 0, first.output
    again = run(*SWEEP, "--out", store, "--overwrite", *SERIAL)
    out = json.loads(again.stdout)
    assert again.exit_code == 0 and out["chunks_run"] == out["n_chunks"]  # all run again
    (store / "notes.txt").write_text("mine")
    res = run(*SWEEP, "--out", store, "--overwrite", *SERIAL)
    assert res.exit_code == 2 and "notes.txt" in res.stderr
    assert (store / "notes.txt").read_text() == "mine"


def test_two_writers_cannot_both_write_one_store(tmp_path):
    """A live writer's lock refuses a second one; a dead writer's lock is taken over."""
    from hsmc.analysis.distributed import LOCK_SUFFIX

    store = tmp_path / "s.zarr"
    lock = tmp_path / ("s.zarr" + LOCK_SUFFIX)
    import socket

    lock.write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname()}))
    res = run(*SWEEP, "--out", store, *SERIAL)
    assert res.exit_code == 2 and "being written by another sweep" in one_line(res.stderr)
    assert not store.exists()  # refused before anything was written
    # a process id that cannot be running (beyond the kernel's pid_max)
    lock.write_text(json.dumps({"pid": 2**30, "host": socket.gethostname()}))
    res = run(*SWEEP, "--out", store, *SERIAL)
    assert res.exit_code == 0, res.output
    assert not lock.exists()


# -- 11.3: nothing from the model cache is evaluated; wrong files are detected ----------------
@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("HSMC_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


def _cache_file(system) -> Path:
    from hsmc.systems.mechanical import _cache_dir

    return _cache_dir() / f"affine-{system._cache_key()[:24]}.json"


def test_tampered_cache_file_runs_no_code(cache_dir, tmp_path):
    from hsmc.systems import builtin

    reference = builtin.quadrotor_stand()
    exprs = reference.affine_exprs  # derived and cached
    path = _cache_file(reference)
    assert path.exists()
    sentinel = tmp_path / "pwned"
    payload = f"__import__('os').system('touch {sentinel}')"
    doc = json.loads(path.read_text())
    for bad in (
        payload,  # what the old sympify-based cache would have executed
        json.dumps({**doc, "exprs": [["__import__", payload]] * 4}),
        json.dumps({**doc, "exprs": [["sym", payload]] * 4}),
        json.dumps({**doc, "exprs": [["Function", "os.system", ["sym", "x1"]]] * 4}),
    ):
        path.write_text(bad)
        fresh = builtin.quadrotor_stand()
        assert fresh.affine_exprs == exprs  # re-derived
        assert not sentinel.exists()
        assert json.loads(path.read_text())["exprs"] == doc["exprs"]  # and rewritten


def test_well_formed_but_wrong_cache_file_is_detected(cache_dir):
    from hsmc.systems import builtin

    reference = builtin.quadrotor_stand()
    f1, f2, g1, g2 = reference.affine_exprs
    path = _cache_file(reference)
    doc = json.loads(path.read_text())
    doc["exprs"] = [doc["exprs"][1], doc["exprs"][0], doc["exprs"][2], doc["exprs"][3]]
    path.write_text(json.dumps(doc))  # right key, parses, f1 and f2 swapped
    fresh = builtin.quadrotor_stand()
    assert fresh.affine_exprs == (f1, f2, g1, g2)
    x = [0.3, -0.2, 0.1, 0.4]
    assert np.allclose(fresh.affine(x), reference.affine(x), rtol=0, atol=0)


def test_matrix_entries_as_strings_are_refused(tmp_path):
    import sympy as sp

    from hsmc.systems import MechanicalSystem

    q1, q2, d1, d2 = sp.symbols("q1 q2 d1 d2")
    sentinel = tmp_path / "pwned"
    code = f"__import__('os').system('touch {sentinel}')"
    with pytest.raises(ValueError, match="string entry"):
        MechanicalSystem("m", (q1, q2), (d1, d2), [[code, 0], [0, 1]], [[0, 0], [0, 0]],
                         [0, 0], [1, 0], {})  # fmt: skip
    assert not sentinel.exists()


# -- 11.5: a design with invalid outer poles fails its verdict --------------------------------
def test_design_with_invalid_outer_poles_fails():
    res = run("design", "pendubot", "--outer-poles", "1", "2")
    assert res.exit_code == 1
    assert "design fails" in res.stdout and "negative real parts" in one_line(res.output)
    ok = run("design", "pendubot", "--outer-poles", "-10", "-12")
    assert ok.exit_code == 0 and "design OK" in ok.stdout


# -- 11.6: a damaged chunk is detected by name and recomputed on --resume ---------------------
def test_damaged_chunk_is_reported_and_recomputed(tmp_path):
    store, clean = tmp_path / "s.zarr", tmp_path / "clean.zarr"
    args = ("sweep", "pendubot", "--axis", "x1=-0.3:0.3:5", "--axis", "x3=-0.3,0.3",
            "--t-final", "1", "--chunk", "3")  # fmt: skip
    reference = json.loads(run(*args, "--out", clean, *SERIAL).stdout)
    assert run(*args, "--out", store, *SERIAL).exit_code == 0
    os.remove(store / "status" / "c" / "1")  # chunk 1's status, its marker kept
    res = run(*args, "--out", store, "--resume", *SERIAL)
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["chunks_run"] == 1 and out["complete"]
    assert out["damaged_recomputed"][0].startswith("chunk 1 (cases 3..5)")
    assert "chunk 1" in res.stderr
    assert out["counts"] == reference["counts"]
    assert out["converged_fraction"] == reference["converged_fraction"]


def test_summary_does_not_count_a_changed_chunk(tmp_path):
    import zarr

    from hsmc.analysis.distributed import summarize

    store = tmp_path / "s.zarr"
    assert run(*SWEEP, "--out", store, "--chunk", "2", *SERIAL).exit_code == 0
    before = summarize(store)
    group = zarr.open_group(str(store), mode="r+")
    group["status"][0] = 1 - group["status"][0]  # a changed value under a set marker
    after = summarize(store)
    assert not after["complete"] and after["cases_done"] == before["cases_done"] - 2
    assert after["damaged"][0].startswith("chunk 0 (cases 0..1)")


# -- 11.7: output paths checked before any computation ----------------------------------------
BAD_PLOT = [
    ("simulate", "pendubot", "--t-final", "0.1"),
    ("roa", "pendubot", "--grid", "x1=-0.1:0.1:2 x3=-0.1:0.1:2", "--t-final", "0.1"),
    ("design", "pendubot"),
    ("rate-sweep", "pendubot", "--rates", "100", "--t-final", "0.1", "--tail", "0.1"),
]


@pytest.mark.parametrize("args", BAD_PLOT, ids=lambda a: a[0])
def test_plot_into_a_missing_folder_or_onto_a_folder_is_refused_first(args, tmp_path):
    for target, why in (
        (tmp_path / "missing" / "p.png", "does not exist"),
        (tmp_path, "is a folder"),
    ):
        res = run(*args, "--plot", target)
        assert res.exit_code == 2, res.output
        assert why in one_line(res.stderr) and "Traceback" not in res.output
    assert sorted(os.listdir(tmp_path)) == []


def test_roa_writes_no_map_when_its_plot_cannot_be_written(tmp_path):
    res = run(*BAD_PLOT[1], "--out", tmp_path / "m.nc", "--plot", tmp_path / "no" / "m.png")
    assert res.exit_code == 2 and not (tmp_path / "m.nc").exists()


@pytest.mark.parametrize(
    "args",
    [
        ("sweep", "pendubot", "--axis", "x1=0,1", "--scheduler", "serial"),
        ("reproduce", "--only", "fig3"),
        ("codegen", "pendubot", "--no-check"),
    ],
    ids=lambda a: a[0],
)
def test_out_onto_an_existing_file_is_refused(args, tmp_path):
    f = tmp_path / "file"
    f.write_text("mine")
    res = run(*args, "--out", f)
    assert res.exit_code == 2 and "is a file" in one_line(res.stderr), res.output
    assert f.read_text() == "mine"


def test_animate_out_checked_first(tmp_path):
    res = run("animate", "pendubot", "--out", tmp_path / "no" / "a.gif", "--t-final", "0.1")
    assert res.exit_code == 2 and "does not exist" in res.stderr


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_plot_into_a_read_only_folder_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        res = run("simulate", "pendubot", "--t-final", "0.1", "--plot", ro / "p.png")
        assert res.exit_code == 2 and "not writable" in res.stderr
    finally:
        ro.chmod(0o700)


# -- 11.8: a sweep that fails validation leaves no store behind -------------------------------
@pytest.mark.parametrize("bad", [("--dt", "0"), ("--axis", "x3=nan,1")], ids=("dt0", "nan-axis"))
def test_invalid_sweep_leaves_nothing(bad, tmp_path):
    store = tmp_path / "s.zarr"
    res = run(*SWEEP, *bad, "--out", store, *SERIAL)
    assert res.exit_code == 2, res.output
    assert not store.exists()
    assert run(*SWEEP, "--out", store, *SERIAL).exit_code == 0  # the corrected rerun


# -- 11.9: the bad value is always shown, user text is not markup -----------------------------
def test_bad_values_appear_verbatim():
    res = run("simulate", "pendubot", "--x0", "nan", "0", "0", "0")
    assert res.exit_code == 2 and "nan" in res.stderr
    res = run("roa", "pendubot", "--grid", "x1=1:-1:5 x3=-1:1:5")
    assert res.exit_code == 2 and "x1=1:-1:5" in res.stderr
    res = run("simulate", "pendubot", "--param", "[bold]k=1")
    assert res.exit_code == 2 and "[bold]k" in res.stderr


# -- 11.10: wrong or missing verdicts ---------------------------------------------------------
@pytest.mark.parametrize(
    "args, needle",
    [
        (("simulate", "pendubot", "--param", "k=1e308"), "k=1e308"),
        (("simulate", "pendubot", "--param", "theta3=0"), "theta3=0 [kg m^2] must be > 0"),
        (("simulate", "pendubot", "--param", "theta1=-1"), "theta1=-1"),
        (("simulate", "pendubot", "--param", "theta3=0.05"), "not positive definite"),
        (("simulate", "pendubot", "--plant-param", "theta2=-0.01"), "theta2=-0.01"),
        (("design", "pendubot", "--param", "theta3=0.05"), "not positive definite"),
        (("design", "pendubot", "--alpha", "nan", "--c1", "1", "--c2", "1"), "--alpha"),
        (("rate-sweep", "pendubot", "--dt-max", "0"), "--dt-max must be a positive"),
        (("animate", "pendubot", "--fps", "1000000"), "--fps must be in [1, 100]"),
        (("roa", "pendubot", "--samples", "10", "--box", "x1=-1:1 x1=0:1"), "['x1']"),
        (("roa", "pendubot", "--grid", "x1=-1:1:3 x1=0:1:3"), "['x1']"),
    ],
    ids=lambda v: v if isinstance(v, str) else " ".join(v[:2]),
)
def test_refused_with_the_reason(args, needle):
    res = run(*args)
    assert res.exit_code == 2, res.output
    assert needle in one_line(res.stderr) and "Traceback" not in res.output


def test_not_positive_definite_is_computed():
    """theta3 = 0.05: det D = theta1 theta2 - theta3^2 cos^2 q2 < 0 at q2 = 0 (closed form)."""
    from hsmc import systems
    from hsmc.systems.checks import check_physical, inertia_on_grid

    s = systems.get("pendubot", theta3=0.05)
    D = inertia_on_grid(s)[0]
    p = s.params
    assert np.linalg.det(D) == pytest.approx(p["theta1"] * p["theta2"] - p["theta3"] ** 2)
    with pytest.raises(ValueError, match="at the equilibrium"):
        check_physical(s)
    check_physical(systems.get("pendubot", theta2=0.5))  # physical: accepted


def test_api_refuses_bool_step_and_malformed_flag():
    from hsmc import control, sim, systems
    from hsmc.sim.batch import run_batch

    plant = systems.get("pendubot")
    ctrl = control.get("pfl-smc", plant)
    x0 = [0.1, 0, 0.1, 0]
    with pytest.raises(ValueError, match="dt must be a positive finite number, got True"):
        sim.simulate(plant, ctrl, x0, dt=True, t_final=1.0)
    for bad in ("yes", 1, None):
        with pytest.raises(ValueError, match="stop_on_converge must be True or False"):
            sim.simulate(plant, ctrl, x0, t_final=0.01, dt=1e-3, stop_on_converge=bad)
        with pytest.raises(ValueError, match="stop_on_converge must be True or False"):
            run_batch(plant, ctrl, [x0], t_final=0.01, dt=1e-3, stop_on_converge=bad)
    # the pieces of a run named when they are not what it takes (was an AttributeError)
    for run in (sim.simulate, run_batch):
        with pytest.raises(ValueError, match="system must be a MechanicalSystem .* got 3.5"):
            run(3.5, ctrl, [x0], t_final=0.01, dt=1e-3)
        with pytest.raises(ValueError, match="controller must be a Controller .* got 'pfl-smc'"):
            run(plant, "pfl-smc", [x0], t_final=0.01, dt=1e-3)
        with pytest.raises(ValueError, match="jit must be True or False, got 'yes'"):
            run(plant, ctrl, [x0], t_final=0.01, dt=1e-3, jit="yes")


# -- sizes checked before allocating ----------------------------------------------------------
@pytest.mark.parametrize(
    "args, needle",
    [
        (("roa", "pendubot", "--grid", "x1=-1:1:100000 x3=-1:1:100000"), "of memory"),
        (("roa", "pendubot", "--samples", "1000000000000", "--box", "x1=-1:1"), "of memory"),
    ],
    ids=("roa-grid", "roa-samples"),
)
def test_sizes_refused_with_the_bytes(args, needle):
    res = run(*args)
    assert res.exit_code == 2, res.output
    assert needle in res.stderr and "B" in res.stderr


def test_sweep_case_count_beyond_int64_is_refused(tmp_path):
    store = tmp_path / "s.zarr"
    axes = [a for n in ("x1", "x2", "x3", "x4") for a in ("--axis", f"{n}=0:1:100000")]
    res = run("sweep", "pendubot", "--out", store, *axes, *SERIAL)  # 1e20 cases > 2**63
    assert res.exit_code == 2 and "cases is beyond" in one_line(res.stderr), res.output
    assert not store.exists()

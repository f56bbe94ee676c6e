"""``hsmc roa`` and ``hsmc sweep`` from the command line (in process)."""

import json

import numpy as np
import xarray as xr
from typer.testing import CliRunner

from hsmc import control, systems
from hsmc.cli import app
from hsmc.sim import simulate

runner = CliRunner()


def test_roa_map_json_netcdf_plot(tmp_path):
    out, png = tmp_path / "m.nc", tmp_path / "m.png"
    res = runner.invoke(
        app,
        [
            "roa",
            "pendubot",
            "--grid",
            "x1=-1:1:21 x3=-1:1:21",
            "--fixed",
            "x2=0",
            "--fixed",
            "x4=0",
            "--t-final",
            "4",
            "--out",
            str(out),
            "--plot",
            str(png),
            "--json",
            "--no-progress",
        ],
    )
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    assert summary["paper_x0_cells"]["Fig. 3"]["status"] == "converged"
    ds = xr.open_dataset(out, engine="scipy")
    assert ds["status"].shape == (21, 21)
    assert summary["counts"]["converged"] == int((ds["status"] == 1).sum())
    assert png.stat().st_size > 10_000
    # one cell against a single run with the CLI's defaults (sat:0.05, dt 1e-3)
    plant = systems.get("pendubot")
    ctrl = control.get("pfl-smc", plant, switch="sat:0.05")
    cell = ds.isel(x1=13, x3=7)
    traj = simulate(
        plant,
        ctrl,
        [float(cell.x1), 0, float(cell.x3), 0],
        t_final=4.0,
        dt=1e-3,
        stop_on_converge=True,
    )
    assert ["finished", "converged", "diverged", "singular"][int(cell["status"])] == traj.status


def test_roa_samples(tmp_path):
    out = tmp_path / "s.nc"
    res = runner.invoke(
        app,
        [
            "roa",
            "pendubot",
            "--samples",
            "50",
            "--box",
            "x1=-0.3:0.3 x3=-0.3:0.3",
            "--seed",
            "4",
            "--t-final",
            "3",
            "--out",
            str(out),
            "--json",
            "--no-progress",
        ],
    )
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout.strip().splitlines()[-1])
    assert s["seed"] == 4 and s["n"] == 50 and sum(s["counts"].values()) == 50
    lo, hi = s["wilson"]
    assert lo <= s["converged_fraction"] <= hi
    ds = xr.open_dataset(out, engine="scipy")
    assert int((ds["status"] == 1).sum()) == s["counts"]["converged"]
    assert ds.attrs["seed"] == "4"
    x0 = ds["x0"].values
    assert np.all(np.abs(x0[:, [0, 2]]) <= 0.3) and np.all(x0[:, [1, 3]] == 0)


def test_bad_input_exits_2_naming_it():
    res = runner.invoke(
        app, ["roa", "pendubot", "--grid", "x1=-1:1:21 x7=-1:1:21", "--no-progress"]
    )
    assert res.exit_code == 2 and "x7" in res.output
    res = runner.invoke(app, ["roa", "pendubot", "--samples", "10", "--no-progress"])
    assert res.exit_code == 2 and "--box" in res.output
    res = runner.invoke(
        app,
        [
            "roa",
            "pendubot",
            "--samples",
            "10",
            "--box",
            "x1=0:1",
            "--plot",
            "p.png",
            "--no-progress",
        ],
    )
    assert res.exit_code == 2 and "--plot draws maps" in res.output
    # what one mode takes is refused in the other, not ignored (a --box ran the default map)
    res = runner.invoke(app, ["roa", "pendubot", "--box", "x9=0:1", "--no-progress"])
    assert res.exit_code == 2, res.output
    assert "--box 'x9=0:1' is the box of --samples" in " ".join(res.output.split())
    res = runner.invoke(app, ["roa", "pendubot", "--samples", "10", "--box", "x1=0:1",
                              "--fixed", "x2=0.1", "--no-progress"])  # fmt: skip
    assert res.exit_code == 2 and "--fixed holds the coordinates a map" in res.output
    res = runner.invoke(
        app,
        [
            "sweep",
            "pendubot",
            "--out",
            "/tmp/never.zarr",
            "--axis",
            "plant.mass=1,2",
            "--no-progress",
        ],
    )
    assert res.exit_code == 2 and "plant.mass" in res.output


def test_sweep_serial_cli(tmp_path):
    out = tmp_path / "s.zarr"
    args = [
        "sweep",
        "pendubot",
        "--out",
        str(out),
        "--axis",
        "gain.k=1:3:3",
        "--axis",
        "x1=0.2,0.4",
        "--t-final",
        "2",
        "--chunk",
        "4",
        "--scheduler",
        "serial",
        "--json",
        "--no-progress",
    ]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout.strip().splitlines()[-1])
    assert s["n_cases"] == 6 and s["n_chunks"] == 2 and s["complete"]
    again = runner.invoke(app, args)
    assert again.exit_code == 2 and "--resume" in again.output
    resumed = runner.invoke(app, [*args, "--resume"])
    assert json.loads(resumed.stdout.strip().splitlines()[-1])["chunks_run"] == 0
    from hsmc.analysis.distributed import load

    ds = load(out)
    np.testing.assert_array_equal(ds["axis_gain.k"].values, [1, 1, 2, 2, 3, 3])

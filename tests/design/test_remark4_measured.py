"""Remark 4 as a tool: the measured region and the transient against pole speed."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from hsmc import control, design, sim, systems
from hsmc.analysis.roa import roa_sample
from hsmc.cli import app
from hsmc.tune.remark4 import measure, plot_remark4
from hsmc.tune.search import DEFAULT_BOX

PENDUBOT = systems.get("pendubot")


@pytest.fixture(scope="module")
def rows():
    sets = design.scaled_poles([-7, -8, -9], [1.0, 2.0])
    return measure(PENDUBOT, design.remark4(PENDUBOT, sets), n=300, seed=2, t_final=3.0)


def test_rows_are_the_designs_measured(rows):
    """Each row's fraction is roa_sample's for the placed design with the other gains at their
    defaults; the transient is simulate's from the paper's x(0)."""
    r = rows[0]
    assert r["speed"] == pytest.approx(8.0)
    ctrl = control.get(
        "pfl-smc", PENDUBOT, switch="sat:0.05", alpha=r["alpha"], c1=r["c1"], c2=r["c2"]
    )
    ref = roa_sample(PENDUBOT, ctrl, DEFAULT_BOX, 300, 2, t_final=3.0)
    assert r["converged_fraction"] == ref["converged_fraction"]
    traj = sim.simulate(PENDUBOT, ctrl, [0.4, 0.2, -0.55, 0.2], t_final=10.0, dt=1e-3)
    assert r["settling_time"] == traj.metrics()["settling_time"]


def test_faster_poles_measured_smaller_region_faster_transient(rows):
    """Remark 4 decided by measurement (it could have gone the other way): doubling the pole
    speed shrinks the converged fraction beyond the Wilson intervals and shortens the median
    settling time of the states that converge."""
    paper, fast = rows
    assert fast["wilson"][1] < paper["wilson"][0]
    assert fast["median_settling"] < paper["median_settling"]
    assert fast["distance"] < paper["distance"]


def test_plot_and_cli(tmp_path, rows):
    fig = plot_remark4(rows, "pendubot", "pfl-smc", tmp_path / "r.png")
    assert len(fig.axes) >= 3 and (tmp_path / "r.png").stat().st_size > 1000
    runner = CliRunner()
    r = runner.invoke(
        app,
        ["remark4", "pendubot", "--scale", "1", "--samples", "50", "--no-progress", "--json"],
    )
    assert r.exit_code == 0, r.output
    (row,) = json.loads(r.stdout)["rows"]
    assert 0.0 <= row["converged_fraction"] <= 1.0 and len(row["wilson"]) == 2
    r = runner.invoke(app, ["remark4", "pendubot", "--samples", "0", "--plot", "x.png"])
    assert r.exit_code == 2 and "--samples N > 0" in " ".join(r.output.split())
    assert np.isfinite(row["distance"])

"""Progress that moves: a sweep without --chunk has at least 16 chunks, and its bar advances
as each one finishes, in this process and on a Dask cluster."""

import json

import pytest
import zarr
from typer.testing import CliRunner

from hsmc.analysis.distributed import run_sweep
from hsmc.analysis.sweep import SweepSpec, default_chunk, parse_axis
from hsmc.cli import app


def test_default_chunk():
    assert [default_chunk(n) for n in (1, 16, 17, 110, 16_000, 10**6)] == [1, 1, 2, 7, 1000, 1000]


def spec(chunk):
    axes = [parse_axis("x1=0.3:0.5:5"), parse_axis("gain.k=1.5:4:4")]  # 20 cases
    return SweepSpec("pendubot", "pfl-smc", axes=axes, t_final=0.5, dt=1e-3, chunk=chunk)


def test_serial_progress_advances_chunk_by_chunk(tmp_path):
    seen = []
    run_sweep(spec(default_chunk(20)), tmp_path / "s.zarr", scheduler="serial",
              progress=seen.append)  # fmt: skip
    assert seen == list(range(0, 21, 2))  # 10 chunks of 2 cases, each reported


def test_cli_sweep_default_chunks(tmp_path):
    out = tmp_path / "c.zarr"
    res = CliRunner().invoke(app, ["sweep", "pendubot", "--out", str(out), "--axis",
                                   "x1=0.3:0.5:5", "--axis", "gain.k=1.5:4:4", "--t-final",
                                   "0.5", "--dt", "1e-3", "--scheduler", "serial",
                                   "--no-progress", "--json"])  # fmt: skip
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["n_chunks"] == 10
    res = CliRunner().invoke(app, ["sweep", "pendubot", "--out", str(tmp_path / "z.zarr"),
                                   "--axis", "x1=0.3,0.4", "--chunk", "0"])  # fmt: skip
    assert res.exit_code == 2 and "chunk must be a positive integer, got 0" in res.output
    assert zarr.open_group(str(out), mode="r")["done"][:].all()


@pytest.mark.slow
def test_dask_progress_advances_as_chunks_finish(tmp_path, capfd):
    seen = []
    run_sweep(spec(default_chunk(20)), tmp_path / "d.zarr", n_workers=2, progress=seen.append)
    assert seen[0] == 0 and seen[-1] == 20
    assert len(seen) == 11 and seen == sorted(seen)  # one step per finished chunk
    err = capfd.readouterr().err
    assert "WARNING" not in err and "nanny" not in err.lower(), err  # a quiet shutdown

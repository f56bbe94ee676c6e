"""A sweep on a real dask.distributed LocalCluster, killed mid-way (SIGKILL of its process
group) and resumed, equals an uninterrupted run chunk for chunk."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zarr

from hsmc.analysis.distributed import run_sweep
from hsmc.analysis.sweep import SweepSpec, parse_axis

# near the paper's x0: the cases converge in 1-2 s, so a chunk takes tens of ms and the
# kill lands with most chunks still to run
AXES = ["x1=0.3:0.5:10", "x3=-0.5:-0.3:10", "gain.k=1.5:4:30"]
ARGS = [
    "--controller",
    "pfl-smc",
    "--t-final",
    "3",
    "--dt",
    "1e-3",
    "--chunk",
    "50",
    "--switch",
    "sat:0.05",
]
N_CHUNKS = 60  # 3000 cases / 50


def _cli(out, *extra):
    cmd = [
        sys.executable,
        "-c",
        "from hsmc.cli import main; main()",
        "sweep",
        "pendubot",
        "--out",
        str(out),
        "--workers",
        "2",
        "--no-progress",
        "--json",
        *ARGS,
        *extra,
    ]
    for a in AXES:
        cmd += ["--axis", a]
    return cmd


def _done(path) -> np.ndarray:
    return zarr.open_group(str(path), mode="r")["done"][:]


def _n_marked(path) -> int:
    """Chunks marked done so far, read as values: zarr writes each marker to a temporary
    file beside it first (``*.partial``, then renamed), which the folder lists too
    (counting its files, a kill in between left 2 marked where 3 were counted)."""
    if not (Path(path) / "done" / "c").is_dir():
        return 0
    try:
        return int(_done(path).sum())
    except Exception:  # noqa: BLE001 (a store being written: not marked yet)
        return 0


@pytest.mark.slow
def test_killed_sweep_resumes_to_the_uninterrupted_store(tmp_path):
    store = tmp_path / "sweep.zarr"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        _cli(store), stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True, env=env
    )
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and _n_marked(store) < 3:
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.005)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)  # the CLI, its scheduler and its workers
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    done = _done(store)
    assert 3 <= done.sum() < N_CHUNKS, done.sum()
    print(f"killed with {int(done.sum())} of {N_CHUNKS} chunks done")

    res = subprocess.run(
        _cli(store, "--resume"), capture_output=True, text=True, timeout=180, env=env
    )
    assert res.returncode == 0, res.stderr
    import json

    summary = json.loads(res.stdout)
    assert summary["complete"]
    assert summary["chunks_run"] == N_CHUNKS - int(done.sum())
    assert summary["chunks_skipped"] == int(done.sum())
    # the kill's unfinished Zarr writes, if any, are gone with the resume
    assert sorted(store.rglob("*.partial")) == [], summary["partial_writes_removed"]

    # the uninterrupted run, in this process (no Dask): the same spec as the CLI built
    spec = SweepSpec(
        "pendubot",
        "pfl-smc",
        axes=[parse_axis(a) for a in AXES],
        t_final=3.0,
        dt=1e-3,
        chunk=50,
        switch="sat:0.05",
    )
    ref = tmp_path / "ref.zarr"
    run_sweep(spec, ref, scheduler="serial")
    a, b = zarr.open_group(str(store), mode="r"), zarr.open_group(str(ref), mode="r")
    assert a.attrs["spec"] == b.attrs["spec"]
    names = sorted(k for k, _ in b.arrays())
    assert names == sorted(k for k, _ in a.arrays())
    for name in names:
        np.testing.assert_array_equal(a[name][:], b[name][:], err_msg=name)
    assert a["done"][:].all()
    assert Path(store).is_dir()


@pytest.mark.slow
def test_existing_scheduler_address(tmp_path):
    """--scheduler tcp://HOST:PORT: a cluster started beforehand runs the chunks."""
    from dask.distributed import LocalCluster

    spec = SweepSpec(
        "pendubot",
        "pfl-smc",
        axes=[parse_axis("x1=0.3:0.5:4"), parse_axis("gain.k=1.5,4")],
        t_final=2.0,
        chunk=3,
    )
    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        out = run_sweep(spec, tmp_path / "c.zarr", scheduler=cluster.scheduler_address)
    assert out["complete"] and out["chunks_run"] == 3
    run_sweep(spec, tmp_path / "r.zarr", scheduler="serial")
    a = zarr.open_group(str(tmp_path / "c.zarr"), mode="r")
    b = zarr.open_group(str(tmp_path / "r.zarr"), mode="r")
    for name in ("status", "final", "metrics", "axis_x1", "axis_gain.k"):
        np.testing.assert_array_equal(a[name][:], b[name][:], err_msg=name)


def test_bad_scheduler_and_workers(tmp_path):
    import pytest

    spec = SweepSpec("pendubot", "pfl-smc", axes=[parse_axis("x1=0.3,0.4")], chunk=1)
    with pytest.raises(ValueError, match="scheduler 'cluster9'"):
        run_sweep(spec, tmp_path / "a.zarr", scheduler="cluster9")
    assert not (tmp_path / "a.zarr").exists()
    with pytest.raises(ValueError, match="n_workers must be a positive integer, got 0"):
        run_sweep(spec, tmp_path / "b.zarr", n_workers=0)

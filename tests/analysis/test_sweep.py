"""Sweeps: each case equals a single-trajectory run with that case's inputs; the store's
resume bookkeeping; seeded draws."""

import uuid

import numpy as np
import pytest
import zarr

from hsmc import control, design, systems
from hsmc.analysis.distributed import create_store, open_store, run_sweep, summarize
from hsmc.analysis.sweep import SweepSpec, chunk_cases, chunk_values, parse_axis, run_chunk
from hsmc.sim import disturbance, simulate
from hsmc.sim.kernel import STATUS_NAMES

PENDUBOT = systems.get("pendubot")


def _spec(**kw):
    base = dict(
        system="pendubot",
        controller="smc-smc",
        disturbance="paper-sin",
        t_final=2.0,
        dt=1e-3,
        chunk=5,
        axes=[
            parse_axis("plant.theta1=0.03:0.038:3"),
            parse_axis("gain.D2=0,1.5"),
            parse_axis("switch=sgn,sat:0.05"),
            parse_axis("dist.amplitude=0.2,1"),
        ],
    )
    base.update(kw)
    return SweepSpec(**base)


def test_grid_cases_equal_single_runs():
    spec = _spec()
    assert spec.n_cases == 24 and spec.n_chunks == 5
    names = list(PENDUBOT.params)
    for c in (0, 3, 4):
        out = run_chunk(spec, c)
        vals = chunk_values(spec, c)
        for i in range(len(out["status"])):
            sw = ["sgn", "sat:0.05"][int(vals["switch"][i])]
            ctrl = control.get("smc-smc", PENDUBOT, switch=sw, D2=float(vals["gain.D2"][i]))
            plant = dict(zip(names, PENDUBOT.p, strict=True))
            plant["theta1"] = float(vals["plant.theta1"][i])
            dist = disturbance.make("paper-sin", amplitude=float(vals["dist.amplitude"][i]))
            traj = simulate(
                PENDUBOT,
                ctrl,
                control.paper_x0("pendubot", "smc-smc"),
                t_final=2.0,
                dt=1e-3,
                disturbance=dist,
                plant_params=plant,
                stop_on_converge=True,
            )
            assert STATUS_NAMES[int(out["status"][i])] == traj.status
            np.testing.assert_allclose(out["final"][i], traj.x[-1], rtol=0, atol=1e-12)
            np.testing.assert_allclose(out["metrics"][i], traj.metrics_vector, rtol=0, atol=1e-12)


def test_grid_order_is_last_axis_fastest():
    spec = _spec()
    v = chunk_values(spec, 0)
    np.testing.assert_array_equal(v["dist.amplitude"], [0.2, 1, 0.2, 1, 0.2])
    np.testing.assert_array_equal(v["switch"], [0, 0, 1, 1, 0])
    assert v["plant.theta1"][0] == 0.03


def test_poles_axis_uses_placement():
    spec = SweepSpec(
        "pendubot", "pfl-smc", axes=[parse_axis("poles=-7,-8,-9/-3,-4,-5")], t_final=3.0, chunk=10
    )
    cases = chunk_cases(spec, 0)
    out = run_chunk(spec, 0)
    for i, poles in enumerate(([-7, -8, -9], [-3, -4, -5])):
        p = design.place(PENDUBOT, poles)[0]
        ctrl = control.get("pfl-smc", PENDUBOT, switch="sat:0.05", alpha=p.alpha, c1=p.c1, c2=p.c2)
        np.testing.assert_array_equal(cases["gains"][i], ctrl.gains_vector)
        traj = simulate(
            PENDUBOT,
            ctrl,
            control.paper_x0("pendubot"),
            t_final=3.0,
            dt=1e-3,
            stop_on_converge=True,
        )
        assert STATUS_NAMES[int(out["status"][i])] == traj.status
        np.testing.assert_allclose(out["final"][i], traj.x[-1], rtol=0, atol=1e-12)


def test_monte_carlo_is_seeded_per_chunk():
    axes = [parse_axis("x1=-0.3:0.3", True), parse_axis("plant.theta3=0.009:0.011", True)]
    spec = SweepSpec("pendubot", "pfl-smc", axes=axes, samples=25, seed=42, chunk=10)
    a, b = chunk_values(spec, 1), chunk_values(spec, 1)
    np.testing.assert_array_equal(a["x1"], b["x1"])
    assert len(chunk_values(spec, 2)["x1"]) == 5
    other = chunk_values(SweepSpec(**{**spec.__dict__, "seed": 43}), 1)
    assert not np.array_equal(other["x1"], a["x1"])
    assert np.all((a["x1"] >= -0.3) & (a["x1"] < 0.3))
    assert np.all((a["plant.theta3"] >= 0.009) & (a["plant.theta3"] < 0.011))
    cases = chunk_cases(spec, 1)
    np.testing.assert_array_equal(cases["x0"][:, 0], a["x1"])
    np.testing.assert_array_equal(cases["plant_params"][:, 2], a["plant.theta3"])
    assert np.all(cases["plant_params"][:, 0] == PENDUBOT.params["theta1"])


def test_store_resume_runs_only_pending_chunks(tmp_path):
    spec = _spec()
    ref = run_sweep(spec, tmp_path / "a.zarr", scheduler="serial")
    assert ref["complete"] and ref["chunks_run"] == 5 and ref["seed"] == 0
    assert sum(ref["counts"].values()) == 24
    # a chunk whose marker is missing is rerun on resume; its stale data are overwritten
    g = zarr.open_group(str(tmp_path / "a.zarr"), mode="r+")
    before = g["final"][:]
    g["done"][2] = 0
    g["final"][10:15] = 99.0
    part = summarize(tmp_path / "a.zarr")
    assert not part["complete"] and part["cases_done"] == 19
    again = run_sweep(spec, tmp_path / "a.zarr", scheduler="serial", resume=True)
    assert again["chunks_run"] == 1 and again["chunks_skipped"] == 4 and again["complete"]
    np.testing.assert_array_equal(zarr.open_group(str(tmp_path / "a.zarr"))["final"][:], before)
    # nothing left to do
    assert run_sweep(spec, tmp_path / "a.zarr", scheduler="serial", resume=True)["chunks_run"] == 0


def test_resume_removes_the_unfinished_writes_of_zarr_and_nothing_else(tmp_path):
    """A killed writer leaves Zarr's temporary files (``NAME.<uuid hex>.partial``, renamed
    to NAME once written): resume removes those of the store's entries, and keeps a file of
    another name, or of that form beside no entry of the store."""
    spec, store = _spec(), tmp_path / "a.zarr"
    run_sweep(spec, store, scheduler="serial")
    hexes = [uuid.uuid4().hex for _ in range(4)]
    zarrs = [f"zarr.{hexes[0]}.partial", f"done/c/2.{hexes[1]}.partial",
             f"final/zarr.{hexes[2]}.partial"]  # fmt: skip
    kept = ["done/c/notes.partial", f"mine.{hexes[3]}.partial", f"done/c/3.{hexes[3]}.partialx"]
    for name in zarrs + kept:
        (store / name).write_bytes(b"half")
    again = run_sweep(spec, store, scheduler="serial", resume=True)
    assert again["partial_writes_removed"] == 3 and again["complete"]
    assert [n for n in zarrs if (store / n).exists()] == []
    assert [n for n in kept if (store / n).exists()] == kept
    assert run_sweep(spec, store, scheduler="serial", resume=True)["partial_writes_removed"] == 0


def test_store_refuses_other_spec_and_existing_path(tmp_path):
    spec = _spec()
    create_store(tmp_path / "s.zarr", spec)
    with pytest.raises(ValueError, match="exists; pass resume=True"):
        create_store(tmp_path / "s.zarr", spec)
    with pytest.raises(ValueError, match="holds another sweep.*'seed': \\(0, 1\\)"):
        open_store(tmp_path / "s.zarr", _spec(seed=1))
    with pytest.raises(ValueError, match="no sweep store"):
        open_store(tmp_path / "missing.zarr", spec)


@pytest.mark.parametrize(
    "axes, msg",
    [
        ([["plant.nope", [1.0]]], r"unknown axis 'plant.nope'.*theta1"),
        ([["gain.k", [0.0, 1.0]]], "gain k must be > 0"),
        ([["dist.amplitude", [1.0]]], "unknown axis 'dist.amplitude'"),
        ([["switch", ["sgn", "bang"]]], "unknown switching function 'bang'"),
        ([["x1", [0.0]], ["x1", [1.0]]], "repeat a name"),
        ([], "at least one axis"),
    ],
)
def test_bad_axes_are_named(axes, msg):
    from hsmc.analysis.sweep import setup

    with pytest.raises(ValueError, match=msg):
        setup(SweepSpec("pendubot", "pfl-smc", axes=axes))


def test_parse_axis_forms():
    assert parse_axis("gain.D2=0:1:3") == ["gain.D2", [0.0, 0.5, 1.0]]
    assert parse_axis("x1=0.1,0.2") == ["x1", [0.1, 0.2]]
    assert parse_axis("poles=-7,-8,-9/-1,-2,-3") == ["poles", [[-7, -8, -9], [-1, -2, -3]]]
    assert parse_axis("x1=-1:1", monte_carlo=True) == ["x1", [-1.0, 1.0]]
    with pytest.raises(ValueError, match="switch can only be a grid axis"):
        parse_axis("switch=sgn", monte_carlo=True)
    with pytest.raises(ValueError, match="is not NAME=VALUES"):
        parse_axis("x1")
    # the fields counted, not Python's unpacking message
    for text, mc, words in (
        ("x1=0:1:3", True, "a Monte-Carlo axis's LO:HI has 2 fields separated by ':', got 3"),
        ("x1=0:1", False, "a grid range LO:HI:N has 3 fields separated by ':', got 2"),
        ("x1=0:1:3:4", False, "a grid range LO:HI:N has 3 fields separated by ':', got 4"),
    ):
        with pytest.raises(ValueError) as e:
            parse_axis(text, monte_carlo=mc)
        assert words in str(e.value) and "unpack" not in str(e.value)


def _junk_server():
    """A TCP server on 127.0.0.1 that answers every connection with an HTTP error (not
    Dask's protocol), and its port."""
    import socket
    import threading

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)

    def serve():
        while True:
            try:
                conn, _ = srv.accept()
            except OSError:
                return
            with conn:
                conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n" * 4)

    threading.Thread(target=serve, daemon=True).start()
    return srv, srv.getsockname()[1]


def test_a_server_that_is_not_dask_is_said_not_a_memory_error(tmp_path):
    """What answers at --scheduler speaks another protocol: Dask read its reply as a frame of
    exabytes (numpy's MemoryError, a traceback); now the sweep and tune say what it is,
    exit 1, and write nothing."""
    from typer.testing import CliRunner

    from hsmc.analysis.distributed import connect
    from hsmc.cli import app

    srv, port = _junk_server()
    address = f"tcp://127.0.0.1:{port}"
    try:
        with pytest.raises(RuntimeError, match=f"what answers at {address} is not a Dask sch"):
            connect(address)
        out = tmp_path / "s.zarr"
        for args in (
            ["sweep", "pendubot", "--axis", "x1=0:0.1:2", "--out", str(out)],
            ["tune", "pendubot", "--budget", "2", "--samples", "2", "--fresh-samples", "2"],
        ):
            res = CliRunner().invoke(app, [*args, "--scheduler", address, "--no-progress"])
            assert res.exit_code == 1, res.output
            assert "is not a Dask scheduler" in " ".join(res.output.split())
            assert "Traceback" not in res.output and "EiB" not in res.output
        assert not out.exists()
    finally:
        srv.close()


def test_marginals_by_axis(tmp_path):
    spec = _spec(
        axes=[
            parse_axis("gain.D2=1.5,0"),
            parse_axis("switch=sgn,sat:0.05"),
            parse_axis("dist.amplitude=0.2,1,3"),
        ]
    )
    out = run_sweep(spec, tmp_path / "m.zarr", scheduler="serial")
    g = zarr.open_group(str(tmp_path / "m.zarr"), mode="r")
    conv = g["status"][:] == 1
    d2 = g["axis_gain.D2"][:]
    rows = out["by_axis"]["gain.D2"]
    assert [r[0] for r in rows] == [1.5, 0.0]
    for value, frac, n in rows:
        assert n == int((d2 == value).sum()) == 6
        assert frac == pytest.approx(conv[d2 == value].mean())
    sw = out["by_axis"]["switch"]
    assert [r[0] for r in sw] == ["sgn", "sat:0.05"]
    assert sw[1][1] == pytest.approx(conv[g["axis_switch"][:] == 1].mean())


def test_connect_works_inside_a_running_event_loop():
    """A notebook runs an event loop in the caller's thread: connect's handshake runs in a
    thread of its own (asyncio.run there refused: 'cannot be called from a running event
    loop'), and the Client is not made the process's default."""
    import asyncio

    import dask
    from dask.distributed import LocalCluster

    from hsmc.analysis.distributed import connect

    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:

        async def inside():
            client = connect(cluster.scheduler_address)
            try:
                return client.submit(sum, [1, 2, 3]).result(), dask.config.get("scheduler", None)
            finally:
                client.close()

        assert asyncio.run(inside()) == (6, None)

"""The robustness benchmark: success criterion, pulses, plumbing against sim.simulate, CLI."""

import inspect
import json
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from typer.testing import CliRunner

from hsmc import control, sim, systems
from hsmc.analysis import benchmark as bm
from hsmc.cli import app
from hsmc.sim import disturbance as disturbances
from hsmc.sim.kernel import CONVERGED, DIVERGED, FINISHED, SINGULAR

HAS_IMPERFECTIONS = "imperfections" in inspect.signature(sim.batch.run_batch).parameters
needs_imperfections = pytest.mark.skipif(
    not HAS_IMPERFECTIONS, reason="run_batch(..., imperfections=...) has not landed"
)

#: A protocol of a few runs per category (seconds, not minutes).
TINY = replace(
    bm.QUICK,
    n_states=2,
    t_final=1.5,
    model_factors=(1.25,),
    roa_samples=6,
    delay=(0.002,),
    control_periods=(0.002,),
    boards=("ideal", "pendubot-2048"),
)


def test_success_counts_an_upright_two_pi_away_and_nothing_broken():
    plant = systems.get("pendubot")
    final = np.array(
        [
            [0.01, 0.1, -0.02, 0.0],  # inside the band
            [0.0, 0.0, -2 * np.pi + 0.01, 0.0],  # the passive link one turn away
            [0.0, 0.0, 0.2, 0.0],  # 0.2 rad off
            [0.0, 0.9, 0.0, 0.0],  # moving
            [0.0, 0.0, 0.0, 0.0],  # at rest but diverged (status)
            [0.0, 0.0, 0.0, 0.0],  # singular
            [np.nan, 0.0, 0.0, 0.0],
        ]
    )
    status = np.array([FINISHED, CONVERGED, FINISHED, FINISHED, DIVERGED, SINGULAR, FINISHED])
    res = SimpleNamespace(final=np.c_[final, np.zeros((7, 2))], status=status)
    ok = bm.success(plant, res, angle_band=0.05, velocity_band=0.5)
    assert ok.tolist() == [True, True, False, False, False, False, False]
    # a coordinate that is not revolute does not wrap
    prismatic = SimpleNamespace(revolute=(True, False))
    assert not bm.success(prismatic, res)[1]


def test_pulses_are_gaussian_bumps_in_time():
    dp = np.array([0.1, 1.0, 2.0, -3.0, 1.5, 0.5, 0.0])
    d = disturbances.pulses(dp)
    for t in (0.7, 1.0, 1.3, 2.0):
        e1, e2 = np.exp(-0.5 * ((t - 1.0) / 0.1) ** 2), np.exp(-0.5 * ((t - 1.5) / 0.1) ** 2)
        np.testing.assert_allclose(d(t, np.zeros(4)), (2 * e1 + 0.5 * e2, -3 * e1), rtol=1e-12)
    assert disturbances.NAMED["pulses"].bound(dp) == (2.5, 3.0)
    a = disturbances.pulses_dp(np.random.default_rng(3), 5, 2, 1.0, (0.5, 3.0), 0.02)
    b = disturbances.pulses_dp(np.random.default_rng(3), 5, 2, 1.0, (0.5, 3.0), 0.02)
    assert a.shape == (5, 7) and np.array_equal(a, b)
    assert np.all((a[:, 1::3] >= 0.5) & (a[:, 1::3] <= 3.0)) and np.all(a[:, 0] == 0.02)
    with pytest.raises(ValueError, match="pulse width must be a finite number > 0"):
        disturbances.pulses([0.0])
    with pytest.raises(ValueError, match=r"\[width, time, a1, a2"):
        disturbances.pulses([0.1, 1.0])


def test_initial_states_are_seeded_and_in_the_box():
    a, b = bm.initial_states(bm.FULL, 4), bm.initial_states(bm.FULL, 4)
    assert np.array_equal(a, b) and a.shape == (bm.FULL.n_states, 4)
    assert np.all(np.abs(a) <= np.array(bm.FULL.box))
    assert not np.array_equal(a, bm.initial_states(bm.FULL, 5))
    r = bm.roa_states(bm.QUICK, 0, "furuta")
    assert r.shape == (bm.QUICK.roa_samples, 4) and np.all(np.abs(r) <= bm.ROA_BOX["furuta"])
    assert np.max(np.abs(r[:, 0])) > bm.ROA_BOX["pendubot"][0]  # the Furuta box is wider


@pytest.fixture(scope="module")
def tiny():
    if not HAS_IMPERFECTIONS:
        pytest.skip("run_batch(..., imperfections=...) has not landed")
    plant = systems.get("pendubot")
    return plant, bm.run_benchmark(plant, ["lqr", "pfl-smc"], seed=1, protocol=TINY)


@needs_imperfections
def test_scores_are_the_fractions_of_the_recorded_runs(tiny):
    _, res = tiny
    o = res.outcomes
    ctrl = np.array(o["controller"])
    cat, ok = np.array(o["category"]), np.array(o["success"], bool)
    assert set(res.scores["lqr"]) == set(bm.CATEGORIES)
    for c in bm.CATEGORIES:
        sel = (ctrl == "lqr") & (cat == c)
        assert sel.sum() > 0
        assert res.scores["lqr"][c] == pytest.approx(ok[sel].mean())
    assert res.robustness["lqr"] == pytest.approx(np.mean(list(res.scores["lqr"].values())))
    roa = ok[(cat == "roa") & (ctrl == "lqr")]
    assert roa.size == TINY.roa_samples and res.roa_fraction["lqr"] == pytest.approx(roa.mean())
    lo, hi = res.roa_wilson["lqr"]
    assert lo <= res.roa_fraction["lqr"] <= hi
    js = res.to_json()
    assert js["categories"] == list(bm.CATEGORIES)
    assert set(js["controllers"]["lqr"]) == {
        "scores",
        "robustness",
        "roa_fraction",
        "roa_wilson",
        "nominal",
    }
    json.dumps(js)


@needs_imperfections
def test_a_model_run_equals_simulate_with_the_scaled_plant(tiny):
    plant, res = tiny
    o = res.outcomes
    idx = next(
        i
        for i, (c, d) in enumerate(zip(o["category"], o["detail"], strict=True))
        if c == "model" and d == "theta3"
    )
    x0 = bm.initial_states(TINY, 1)[0]
    ctrl = bm.resolve(plant, ["lqr"])[0]
    traj = sim.simulate(
        plant,
        ctrl,
        x0,
        t_final=TINY.t_final,
        dt=TINY.dt,
        plant_params={"theta3": plant.params["theta3"] * 1.25},
        stop_on_converge=True,
        disturbance=disturbances.pulses([TINY.pulse_width]),
    )
    np.testing.assert_allclose(o["final"][idx], traj.x[-1, :4], rtol=1e-9, atol=1e-12)


def _run(res, controller, category, detail):
    o = res.outcomes
    return [
        i
        for i, (c, k, d) in enumerate(zip(o["controller"], o["category"], o["detail"], strict=True))
        if c == controller and k == category and d == detail
    ]


CALM = dict(stop_on_converge=True, disturbance=disturbances.pulses([TINY.pulse_width]))


@needs_imperfections
@pytest.mark.parametrize("detail", ["rotor_inertia", "viscous", "coulomb"])
def test_a_joint_loss_run_is_the_lossy_plant_under_the_nominal_law(tiny, detail):
    """The lossy plant (hsmc.systems.losses) with the law on the same system, losses at 0:
    simulate gives the recorded final state, and the losses changed it."""
    from hsmc.control import Controller
    from hsmc.systems.losses import with_joint_losses

    plant, res = tiny
    lossy = with_joint_losses(plant)
    d_jj = plant.params["theta1"] + plant.params["theta2"] + 2 * plant.params["theta3"]
    value = {"rotor_inertia": 0.25 * d_jj, "viscous": 0.1, "coulomb": 0.1}[detail]
    names = {"rotor_inertia": ["rotor_inertia"], "viscous": ["b1", "b2"]}.get(
        detail, ["fc1", "fc2"]
    )
    x0 = bm.initial_states(TINY, 1)
    for ctrl in bm.resolve(plant, ["lqr", "pfl-smc"]):
        idx = _run(res, ctrl.name, "model", detail)
        assert len(idx) == TINY.n_states
        np.testing.assert_allclose(res.outcomes["value"][idx[0]], value, rtol=1e-12)
        law = Controller(ctrl.spec, lossy, **ctrl.options, **ctrl.gains)
        for i, x in zip(idx, x0, strict=True):
            kw = dict(t_final=TINY.t_final, dt=TINY.dt, **CALM)
            traj = sim.simulate(lossy, law, x, plant_params=dict.fromkeys(names, value), **kw)
            np.testing.assert_allclose(
                res.outcomes["final"][i], traj.x[-1, :4], rtol=1e-9, atol=1e-12
            )
            nominal = sim.simulate(plant, ctrl, x, **kw)
            assert np.max(np.abs(nominal.x[-1, :4] - traj.x[-1, :4])) > 1e-6


@needs_imperfections
def test_the_torque_limit_is_told_to_a_law_with_limits(tiny):
    """pfl-smc's torque_limit run is simulate with the law given u_max and its anti-windup;
    LQR (no limits of its own) is limited by the actuator alone."""
    from hsmc.sim.imperfections import Imperfections

    plant, res = tiny
    x0 = bm.initial_states(TINY, 1)
    for ctrl in bm.resolve(plant, ["pfl-smc", "lqr"]):
        nom = [i for i in _run(res, ctrl.name, "nominal", "")]
        peak = max(
            sim.simulate(plant, ctrl, x, t_final=TINY.t_final, dt=TINY.dt, **CALM).metrics()[
                "max_abs_u"
            ]
            for x in x0
        )
        assert len(nom) == TINY.n_states
        u_max = TINY.torque_limit[0] * peak
        law = bm.told(ctrl, u_max)
        if ctrl.spec.limits:
            assert law.u_max == pytest.approx(u_max) and law.anti_windup
        else:
            assert law is ctrl
        idx = _run(res, ctrl.name, "torque_limit", "")
        for i, x in zip(idx, x0, strict=True):
            traj = sim.simulate(
                plant, law, x, t_final=TINY.t_final, dt=TINY.dt,
                imperfections=Imperfections(u_max=u_max), **CALM,
            )  # fmt: skip
            np.testing.assert_allclose(
                res.outcomes["final"][i], traj.x[-1, :4], rtol=1e-9, atol=1e-12
            )


@needs_imperfections
def test_a_board_run_is_simulate_on_the_board(tiny):
    """The board category's pendubot-2048 runs: simulate(board=...) with the law told the
    board's 3 N m, the same final state; each board listed is run."""
    plant, res = tiny
    x0 = bm.initial_states(TINY, 1)
    for ctrl in bm.resolve(plant, ["pfl-smc", "lqr"]):
        assert len(_run(res, ctrl.name, "board", "ideal")) == TINY.n_states
        idx = _run(res, ctrl.name, "board", "pendubot-2048")
        assert len(idx) == TINY.n_states
        law = bm.told(ctrl, 3.0)
        for i, x in zip(idx, x0, strict=True):
            traj = sim.simulate(
                plant, law, x, t_final=TINY.t_final, dt=TINY.dt, board="pendubot-2048", **CALM
            )
            np.testing.assert_allclose(
                res.outcomes["final"][i], traj.x[-1, :4], rtol=1e-9, atol=1e-12
            )


@needs_imperfections
def test_netcdf_table_and_plot(tiny, tmp_path):
    _, res = tiny
    ds = res.to_xarray()
    assert ds.sizes["run"] == len(res.outcomes["status"])
    path = tmp_path / "b.nc"
    ds.to_netcdf(path)
    import xarray as xr

    back = xr.load_dataset(path)
    assert int(back["success"].sum()) == int(np.sum(res.outcomes["success"]))
    assert "| lqr |" in res.table() and "robustness" in bm.markdown(res)
    bm.plot(res, tmp_path / "b.png")
    assert (tmp_path / "b.png").read_bytes()[:4] == b"\x89PNG"


def test_bad_input_is_named():
    plant = systems.get("pendubot")
    with pytest.raises(ValueError, match="unknown controller 'nope'"):
        bm.resolve(plant, ["nope"])
    with pytest.raises(ValueError, match="name or a Controller"):
        bm.resolve(plant, [3])
    assert {"pfl-smc", "smc-smc", "lqr", "switching", "classic-hsmc"} <= set(
        bm.default_controllers(plant)
    )
    ctrl = control.get("lqr", plant)
    assert bm.resolve(plant, [ctrl])[0] is ctrl


def test_cli_bad_input(tmp_path):
    runner = CliRunner()
    res = runner.invoke(app, ["benchmark", "pendubot", "--controllers", "lqr,nope"])
    assert res.exit_code == 2 and "unknown controller 'nope'" in res.output
    res = runner.invoke(app, ["benchmark", "nosys"])
    assert res.exit_code == 2
    (tmp_path / "benchmark.md").write_text("mine")
    res = runner.invoke(app, ["benchmark", "pendubot", "--out", str(tmp_path)])
    assert res.exit_code == 2 and "--overwrite" in res.output
    assert (tmp_path / "benchmark.md").read_text() == "mine"


@needs_imperfections
def test_cli_json_and_out(tmp_path, monkeypatch):
    monkeypatch.setattr(bm, "QUICK", TINY)
    res = CliRunner().invoke(
        app,
        [
            "benchmark",
            "pendubot",
            "--controllers",
            "lqr",
            "--quick",
            "--predictor",
            "--json",
            "--no-progress",
            "--out",
            str(tmp_path),
        ],
    )
    assert res.exit_code == 0, res.output
    js = json.loads(res.stdout)
    assert js["categories"] == list(bm.CATEGORIES) and list(js["controllers"]) == ["lqr"]
    assert "board" in js["categories"] and len(bm.CATEGORIES) == 9
    assert js["protocol"]["predictor"] is True
    for name in ("benchmark.nc", "benchmark.md", "benchmark.png", "benchmark.json"):
        assert (tmp_path / name).exists()


@needs_imperfections
def test_cli_board_sets_the_board_category(tmp_path, monkeypatch):
    """``--board NAME|FILE`` (repeatable): the board category runs those boards, as
    ``run_benchmark`` with ``Protocol.boards``; a bad board exits 2 naming it."""
    from importlib.resources import files

    monkeypatch.setattr(bm, "QUICK", TINY)
    mine = tmp_path / "mine.toml"  # the preset's record under another name, as a file
    text = (files("hsmc.sim") / "boards" / "pendubot-2048.toml").read_text()
    mine.write_text(text.replace('name = "pendubot-2048"', 'name = "mine"', 1))
    args = ["benchmark", "pendubot", "--controllers", "lqr", "--quick", "--json"]
    res = CliRunner().invoke(app, [*args, "--no-progress", "--board", str(mine)])
    assert res.exit_code == 0, res.output
    js = json.loads(res.stdout)
    assert [b["name"] for b in js["protocol"]["boards"]] == ["mine"]
    plant = systems.get("pendubot")
    ref = bm.run_benchmark(plant, ["lqr"], protocol=replace(TINY, boards=("pendubot-2048",)))
    assert js["controllers"]["lqr"]["scores"] == ref.to_json()["controllers"]["lqr"]["scores"]
    res = CliRunner().invoke(app, [*args, "--board", "nope"])
    assert res.exit_code == 2 and "--board:" in res.output and "neither a preset" in res.output


def test_compile_ahead_jobs_are_one_kernel_each(monkeypatch):
    """Each law's two kernels (the plant, the plant with losses) are two jobs, and each job
    runs what compiles its kernel and nothing of the other's."""
    from hsmc.sim import kernel_cache

    pend = systems.get("pendubot")
    ctrl = control.get("lqr", pend)
    seen = []
    monkeypatch.setattr(kernel_cache, "compile_ahead", seen.extend)
    calm = bm._base(bm.QUICK)["disturbance"]
    bm._compile_ahead(pend, [ctrl], bm.QUICK, calm)
    lossy = bm.losses_plant(pend)
    assert [pieces[:2] for pieces, *_ in seen] == [
        (pend.affine_kernel, ctrl.spec.law), (lossy.affine_kernel, ctrl.spec.law)]  # fmt: skip
    ran, real = [], bm.batch

    def batch(plant, law, x0, **kw):
        ran.append(plant.name)
        return real(plant, law, x0, **kw)

    monkeypatch.setattr(bm, "batch", batch)
    jobs = list(seen)
    monkeypatch.setattr(kernel_cache, "compile_ahead", lambda jobs: 0)  # a worker's own
    for _, fn, args in jobs:
        ran.clear()
        fn(*args)
        want = "pendubot+losses" if args[-1] == "losses" else "pendubot"
        assert ran and set(ran) == {want}, (args[-1], ran)
    # a protocol without losses: one job a law
    seen.clear()
    monkeypatch.setattr(kernel_cache, "compile_ahead", seen.extend)
    bm._compile_ahead(pend, [ctrl], replace(bm.QUICK, **dict.fromkeys(bm._LOSS_FIELDS, ())), calm)
    assert [pieces[:2] for pieces, *_ in seen] == [(pend.affine_kernel, ctrl.spec.law)]


def test_what_cannot_run_on_the_quadrotor_stand_is_left_out_and_said():
    """The stand's linearization is not stabilizable (python-control's ctrb: rank 2 of 4),
    so no LQR gain and no switching baseline (its catching law is LQR) exist: they are left
    out of the defaults with why, and its input drives no single joint, so the model
    category's rotor inertia is left out and its friction kept. The pendubot loses nothing."""
    import control as ct

    from hsmc.design.linear import linearization

    stand, pend = systems.get("quadrotor-stand"), systems.get("pendubot")
    A, B = linearization(stand)
    assert np.linalg.matrix_rank(ct.ctrb(A, B)) == 2
    left = bm.left_out_controllers(stand)
    assert {"lqr", "switching"} <= set(left) and "not stabilizable" in left["lqr"]
    assert not {"lqr", "switching"} & set(bm.default_controllers(stand))
    assert {"pfl-smc", "smc-smc"} <= set(bm.default_controllers(stand))
    assert {"pfl-smc", "smc-smc", "lqr", "switching"}.isdisjoint(bm.left_out_controllers(pend))
    assert list(bm.left_out_runs(stand, bm.QUICK)) == ["model: rotor_inertia"]
    assert "B = (1, 1)" in bm.left_out_runs(stand, bm.QUICK)["model: rotor_inertia"]
    assert bm.left_out_runs(pend, bm.QUICK) == {}
    x0 = bm.initial_states(bm.QUICK, 0)
    for system, want in (
        (stand, {"viscous", "coulomb"}),
        (pend, {"rotor_inertia", "viscous", "coulomb"}),
    ):
        details = {
            d for e in bm._plan(system, bm.QUICK, x0, 0) if "losses" in e for d in e["detail"]
        }
        assert details == want
    assert len(bm.system_notes(stand)) == 1 and "rank 2 of 4" in bm.system_notes(stand)[0]
    assert bm.system_notes(pend) == []


@pytest.mark.slow
def test_the_stand_benchmarks_and_says_what_it_left_out(tmp_path, monkeypatch):
    """``hsmc benchmark quadrotor-stand`` (exit 2 before: LQR refused) runs the theorems,
    and its JSON and report say what was left out and why, and what caps the scores."""
    monkeypatch.setattr(bm, "QUICK", replace(TINY, boards=("ideal",)))
    args = ["benchmark", "quadrotor-stand", "--quick", "--json", "--no-progress"]
    res = CliRunner().invoke(app, [*args, "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    js = json.loads(res.stdout)
    assert list(js["controllers"]) == ["pfl-smc", "smc-smc"]
    assert set(js["left_out"]["controllers"]) == {"lqr", "switching", "classic-hsmc"}
    assert list(js["left_out"]["runs"]) == ["model: rotor_inertia"]
    assert "not stabilizable" in js["notes"][0]
    report = (tmp_path / "benchmark.md").read_text()
    assert "## Left out" in report and "- controller lqr: the linearization" in report
    assert "## Notes" in report

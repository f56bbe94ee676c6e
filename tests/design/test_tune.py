"""hsmc.tune.search: deterministic CMA-ES searches under the paper's conditions (tiny budgets)."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from hsmc import control, design, systems
from hsmc.analysis.roa import roa_sample
from hsmc.cli import app
from hsmc.control.gains_file import load_gains
from hsmc.sim.board import load as load_board
from hsmc.tune.search import DEFAULT_BOX, tune

PENDUBOT = systems.get("pendubot")
SMALL = dict(budget=8, n_samples=30, fresh_samples=40, popsize=4, t_final=2.0)
#: the search starts from the board's own filter cutoff
PRESET_CUTOFF = load_board("pendubot-2048").estimator.cutoff_hz


@pytest.fixture(scope="module")
def result():
    ctrl = control.get("pfl-smc", PENDUBOT, switch="sat:0.05")
    return tune(PENDUBOT, ctrl, seed=3, **SMALL)


def test_same_seed_same_search(result):
    again = tune(PENDUBOT, control.get("pfl-smc", PENDUBOT, switch="sat:0.05"), seed=3, **SMALL)
    assert again.gains == result.gains
    for k, v in result.history.items():
        np.testing.assert_array_equal(again.history[k], v)
    other = tune(PENDUBOT, control.get("pfl-smc", PENDUBOT, switch="sat:0.05"), seed=4, **SMALL)
    assert not np.array_equal(other.history["k"], result.history["k"])


def test_reported_objectives_are_what_roa_measures(result):
    """The best gains rebuilt from the JSON give the same converged fractions through
    roa_sample (the `hsmc roa` path), on the tuning sample and the fresh one."""
    doc = result.to_json()
    gains = dict(doc["gains"])
    eps = gains.pop("eps")
    ctrl = control.get("pfl-smc", PENDUBOT, switch=f"sat:{eps:.6g}", **gains)
    kw = dict(t_final=2.0)
    tuned = roa_sample(PENDUBOT, ctrl, DEFAULT_BOX, 30, 3, **kw)
    assert tuned["converged_fraction"] == doc["objective_after"]
    fresh = roa_sample(PENDUBOT, ctrl, DEFAULT_BOX, 40, 4, **kw)
    assert fresh["converged_fraction"] == doc["fresh_sample"]["after"]
    paper = roa_sample(PENDUBOT, result.before, DEFAULT_BOX, 30, 3, **kw)
    assert paper["converged_fraction"] == doc["objective_before"]
    assert doc["evaluations"] == 9  # the start and the budget


def test_every_simulated_candidate_satisfies_condition_10(result):
    """A_nominal of each feasible candidate (floats, numpy's eigenvalues: not the exact path
    the constraint used) is Hurwitz with the eigenvalues the search placed."""
    h = result.history
    assert h["feasible"].sum() >= 5
    for i in np.flatnonzero(h["feasible"])[1:]:
        A = design.reduced_jacobian(PENDUBOT, h["alpha"][i], h["c1"][i], h["c2"][i])
        eig = np.sort(np.linalg.eigvals(A).real)
        want = np.sort([-float(f"{h[p][i]:.4g}") for p in ("p1", "p2", "p3")])
        np.testing.assert_allclose(eig, want, rtol=1e-6)


def test_mu2_constraint_direct_search():
    """With --mu2 every simulated candidate keeps max_mu2 >= mu2; searching alpha, c1, c2
    directly, candidates that break (10)/(45) are rejected unsimulated."""
    ctrl = control.get("smc-smc", PENDUBOT, switch="sat:0.05")
    res = tune(PENDUBOT, ctrl, seed=0, inner="direct", mu2=60.0, sigma0=0.05, **SMALL)
    h = res.history
    for i in range(h["objective"].size):
        c = design.check(PENDUBOT, h["alpha"][i], h["c1"][i], h["c2"][i], mu2=60.0)
        assert bool(h["feasible"][i]) == (c.hurwitz and c.max_mu2 > 60.0)
    assert h["feasible"].sum() >= 2


@pytest.mark.parametrize(
    "name, kw, match",
    [
        ("pfl-smc", dict(objective="speed"), "unknown objective 'speed'"),
        ("pfl-smc", dict(budget=1), "budget must be an integer >= 2"),
        ("pfl-smc", dict(search=("k", "zz")), r"cannot search \['zz'\]"),
        ("pfl-smc", dict(inner="grid"), "unknown inner search 'grid'"),
        ("pfl-smc", dict(mu2=1e6), "violates the conditions"),
        ("pfl-smc", dict(box={"x9": (0, 1)}), r"\['x9'\] are not x1..x4"),
        ("classic-hsmc", {}, "no default search for classic-hsmc"),
    ],
)
def test_bad_input_is_named(name, kw, match):
    ctrl = control.get(name, PENDUBOT)
    with pytest.raises(ValueError, match=match):
        tune(PENDUBOT, ctrl, **{**SMALL, **kw})


def test_eps_needs_a_smooth_switch():
    with pytest.raises(ValueError, match="eps is the boundary layer"):
        tune(PENDUBOT, control.get("pfl-smc", PENDUBOT), search=("k", "eps"), **SMALL)


def test_cli_json_and_out(tmp_path):
    runner = CliRunner()
    args = ["tune", "pendubot", "--controller", "smc-smc", "--budget", "4", "--samples", "20"]
    args += ["--fresh-samples", "20", "--popsize", "4", "--t-final", "1.5", "--no-progress"]
    args += ["--out", str(tmp_path), "--map-points", "5", "--json"]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert {"gains", "objective_before", "objective_after", "fresh_sample"} <= set(out)
    for f in ("gains.json", "history.nc", "objective.png", "roa_before.png", "roa_after.png"):
        assert (tmp_path / f).stat().st_size > 0
    system, name, switch, gains = load_gains(tmp_path / "gains.json")
    assert (system, name) == ("pendubot", "smc-smc")
    assert {k: v for k, v in out["gains"].items() if k != "eps"} == gains
    assert switch == out["switch"]
    again = runner.invoke(app, args)
    assert again.exit_code == 2 and "--overwrite" in again.output


@pytest.mark.slow  # three benchmark protocols end to end
def test_robustness_objective_is_the_benchmark_score():
    """The robustness objective of the start is run_benchmark's (quick protocol, same seed);
    the fresh re-measurement is the benchmark with seed + 1."""
    from hsmc.analysis.benchmark import run_benchmark

    ctrl = control.get("smc-smc", PENDUBOT, switch="sat:0.05")
    res = tune(PENDUBOT, ctrl, objective="robustness", seed=5, budget=3, popsize=3, search=("k",))
    ref = run_benchmark(PENDUBOT, [ctrl], quick=True, seed=5)
    assert res.objective_before == pytest.approx(ref.robustness["smc-smc"])
    fresh = run_benchmark(PENDUBOT, [ctrl, res.after], quick=True, seed=6)
    assert res.fresh["before"] == pytest.approx(list(fresh.robustness.values())[0])
    assert res.fresh["after"] == pytest.approx(list(fresh.robustness.values())[1])
    assert res.history["k"].size == 4


def test_dask_scheduler_gives_the_serial_search(result):
    """A generation's candidates split over Dask workers: the same history as in-process."""
    from dask.distributed import LocalCluster

    with LocalCluster(
        n_workers=2, processes=False, threads_per_worker=1, dashboard_address=None
    ) as cluster:
        ctrl = control.get("pfl-smc", PENDUBOT, switch="sat:0.05")
        res = tune(PENDUBOT, ctrl, seed=3, scheduler=cluster.scheduler_address, **SMALL)
    assert res.gains == result.gains
    for k, v in result.history.items():
        np.testing.assert_array_equal(res.history[k], v)
    with pytest.raises(ValueError, match="give 'serial', 'local' or tcp://HOST:PORT"):
        tune(PENDUBOT, ctrl, scheduler="cluster9", **SMALL)


@pytest.fixture(scope="module")
def on_board():
    ctrl = control.get("pfl-smc", PENDUBOT, switch="sat:0.05")
    return tune(PENDUBOT, ctrl, seed=3, board="pendubot-2048", **SMALL)


def test_a_board_search_runs_the_board_and_searches_its_filter(on_board):
    """Every candidate carries the board's filter cutoff (within its bounds); the law is
    told the board's 3 N m; the reported objective is the balanced fraction of the best
    design re-run one state at a time by simulate(board=...) on roa_sample's states."""
    from types import SimpleNamespace

    from hsmc.analysis.benchmark import success
    from hsmc.sim import simulate
    from hsmc.sim.kernel import DIVERGED, FINISHED, SINGULAR
    from hsmc.tune.search import _draw

    res = on_board
    assert res.names[-1] == "est.cutoff_hz" and res.settings["board"] == "pendubot-2048"
    cut = res.history["est.cutoff_hz"]
    assert cut[0] == PRESET_CUTOFF and np.all((cut >= 2.0) & (cut <= 450.0)) and np.ptp(cut) > 1.0
    assert res.after.u_max == 3.0 and res.after.anti_windup
    best = int(np.nanargmax(res.history["objective"]))
    assert res.board.estimator.cutoff_hz == pytest.approx(cut[best], rel=1e-5)
    # roa_sample's draw, the same states
    x0 = _draw(DEFAULT_BOX, 30, 3)
    np.testing.assert_array_equal(x0, roa_sample(PENDUBOT, res.before, DEFAULT_BOX, 30, 3,
                                                 t_final=0.01)["x0"])  # fmt: skip
    finals = [
        simulate(
            PENDUBOT, res.after, x, t_final=2.0, dt=1e-3, board=res.board, stop_on_converge=True
        )  # fmt: skip
        for x in x0
    ]
    code = {"diverged": DIVERGED, "singular": SINGULAR}
    status = np.array([code.get(t.status, FINISHED) for t in finals])
    fake = SimpleNamespace(final=np.array([t.x[-1] for t in finals]), status=status)
    assert np.mean(success(PENDUBOT, fake)) == pytest.approx(res.objective_after)
    doc = res.to_json()
    assert doc["board"]["estimator"]["cutoff_hz"] == res.board.estimator.cutoff_hz


def test_lqr_is_tuned_under_the_board_by_the_same_procedure():
    res = tune(PENDUBOT, control.get("lqr", PENDUBOT), seed=3, board="pendubot-2048", **SMALL)
    assert res.names == ("q1", "q2", "q3", "q4", "r", "est.cutoff_hz")
    assert res.history["objective"].size == SMALL["budget"] + 1
    assert res.objective_after >= res.objective_before


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(search=("k", "est.L")), r"cannot search \['est.L'\]: the board's estimator"),
        (dict(control_period=2e-3), "give neither control_period"),
        (dict(scheduler="local"), "runs serially"),
    ],
)
def test_board_bad_input_is_named(kw, match):
    ctrl = control.get("pfl-smc", PENDUBOT, switch="sat:0.05")
    with pytest.raises(ValueError, match=match):
        tune(PENDUBOT, ctrl, board="pendubot-2048", **{**SMALL, **kw})


def test_cli_board():
    runner = CliRunner()
    base = ["tune", "pendubot", "--board", "pendubot-2048", "--no-progress"]
    r = runner.invoke(app, [*base, "--u-max", "2"])
    assert r.exit_code == 2 and "give --u-max in the board file instead" in " ".join(
        r.output.split()
    )
    r = runner.invoke(app, ["tune", "pendubot", "--board", "nope"])
    assert r.exit_code == 2 and "neither a preset" in r.output
    args = [*base, "--controller", "lqr", "--budget", "4", "--samples", "10"]
    r = runner.invoke(app, [*args, "--fresh-samples", "10", "--popsize", "4", "--t-final", "1",
                            "--json"])  # fmt: skip
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["board"]["name"] == "pendubot-2048" and "est.cutoff_hz" in out["searched"]


def test_robustness_under_a_board_is_the_benchmark_with_that_board():
    """The robustness objective under pendubot-2048 is run_benchmark's quick protocol with
    the board (the candidate's filter) as its board category, the design without a limit
    of its own (the categories tell it theirs)."""
    from dataclasses import replace

    from hsmc.analysis.benchmark import QUICK, run_benchmark
    from hsmc.sim.board import load

    ctrl = control.get("pfl-smc", PENDUBOT, switch="sat:0.05")
    res = tune(PENDUBOT, ctrl, objective="robustness", seed=5, budget=2, popsize=2,
               search=("k",), board="pendubot-2048")  # fmt: skip
    protocol = replace(QUICK, boards=(load("pendubot-2048"),))
    ref = run_benchmark(PENDUBOT, [ctrl], seed=5, protocol=protocol)
    assert res.objective_before == pytest.approx(ref.robustness["pfl-smc"])
    assert ref.scores["pfl-smc"]["board"] > 0

"""The page's callbacks without a browser (no server: refreshes run at once): changes rerun,
bad input is shown next to its field and never escapes a callback."""

import html

import pytest

pytest.importorskip("panel")

from hsmc import control, design, systems  # noqa: E402
from hsmc.app.page import TuningPage  # noqa: E402


@pytest.fixture(scope="module")
def page():
    return TuningPage()


def shown(pane) -> str:
    return html.unescape(pane.object or "")


def test_a_pole_change_reruns_and_fills_the_placed_gains(page):
    runs = page.runs
    page.poles[0].value = -6.0
    assert page.runs == runs + 1
    placed = [p for p in design.place(systems.get("pendubot"), [-6, -8, -9]) if p.positive][0]
    assert float(page.gain_inputs["alpha"].value) == pytest.approx(placed.alpha, rel=1e-5)
    assert page.result.check.hurwitz
    assert page.result.check.eigenvalues.real == pytest.approx([-9, -8, -6], abs=1e-9)


def test_bad_input_is_shown_and_nothing_escapes(page):
    runs = page.runs
    bad = {"eps": "zero", "mu2": "-2", "t_final": "x", "noise": "a,b", "delay": "-1"}
    for key, value in bad.items():
        getattr(page, key).value = value
    page.gain_inputs["k"].value = "-1"
    assert page.runs == runs  # not run
    assert "gain k must be > 0" in shown(page.errors["gain:k"])
    for key in bad:
        assert shown(page.errors[key]), key
    assert shown(page.crash) == ""
    good = {"eps": "0.05", "mu2": "0", "t_final": "10", "noise": "0", "delay": "0"}
    for key, value in good.items():
        getattr(page, key).value = value
    page.gain_inputs["k"].value = "2.5"
    assert page.runs > runs and all(shown(p) == "" for p in page.errors.values())


def test_a_controller_without_the_inner_loop(page):
    page.controller.value = "lqr"
    assert page.setup.controller.name == "lqr" and page.setup.inner is None
    assert "do not apply" in shown(page.checks)
    assert not page.poles[0].visible and page.switch.disabled
    page.controller.value = "pfl-smc"
    assert page.poles[0].visible and page.setup.inner is not None


def test_a_system_change_takes_its_defaults(page):
    page.system.value = "furuta"
    want = control.paper_x0("furuta", "pfl-smc")
    assert [float(w.value) for w in page.x0] == pytest.approx(want)
    assert page.setup.system.name == "furuta"
    assert page.fig_u.yaxis.axis_label == "u [N m]"
    page.system.value = "crane"  # -7, -8, -9 has no positive placement there: its own design
    assert page.inner.value == "alpha, c1, c2" and page.setup.system.name == "crane"
    assert page.fig_singular.xaxis.axis_label == page.setup.system.state_labels[0]
    assert "[m]" in page.fig_singular.xaxis.axis_label
    page.inner.value = "poles"
    assert "no placement" in shown(page.errors["poles"])
    page.system.value = "pendubot"
    page.inner.value = "poles"
    assert page.setup.system.name == "pendubot" and page.setup.placements


def test_torque_limit_runs_the_board_loop(page):
    page.u_max.value = "2.6"
    imp = page.setup.options["imperfections"]
    assert imp is not None and imp.u_max == 2.6
    assert abs(page.result.trajectory.u).max() <= 2.6 + 1e-12
    page.u_max.value = ""
    assert page.setup.options["imperfections"] is None


def test_the_anti_windup_box_is_on_whenever_a_limit_is_given(page):
    """The box defaults to on (the CLI's --u-max): greyed out without a limit, acting as
    soon as one is typed (the law told it), and unticked the law is not told (the actuator
    alone saturates: simulate --u-max 2.6 --no-anti-windup)."""
    assert page.anti_windup.value is True and page.anti_windup.disabled  # no limit yet
    assert page.setup.controller.u_max is None
    page.u_max.value = "2.6"
    assert not page.anti_windup.disabled
    assert page.setup.controller.u_max == 2.6 and page.setup.controller.anti_windup
    told = page.result.trajectory
    page.anti_windup.value = False
    assert page.setup.controller.u_max is None and not page.setup.controller.anti_windup
    assert page.setup.options["imperfections"].u_max == 2.6
    # the paper's x(0) needs 2.99 N m: the law that is told 2.6 never asks beyond it, the
    # other is clipped (docs/hardware.md, "Actuator limits")
    untold = page.result.trajectory
    assert abs(told.u_command).max() <= 2.6 + 1e-12 < abs(untold.u_command).max()
    page.anti_windup.value = True
    page.u_max.value = ""
    assert page.anti_windup.disabled and page.setup.controller.u_max is None
    page.controller.value = "lqr"  # a law without a limit of its own: nothing to tell
    page.u_max.value = "2.6"
    assert page.anti_windup.disabled
    page.u_max.value = ""
    page.controller.value = "pfl-smc"


@pytest.mark.slow
def test_benchmark_scores_on_request(page):
    from hsmc.analysis.benchmark import run_benchmark

    assert page.bench_with.value == ["lqr"]
    page._bench_clicked()  # without a server the job runs inline
    res = page.bench
    assert res.controllers == [page.setup.controller.name, "lqr"]
    direct = run_benchmark(page.setup.system, [page.setup.controller, "lqr"], quick=True)
    assert res.robustness == direct.robustness and res.roa_fraction == direct.roa_fraction
    text = shown(page.bench_note)
    assert f"{direct.robustness['lqr']:.2f}" in text
    if direct.robustness["lqr"] > direct.robustness[res.controllers[0]]:
        assert "lqr beats the design on robustness" in text  # a loss is said, with numbers
    assert not page.bench_progress.visible and not page.bench_button.disabled


def test_roa_map_inline(page):
    page.roa_n.value = "3"
    page._roa_clicked()
    assert page.roa is not None and page.roa[1]["status"].shape == (3, 3)
    assert "9 cases" in shown(page.roa_note)
    page.roa_n.value = "1"
    page._roa_clicked()
    assert "from 2 to 201" in shown(page.errors["roa_n"])


def test_stale_marks_and_a_good_run_clears_the_crash_pane(page):
    page.crash.object = "<pre>an earlier traceback</pre>"
    page.poles[0].value = 3.0  # (10) fails: not run, the plots marked stale
    assert "must have negative real parts ((10): A_nominal Hurwitz), got 3" in shown(
        page.errors["poles"]
    )
    assert "data-stale='1'" in page.status.object
    assert page.fig_states.title.text == "states (stale: the last valid design)"
    page.poles[0].value = -7.0
    assert "data-stale" not in page.status.object and page.fig_states.title.text == "states"
    assert shown(page.crash) == ""  # the good run cleared it


def test_huge_gain_and_delay_give_messages(page):
    runs = page.runs
    page.gain_inputs["k"].value = "1e308"  # runs, and breaks down: reported, no crash
    assert page.runs == runs + 1 and page.result.trajectory.status in ("singular", "diverged")
    assert "max |u|" in page.status.object and shown(page.crash) == ""
    page.delay.value = "1e9"  # refused by the library before anything is allocated
    assert "in [0, 1,000,000], got 1,000,000,000" in shown(page.errors["delay"])
    page.delay.value = "200000"  # allowed, but longer than the run: the page's own check
    assert "at most 100000" in shown(page.errors["delay"]) and page.runs == runs + 1
    page.delay.value = "0"
    page.gain_inputs["k"].value = "2.5"
    assert page.result.trajectory.status == "converged" and shown(page.crash) == ""


def test_singular_policy_choice_and_units_in_labels(page):
    assert page.singular_kind.options == ["stop", "bound"]
    page.singular_kind.value = "bound"
    assert page.setup.controller.options["singular_policy"] == "bound:0.05"
    page.singular_kind.value = "stop"
    assert [w.name for w in page.x0] == ["x1(0) [rad]", "x2(0) [rad/s]", "x3(0) [rad]",
                                         "x4(0) [rad/s]"]  # fmt: skip
    assert page.u_max.name == "torque limit u_max [N m]"
    labels = {k: w.name for k, w in page.gain_inputs.items()}
    assert labels == {"alpha": "alpha [-]", "c1": "c1 [1/s]", "c2": "c2 [1/s]", "k": "k [1/s]",
                      "eta": "eta [rad/s^2]", "k1": "k1 [1/s^2]", "k2": "k2 [1/s]"}  # fmt: skip
    assert "[1/s^2]" in page.mu2.name


def test_roa_progress_reports_an_estimate(page, monkeypatch):
    from hsmc.app import page as page_module
    from hsmc.app import results

    page.roa_n.value = "5"  # (a refresh: before the clock below)
    ticks = iter([0.0, 0.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0])
    monkeypatch.setattr(page_module.time, "perf_counter", lambda: next(ticks, 3.0))
    notes = []

    def fake_map(setup, window, n, report):
        report(0.25)  # 3 s for a quarter: about 9 s left
        notes.append(shown(page.roa_note))
        raise ValueError("stopped here")

    monkeypatch.setattr(results, "roa_map", fake_map)
    page._roa_clicked()
    assert notes == [
        "<span class='eta'>ROA map, 25 cases: 25% done in 3.0 s, about 9 s left</span>"
    ]


def test_a_board_choice_runs_the_boards_loop(page):
    """pendubot-2048 on the page: the run is ``simulate(..., board=...)`` of the law told the
    board's limit (what ``hsmc simulate --board`` runs), its status and band shown."""
    import numpy as np

    from hsmc import sim

    assert page.board.options == ["none", "ideal", "pendubot-2048", "stand-imu"]
    for w, v in zip(page.x0, ("0", "0.3", "0", "0"), strict=True):
        w.value = v
    page.t_final.value = "3"
    page.board.value = "pendubot-2048"
    setup = page.setup
    assert setup.options["board"].name == "pendubot-2048"
    assert setup.options["imperfections"] is None and setup.options["control_period"] is None
    plant = systems.get("pendubot")
    gains = {k: setup.controller.gains[k] for k in control.REGISTRY["pfl-smc"].parameters}
    told = control.get(
        "pfl-smc", plant, switch=str(setup.controller.switch), u_max=3.0, anti_windup=True, **gains
    )
    want = sim.simulate(plant, told, [0, 0.3, 0, 0], t_final=3.0, dt=1e-4, board="pendubot-2048")
    traj = page.result.trajectory
    assert traj.status == want.status and traj.reason == want.reason
    np.testing.assert_allclose(traj.x, want.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.u, want.u, rtol=0, atol=1e-12)
    # PWM steps of 3/255 N m: the board's actuator ran
    np.testing.assert_allclose(traj.u / (3 / 255), np.round(traj.u / (3 / 255)), atol=1e-9)
    status = shown(page.status)
    band = want.info["band"]
    assert (
        "board <b class='board'>pendubot-2048</b> (1000 Hz, estimator filtered, limit 3)" in status
    )
    assert "band |x1| ≤ 0.0092, |x3| ≤ 0.0092 rad (3 counts of 2048, 2048 counts/rev)" in status
    assert f"max |x1| = {band['amplitude'][0]:.3g}" in status
    assert ("held" if band["held"] else "not held") + "</span>" in status
    assert f">{want.status}</b>: {want.reason}" in status
    # a field the board sets, changed beside it: refused on the board's field, not run
    runs = page.runs
    page.u_max.value = "2.6"
    assert page.runs == runs
    assert "clear u_max (or choose no board)" in shown(page.errors["board"])
    page.u_max.value = ""
    page.board.value = "none"
    assert page.setup.options["board"] is None
    for w, v in zip(page.x0, ("0.4", "0.2", "-0.55", "0.2"), strict=True):
        w.value = v
    page.t_final.value = "10"

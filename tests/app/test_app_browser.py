"""The tuning page in a real headless Chromium: what a user does, checked against the library.

Every expected number comes from the library called here directly (placement, simulate,
the design checks, the CLI), not from the page. The tests run in order on one page.
"""

import json
import os
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from hsmc import control, design, sim, systems
from hsmc.app.browser import first_view
from hsmc.cli import app as cli
from hsmc.control.gains_file import load_gains

pytestmark = pytest.mark.slow  # a real browser: CI's second pass (`pytest -m slow`)
PlaywrightTimeout = pytest.importorskip(
    "playwright.sync_api", reason="playwright is not installed: pip install -e .[dev]"
).TimeoutError

X0 = [0.4, 0.2, -0.55, 0.2]  # the paper's pendubot x(0), Fig. 3 (the page's default)

JS_TRAJECTORY = """() => {
  const s = Bokeh.documents[0].get_model_by_name('trajectory');
  return {x3: Array.from(s.data.x3), t: Array.from(s.data.t)};
}"""
JS_CHANGED = """(before) => {
  const s = Bokeh.documents[0].get_model_by_name('trajectory');
  const x3 = s.data.x3;
  if (x3.length !== before.length) return true;
  for (let i = 0; i < x3.length; i++) if (x3[i] !== before[i]) return true;
  return false;
}"""


def run_id(page) -> int:
    return int(page.locator(".status [data-run]").get_attribute("data-run"))


def _attribute(page, selector, name):
    """``name`` of the first element at ``selector`` now, None where there is none (the
    pane may be replaced between finding and reading it)."""
    try:
        return page.locator(selector).first.get_attribute(name, timeout=1_000)
    except PlaywrightTimeout:
        return None


def set_field(page, key, value, new_run=True):
    """Type ``value`` into field ``key`` and press Enter; with ``new_run``, wait for the run
    it starts and return its status (:func:`wait_run`)."""
    before = run_id(page)
    box = page.locator(f".field-{key} input")
    box.fill(str(value))
    box.press("Enter")
    return wait_run(page, before) if new_run else None


def wait_run(page, before, timeout_s=60.0) -> str:
    """Until a run after ``before`` is shown, its design checks included: the status and the
    checks name the same run, not ``before`` (a run a newer one overtook is not waited for:
    its checks are skipped); its status (``converged``...). The status read at that moment:
    a later query may catch the pane between two renders. On a timeout, what the page shows
    instead."""
    deadline = time.monotonic() + timeout_s
    while True:
        run = _attribute(page, ".status [data-run]", "data-run")
        status = _attribute(page, ".status [data-run]", "data-status")
        checks = _attribute(page, ".checks [data-run]", "data-run")
        if run not in (None, str(before)) and status != "running" and checks == run:
            return status
        if time.monotonic() > deadline:
            crash = page.locator(".crash pre")
            pytest.fail(
                f"no run after {before} shown with its checks within {timeout_s:.0f} s: the "
                f"status shows run {run} ({status}), the checks run {checks}; crash report: "
                + (crash.first.text_content() if crash.count() else "none")
            )
        time.sleep(0.05)


def error_text(page, key) -> str:
    msg = page.locator(f".error-{key} .message")
    return msg.text_content() if msg.count() else ""


def verdicts(page) -> dict:
    return {
        v.get_attribute("data-check"): v.get_attribute("data-pass") == "1"
        for v in page.locator(".checks .verdict").all()
    }


def expected(p1, p2=-8.0, p3=-9.0, **kw):
    """The library's run and checks for poles (p1, p2, p3) on the pendubot, Theorem 1."""
    plant = systems.get("pendubot")
    chosen = [p for p in design.place(plant, [p1, p2, p3]) if p.positive][0]
    ctrl = control.get(
        "pfl-smc", plant, switch="sat:0.05", alpha=chosen.alpha, c1=chosen.c1, c2=chosen.c2
    )
    return plant, chosen, sim.simulate(plant, ctrl, X0, t_final=10.0, dt=1e-4, **kw)


def library_verdicts(check) -> dict:
    out = {"hurwitz": check.hurwitz}
    out.update({c.name: c.passed for c in check.routh_hurwitz + check.robust})
    return out


def test_page_loads_with_the_paper_design(page):
    plant, chosen, traj = expected(-7.0)
    wait_run(page, 0)  # the first run, checks included
    status = page.locator(".status [data-run]")
    assert status.get_attribute("data-status") == traj.status == "converged"
    data = page.evaluate(JS_TRAJECTORY)
    # the plotted envelope keeps every extreme of the run exactly
    assert max(data["x3"]) == pytest.approx(traj.x[:, 2].max(), abs=1e-12)
    assert min(data["x3"]) == pytest.approx(traj.x[:, 2].min(), abs=1e-12)
    check = design.check(plant, chosen.alpha, chosen.c1, chosen.c2, 0.0)
    assert verdicts(page) == library_verdicts(check)
    assert all(verdicts(page).values())  # a placement at -7, -8, -9 is Hurwitz, mu2 = 0
    alpha = page.locator(".field-gain-alpha input").input_value()
    assert float(alpha) == pytest.approx(chosen.alpha, rel=1e-5)


def test_pole_slider_moves_the_plot_and_the_verdicts(page, capsys):
    plant = systems.get("pendubot")
    handle = page.locator(".field-pole-1 .noUi-handle")
    step = 0.1  # the slider's step; one key press moves one step
    designs = {}
    for p1 in (-7.0, -7.0 + step):
        c = [p for p in design.place(plant, [p1, -8.0, -9.0]) if p.positive][0]
        designs[p1] = design.check(plant, c.alpha, c.c1, c.c2, 0.0).max_mu2
    # a mu2 between the two designs' largest tolerated values: (45) flips with the pole
    mu2 = 0.5 * (designs[-7.0] + designs[-7.0 + step])
    set_field(page, "mu2", f"{mu2:.10g}")
    before_verdicts = verdicts(page)
    before = page.evaluate(JS_TRAJECTORY)["x3"]
    run = run_id(page)
    handle.focus()
    start = time.perf_counter()
    page.keyboard.press("ArrowRight")
    page.wait_for_function(JS_CHANGED, arg=before, polling="raf")
    latency = time.perf_counter() - start
    with capsys.disabled():
        print(f"\n[hsmc app] slider change -> updated trajectory plot: {1e3 * latency:.0f} ms")
    wait_run(page, run)  # the checks pane comes with the same update
    p1 = float(page.locator(".field-pole-1 input").input_value())
    assert p1 == pytest.approx(-7.0 + step, abs=1e-9)
    _, chosen, traj = expected(p1)
    data = page.evaluate(JS_TRAJECTORY)
    assert max(data["x3"]) == pytest.approx(traj.x[:, 2].max(), abs=1e-12)
    want = library_verdicts(design.check(plant, chosen.alpha, chosen.c1, chosen.c2, mu2))
    assert verdicts(page) == want
    assert verdicts(page) != before_verdicts


def test_bad_value_gets_the_cli_message_next_to_the_field(page):
    cli_out = CliRunner().invoke(cli, ["simulate", "pendubot", "--param", "k=-1"]).output
    before = run_id(page)
    set_field(page, "gain-k", "-1", new_run=False)
    page.locator(".error-gain-k .message").wait_for()
    message = error_text(page, "gain-k")
    assert message == "gain k must be > 0, got -1.0"
    assert message in " ".join(cli_out.split())  # the CLI prints the same sentence
    assert run_id(page) == before  # not run; the last good plots stay
    set_field(page, "gain-k", "abc", new_run=False)
    page.locator(".error-gain-k .message", has_text="abc").wait_for()
    assert "not a number" in error_text(page, "gain-k")
    set_field(page, "gain-k", "2.5")  # fixed: the message goes, the page runs again
    assert error_text(page, "gain-k") == ""
    assert page.locator(".crash pre").count() == 0  # nothing broke on the server


def test_export_gains_that_the_cli_accepts(page, tmp_path):
    with page.expect_download() as info:
        page.locator(".export-gains button").click()
    path = tmp_path / "gains.json"
    info.value.save_as(path)
    system, name, switch, gains = load_gains(path)
    assert (system, name, switch) == ("pendubot", "pfl-smc", "sat:0.05")
    p1 = float(page.locator(".field-pole-1 input").input_value())
    plant, chosen, traj = expected(p1)
    assert gains["alpha"] == pytest.approx(chosen.alpha, rel=1e-12)
    assert gains["k"] == 2.5
    # hsmc simulate --gains FILE runs the design the page ran (same x(0), horizon, step)
    out = CliRunner().invoke(cli, ["simulate", "pendubot", "--gains", str(path), "--json"])
    assert out.exit_code == 0, out.output
    summary = json.loads(out.stdout)
    assert summary["status"] == traj.status
    np.testing.assert_allclose(summary["final_state"], traj.x[-1], atol=1e-12)
    with page.expect_download() as info:
        page.locator(".export-figures button").click()
    png = tmp_path / "figures.png"
    info.value.save_as(png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_roa_map_on_request(page):
    n = 5
    set_field(page, "roa-n", str(n))
    page.locator(".roa-button button").click()
    page.locator(".roa-note .roa-done").wait_for(timeout=180_000)
    image = page.evaluate(
        "() => Array.from(Bokeh.documents[0].get_model_by_name('roa').data.image[0])"
    )
    status = np.asarray(image, float).reshape(n, n)  # rows: x3, columns: x1
    # each cell against a single run of the compiled loop from that state
    p1 = float(page.locator(".field-pole-1 input").input_value())
    plant = systems.get("pendubot")
    chosen = [p for p in design.place(plant, [p1, -8.0, -9.0]) if p.positive][0]
    ctrl = control.get(
        "pfl-smc", plant, switch="sat:0.05", alpha=chosen.alpha, c1=chosen.c1, c2=chosen.c2
    )
    axis = np.linspace(-1.0, 1.0, n)
    names = {v: k for k, v in sim.STATUS_NAMES.items()}
    for j, x3 in enumerate(axis):
        for i, x1 in enumerate(axis):
            run = sim.simulate(plant, ctrl, [x1, X0[1], x3, X0[3]], t_final=10.0, dt=1e-4,
                               stop_on_converge=True)  # fmt: skip
            assert status[j, i] == names[run.status], (x1, x3)


def shot(page, name, tmp_path):
    """A screenshot of the whole page: into ``$HSMC_SCREENSHOTS`` (docs/figures when making
    the docs' pictures), else the test's temporary folder."""
    folder = Path(os.environ.get("HSMC_SCREENSHOTS") or tmp_path)
    page.wait_for_timeout(300)
    page.screenshot(path=str(folder / name), full_page=True)
    return folder / name


def test_first_view_time(browser, page, app_url, capsys):
    """A new session on the warm server, in a browser that has loaded the page before (its
    scripts cached), from the request to the first run shown: printed (docs/app.md quotes
    it), never asserted (a timing)."""
    times = []
    context = browser.new_context(viewport={"width": 1500, "height": 1250})
    for _ in range(4):
        p = context.new_page()
        times.append(first_view(p, app_url, 120_000))
        # what the first view does not show is not built: the ROA map's figure
        assert p.locator(".roa-plot canvas").count() == 0
        p.close()
    context.close()
    times = times[1:]  # the first load fills the browser's cache
    with capsys.disabled():
        print("\n[hsmc app] first view (status shown, checks shown): "
              + ", ".join(f"{a:.2f} s, {b:.2f} s" for a, b in times))  # fmt: skip


def test_positive_pole_gets_the_cli_message_and_the_plots_go_stale(page, tmp_path):
    cli_out = CliRunner().invoke(cli, ["design", "pendubot", "--poles", "3", "-8", "-9"])
    assert cli_out.exit_code == 2
    set_field(page, "pole-1", "3", new_run=False)
    page.locator(".error-poles .message").wait_for()
    message = error_text(page, "poles")
    assert (
        message
        == "poles must have negative real parts ((10): A_nominal Hurwitz), got 3; e.g. -7 -8 -9"
    )
    assert message in " ".join(cli_out.output.split())
    page.locator(".status [data-stale='1']").wait_for()
    assert "stale" in page.locator(".status .stale").text_content()
    title = page.evaluate("() => Bokeh.documents[0].get_model_by_name('trajectory') !== null")
    assert title
    shot(page, "app-bad-value.png", tmp_path)
    before = run_id(page)
    set_field(page, "pole-1", "-7", new_run=False)
    assert wait_run(page, before) == "converged"
    assert error_text(page, "poles") == ""
    assert page.locator(".status [data-stale='1']").count() == 0
    shot(page, "app-good-value.png", tmp_path)


def test_singular_policy_is_a_choice_list_and_symbols_are_explained(page):
    options = page.locator(".field-singular-policy select option").all_text_contents()
    assert options == ["stop", "bound"]
    text = page.locator(".symbols small").first.text_content()
    assert "(10): A_nominal Hurwitz" in text and "(45): Corollary 1" in text
    labels = page.locator(".field-x0-0 label").text_content()
    assert labels.strip() == "x1(0) [rad]"
    before = run_id(page)
    page.locator(".field-singular-policy select").select_option("bound")
    wait_run(page, before)
    set_field(page, "singular-delta", "-1", new_run=False)
    page.locator(".error-singular-policy .message").wait_for()
    assert "the band must be > 0" in error_text(page, "singular-policy")
    before = run_id(page)
    page.locator(".field-singular-policy select").select_option("stop")
    wait_run(page, before)  # the next test starts from this run, not from one on its way
    assert page.locator(".status [data-stale='1']").count() == 0
    assert error_text(page, "singular-policy") == ""


def test_huge_values_give_messages_not_crashes(page):
    before = run_id(page)
    set_field(page, "gain-k", "1e308", new_run=False)
    # it runs: the simulator reports where it broke down
    assert wait_run(page, before) in ("singular", "diverged")
    assert page.locator(".crash pre").count() == 0
    set_field(page, "delay", "1e9", new_run=False)  # the library's refusal, before allocating
    page.locator(".error-delay .message").wait_for()
    assert "in [0, 1,000,000], got 1,000,000,000" in error_text(page, "delay")
    set_field(page, "delay", "200000", new_run=False)  # longer than the run: the page's check
    page.locator(".error-delay .message:has-text('at most 100000')").wait_for()
    assert "delay = 200000 samples is longer than the run" in error_text(page, "delay")
    set_field(page, "delay", "0")  # valid again: it runs (k still 1e308)
    assert set_field(page, "gain-k", "2.5") == "converged"
    assert page.locator(".crash pre").count() == 0


def test_board_choice_shows_the_boards_run(page):
    """pendubot-2048 chosen: the run is the library's ``simulate(..., board=...)`` of the law
    told the board's limit (``hsmc simulate --board``), with the band shown; a field the board
    sets is refused on the board's field; "none" goes back to the ideal loop."""
    # the board's card comes after the first view (run alone, this test is the first)
    page.locator(".field-board select option").first.wait_for(state="attached")
    options = page.locator(".field-board select option").all_text_contents()
    assert options == ["none", "ideal", "pendubot-2048", "stand-imu"]
    p1 = float(page.locator(".field-pole-1 input").input_value())
    plant = systems.get("pendubot")
    chosen = [p for p in design.place(plant, [p1, -8.0, -9.0]) if p.positive][0]
    ctrl = control.get("pfl-smc", plant, switch="sat:0.05", alpha=chosen.alpha, c1=chosen.c1,
                       c2=chosen.c2, u_max=3.0, anti_windup=True)  # fmt: skip
    want = sim.simulate(plant, ctrl, X0, t_final=10.0, dt=1e-4, board="pendubot-2048")
    before = run_id(page)
    page.locator(".field-board select").select_option("pendubot-2048")
    assert wait_run(page, before) == want.status
    status = page.locator(".status [data-run]")
    assert page.locator(".status .board").text_content() == "pendubot-2048"
    band = want.info["band"]
    held = page.locator(".status .band")
    assert held.get_attribute("data-held") == str(band["held"]).lower()
    text = " ".join(status.text_content().split())
    assert want.reason in text and "band |x1| ≤ 0.0092, |x3| ≤ 0.0092 rad" in text
    data = page.evaluate(JS_TRAJECTORY)
    assert max(data["x3"]) == pytest.approx(want.x[:, 2].max(), abs=1e-12)
    set_field(page, "u-max", "2.6", new_run=False)
    page.locator(".error-board .message").wait_for()
    assert "clear u_max (or choose no board)" in error_text(page, "board")
    set_field(page, "u-max", "")  # the board's run again
    before = run_id(page)
    page.locator(".field-board select").select_option("none")
    wait_run(page, before)
    assert page.locator(".status .board").count() == 0

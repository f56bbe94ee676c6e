"""``hsmc reproduce`` end to end (horizons shortened to 5 s), the claims with numbers, and
the figures and report it writes."""

import json
import math
import re

import matplotlib.image as mpimg
import numpy as np
import pytest
from typer.testing import CliRunner

from hsmc import paper
from hsmc.cli import app
from hsmc.paper import claims, experiments, facts, verdicts
from hsmc.paper.experiments import REF28, T1, T2

T_SHORT = 5.0  # after both switching times (1.9 s, 3.2 s) and the settling (< 2 s)
#: The whole reproduction (every experiment, minutes on 2 cores from an empty cache): the
#: slow pass (``python -m pytest -m slow``, CI's second pass)
SLOW = pytest.mark.slow


@pytest.fixture(scope="module")
def rep(tmp_path_factory):
    return paper.reproduce(tmp_path_factory.mktemp("results"), t_final=T_SHORT, progress=False)


@SLOW
def test_every_figure_is_written_as_a_png(rep):
    names = sorted(p.name for p in rep.out.glob("*.png"))
    expected = sorted(
        [f"fig{n}.png" for n in (3, 4, 5, 6, 7, 8, 9, 11, 12, 14, 15)]
        + ["baselines-states.png", "baselines-control.png"]
    )
    assert names == expected
    assert sorted(f"{f}.png" for f in paper.all_figures(paper_only=True)) == expected[2:]
    for p in rep.figures:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        img = mpimg.imread(p)
        assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 400
        assert img[..., :3].std() > 0.05  # not a blank canvas


@SLOW
def test_theorem2_peak_u_below_theorem1_nominal(rep):
    res = rep.results["fig3-4"]
    u1 = np.max(np.abs(res.by_label(T1).traj.u[:-1]))
    u2 = np.max(np.abs(res.by_label(T2).traj.u[:-1]))
    assert u2 < u1
    assert res.by_label(T1).traj.status == res.by_label(T2).traj.status == "converged"
    c = claims.peak_u(res)
    assert c.holds and f"{u2:.4g}" in c.evidence and f"{u1:.4g}" in c.evidence


@SLOW
@pytest.mark.parametrize("key, t_switch", [("fig5-6", 3.2), ("fig7-8", 1.9)])
def test_switching_jump_is_measured_against_theorem2s_peak(rep, key, t_switch):
    """ "A very huge jump": the jump at the switch over Theorem 2's own peak |u|, recomputed
    from the samples; the claim holds exactly when the ratio reaches JUMP_FACTOR."""
    r = rep.results[key].by_label(REF28)
    assert r.switch_time == pytest.approx(t_switch, abs=1e-9)
    k = int(np.searchsorted(r.traj.t, t_switch))
    jump = abs(r.traj.u[k] - r.traj.u[k - 1])
    peak2 = np.max(np.abs(rep.results[key].by_label(T2).traj.u[:-1]))
    c = claims.switching_jump(rep.results[key])
    assert (claims._jump(rep.results[key])[0] >= 0) == (jump / peak2 >= claims.JUMP_FACTOR)
    assert f"{jump:.4g} N m" in c.evidence and f"{peak2:.4g} N m" in c.evidence
    assert "Theorem 2's own peak" in c.criterion
    # the verdict over the open choices: holds only if the figures' choice holds too
    assert c.verdict in verdicts.VERDICTS[:3]
    if c.verdict == verdicts.HOLDS:
        assert jump / peak2 >= claims.JUMP_FACTOR
    full = next(x for x in rep.claims if x.figure == c.figure and "jump" in x.statement)
    assert full.evidence.startswith(c.evidence.split(";")[0])


@SLOW
def test_better_transient_is_decided_by_settling_time_and_iae(rep):
    res = rep.results["fig3-4"]
    t1, t2 = (res.by_label(lab).traj for lab in (T1, T2))
    e1 = np.sum(np.abs(t1.x[:-1, :4])) * np.diff(t1.t)[0]
    e2 = np.sum(np.abs(t2.x[:-1, :4])) * np.diff(t2.t)[0]
    c = claims.better_transient(res)  # the figures' choice alone: holds or does not
    s1, s2 = t1.settling_time, t2.settling_time
    assert c.holds == bool(s1 is not None and s2 is not None and s1 < s2 and e1 < e2)
    assert c.verdict == (verdicts.HOLDS if c.holds else verdicts.FAILS)
    assert f"{e1:.4g}" in c.evidence and f"{e2:.4g}" in c.evidence
    assert "transient response of the closed-loop system is better" in c.words


@SLOW
def test_remark4_is_decided_by_the_measured_region(rep):
    """Each step between neighbouring pole scales by the Wilson intervals printed in the
    report (3000 states): a trend holds if every step's intervals are disjoint its way."""
    found = [c for c in rep.claims if c.figure == "remark4"]
    assert len(found) == 2
    text = rep.report.read_text()
    rows = re.findall(
        r"^\| ([\d.]+) \| [^|]+ \| [^|]+ \| ([\d.]+) \[([\d.]+), ([\d.]+)\]", text, re.M
    )
    ci = {float(s): (float(lo), float(hi)) for s, _, lo, hi in rows}
    assert sorted(ci) == sorted(paper.facts.REMARK4_SCALES)
    assert "from the same 3000 seeded states" in text
    for claim, order in ((found[0], [1.0, 1.5, 2.0]), (found[1], [1.0, 0.75, 0.5])):
        steps = []
        for a, b in zip(order, order[1:], strict=False):
            if ci[b][1] < ci[a][0] - 1e-3:  # b clearly below a: as claimed (faster)
                steps.append("down")
            elif ci[b][0] > ci[a][1] + 1e-3:
                steps.append("up")
            elif max(ci[a][0], ci[b][0]) < min(ci[a][1], ci[b][1]) - 1e-3:
                steps.append("overlap")
            else:
                steps.append("edge")  # printed to 3 digits: too close to call here
        want = "down" if order[1] > 1 else "up"
        if "edge" in steps:
            continue
        if all(s == want for s in steps):
            assert claim.verdict == verdicts.HOLDS, (claim.evidence, steps)
        elif any(s not in (want, "overlap") for s in steps):
            assert claim.verdict == verdicts.FAILS, (claim.evidence, steps)
        else:
            assert claim.verdict == verdicts.UNDECIDED, (claim.evidence, steps)


@SLOW
def test_larger_d2_gives_smaller_error(rep):
    res = rep.results["fig9"]
    for dist in {r.run.disturbance for r in res.results}:
        runs = sorted(
            (r for r in res.results if r.run.disturbance == dist), key=lambda r: r.gains["D2"]
        )
        assert [r.gains["D2"] for r in runs] == list(experiments.FIG9_D2)
        # the error recomputed from the samples (rectangle rule with the held step)
        err = [np.sum(np.abs(r.traj.x[:-1, :4])) * np.diff(r.traj.t)[0] for r in runs]
        assert all(b < a for a, b in zip(err, err[1:], strict=False)), (dist, err)
        np.testing.assert_allclose(err, [claims.total_iae(r.traj) for r in runs], rtol=1e-9)
    assert all(c.holds for c in claims.d2_effect(res))


@SLOW
def test_furuta_converges_under_the_disturbance(rep):
    r = rep.results["fig11-12"].by_label(T2)
    assert r.disturbance["name"] == "paper-sin" and r.disturbance["amplitude"] == 0.5
    tail = r.traj.x[r.traj.t >= 4.0, :4]
    assert np.max(np.abs(tail)) < 1e-2
    assert np.max(np.abs(r.traj.x[0, :4])) > 0.5  # it started far away


@SLOW
def test_quadrotor_offsets_and_uncontrollable_mode(rep):
    r = rep.results["fig14-15"].results[0]
    assert r.traj.info["control_period"] == pytest.approx(1 / experiments.QUADROTOR_RATE_HZ)
    phi, theta = np.degrees(r.traj.x[-1, [0, 2]])
    assert phi == pytest.approx(-0.39, abs=0.005) and theta == pytest.approx(0.39, abs=0.005)
    # the input is held over each controller period: u changes only every 5 ms
    assert np.all(np.diff(r.traj.t) == pytest.approx(1 / experiments.QUADROTOR_RATE_HZ))
    from hsmc.paper import facts

    q = facts.quadrotor_facts(r.traj)
    assert (q["rank_r0"], q["rank_r50"]) == (2, 3)
    np.testing.assert_allclose(q["closed_form_deg"], (phi, theta), atol=2e-3)


@SLOW
def test_report_shows_the_quadrotor_stand_at_board_rates(rep):
    """Noisy, quantized sensors at 50..1000 Hz: the offset stays at the closed form of the
    conserved Ixx phi - Iyy theta, and the chattering grows with the rate."""
    text = rep.report.read_text()
    rows = re.findall(
        r"^\| (\d+) \| (\w+) \| (-?[\d.]+), (-?[\d.]+) \| [^|]+ \| ([\d.e+]+) \|", text, re.M
    )
    assert [int(r[0]) for r in rows] == [50, 100, 200, 500, 1000]
    for _, status, phi, theta, _ in rows:
        assert status in ("finished", "converged")
        assert float(phi) == pytest.approx(-0.390, abs=0.02)
        assert float(theta) == pytest.approx(0.390, abs=0.02)
    tv = [float(r[4]) for r in rows]
    assert tv == sorted(tv) and tv[-1] > 5 * tv[0]


@SLOW
def test_report_is_written_with_the_runs_numbers(rep):
    text = rep.report.read_text()
    for f in paper.all_figures():
        assert f"![{f}]({f}.png)" in text
    for key, res in rep.results.items():
        for r in res.results:
            m = r.traj.metrics()
            row = f"| {r.run.label} | {r.traj.status} | "
            assert row in text, (key, row)
            assert f"{m['max_abs_u']:.4g}" in text
    # the paper's printed design numbers beside hsmc.design's (when it is installed)
    assert "-6.9942, -7.9998, -9.0158" in text
    assert "no initial tracking error: **converged**" in text
    assert "x1d(0) = x1d'(0) = 0: **singular**" in text
    assert re.search(r"rank of the controllability matrix: 2 of 4 at r = 0", text)
    saved = json.loads((rep.out / "claims.json").read_text())
    assert [c["holds"] for c in saved] == [c.holds for c in rep.claims]
    assert all(c["criterion"] for c in saved)
    assert rep.ok == all(c.holds for c in rep.claims) and len(rep.claims) == 13
    for c in rep.claims:
        if not c.holds:
            cell = c.statement.replace("|", "\\|")
            assert f"| {c.figure} | {cell} |" in text


@SLOW
def test_report_design_numbers_come_from_hsmc_design(rep):
    from hsmc import design

    if not hasattr(design, "place"):
        pytest.skip("hsmc.design.place has not landed")
    text = rep.report.read_text()
    m = re.search(
        r"pendubot.*?placement at \{-7, -8, -9\}.*?: \(([-\d.]+), ([-\d.]+), "
        r"([-\d.]+)\)",
        text,
        re.S,
    )
    assert m, "no placement line for the pendubot"
    np.testing.assert_allclose([float(v) for v in m.groups()], (0.619, 7.5676, 5.6899), atol=6e-5)
    eig = re.search(
        r"### pendubot.*?eigenvalues of A_nominal \(hsmc.design.check\): ([^;]+);", text, re.S
    ).group(1)
    np.testing.assert_allclose(
        sorted(float(v) for v in eig.split(",")), (-9.0158, -7.9998, -6.9942), atol=6e-5
    )
    quad = re.search(
        r"A_nominal for alpha = 1, c1 = c2 = 5: eigenvalues ([^,]+), ([^,]+), "
        r"([^,]+), so",
        text,
    )
    np.testing.assert_allclose(sorted(float(v) for v in quad.groups()), (-5, 0, 0), atol=1e-9)
    assert re.search(r"vanishes at \|x1\| = [\d.]+ rad, cos x1 = 0\.80[78]", text)
    x3 = float(re.search(r"alpha g2/g1 \+ 1 = 0 at \|x3\| = ([\d.]+)", text).group(1))
    assert x3 == pytest.approx(0.693, abs=5e-4)


def test_svg_and_selection(tmp_path, monkeypatch):
    def not_asked(*a, **k):
        raise AssertionError("--only fig14 ran the Remark 4 check")

    # --only runs what it names, nothing else (Remark 4 is 400 states x 5 pole scales)
    monkeypatch.setattr(facts, "remark4_region", not_asked)
    rep = paper.reproduce(tmp_path, fmt="svg", only=["fig14"], t_final=1.0, progress=False)
    assert sorted(p.name for p in rep.figures) == ["fig14.svg", "fig15.svg"]
    assert "<svg" in rep.figures[0].read_text()[:2000]
    assert list(rep.results) == ["fig14-15"]


def test_bad_input_is_named(tmp_path):
    with pytest.raises(ValueError, match="unknown figure format 'jpg'.*png, svg, pdf"):
        paper.reproduce(tmp_path, fmt="jpg", progress=False)
    with pytest.raises(ValueError, match="unknown experiment.*'fig10'"):
        paper.reproduce(tmp_path, only=["fig10"], progress=False)
    with pytest.raises(ValueError, match="t_final must be > 0"):
        paper.reproduce(tmp_path, t_final=-1.0, progress=False)


@SLOW
def test_cli_experiments_and_reproduce(tmp_path):
    runner = CliRunner()
    res = runner.invoke(app, ["experiments", "--json"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)
    assert [r["key"] for r in rows] == [e.key for e in paper.EXPERIMENTS]
    fig78 = next(r for r in rows if r["key"] == "fig7-8")
    assert fig78["runs"][1]["gains"]["t_switch"] == 1.9
    res = runner.invoke(
        app,
        [
            "reproduce",
            "--out",
            str(tmp_path),
            "--only",
            "fig3-4",
            "--t-final",
            "3",
            "--no-progress",
            "--check-claims",
        ],
    )
    # --check-claims: exit 1 exactly when one of the paper's claims does not hold
    saved = json.loads((tmp_path / "claims.json").read_text())
    assert res.exit_code == (0 if all(c["holds"] for c in saved) else 1), res.output
    # each claim printed with its three-way verdict (holds, does not hold, undecided)
    verdicts = ("holds", "does not hold", "undecided")
    assert sum(res.stdout.count(w) for w in verdicts) >= len(saved), res.stdout
    assert (tmp_path / "fig4.png").exists()
    # without it a claim that fails is reported, and the reproduction itself succeeded
    out2 = tmp_path / "plain"
    res = runner.invoke(
        app,
        ["reproduce", "--out", str(out2), "--only", "fig3-4", "--t-final", "3", "--no-progress"],
    )
    assert res.exit_code == 0, res.output
    n_failed = sum(not c["holds"] for c in json.loads((out2 / "claims.json").read_text()))
    assert (f"{n_failed} of the paper's" in res.output) == (n_failed > 0), res.output
    res = runner.invoke(app, ["reproduce", "--out", str(tmp_path), "--format", "gif"])
    assert res.exit_code == 2 and "accepted: png, svg, pdf" in res.output
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    res = runner.invoke(
        app, ["reproduce", "--out", str(blocker), "--only", "fig14", "--no-progress"]
    )
    assert res.exit_code == 2 and "is a file; give a folder" in res.output  # checked first


def test_lyapunov_eta_is_the_bound_in_input_units():
    from hsmc import systems

    g1 = systems.get("pendubot").affine([0, 0, 0, 0])[2]
    assert experiments.lyapunov_eta("pendubot", 0.5) == pytest.approx(0.5 / abs(g1))
    assert math.isclose(g1, 0.0125 / (0.034 * 0.0125 - 0.01**2), rel_tol=1e-12)  # t2 / det


@SLOW
@pytest.mark.parametrize("key, t_switch", [("fig5-6", 3.2), ("fig7-8", 1.9)])
def test_paper_faithful_ref28_is_not_a_stabilizer(rep, key, t_switch):
    """ref. [28]'s collocated first phase brings x1 to the upright and lets the passive link
    fall: at the switching time x3 is far from it, so the switch has a state to catch; the
    balance claim is decided on how the run ends."""
    from hsmc.paper.report import turns_away

    r = rep.results[key].by_label(REF28)
    assert r.gains["kq"] == r.gains["kw"] == 0.0
    assert r.gains["kp"] == experiments.REF28_LAM**2 and r.gains["kd"] == 2 * experiments.REF28_LAM
    k = int(np.searchsorted(r.traj.t, t_switch))
    assert abs(r.traj.x[k - 1, 0]) < 0.1 and abs(r.traj.x[k - 1, 2]) > 0.3
    c = claims.baseline_balances(rep.results[key])
    ends = r.traj.ok and turns_away(r.traj) is None and np.max(np.abs(r.traj.x[-1, :4])) < 1e-2
    assert c.holds == ends


def test_holding_variant_is_the_baselines_figure(rep):
    """The holding first phase (the switching controller's defaults) stays a named variant:
    the baselines figure runs it and it balances the pendubot."""
    r = next(x for x in rep.results["baselines"].results if x.run.controller == "switching")
    assert r.gains["kq"] != 0.0 and r.traj.ok
    assert np.max(np.abs(r.traj.x[-1, :4])) < 1e-2


@SLOW
def test_markdown_tables_have_a_fixed_number_of_columns(rep):
    for line in rep.report.read_text().splitlines():
        if re.match(r"\| (fig\d+|remark4) \|", line):  # the claims table: 7 columns
            assert len(re.split(r"(?<!\\)\|", line)) == 9, line


def test_furuta_initial_state_is_close_to_its_singular_set():
    """alpha g2/g1 + 1 = 1 - alpha t1 / (t2 cos x1) vanishes on the lines cos x1 = alpha t1/t2:
    the paper's x1(0) = 0.6 is 0.03 rad from x1 = arccos(0.808)."""
    from hsmc import systems
    from hsmc.paper import facts

    p = systems.get("furuta").params
    edge = math.acos(3.741 * p["theta1"] / p["theta2"])
    found = facts.singular_facts()
    assert found["furuta_abs_x1"] == pytest.approx(edge, abs=1e-8)
    (dist,) = found["furuta_x0_distance"].values()
    assert dist == pytest.approx(edge - 0.6, abs=1e-6)

"""``hsmc design`` and ``hsmc remark4``: the issue's "must show" items, exit codes."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from hsmc.cli import app

runner = CliRunner()


def run(*args):
    return runner.invoke(app, list(args))


def run_json(*args):
    r = run(*args, "--json")
    return r.exit_code, json.loads(r.stdout.strip().splitlines()[-1])


def test_pendubot_placement_and_check():
    code, d = run_json("design", "pendubot", "--poles", "-7", "-8", "-9")
    assert code == 0
    assert [round(d[k], 4) for k in ("alpha", "c1", "c2")] == [0.6190, 7.5676, 5.6899]
    np.testing.assert_allclose(sorted(e[0] for e in d["eigenvalues"]), [-9, -8, -7], atol=1e-9)
    code, d = run_json("design", "pendubot", "--alpha", "0.619", "--c1", "7.5676", "--c2", "5.6899")
    assert code == 0
    assert sorted(round(e[0], 4) for e in d["eigenvalues"]) == [-9.0158, -7.9998, -6.9942]
    assert [c["pass"] for c in d["routh_hurwitz"]] == [True] * 4
    for key in (
        "a",
        "hurwitz",
        "robust",
        "max_mu2",
        "controllable",
        "controllability_rank",
        "singular",
    ):
        assert key in d
    assert len(d["a"]) == 6 and d["controllable"] and d["controllability_rank"] == 4
    assert round(d["singular"]["den"]["distance_from_equilibrium"], 3) == 0.693


def test_furuta_placement():
    code, d = run_json("design", "furuta", "--poles", "-7", "-8", "-9")
    assert code == 0
    assert [round(d[k], 4) for k in ("alpha", "c1", "c2")] == [3.7410, 2.6387, 6.7434]


def test_quadrotor_paper_design_fails_plainly_in_both_forms():
    code, d = run_json("design", "quadrotor-stand")
    assert code == 1
    np.testing.assert_allclose([e[0] for e in d["eigenvalues"]], [-5, 0, 0], atol=1e-12)
    assert d["hurwitz"] is False and d["controllable"] is False
    assert d["controllability_rank"] == 2
    r = run("design", "quadrotor-stand")
    assert r.exit_code == 1
    text = " ".join(r.output.split())
    assert "NOT Hurwitz" in text and "NOT controllable (rank 2 of 4" in text
    assert "-5.0000, 0.0000, 0.0000" in text


def test_complex_poles_and_outer_poles():
    code, d = run_json(
        "design", "pendubot", "--poles", "-4+2j", "-4-2j", "-10", "--outer-poles", "-10", "-12"
    )
    assert code == 0
    eig = sorted((round(e[0], 6), round(e[1], 6)) for e in d["eigenvalues"])
    assert eig == [(-10, 0), (-4, -2), (-4, 2)]
    assert d["outer"]["pfl-smc"]["k1"] == pytest.approx(120) and d["outer"]["pfl-smc"][
        "k2"
    ] == pytest.approx(22)
    assert d["outer"]["smc-smc"]["c_outer"] == pytest.approx(10)


def test_robust_margin_failure_exits_1():
    code, d = run_json("design", "pendubot", "--mu2", "100")
    assert code == 1 and d["hurwitz"] and not d["robust_pass"]
    assert d["max_mu2"] == pytest.approx(88.6579, abs=1e-4)
    code, d = run_json("design", "pendubot", "--mu2", "50")
    assert code == 0 and d["robust_pass"]


@pytest.mark.parametrize(
    "args, code, words",
    [
        (["quadrotor-stand", "--poles", "-7", "-8", "-9"], 1, "eigenvalue 0 for every design"),
        # unstable poles are bad input, refused with (10)'s reason before any placement
        (["pendubot", "--poles", "1", "2", "3"], 2, "must have negative real parts ((10)"),
        (["pendubot", "--poles", "-4+2j", "-4", "-10"], 2, "conjugate"),
        (["pendubot", "--poles", "-7", "x", "-9"], 2, "not a number"),
        (["pendubot", "--alpha", "1"], 2, "all of --alpha"),
        (["pendubot", "--mu2", "-1"], 2, "mu2"),
        (["segway"], 2, "unknown system"),
    ],
)
def test_failures_exit_nonzero_with_the_reason(args, code, words):
    r = run("design", *args)
    assert r.exit_code == code
    assert words in " ".join(r.output.split())


def test_remark4_command():
    code, d = run_json("remark4", "pendubot", "--scale", "1", "--scale", "4")
    assert code == 0
    dist = [row["distance"] for row in d["rows"]]
    assert dist[0] > dist[1] and round(dist[0], 3) == 0.693
    r = run("remark4", "quadrotor-stand")
    assert r.exit_code == 1


def test_plot_file(tmp_path):
    out = tmp_path / "s.png"
    r = run("design", "furuta", "--plot", str(out))
    assert r.exit_code == 0 and out.stat().st_size > 1000

"""What a newcomer reads: help texts that say what the option does, human tables with units
and intervals, and the clear refusal of unstable poles."""

import re

import pytest
from typer.testing import CliRunner

from hsmc import codegen, control, systems
from hsmc.cli import app
from hsmc.cli.format import interval, summary_rows
from hsmc.codegen.c99 import HEADER

runner = CliRunner()


def plain(text: str) -> str:
    """Help text without rich's colours and line breaks."""
    return " ".join(re.sub(r"\x1b\[[0-9;]*m", "", text).replace("│", " ").split())


def test_animate_help_names_its_own_default():
    res = runner.invoke(app, ["animate", "--help"], env={"COLUMNS": "200"})
    text = plain(res.output)
    assert "default smc-smc here" in text and "[default: smc-smc]" in text
    assert "(default pfl-smc" not in text


def test_disturbance_help_gives_the_accelerations_unit():
    res = runner.invoke(app, ["simulate", "--help"], env={"COLUMNS": "200"})
    text = plain(res.output)
    assert "x2', x4'" in text and "rad/s^2" in text and "[input unit]" not in text


@pytest.mark.parametrize("poles", [["7", "8", "9"], ["-7", "0", "-9"], ["1+2j", "1-2j", "-3"]])
def test_design_refuses_poles_that_are_not_stable(poles):
    res = runner.invoke(app, ["design", "pendubot", "--poles", *poles])
    assert res.exit_code == 2, res.output
    assert "must have negative real parts ((10): A_nominal Hurwitz)" in res.output


def test_interval_format():
    assert interval(0.30412434938430005, 0.297, 0.31694843228096364) == "0.304 [0.297, 0.317]"
    rows = dict(summary_rows({"n": 400, "converged_fraction": 0.30412434938430005,
                              "wilson": (0.2969, 0.3169), "level": 0.95,
                              "box": {"x1": [-0.6, 0.6]}, "param": {}, "t_final": 5.0},
                             {"x1": "rad"}))  # fmt: skip
    assert rows == {
        "cases": "400",
        "converged fraction [95% Wilson]": "0.304 [0.297, 0.317]",
        "sampled box": "x1 -0.6 to 0.6 rad",
        "parameters": "nominal",
        "t_final [s]": "5",
    }


def test_roa_and_simulate_tables_have_units():
    args = ["roa", "pendubot", "--samples", "20", "--box", "x1=-0.3:0.3", "--t-final", "0.5"]
    res = runner.invoke(app, [*args, "--no-progress"], env={"COLUMNS": "200"})
    assert res.exit_code == 0, res.output
    assert re.search(r"converged fraction \[95% Wilson\] +\S* +\d\.\d{3} \[\d\.\d{3}, \d\.\d{3}\]",
                     res.output), res.output  # fmt: skip
    assert "x1 -0.3 to 0.3 rad" in res.output and "wilson" not in res.output
    res = runner.invoke(app, ["simulate", "pendubot", "--t-final", "1"], env={"COLUMNS": "200"})
    assert res.exit_code == 0, res.output
    for label in ("metric [unit]", "settling time [s]", "max abs u [N m]",
                  "iae of x1..x4 [rad s, rad, rad s, rad]"):  # fmt: skip
        assert label in res.output, res.output


def test_fixed_header_names_fixed():
    gen = codegen.generate(control.get("pfl-smc", systems.get("pendubot")), precision="fixed")
    header = gen.files[HEADER]
    assert "precision asked at generation: --fixed" in header
    assert '#error "hsmc: generated with --fixed,' in header
    assert "--float," not in header
    header = codegen.generate(control.get("pfl-smc", systems.get("pendubot"))).files[HEADER]
    assert "precision asked at generation: --double (53-bit mantissa)" in header

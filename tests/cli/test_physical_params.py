"""``--param m1=...``: the physical parametrization from every command that takes --param,
and descriptions that say where each value came from."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from hsmc import control, systems
from hsmc.analysis.sweep import SweepSpec, setup
from hsmc.cli import app
from hsmc.cli.setup import split_params

runner = CliRunner()
PHYS = dict(m1=0.8, m2=0.3, l1=0.2, lc1=0.1, lc2=0.15, I1=0.005, I2=0.004)
# Block & Spong's map, by hand: theta1 = m1 lc1^2 + m2 l1^2 + I1, theta2 = m2 lc2^2 + I2,
# theta3 = m2 l1 lc2, theta4 = m1 lc1 + m2 l1, theta5 = m2 lc2
LUMPED = dict(theta1=0.025, theta2=0.01075, theta3=0.009, theta4=0.14, theta5=0.045)


def args(d):
    return [a for k, v in d.items() for a in ("--param", f"{k}={v}")]


def test_parameter_names_lists_lumped_then_physical():
    assert systems.parameter_names("pendubot") == [
        "theta1", "theta2", "theta3", "theta4", "theta5", "g",
        "m1", "m2", "l1", "lc1", "lc2", "I1", "I2",
    ]  # fmt: skip
    assert systems.parameter_names("furuta")[-6:] == ["mp", "lp", "Jp", "Lr", "Jr", "g"]
    assert systems.parameter_names("crane") == list(systems.get("crane").params)


def test_every_command_splits_physical_parameters():
    # simulate, roa, sweep, tune, codegen, animate and rate-sweep go through split_params
    sys_params, gains = split_params("pendubot", "pfl-smc", {**PHYS, "k": 3.0})
    assert sys_params == PHYS and gains == {"k": 3.0}
    with pytest.raises(ValueError, match=r"unknown --param \['mass'\].*'m1'"):
        split_params("pendubot", "pfl-smc", {"mass": 1.0})
    spec = SweepSpec("pendubot", "pfl-smc", axes=[["gain.k", [2.0, 3.0]]], params=PHYS, t_final=0.1)
    plant = setup(spec)[0]
    np.testing.assert_allclose([plant.params[k] for k in LUMPED], list(LUMPED.values()))


def test_design_with_physical_equals_design_with_lumped():
    phys = runner.invoke(app, ["design", "pendubot", *args(PHYS), "--json"])
    lumped = runner.invoke(app, ["design", "pendubot", *args(LUMPED), "--json"])
    assert phys.exit_code == lumped.exit_code == 0, phys.output
    a, b = json.loads(phys.stdout), json.loads(lumped.stdout)
    assert a["alpha"] == pytest.approx(b["alpha"], rel=1e-12)
    np.testing.assert_allclose(a["a"], b["a"], rtol=1e-12)


@pytest.mark.parametrize("command", [["tune", "pendubot"], ["simulate", "pendubot"]])
def test_incomplete_physical_set_is_named(command):
    res = runner.invoke(app, [*command, "--param", "m1=1"])
    assert res.exit_code == 2
    assert "physical parametrization needs all of" in res.output and "missing ['m2'" in res.output


def test_describe_says_where_every_value_came_from():
    lqr = control.get("lqr", systems.get("pendubot"), q1=5.0, r=2.0)
    d = lqr.describe()
    assert d["design"] == "defaults of lqr for pendubot; given: q1, r"
    assert d["plant"] == "paper Table I (lumped theta1..theta5)"
    assert control.get("lqr", systems.get("pendubot")).describe()["design"] == (
        "defaults of lqr for pendubot"
    )
    inner = control.get("pfl-smc", systems.get("pendubot"), alpha=0.6, c1=7.5, c2=5.6)
    assert inner.describe()["design"] == "defaults of pfl-smc for pendubot; given: alpha, c1, c2"
    every = dict.fromkeys(control.REGISTRY["lqr"].parameters, 1.0)
    assert control.get("lqr", systems.get("pendubot"), **every).describe()["design"] == "given"
    plant = systems.get("pendubot", **PHYS)
    assert plant.source.startswith("lumped parameters computed from the physical ones given")
    assert "m1=0.8" in plant.source
    changed = systems.get("pendubot", theta3=0.012)
    assert changed.source == "paper Table I (lumped theta1..theta5), with theta3=0.012 given"
    assert control.get("pfl-smc", changed, k=3.0).describe()["plant"] == changed.source


def test_plant_param_takes_physical_parameters_too():
    def final(params):
        a = [x for k, v in params.items() for x in ("--plant-param", f"{k}={v}")]
        res = runner.invoke(app, ["simulate", "pendubot", "--t-final", "0.5", *a, "--json"])
        assert res.exit_code == 0, res.output
        return json.loads(res.stdout)["final_state"]

    # the true plant from its links, the controller on the nominal model: as the lumped set
    np.testing.assert_allclose(final(PHYS), final(LUMPED), rtol=0, atol=1e-12)
    res = runner.invoke(app, ["simulate", "pendubot", "--plant-param", "m1=1"])
    assert res.exit_code == 2 and "--plant-param: physical parametrization needs all" in res.output

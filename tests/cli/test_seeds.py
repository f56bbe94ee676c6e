"""One validator for every seed (``hsmc.inputs.seed_value``): the API's ``seed=``, a board's
``seed``, the environment's ``reset(seed=)`` and every command's ``--seed`` refuse the same
values with the same words, before any work starts; and a pulse's width must be > 0 however
the pulse is given."""

import numpy as np
import pytest
from typer.testing import CliRunner

from hsmc import control, systems
from hsmc.analysis.benchmark import run_benchmark
from hsmc.analysis.roa import roa_sample
from hsmc.analysis.sweep import SweepSpec, parse_axis, setup
from hsmc.cli import app
from hsmc.inputs import SEED_END, seed_value
from hsmc.sim import disturbance as D
from hsmc.sim.imperfections import Imperfections
from hsmc.tune import tune

PEND = systems.get("pendubot")
CTRL = control.get("pfl-smc", PEND)
WORDS = "seed must be an integer in [0, 2^64)"
BAD = [-1, SEED_END, True, 1.0, "3", None]


@pytest.mark.parametrize("good", [0, 7, np.int64(5), np.uint64(2**64 - 1), SEED_END - 1])
def test_the_seeds_accepted_are_the_integers_numpy_takes(good):
    v = seed_value(good)
    assert type(v) is int and v == int(good)
    np.random.default_rng(v)  # numpy takes it


@pytest.mark.parametrize("bad", BAD)
def test_a_bad_seed_is_named_with_what_is_accepted(bad):
    with pytest.raises(ValueError) as e:
        seed_value(bad)
    assert str(e.value) == f"{WORDS}, got {bad!r}"


@pytest.mark.parametrize(
    "call",
    [
        lambda s: Imperfections(seed=s),
        lambda s: run_benchmark(PEND, ["pfl-smc"], quick=True, seed=s),
        lambda s: roa_sample(PEND, CTRL, {"x1": (-0.1, 0.1)}, 4, s, t_final=0.1),
        lambda s: setup(SweepSpec("pendubot", "pfl-smc", axes=[parse_axis("x1=0:0.1:2")], seed=s)),
        lambda s: tune(PEND, "pfl-smc", budget=2, seed=s),
    ],
    ids=["imperfections", "benchmark", "roa", "sweep", "tune"],
)
def test_every_api_entry_refuses_a_negative_seed_the_same_way(call):
    with pytest.raises(ValueError, match=r"seed must be an integer in \[0, 2\^64\), got -1"):
        call(-1)


@pytest.mark.parametrize(
    "args",
    [
        ["benchmark", "pendubot", "--quick"],
        ["tune", "pendubot", "--budget", "2"],
        ["roa", "pendubot", "--samples", "4"],
        ["simulate", "pendubot", "--noise", "0.001"],
        ["sweep", "pendubot", "--axis", "x1=0:0.1:2", "--out", "never-written.zarr"],
    ],
    ids=["benchmark", "tune", "roa", "simulate", "sweep"],
)
def test_every_seed_option_is_refused_before_the_command_starts(args, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(app, [*args, "--seed", "-1"])
    assert res.exit_code == 2, res.output
    assert WORDS in " ".join(res.output.split()) and "got -1" in res.output
    assert "0%" not in res.output  # no progress bar: nothing ran
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("width", [0.0, -1.0])
def test_a_pulse_width_must_be_positive_however_the_pulse_is_given(width):
    words = f"pulse width must be a finite number > 0 [s], got {width}"
    for make in (
        lambda: D.make("pulses", width=width),
        lambda: D.parse(f"pulses:width={width}"),
        lambda: D.pulses([width, 1.0, 1.0, 1.0]),
        lambda: D.pulses_dp(np.random.default_rng(0), 2, 1, 1.0, (0.0, 1.0), width),
    ):
        with pytest.raises(ValueError) as e:
            make()
        assert str(e.value) == words
    assert D.make("pulses", width=0.1).dp.tolist() == [0.1, 1.0, 1.0, 1.0]

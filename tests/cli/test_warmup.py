"""``hsmc warmup`` compiles ahead into the cache; a later command then compiles nothing and
prints no compile notice."""

import json
import os
import subprocess
import sys

from typer.testing import CliRunner

from hsmc.cli import app

runner = CliRunner()


def test_warmup_refuses_unknown_names():
    for argv, what in (
        (["warmup", "pendubot2"], "unknown system 'pendubot2'; accepted: pendubot"),
        (["warmup", "pendubot", "--controller", "pid"], "unknown controller 'pid'"),
        (["warmup", "--disturbance", "wind"], "unknown disturbance 'wind'"),
    ):
        res = runner.invoke(app, argv)
        assert res.exit_code == 2 and what in " ".join(res.output.split()), res.output


def test_warmup_then_a_command_compiles_nothing():
    # the suite's shared kernel cache (HSMC_CACHE_DIR): warm after the first run of the suite
    res = runner.invoke(app, ["warmup", "pendubot", "--controller", "pfl-smc", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert [(k["system"], k["controller"], k["disturbance"]) for k in out["kernels"]] == [
        ("pendubot", "pfl-smc", "none")
    ]
    assert out["kernels"][0]["loop_s"] >= 0 and out["kernels"][0]["batch_s"] >= 0
    code = "from hsmc.cli import main; main()"
    argv = [sys.executable, "-c", code, "simulate", "pendubot", "--t-final", "0.5", "--json"]
    run = subprocess.run(argv, capture_output=True, text=True, env=dict(os.environ))
    assert run.returncode == 0, run.stderr
    assert "compiling" not in run.stderr, run.stderr
    assert json.loads(run.stdout)["status"] in ("finished", "converged")

"""Issue 27 (files read safely, no file replaced, sizes before allocation, resume) and
issue 26.3 (a gains file records its plant): each defect's command, with the refusal.

Every refusal here happens before any simulation, so each test runs in about a second
(the few that run a closed loop use horizons of 0.01-0.5 s).
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from hsmc import control, systems
from hsmc.cli import app
from hsmc.control.gains_file import save_gains

# hsmc.files, read_gains: imported in the tests that use them, so that this file also runs
# on a tree without them (each test then fails on its own assertion, not at import)

runner = CliRunner()


def run(*args):
    result = runner.invoke(app, [str(a) for a in args])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.output
    assert "Traceback" not in result.output
    return result


def one_line(text: str) -> str:
    return " ".join(text.split())


RESULT = {
    "inputs": {
        "system": "pendubot",
        "controller": "pfl-smc",
        "x0": [0.4, 0.2, -0.55, 0.2],
        "t_final": 0.01,
        "dt": 0.0001,
        "param": {},
        "delay": 0,
    }
}


def result_file(tmp_path, **inputs) -> Path:
    doc = json.loads(json.dumps(RESULT))
    doc["inputs"].update(inputs)
    p = tmp_path / "result.json"
    p.write_text(json.dumps(doc))
    return p


def gains_file(tmp_path, name="g.json", **params) -> Path:
    plant = systems.get("pendubot", **params)
    return save_gains(tmp_path / name, control.get("pfl-smc", plant))


# -- 27.1: every file hsmc reads is read safely ----------------------------------------------
def _hostile(tmp_path) -> dict:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    link = tmp_path / "zero.json"
    link.symlink_to("/dev/zero")
    fifo_link = tmp_path / "fifo.json"
    fifo_link.symlink_to(fifo)
    huge = tmp_path / "huge.json"
    with open(huge, "wb") as fh:  # sparse: 10 GB long, nothing written
        fh.truncate(10 * 2**30)
    return {
        "fifo": (fifo, "is a FIFO"),
        "symlink to a FIFO": (fifo_link, "is a FIFO"),
        "/dev/zero": (Path("/dev/zero"), "is a character device"),
        "symlink to /dev/zero": (link, "is a character device"),
        "folder": (tmp_path, "is a folder"),
        "10 GB": (huge, "more than the 1000000 accepted"),
    }


HOSTILE_TEXT = {
    "400-digit integer": ('{"inputs": {"t_final": %s}}' % ("9" * 400), "integer of 400 digits"),
    "deep nesting": ("[" * 100_000 + "]" * 100_000, "nested 100000 deep"),
    "1e999": ('{"inputs": {"t_final": 1e999}}', "1e999 overflows double precision"),
    "NaN": ('{"inputs": {"t_final": NaN}}', "NaN is not a finite number"),
    "not UTF-8": (b'{"a": "\xff"}', "not UTF-8"),
}


@pytest.mark.parametrize("option", ["--from", "--gains"])
def test_hostile_files_are_refused_before_reading(option, tmp_path):
    """A FIFO (blocked forever on today's main), /dev/zero (MemoryError), symlinks to them,
    a folder and a 10 GB file: exit 2 naming the file and why, never read."""
    for label, (path, needle) in _hostile(tmp_path).items():
        args = ["simulate", "--from", path] if option == "--from" else ["simulate", "pendubot"]
        if option == "--gains":
            args += ["--gains", path]
        res = run(*args)
        assert res.exit_code == 2, (label, res.output)
        assert needle in one_line(res.stderr), (label, res.stderr)


@pytest.mark.parametrize("label", list(HOSTILE_TEXT))
@pytest.mark.parametrize("option", ["--from", "--gains"])
def test_hostile_json_is_refused_clearly(option, label, tmp_path):
    """OverflowError, RecursionError on today's main: exit 2 with the reason."""
    text, needle = HOSTILE_TEXT[label]
    p = tmp_path / "f.json"
    (p.write_bytes if isinstance(text, bytes) else p.write_text)(text)
    args = (
        ["simulate", "--from", p] if option == "--from" else ["simulate", "pendubot", "--gains", p]
    )
    res = run(*args)
    assert res.exit_code == 2, res.output
    assert needle in one_line(res.stderr)


def test_reader_api_refuses_the_same(tmp_path):
    from hsmc.files import FileRefused, read_json

    for path, needle in _hostile(tmp_path).values():
        with pytest.raises(FileRefused, match=needle):
            read_json(path, "file")
    p = tmp_path / "ok.json"
    p.write_text('{"a": [1, 2.5, {"b": 12345678901234567890}], "s": "[[[[{{{{"}')
    assert read_json(p) == {"a": [1, 2.5, {"b": 12345678901234567890}], "s": "[[[[{{{{"}


TAMPERED = [
    ({"param": 5}, "param: 5 is not a list"),
    ({"param": [1, 2]}, "param: 1 is not a string"),
    ({"param": {"k": "2"}}, "param: k = '2' is not a number"),
    ({"disturbance": {"name": "constant"}}, "disturbance: {'name': 'constant'} is not a string"),
    ({"u_max": "2"}, "u_max: '2' is not a number"),
    ({"u_max": True}, "u_max: True is not a number"),
    ({"delay": 10**12}, "delay must be a whole number of samples in [0, 1,000,000]"),
    ({"delay": 1.5}, "delay: 1.5 is not a whole number"),
    ({"t_final": None}, "t_final is null"),
    ({"x0": [0.1, 0.2, 0.3]}, "x0: 4 values needed, got 3"),
    ({"x0": [0.1, 0.2, 0.3, "a"]}, "x0: 'a' is not a number"),
    ({"anti_windup": 1}, "anti_windup: 1 is not true or false"),
    ({"record_every": 0}, "record_every must be a whole number >= 1"),
]


@pytest.mark.parametrize("inputs, needle", TAMPERED, ids=lambda v: str(v)[:30])
def test_tampered_from_fields_are_refused(inputs, needle, tmp_path):
    """TypeError, AttributeError, MemoryError on today's main: exit 2 naming the field."""
    res = run("simulate", "--from", result_file(tmp_path, **inputs))
    assert res.exit_code == 2, res.output
    assert needle in one_line(res.stderr)


@pytest.mark.parametrize(
    "cli, inputs",
    [
        (("--delay", "-1"), {"delay": -1}),
        (("--param", "k=1e300"), {"param": {"k": 1e300}}),
        (("--tau", "-1"), {"tau": -1}),
        (("--counts-per-rev", "0"), {"counts_per_rev": 0}),
        (("--switch", "sat:-1"), {"switch": "sat:-1"}),
        (("--t-final", "0"), {"t_final": 0}),
    ],
    ids=lambda v: str(v)[:20],
)
def test_from_and_command_line_share_one_validator(cli, inputs, tmp_path):
    """The same value gives the same message from the command line and from --from."""
    direct = run(
        "simulate", "pendubot", *(() if "t_final" in inputs else ("--t-final", "0.01")), *cli
    )
    via_file = run("simulate", "--from", result_file(tmp_path, **inputs))
    assert direct.exit_code == via_file.exit_code == 2, (direct.output, via_file.output)
    message = one_line(direct.stderr).removeprefix("error: ")
    if cli[0] == "--param":  # parse_params names the item as it was given
        message = message.split(": ", 1)[1]
    assert message in one_line(via_file.stderr)


def test_gains_file_numbers_pass_the_param_validator(tmp_path):
    p = gains_file(tmp_path)
    doc = json.loads(p.read_text())
    doc["gains"]["k"] = 1e300
    p.write_text(json.dumps(doc))
    res = run("simulate", "pendubot", "--gains", p)
    assert res.exit_code == 2
    assert "k: |value| above 1e+15 overflows" in one_line(res.stderr)
    direct = run("simulate", "pendubot", "--param", "k=1e300")
    assert "|value| above 1e+15 overflows" in one_line(direct.stderr)


# -- 27.2: no output over a file hsmc did not write -------------------------------------------
def _writers(tmp_path):
    """(command's args with the output in place, the foreign file that must survive)."""
    d = tmp_path / "out"
    f = {n: tmp_path / n for n in ("f.png", "f.nc", "f.gif")}
    return {
        "simulate --plot": (["simulate", "pendubot", "--plot", f["f.png"]], f["f.png"]),
        "design --plot": (["design", "pendubot", "--plot", f["f.png"]], f["f.png"]),
        "remark4 --plot": (["remark4", "pendubot", "--plot", f["f.png"]], f["f.png"]),
        "rate-sweep --plot": (["rate-sweep", "pendubot", "--plot", f["f.png"]], f["f.png"]),
        "roa --out": (["roa", "pendubot", "--out", f["f.nc"]], f["f.nc"]),
        "roa --plot": (["roa", "pendubot", "--plot", f["f.png"]], f["f.png"]),
        "animate --out": (["animate", "pendubot", "--out", f["f.gif"]], f["f.gif"]),
        "reproduce --out": (["reproduce", "--out", d], d / "report.md"),
        "tune --out": (["tune", "pendubot", "--out", d], d / "gains.json"),
        "benchmark --out": (["benchmark", "pendubot", "--out", d], d / "benchmark.md"),
        "codegen --out": (["codegen", "pendubot", "--out", d], d / "hsmc_controller.c"),
        "sweep --out": (
            ["sweep", "pendubot", "--axis", "x1=0:1:2", "--out", d, "--overwrite"],
            d / "notes.txt",
        ),
    }


#: Options of a command that name something it writes.
OUTPUT_OPTIONS = ("out", "plot", "save", "screenshot", "export")


def test_every_writing_command_is_covered(tmp_path):
    """Every command with an output option appears in :func:`_writers` (app --screenshot
    refuses any existing file, with or without --overwrite: tested in tests/app)."""
    commands = typer.main.get_command(app).commands
    writing = {
        f"{name} --{p.name}"
        for name, cmd in commands.items()
        for p in cmd.params
        if p.name in OUTPUT_OPTIONS
    }
    assert writing - set(_writers(tmp_path)) == {"app --screenshot"}


@pytest.mark.parametrize("label", list(_writers(Path("/nonexistent-never-used"))))
def test_no_output_over_a_foreign_file(label, tmp_path):
    """``roa --out existing.nc`` replaced a user's file on today's main; every writing
    command now refuses before any work (exit 2) and the file keeps its bytes."""
    args, foreign = _writers(tmp_path)[label]
    foreign.parent.mkdir(exist_ok=True)
    foreign.write_text("mine")
    res = run(*args)
    assert res.exit_code == 2, res.output
    text = one_line(res.stderr)
    named = foreign.name in text or "never replaced" in text  # sweep: the whole folder
    assert named and ("--overwrite" in text or "never replaced" in text), text
    assert foreign.read_text() == "mine"


def test_overwrite_replaces_a_file_but_never_a_fifo(tmp_path):
    png = tmp_path / "f.png"
    png.write_text("old")
    res = run("design", "pendubot", "--plot", png, "--overwrite")
    assert res.exit_code == 0, res.output
    assert png.read_bytes()[:4] == b"\x89PNG"
    fifo = tmp_path / "p.png"
    os.mkfifo(fifo)
    res = run("design", "pendubot", "--plot", fifo, "--overwrite")
    assert res.exit_code == 2 and "not a regular file" in one_line(res.stderr)


# -- 27.4: sizes before allocation, None reported as "-" --------------------------------------
def test_delay_line_is_bounded_before_allocation():
    from hsmc.sim.imperfections import MAX_DELAY, Imperfections

    res = run("simulate", "pendubot", "--t-final", "0.01", "--delay", str(10**12))
    assert res.exit_code == 2
    assert "delay must be a whole number of samples in [0, 1,000,000]" in one_line(res.stderr)
    with pytest.raises(ValueError, match="allocated before the run"):
        Imperfections(delay=MAX_DELAY + 1)
    with pytest.raises(ValueError, match="whole number"):
        Imperfections(delay=float("inf"))
    assert Imperfections(delay=MAX_DELAY).delay == MAX_DELAY


def test_tiny_dt_message_has_no_300_digit_number():
    res = run("simulate", "pendubot", "--t-final", "1", "--dt", "1e-300")
    assert res.exit_code == 2
    text = one_line(res.stderr)
    assert "1e+300 steps, more than 1e+12" in text
    assert not re.search(r"\d{16,}", text.replace(",", "")) and len(text) < 200


def test_overflowing_disturbance_is_reported_not_a_typeerror():
    """TypeError in cli/simulate.py on today's main: the run ends diverged (exit 1: the
    state overflowed, not the singular set its NaN made the law report) and its report
    shows what it has."""
    res = run("simulate", "pendubot", "--t-final", "0.01", "--disturbance", "constant:d1=1e308")
    assert res.exit_code == 1, res.output
    assert "closest to singular set" in res.stdout
    assert "diverged" in res.stderr and "not finite" in res.stderr
    assert "singular set:" not in res.stderr


def test_report_formats_none_as_a_dash():
    from hsmc.cli.format import num

    assert num(None) == "-" and num(1.23456) == "1.235" and num(2.0, ".2f") == "2.00"


# -- 27 (resume): a store whose metrics array was removed ------------------------------------
def test_resume_remakes_a_removed_array_and_recomputes(tmp_path):
    import shutil

    sweep = ("sweep", "pendubot", "--axis", "x1=-0.5:0.5:5", "--t-final", "0.5")
    flags = ("--scheduler", "serial", "--no-progress", "--json")
    store = tmp_path / "s.zarr"
    first = run(*sweep, "--out", store, *flags)
    assert first.exit_code == 0, first.output
    shutil.rmtree(store / "metrics")
    again = run(*sweep, "--out", store, "--resume", *flags)
    assert again.exit_code == 0, again.output  # KeyError: 'metrics' on today's main
    a, b = json.loads(first.stdout), json.loads(again.stdout)
    # every chunk lost its metrics: every one is recomputed
    assert b["recreated_arrays"] == ["metrics"] and b["chunks_run"] == a["chunks_run"] >= 1
    assert b["counts"] == a["counts"] and b["complete"]
    assert "no metrics array" in one_line(again.stderr)


# -- 26.3: a gains file records the plant -----------------------------------------------------
def test_gains_file_records_the_plant(tmp_path):
    from hsmc.control.gains_file import read_gains

    p = gains_file(tmp_path, theta1=0.04)
    f = read_gains(p)
    assert f.system == "pendubot"
    assert f.params == {**systems.get("pendubot").params, "theta1": 0.04}


def test_gains_on_another_plant_are_refused_naming_both(tmp_path):
    p = gains_file(tmp_path, theta1=0.04)
    res = run("simulate", "pendubot", "--t-final", "0.01", "--gains", p)
    assert res.exit_code == 2
    text = one_line(res.stderr)
    assert "made for pendubot with theta1=0.04" in text
    assert "this plant pendubot has theta1=0.034" in text
    # the plant it was made for: accepted
    ok = run("simulate", "pendubot", "--t-final", "0.01", "--gains", p, "--param", "theta1=0.04")
    assert ok.exit_code == 0, ok.output
    # another plant asked for by --param: run, with a warning naming both
    other = run("simulate", "pendubot", "--t-final", "0.01", "--gains", p, "--param", "theta1=0.05")
    assert other.exit_code == 0, other.output
    assert "theta1=0.04" in one_line(other.stderr) and "theta1=0.05" in one_line(other.stderr)


def test_gains_file_without_a_plant_is_taken_for_its_system(tmp_path):
    from hsmc.control.gains_file import read_gains

    p = gains_file(tmp_path, theta1=0.04)
    doc = json.loads(p.read_text())
    del doc["params"]  # a file written before the plant was recorded
    p.write_text(json.dumps(doc))
    assert read_gains(p).params is None
    assert run("simulate", "pendubot", "--t-final", "0.01", "--gains", p).exit_code == 0


@pytest.mark.parametrize("kind", ["fifo", "symlink to /dev/zero", "symlink to a FIFO"])
def test_model_cache_entry_that_is_no_file_is_derived_again(kind, tmp_path, monkeypatch):
    """A FIFO blocked the read forever on today's main, /dev/zero raised MemoryError: the
    entry is now refused unread, the model derived again and the entry rewritten."""
    from hsmc.systems import builtin
    from hsmc.systems.mechanical import _cache_dir

    monkeypatch.setenv("HSMC_CACHE_DIR", str(tmp_path / "cache"))
    reference = builtin.quadrotor_stand()
    exprs = reference.affine_exprs  # derived and cached
    path = _cache_dir() / f"affine-{reference._cache_key()[:24]}.json"
    assert path.is_file()
    path.unlink()
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "symlink to /dev/zero":
        path.symlink_to("/dev/zero")
    else:
        os.mkfifo(tmp_path / "pipe")
        path.symlink_to(tmp_path / "pipe")
    assert builtin.quadrotor_stand().affine_exprs == exprs
    assert path.is_file() and not path.is_symlink()


@pytest.mark.parametrize(
    "args, needle",
    [
        # a ValueError traceback after the whole search on today's main
        (["--map-points", "10000000", "--out", "{tmp}/t"], "--map-points 10000000: tune maps"),
        # CMA-ES set up for 10^12 candidates: ran until killed on today's main
        (["--popsize", str(10**12)], "--popsize must be in [2, --budget 2]"),
    ],
    ids=("map-points", "popsize"),
)
def test_tune_sizes_checked_before_the_search(args, needle, tmp_path):
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    res = run("tune", "pendubot", "--budget", "2", "--no-progress", *args)
    assert res.exit_code == 2, res.output
    assert needle in one_line(res.stderr)


@pytest.mark.parametrize("command", ["sweep", "tune"])
def test_workers_bounded_before_any_process_starts(command, tmp_path):
    """``sweep --workers 1000000`` asks today's main for a million worker processes (its default
    local cluster); the same bound for tune's."""
    args = ["--out", tmp_path / "s.zarr", "--axis", "x1=0:1:2"] if command == "sweep" else []
    res = run(command, "pendubot", "--workers", "1000000", "--no-progress", *args)
    assert res.exit_code == 2, res.output
    most = 4 * (os.cpu_count() or 1)
    assert f"--workers must be in [1, {most}]" in one_line(res.stderr)
    assert not (tmp_path / "s.zarr").exists()

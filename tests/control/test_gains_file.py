"""Gains files: written, read back, validated (JSON parsed, never evaluated)."""

import json

import pytest

from hsmc import control, systems
from hsmc.control.gains_file import load_gains, save_gains

PENDUBOT = systems.get("pendubot")


def test_round_trip_rebuilds_the_same_gains_vector(tmp_path):
    ctrl = control.get(
        "smc-smc",
        PENDUBOT,
        switch="sat:0.05",
        alpha=0.5,
        k=3.0,
        u_max=2.6,
        anti_windup=True,
        singular_policy="bound:0.02",
    )
    path = save_gains(tmp_path / "g.json", ctrl, note={"objective": 0.5})
    system, name, switch, gains = load_gains(path)
    assert (system, name, switch) == ("pendubot", "smc-smc", "sat:0.05")
    assert gains["alpha"] == 0.5 and gains["anti_windup"] is True and gains["u_max"] == 2.6
    again = control.get(name, systems.get(system), switch=switch, **gains)
    assert again.gains_vector.tolist() == ctrl.gains_vector.tolist()
    assert json.loads(path.read_text())["note"] == {"objective": 0.5}


def _write(tmp_path, doc, raw=None):
    p = tmp_path / "g.json"
    p.write_text(raw if raw is not None else json.dumps(doc))
    return p


BASE = {
    "format": "hsmc-gains",
    "version": 1,
    "system": "pendubot",
    "controller": "pfl-smc",
    "switch": "sgn",
    "gains": {"k": 2.0},
}


@pytest.mark.parametrize(
    "doc, raw, match",
    [
        (None, "{not json", "not JSON"),
        (
            None,
            '{"format": "hsmc-gains", "version": 1, "system": "pendubot", "controller": '
            '"pfl-smc", "switch": "sgn", "gains": {"k": NaN}}',
            "NaN is not a finite number",
        ),
        (
            None,
            '{"format": "hsmc-gains", "version": 1, "system": "pendubot", "controller": '
            '"pfl-smc", "switch": "sgn", "gains": {"k": 1e999}}',
            "1e999 overflows double precision",
        ),
        ({**BASE, "format": "x"}, None, "not an hsmc gains file"),
        ({**BASE, "version": 7}, None, "version 7"),
        ({**BASE, "controller": "pid"}, None, "unknown controller 'pid'"),
        ({**BASE, "gains": {"kk": 1.0}}, None, r"unknown name\(s\) \['kk'\]"),
        ({**BASE, "gains": {"k": "__import__('os')"}}, None, "is not a finite number"),
        ({**BASE, "gains": {"k": True}}, None, "is not a finite number"),
        ({**BASE, "gains": {"anti_windup": 1}}, None, "true or false"),
        ({**BASE, "gains": []}, None, "must be an object"),
    ],
)
def test_bad_files_are_named(tmp_path, doc, raw, match):
    with pytest.raises(ValueError, match=match):
        load_gains(_write(tmp_path, doc, raw))


def test_missing_file_and_foreign_file_not_overwritten(tmp_path):
    with pytest.raises(ValueError, match="cannot read"):
        load_gains(tmp_path / "nope.json")
    foreign = tmp_path / "notes.json"
    foreign.write_text('{"mine": 1}')
    with pytest.raises(ValueError, match="not overwriting"):
        save_gains(foreign, control.get("pfl-smc", PENDUBOT))
    assert foreign.read_text() == '{"mine": 1}'

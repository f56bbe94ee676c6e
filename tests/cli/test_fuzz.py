"""Property tests (hypothesis) over what a user hands the CLI: options, a gains file, a
``simulate --from`` result. Whatever the input, the command exits 0, 1 or 2 and prints
no traceback (issue 27.6).

Bounded and reproducible: ``derandomize=True`` (the same examples every run),
``max_examples`` per test below; the horizons drawn keep every accepted run under 0.05 s
of simulated time, so the whole file runs in well under a minute once the closed loop is
compiled (the disk cache of the other tests).
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from hsmc import control, systems
from hsmc.cli import app
from hsmc.cli.simulate import RERUN_INPUTS
from hsmc.control.gains_file import save_gains

runner = CliRunner()
FUZZ = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)


def check(args) -> None:
    """Run ``hsmc ARGS`` in this process: exit 0, 1 or 2, and no traceback."""
    res = runner.invoke(app, [str(a) for a in args])
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        raise AssertionError(f"hsmc {args} raised {res.exception!r}\n{res.output}")
    assert res.exit_code in (0, 1, 2), (args, res.exit_code, res.output)
    assert "Traceback" not in res.output, (args, res.output)
    event(f"exit {res.exit_code}")  # pytest --hypothesis-show-statistics: how many ran


# numbers as a user types them: edge values and nonsense
NUMBERS = st.one_of(
    st.sampled_from(["0", "-1", "1", "0.5", "nan", "inf", "-inf", "1e308", "1e-308", "", "x"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**400), 10**400).map(str),
    st.text(max_size=8),
)


def either(good: list, bad=NUMBERS):
    """Half the draws a value a run accepts, half anything: so that a third of the examples
    reach a closed loop and the others its refusals."""
    return st.one_of(st.sampled_from(good), bad)


#: (t_final, dt): short accepted horizons, and refused ones (never a long run)
HORIZONS = either(
    [("0.01", "1e-4"), ("0.02", "1e-3"), ("0.03", "1e-4")],
    st.sampled_from(
        [("0", "1e-4"), ("1", "1e-300"), ("nan", "1e-4"), ("0.01", "0"), ("0.01", "-1"),
         ("1e308", "1e-4"), ("0.01", "0.02"), ("x", "1e-4"), ("1e308", "1e-300")]
    ),
)  # fmt: skip
TEXT = st.one_of(st.text(max_size=20), st.sampled_from(["sgn", "sat:0.05", "tanh:-1", "pid"]))
OPTIONS = {
    "--param": either(
        ["k=3", "alpha=0.6", "theta1=0.035", "g=9.81"],
        st.builds(
            "{}={}".format,
            st.sampled_from(["k", "alpha", "c1", "theta1", "g", "m1", "", "="]),
            NUMBERS,
        ),
    ),
    "--plant-param": either(
        ["theta1=0.036", "g=9.7"],
        st.builds("{}={}".format, st.sampled_from(["theta1", "g", "k", "x"]), NUMBERS),
    ),
    "--switch": either(["sgn", "sat:0.05", "tanh:0.1"], TEXT),
    "--controller": st.sampled_from([*control.names(), "pid", ""]),
    "--disturbance": either(
        ["paper-sin", "constant:d1=0.1", "none", "pulses"],
        st.one_of(
            TEXT,
            st.builds(
                "{}:{}={}".format,
                st.sampled_from(["constant", "paper-sin", "pulses", "none", "x"]),
                st.sampled_from(["d1", "amplitude", "width", "time", "q"]),
                NUMBERS,
            ),
        ),
    ),
    "--u-max": either(["2", "5"]),
    "--delay": either(["0", "1", "3"]),
    "--tau": either(["0", "0.01"]),
    "--noise": either(["0", "1e-4", "1e-4,1e-4,1e-4,1e-4"]),
    "--counts-per-rev": either(["4096", "1000"]),
    "--velocity": st.sampled_from(["measured", "difference", "x", ""]),
    "--control-period": st.sampled_from(["1e-4", "2e-4", "3e-4", "0", "nan", "x"]),
    "--singular-policy": st.sampled_from(["stop", "bound:0.02", "bound:-1", "bound:x", "x"]),
    "--x1d0": either(["0.4", "0"]),
    "--seed": either(["0", "7"]),
    "--record-every": st.sampled_from(["1", "7", "0", "-1", "1e3", str(10**30)]),
}


@FUZZ
@given(
    horizon=HORIZONS,
    chosen=st.lists(
        st.tuples(st.sampled_from(sorted(OPTIONS)), st.data()), max_size=3, unique_by=lambda t: t[0]
    ),
    x0=st.one_of(
        st.none(),
        st.lists(st.sampled_from(["0.1", "-0.2", "0.05"]), min_size=4, max_size=4),
        st.lists(NUMBERS, min_size=4, max_size=4),
    ),
)
def test_simulate_options(horizon, chosen, x0):
    args = ["simulate", "pendubot", "--t-final", horizon[0], "--dt", horizon[1]]
    for name, data in chosen:
        args += [name, data.draw(OPTIONS[name])]
    if x0 is not None:
        args += ["--x0", *x0]
    check(args)


def _json_values():
    scalars = st.one_of(
        st.none(),
        st.booleans(),
        st.integers(-(10**25), 10**25),
        st.floats(allow_nan=False, allow_infinity=False),
        st.text(max_size=10),
    )
    return st.recursive(
        scalars,
        lambda inner: st.one_of(
            st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=4)
        ),
        max_leaves=8,
    )


# a gains file as tune writes it, for the mutations below
with tempfile.TemporaryDirectory() as _tmp:
    GAINS = json.loads(
        save_gains(
            Path(_tmp) / "g.json",
            control.get("pfl-smc", systems.get("pendubot"), switch="sat:0.05"),
        ).read_text()
    )


def _mutated(doc: dict, keys, data) -> dict:
    """``doc`` with some of ``keys`` (top level or under a sub-object) set to drawn values."""
    doc = json.loads(json.dumps(doc))
    for key in data.draw(st.lists(st.sampled_from(keys), max_size=2, unique=True)):
        where, _, leaf = key.rpartition(".")
        target = doc.get(where) if where else doc
        if not isinstance(target, dict):  # the sub-object itself was replaced or removed
            continue
        if data.draw(st.booleans()):  # a nearby number (often accepted), or anything
            target[leaf] = data.draw(st.one_of(st.floats(0.01, 10), _json_values()))
        else:
            target.pop(leaf, None)
    return doc


GAINS_KEYS = [
    *GAINS,
    *(f"gains.{k}" for k in GAINS["gains"]),
    *(f"params.{k}" for k in GAINS.get("params", {})),
    "gains.u_max",
    "gains.anti_windup",
    "gains.singular_policy",
    "gains.zz",
]


@FUZZ
@given(data=st.data(), raw=st.one_of(st.none(), st.binary(max_size=64)))
def test_gains_file(data, raw):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "gains.json"
        if raw is not None:
            path.write_bytes(raw)
        else:
            path.write_text(json.dumps(_mutated(GAINS, GAINS_KEYS, data)))
        check(["simulate", "pendubot", "--t-final", "0.01", "--gains", path])


RESULT = {
    "inputs": {
        "system": "pendubot",
        "controller": "pfl-smc",
        "x0": [0.4, 0.2, -0.55, 0.2],
        "t_final": 0.01,
        "dt": 0.0001,
        "switch": "sgn",
        "disturbance": "none",
        "param": {},
        "plant_param": {},
        "delay": 0,
        "u_max": None,
        "record_every": 1,
    }
}
#: Inputs whose drawn values could make an accepted run long: drawn from HORIZONS only.
TIMING = ("t_final", "dt", "control_period", "record_every", "method")


@FUZZ
@given(data=st.data(), horizon=HORIZONS)
def test_from_result(data, horizon):
    keys = [f"inputs.{k}" for k in RERUN_INPUTS if k not in TIMING] + ["inputs.zz", "inputs"]
    doc = _mutated(RESULT, keys, data)
    if isinstance(doc.get("inputs"), dict):
        for name, value in zip(("t_final", "dt"), horizon, strict=True):
            try:
                doc["inputs"][name] = json.loads(value)
            except ValueError:
                doc["inputs"][name] = value  # "nan", "x": a string where a number belongs
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "result.json"
        path.write_text(json.dumps(doc))
        check(["simulate", "--from", path])

"""The generated C, byte for byte, for every shipped system, law, precision and option set.

The reference hashes were recorded from the tree before codegen/c99.py and codegen/fixed.py
were split into their concepts (same bytes then, under one hash seed; the generator is now
independent of the seed). A change that is meant to change the C updates them:

    python tests/codegen/test_generated_bytes.py --update
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import pytest

from hsmc import codegen, control, systems

DATA = Path(__file__).with_name("data") / "generated_c_sha256.json"
SYSTEMS = ("pendubot", "furuta", "quadrotor-stand")
LAWS = ("pfl-smc", "smc-smc")
OPTIONS = ({}, {"switch": "sat:0.05"}, {"u_max": 2.5}, {"switch": "tanh:0.05", "u_max": 3.0})


def _cases():
    for name in SYSTEMS:
        for law in LAWS:
            for precision in ("double", "float", "fixed"):
                for opts in OPTIONS:
                    tag = ",".join(f"{k}={v}" for k, v in opts.items())
                    yield f"{name}/{law}/{precision}/{tag}", name, law, precision, opts


def _digest(name, law, precision, opts) -> dict:
    ctrl = control.get(law, systems.get(name), switch=opts.get("switch", "sgn"))
    try:
        gen = codegen.generate(ctrl, rate_hz=1000, precision=precision, u_max=opts.get("u_max"))
    except ValueError as e:  # refusals are part of the contract too
        return {"error": str(e).split(";")[0]}
    return {n: hashlib.sha256(t.encode()).hexdigest() for n, t in sorted(gen.files.items())}


def current() -> dict:
    return {key: _digest(*args) for key, *args in _cases()}


def test_generated_c_is_byte_identical_to_the_reference():
    ref = json.loads(DATA.read_text())
    now = current()
    assert sorted(now) == sorted(ref)
    changed = [k for k in ref if now[k] != ref[k]]
    assert not changed, f"generated C changed for {changed}"


def test_generated_c_does_not_depend_on_the_hash_seed():
    import os
    import subprocess

    src = str(Path(codegen.__file__).parents[2])
    code = (
        f"import sys, hashlib; sys.path.insert(0, {src!r});"
        "from hsmc import codegen, control, systems;"
        "g = codegen.generate(control.get('pfl-smc', systems.get('pendubot')), precision='float');"
        "print(hashlib.sha256(g.files['hsmc_controller.c'].encode()).hexdigest())"
    )
    seen = set()
    for seed in ("1", "2", "3"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
        assert out.returncode == 0, out.stderr
        seen.add(out.stdout.strip())
    ref = json.loads(DATA.read_text())["pendubot/pfl-smc/float/"]["hsmc_controller.c"]
    assert seen == {ref}


if __name__ == "__main__":
    if "--update" not in sys.argv:
        pytest.main([__file__, "-q", "-p", "no:xdist"])
    else:
        DATA.parent.mkdir(exist_ok=True)
        DATA.write_text(json.dumps(current(), indent=1, sort_keys=True) + "\n")
        print(f"wrote {DATA}")

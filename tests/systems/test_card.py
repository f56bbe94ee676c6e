"""The model card of a built-in system: read without sympy, the same system as the one sympy
builds, and a wrong or tampered card never used (and never run)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from hsmc.systems import BUILTIN, builtin, card


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("HSMC_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


def _fresh(name):
    """The system as ``systems.get`` gives it in a new process (card read or written)."""
    from hsmc import systems

    systems._nominal.cache_clear()
    return systems.get(name)


@pytest.mark.parametrize("name", ["pendubot", "acrobot", "quadrotor-stand"])
def test_card_system_is_the_built_one(cache_dir, name):
    built = BUILTIN[name]()  # sympy, no card involved
    _fresh(name)  # writes the card
    light = _fresh(name)  # reads it
    assert "_build" in light.__dict__ and "D" not in light.__dict__
    rng = np.random.default_rng(3)
    x = rng.uniform(-1.5, 1.5, (20, 4))
    for got, want in zip(light.affine(x), built.affine(x), strict=True):
        np.testing.assert_array_equal(got, want)  # the same printed source: the same bits
    assert light.affine_source == built.affine_source
    assert light.summary() == built.summary()
    assert light.input_unit == built.input_unit
    assert light.state_labels == built.state_labels
    # the symbolic fields are still there, built on first use
    assert light.D == built.D and light.affine_exprs == built.affine_exprs
    other = light.with_params(**{next(iter(light.params)): 0.5})
    np.testing.assert_array_equal(
        other.affine(x[0]), built.with_params(**{next(iter(light.params)): 0.5}).affine(x[0])
    )


def _card_file(name):
    return card.card_path(name, card.card_key(name))


def test_get_reads_the_card_without_sympy(cache_dir):
    _fresh("pendubot")
    code = (
        "import sys; from hsmc import systems; from hsmc.systems.checks import check_physical; "
        "s = systems.get('pendubot'); check_physical(s.with_params(theta1=0.04)); "
        "print(s.affine([0.1, 0, -0.2, 0])[2], s.with_params(theta1=0.04).p[0]); "
        "print(sorted(m for m in ('sympy', 'scipy', 'control', 'numba') if m in sys.modules))"
    )
    env = {**os.environ, "HSMC_CACHE_DIR": str(cache_dir)}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    ).stdout.splitlines()
    assert float(out[0].split()[0]) == builtin.pendubot().affine([0.1, 0, -0.2, 0])[2]
    assert out[1] == "[]", out


def _tamper(path, edit):
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))


def _scale_first_number(tree):
    """The tree with its first float or int leaf changed."""
    if tree[0] in ("float", "int"):
        return ["float", repr(float(tree[1]) * 1.5 + 0.25)]
    if tree[0] in ("sym", "rat", "pi", "E"):
        return None
    for k, a in enumerate(tree[1:], 1):
        new = _scale_first_number(a)
        if new is not None:
            return [*tree[:k], new, *tree[k + 1 :]]
    return None


PAYLOAD = "__import__('os').system('touch {sentinel}')"


@pytest.mark.parametrize(
    "edit",
    [
        "affine",
        "source-number",
        "source-payload",
        "source-attribute",
        "key",
        "not-json",
    ],
)
def test_tampered_card_is_rebuilt_and_runs_nothing(cache_dir, tmp_path, edit):
    reference = builtin.pendubot()
    x = np.array([0.3, -0.2, 0.5, 0.1])
    _fresh("pendubot")
    path = _card_file("pendubot")
    assert path.exists()
    sentinel = tmp_path / "pwned"
    payload = PAYLOAD.format(sentinel=sentinel)

    def change(doc):
        if edit == "affine":
            doc["affine"][0] = _scale_first_number(doc["affine"][0])
        elif edit == "source-number":
            doc["affine_source"] = doc["affine_source"].replace("2*", "3*", 1)
        elif edit == "source-payload":
            doc["affine_source"] = doc["affine_source"].replace(
                "    theta1 = p[0]", f"    theta1 = {payload}"
            )
        elif edit == "source-attribute":
            doc["affine_source"] = doc["affine_source"].replace("numpy.cos(", "numpy.os.system(", 1)
        elif edit == "key":
            doc["key"] = "0" * 64

    if edit == "not-json":
        path.write_text(payload)
    else:
        _tamper(path, change)
    tampered = path.read_text()
    system = _fresh("pendubot")
    assert not sentinel.exists()
    assert "D" in system.__dict__  # not read from the card: built again by sympy
    assert system.affine(x) == reference.affine(x)
    assert path.read_text() != tampered  # and the card rewritten
    assert "_build" in _fresh("pendubot").__dict__  # which the next process reads


def test_card_source_allow_list():
    ok = builtin.quadrotor_stand().affine_source
    params = ["Ixx", "Iyy", "Izz", "Irotor", "r"]
    assert card._is_affine_source(ok, params)
    for bad in (
        ok.replace("numpy.", "__import__('os').", 1) if "numpy." in ok else ok + "import os\n",
        ok.replace("def affine(x1, x2, x3, x4, p):", "def affine(x1, x2, x3, x4, p=print):"),
        ok.replace("    Ixx = p[0]", "    Ixx = p.__class__"),
        ok.replace("    Ixx = p[0]", "    import os"),
        ok.replace("    Ixx = p[0]", "    Ixx = (lambda: 1)()"),
        ok.replace("    Ixx = p[0]", "    Ixx = 2**2**2**40"),
        ok + "print(1)\n",
    ):
        assert not card._is_affine_source(bad, params), bad


@pytest.mark.parametrize("name", ["pendubot", "acrobot"])
def test_inertia_from_the_card_is_sympys(cache_dir, name):
    from hsmc.systems.checks import inertia_on_grid

    _fresh(name)
    light = _fresh(name).with_params(**{next(iter(BUILTIN[name]().params)): 0.7})
    assert "_D_trees" in light.__dict__
    built = BUILTIN[name]().with_params(**{next(iter(light.params)): 0.7})  # lambdified D
    np.testing.assert_allclose(inertia_on_grid(light), inertia_on_grid(built), rtol=1e-14)

"""The model card of a built-in system: shipped in the package, read without sympy, the same
system as the one sympy builds, and a wrong or tampered card never used (and never run)."""

import hashlib
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from hsmc.systems import BUILTIN, builtin, card, card_pins, mechanical


@pytest.fixture(scope="module")
def shared_cache(tmp_path_factory):
    """One model cache for the module: a system built with sympy is derived once."""
    return tmp_path_factory.mktemp("model-cache")


@pytest.fixture
def cache_dir(shared_cache, monkeypatch):
    monkeypatch.setenv("HSMC_CACHE_DIR", str(shared_cache))
    monkeypatch.setattr(mechanical, "_SAID", set())  # each test sees its own notices
    return shared_cache


@pytest.fixture(scope="module")
def reference(shared_cache):
    """Pendubot as sympy builds it (its affine form derived into the module's cache)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("HSMC_CACHE_DIR", str(shared_cache))
        system = builtin.pendubot()
        system.affine_exprs  # noqa: B018 (derived now, cached)
    return system


@pytest.fixture
def cards(tmp_path, monkeypatch, cache_dir):
    """A copy of the shipped cards that a test may edit, read in place of the package's."""
    folder = tmp_path / "cards"
    shutil.copytree(card.CARDS_DIR, folder)
    monkeypatch.setattr(card, "CARDS_DIR", folder)
    monkeypatch.setattr(card_pins, "PINS", dict(card_pins.PINS))
    yield folder
    _fresh_clear()


def _fresh_clear():
    from hsmc import systems

    systems._nominal.cache_clear()


def _fresh(name):
    """The system as ``systems.get`` gives it in a new process."""
    from hsmc import systems

    _fresh_clear()
    return systems.get(name)


def _same(a, b, rtol=1e-13):
    for got, want in zip(a, b, strict=True):
        np.testing.assert_allclose(got, want, rtol=rtol, atol=rtol)


@pytest.mark.parametrize("name", ["pendubot", "cart-pole", "quadrotor-stand"])
def test_card_system_is_the_built_one(cache_dir, name):
    built = BUILTIN[name]()  # sympy, no card involved
    light = _fresh(name)  # the shipped card
    assert "_build" in light.__dict__ and "D" not in light.__dict__
    rng = np.random.default_rng(3)
    x = rng.uniform(-1.5, 1.5, (20, 4))
    # the card's source was printed by the sympy that wrote it: equal, not always the bits
    _same(light.affine(x), built.affine(x))
    assert light.summary() == built.summary()
    assert light.input_unit == built.input_unit
    assert light.state_labels == built.state_labels
    # the symbolic fields are still there, built on first use
    assert light.D == built.D
    other = light.with_params(**{next(iter(light.params)): 0.5})
    _same(other.affine(x[0]), built.with_params(**{next(iter(light.params)): 0.5}).affine(x[0]))


def test_every_shipped_card_is_current_and_pinned():
    """What CI's ``python -m hsmc.systems.card --check`` proves, for two systems here."""
    assert set(card_pins.PINS) == set(BUILTIN)
    for name in BUILTIN:
        data = card.card_file(name).read_bytes()
        assert hashlib.sha256(data).hexdigest() == card_pins.PINS[name]
        assert json.loads(data)["key"] == card.card_key(name)
    assert card.check_cards(["cart-pole"]) == {}  # CI's check derives every system
    # and they are package data: a wheel carries them
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    data = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert "cards/*.json" in data["package-data"]["hsmc.systems"]
    assert "cards/*.json" in data["package-data"]["hsmc.design"]


def test_get_reads_the_card_without_sympy(tmp_path):
    code = (
        "import sys; from hsmc import systems; from hsmc.systems.checks import check_physical; "
        "[systems.get(n) for n in systems.names()]; "
        "s = systems.get('pendubot'); check_physical(s.with_params(theta1=0.04)); "
        "print(s.affine([0.1, 0, -0.2, 0])[2], s.with_params(theta1=0.04).p[0]); "
        "print(sorted(m for m in ('sympy', 'scipy', 'control', 'numba') if m in sys.modules))"
    )
    env = {**os.environ, "HSMC_CACHE_DIR": str(tmp_path / "empty")}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stderr
    out = res.stdout.splitlines()
    want = builtin.pendubot().affine([0.1, 0, -0.2, 0])[2]
    assert float(out[0].split()[0]) == pytest.approx(want, rel=1e-14)
    assert out[1] == "[]", out
    assert res.stderr == ""  # no notice: every shipped card was used
    assert not (tmp_path / "empty").exists()  # an empty cache stays empty


def _edit(folder, name, change, *, repin: bool):
    """Edit the card ``name`` in ``folder``; ``repin``: also rewrite its pinned SHA-256 (one
    who can write the package could): then only the numeric checks stand."""
    path = folder / f"{name}.json"
    doc = json.loads(path.read_text())
    change(doc)
    text = json.dumps(doc) if isinstance(doc, dict) else doc
    path.write_text(text)
    if repin:
        card_pins.PINS[name] = hashlib.sha256(text.encode()).hexdigest()
    return path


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


def _old_x1(seed: int = 1, n_params: int = 6) -> list:
    """The x1 of the four points issue 27's checks used (seeded: ``default_rng(1)`` for the
    card's source, ``default_rng(0)`` for the model cache; the system's parameters drawn
    between the states, six for the pendubot): a term with these roots passed them."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(4):
        out.append(float(rng.uniform(-1.0, 1.0, 4)[0]))
        rng.uniform(0.8, 1.2, n_params), rng.uniform(0.5, 1.5)  # noqa: B018 (parameter draws)
    return out


def _vanishing_term(seed: int = 1) -> str:
    """An allowed-arithmetic term zero at the old check's points, large from x1 = 1.5 on."""
    return "1000.0*" + "*".join(f"(x1 - ({a!r}))" for a in _old_x1(seed))


@pytest.mark.parametrize(
    "edit",
    [
        "g",  # issue 27: params.g changed to 5.0
        "vanishing-term",  # issue 27: an extra term zero at the fixed check points
        "affine",
        "jacobian",  # the linearization's entries, shipped in the card
        "source-number",
        "source-payload",
        "source-attribute",
        "key",
        "not-json",
    ],
)
@pytest.mark.parametrize("repin", [False, True], ids=["pin-kept", "re-pinned"])
def test_tampered_card_is_refused_said_and_runs_nothing(
    cards, reference, capfd, tmp_path, edit, repin
):
    x = np.array([0.3, -0.2, 0.5, 0.1])
    sentinel = tmp_path / "pwned"
    payload = PAYLOAD.format(sentinel=sentinel)

    def change(doc):
        if edit == "g":
            doc["params"]["g"] = 5.0
        elif edit == "vanishing-term":
            src = doc["affine_source"].splitlines()
            src[-1] = src[-1].replace("return (", f"return ({_vanishing_term()} + ", 1)
            doc["affine_source"] = "\n".join(src) + "\n"
        elif edit == "affine":
            doc["affine"][0] = _scale_first_number(doc["affine"][0])
        elif edit == "jacobian":
            k = next(i for i, t in enumerate(doc["jacobian"]) if _scale_first_number(t))
            doc["jacobian"][k] = _scale_first_number(doc["jacobian"][k])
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
        (cards / "pendubot.json").write_text(payload)
        if repin:
            card_pins.PINS["pendubot"] = hashlib.sha256(payload.encode()).hexdigest()
    else:
        _edit(cards, "pendubot", change, repin=repin)
    capfd.readouterr()
    system = _fresh("pendubot")
    err = capfd.readouterr().err
    assert not sentinel.exists()
    if edit == "g" and repin:
        # consistent with itself: only a comparison with the definition finds it (CI's check)
        assert system.params["g"] == 5.0
        assert "description fields ['params']" in card.check_cards(["pendubot"])["pendubot"]
        return
    assert "D" in system.__dict__  # not read from the card: built again by sympy
    assert system.params["g"] == 9.81
    assert system.affine(x) == reference.affine(x)
    assert "the shipped model card of pendubot is not used" in err, err
    assert ("SHA-256" in err) == (not repin), err
    if edit == "vanishing-term":
        # the term is zero where the old check looked and large where a run from x1 = 2 goes
        doc = json.loads((cards / "pendubot.json").read_text())
        kernel = mechanical.compile_source(doc["affine_source"], "affine")
        for a in _old_x1():
            assert kernel(a, 0, 0, 0, reference.p)[0] == pytest.approx(
                reference.affine([a, 0, 0, 0])[0], abs=1e-9
            )
        assert abs(kernel(2.0, 0, 0, 0, reference.p)[0] - reference.affine([2, 0, 0, 0])[0]) > 1


def test_user_system_model_cache_checked_against_its_definition(cache_dir, capfd):
    """The affine cache of a system built with sympy (the quadrotor stand: the quickest to
    derive): keyed by its definition, the parameters it records checked, the form compared
    at fresh random states."""
    import sympy as sp

    from hsmc.systems.exprjson import from_tree, to_tree

    reference = builtin.quadrotor_stand()
    exprs = reference.affine_exprs  # derived and cached
    path = cache_dir / f"affine-{reference._cache_key()[:24]}.json"
    doc = json.loads(path.read_text())
    assert doc["params"] == list(reference.params)
    x1 = sp.Symbol("x1", real=True)
    roots = _old_x1(0, len(reference.params))
    term = 1000 * sp.Mul(*(x1 - sp.Float(a, 17) for a in roots))
    symbols = {s.name: s for s in (*mechanical.state_symbols(), *reference.param_symbols)}
    for bad in ("params", "vanishing-term"):
        edited = dict(doc)
        if bad == "params":
            edited["params"] = list(reversed(doc["params"]))
        else:
            f1 = from_tree(doc["exprs"][0], symbols) + term
            edited["exprs"] = [to_tree(f1), *doc["exprs"][1:]]
        path.write_text(json.dumps(edited))
        capfd.readouterr()
        mechanical._SAID.clear()
        fresh = builtin.quadrotor_stand()
        assert fresh.affine_exprs == exprs  # derived again
        err = capfd.readouterr().err
        assert f"the model cache file {path} is not used" in err, err
        assert ("other parameters" in err) == (bad == "params")
        assert json.loads(path.read_text()) == doc  # and rewritten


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


@pytest.mark.parametrize("name", ["pendubot", "cart-pole"])
def test_inertia_from_the_card_is_sympys(cache_dir, name):
    from hsmc.systems.checks import inertia_on_grid

    light = _fresh(name).with_params(**{next(iter(BUILTIN[name]().params)): 0.7})
    assert "_D_trees" in light.__dict__
    built = BUILTIN[name]().with_params(**{next(iter(light.params)): 0.7})  # lambdified D
    np.testing.assert_allclose(inertia_on_grid(light), inertia_on_grid(built), rtol=1e-14)

"""A system argument is a MechanicalSystem or a built-in system's name, everywhere: one
validator (``systems.as_system``), the same call with either, one message for anything else."""

import importlib
import inspect

import numpy as np
import pytest

from hsmc import control, design, interop, sim, systems

#: The packages whose public functions take a system.
PUBLIC = ("hsmc.design", "hsmc.control", "hsmc.sim", "hsmc.analysis", "hsmc.tune", "hsmc.interop")
X0 = [0.4, 0.2, -0.55, 0.2]


def _public_functions_taking_a_system():
    out = []
    for name in PUBLIC:
        module = importlib.import_module(name)
        names = getattr(module, "__all__", None) or [
            n for n, f in vars(module).items() if getattr(f, "__module__", None) == name
        ]
        for n in names:
            f = getattr(module, n)
            if inspect.isfunction(f) and "system" in inspect.signature(f).parameters:
                out.append(pytest.param(f, id=f"{name}.{n}"))
    return out


FUNCTIONS = _public_functions_taking_a_system()


def test_as_system_takes_a_system_or_a_name():
    plant = systems.get("pendubot")
    assert systems.as_system(plant) is plant
    assert systems.as_system("pendubot") is plant  # the nominal built-in, not a copy
    own = plant.with_params(m1=0.2) if "m1" in plant.params else plant.with_params()
    assert systems.as_system(own) is own
    with pytest.raises(ValueError, match=r"unknown system 'pendubo'; accepted: \['pendubot'"):
        systems.as_system("pendubo")
    for bad in (3.5, None, b"pendubot", ["pendubot"]):
        with pytest.raises(ValueError, match="system must be a MechanicalSystem") as info:
            systems.as_system(bad)
        assert repr(bad) in str(info.value) and "'furuta'" in str(info.value)


def test_the_public_functions_taking_a_system_are_found():
    # the discovery below must see the functions users call first, or the next test is empty
    ids = {p.id for p in FUNCTIONS}
    for want in ("hsmc.design.place", "hsmc.design.check", "hsmc.control.get",
                 "hsmc.sim.simulate", "hsmc.analysis.roa_grid", "hsmc.tune.tune",
                 "hsmc.interop.linearize"):  # fmt: skip
        assert want in ids
    assert len(ids) >= 30


@pytest.mark.parametrize("fn", FUNCTIONS)
def test_every_public_function_gives_the_one_message_for_a_bad_system(fn):
    """Each checks its system before anything else it is given (the other arguments here are
    placeholders it never reaches), with as_system's words: not an AttributeError."""
    kwargs = {}
    for p in inspect.signature(fn).parameters.values():
        if p.name == "system":
            kwargs[p.name] = 3.5
        elif p.default is inspect.Parameter.empty and p.kind not in (p.VAR_POSITIONAL,
                                                                      p.VAR_KEYWORD):  # fmt: skip
            kwargs[p.name] = "pfl-smc" if p.name == "name" else None
    with pytest.raises(ValueError, match=r"system must be a MechanicalSystem .* got 3\.5"):
        fn(**kwargs)


def test_a_name_gives_the_same_results_as_the_system():
    plant = systems.get("pendubot")
    by_name = design.place("pendubot", [-7.0, -8.0, -9.0])
    by_object = design.place(plant, [-7.0, -8.0, -9.0])
    assert [(p.alpha, p.c1, p.c2) for p in by_name] == [(p.alpha, p.c1, p.c2) for p in by_object]
    a, c1, c2 = by_object[0].alpha, by_object[0].c1, by_object[0].c2
    checks = [design.check(s, a, c1, c2, 0.5) for s in ("pendubot", plant)]
    assert [(c.max_mu2, [r.value for r in c.routh_hurwitz + c.robust]) for c in checks] == [
        (checks[1].max_mu2, [r.value for r in checks[1].routh_hurwitz + checks[1].robust])
    ] * 2
    np.testing.assert_array_equal(checks[0].eigenvalues, checks[1].eigenvalues)
    assert design.nearest_singular("pendubot", a, X0) == design.nearest_singular(plant, a, X0)
    ctrl = control.get("pfl-smc", "pendubot", switch="sat:0.05", alpha=a, c1=c1, c2=c2)
    assert ctrl.model is plant
    run_name = sim.simulate("pendubot", ctrl, X0, t_final=1.0, dt=1e-3)
    run_object = sim.simulate(plant, ctrl, X0, t_final=1.0, dt=1e-3)
    np.testing.assert_array_equal(run_name.x, run_object.x)
    lin = [interop.linearize(s) for s in ("furuta", systems.get("furuta"))]
    np.testing.assert_array_equal(lin[0].A, lin[1].A)
    np.testing.assert_array_equal(lin[0].B, lin[1].B)
    assert control.paper_x0("pendubot") == control.paper_x0(plant) == tuple(X0)

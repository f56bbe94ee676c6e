"""What a real joint has and the nominal model lacks: the motor's rotor and joint friction.

:func:`with_joint_losses` returns a copy of a system with five more parameters, all 0 by
default (the system itself, to round-off)::

    D[j, j] += rotor_inertia                      (j: the actuated joint)
    D q'' + C q' + G + b_i q_i' + fc_i tanh(q_i' / COULOMB_SPEED) = B u

A system whose input drives no single joint (``B`` not one constant nonzero entry: the
quadrotor stand's ``B = (1, 1)``) has no joint for a rotor to sit on: it gets the four
friction parameters only (:func:`rotor_joint` says why).

``rotor_inertia`` [kg m^2] is the motor's rotor inertia reflected to the actuated joint
(times the gear ratio squared); ``b1, b2`` [N m s/rad] viscous and ``fc1, fc2`` [N m]
Coulomb friction on ``q1, q2``. The Coulomb term is the sign of the joint's rate smoothed
over :data:`COULOMB_SPEED` (``tanh``: the plant stays a smooth ODE for RK4, and reaches
``fc`` within 2% from 2.3 times that rate). The benchmark's ``model`` category runs a plant
built from it with the law on the same system with the losses at 0: the law keeps the
nominal model (:mod:`hsmc.analysis.benchmark`).
"""

from __future__ import annotations

from .mechanical import MechanicalSystem

#: The joint rate over which the Coulomb friction's sign is smoothed [rad/s].
COULOMB_SPEED = 0.01
#: The parameters :func:`with_joint_losses` adds, with their units.
LOSS_UNITS = {
    "rotor_inertia": "kg m^2",
    "b1": "N m s/rad",
    "b2": "N m s/rad",
    "fc1": "N m",
    "fc2": "N m",
}


def rotor_joint(system: MechanicalSystem) -> tuple[int | None, str]:
    """``(j, "")`` with ``j`` the joint the input drives (:func:`actuated_joint`), or
    ``(None, why)`` when there is none (then no rotor inertia is modelled)."""
    try:
        return actuated_joint(system), ""
    except ValueError as e:
        return None, str(e)


def actuated_joint(system: MechanicalSystem) -> int:
    """The index (0: q1, 1: q2) of the joint the input drives, or ValueError when ``B`` is
    not one constant nonzero entry (a rotor then has no single joint to sit on)."""
    system._materialize()
    entries = [system.B[i] for i in range(2)]
    nonzero = [i for i, e in enumerate(entries) if e != 0]
    if len(nonzero) != 1 or not entries[nonzero[0]].is_number:
        raise ValueError(
            f"{system.name}: B = {tuple(entries)} does not drive one joint by a constant; "
            "the rotor's inertia needs one actuated joint"
        )
    return nonzero[0]


def with_joint_losses(system: MechanicalSystem) -> MechanicalSystem:
    """``system`` with the rotor's inertia and joint friction as parameters (module
    docstring), all 0: set them with ``param_vector`` / ``with_params``. Without a single
    actuated joint (:func:`rotor_joint`) the friction only: no ``rotor_inertia``.

    Raises
    ------
    ValueError
        When the system already has a parameter of those names.
    """
    import sympy as sp

    clash = sorted(set(LOSS_UNITS) & set(system.params))
    if clash:
        raise ValueError(f"{system.name} already has parameter(s) {clash}")
    j, _ = rotor_joint(system)
    units = {k: v for k, v in LOSS_UNITS.items() if j is not None or k != "rotor_inertia"}
    ir, b1, b2, fc1, fc2 = sp.symbols(" ".join(LOSS_UNITS), real=True)
    D = sp.Matrix(system.D)
    if j is not None:
        D[j, j] = D[j, j] + ir
    dq = system.dq
    friction = sp.Matrix(
        [
            b * v + fc * sp.tanh(v / sp.Float(COULOMB_SPEED))
            for b, fc, v in ((b1, fc1, dq[0]), (b2, fc2, dq[1]))
        ]
    )
    out = MechanicalSystem(
        f"{system.name}+losses",
        system.q,
        system.dq,
        D,
        system.C,
        sp.Matrix(system.G) + friction,
        system.B,
        {**system.params, **dict.fromkeys(units, 0.0)},
        equilibrium=system.equilibrium,
        x1=system.x1,
        description=f"{system.description}; with "
        + ("rotor inertia and " if j is not None else "")
        + "joint friction",
        units={**system.units, **units},
        revolute=system.revolute,
        coordinate_names=system.coordinate_names,
        coordinate_units=system.coordinate_units,
        potential=system.potential,
        physical=system.physical,
        conventions=system.conventions,
        source=f"{system.source}; losses: hsmc.systems.losses",
    )
    # why: sympy's simplify of the affine form with the tanh terms takes minutes; the
    # plain quotient adj(D) (B u - C q' - G) / det(D) is the same function
    out.__dict__["affine_exprs"] = _plain_affine(out)
    return out


def _plain_affine(system: MechanicalSystem) -> tuple:
    """``(f1, f2, g1, g2)`` of ``system`` without simplification (as ``_derive_affine``)."""
    import sympy as sp

    sub, i = system._to_state()
    D = system.D.subs(sub)
    det = D.det()
    adj = D.adjugate()
    dq = sp.Matrix([system.dq[0], system.dq[1]]).subs(sub)
    f = adj * (-system.C.subs(sub) * dq - system.G.subs(sub)) / det
    g = adj * system.B.subs(sub) / det
    return (f[i], f[1 - i], g[i], g[1 - i])


__all__ = ["COULOMB_SPEED", "LOSS_UNITS", "actuated_joint", "rotor_joint", "with_joint_losses"]

"""The built-in systems: the paper's three (Tables I-III) and five the field studies.

The paper's pendubot and Furuta pendulum keep their lumped parameters ``theta1..``; each
also has a physical parametrization (:data:`PHYSICAL`) mapped onto them. The acrobot, the
cart-pole, the inertia-wheel pendulum, the TORA and the overhead crane are built from their
physical parameters: ``D, C, G, B`` derived by sympy from the Lagrangian
(:mod:`hsmc.systems.lagrangian`), not typed in.

Conventions (``hsmc systems`` prints each system's): ``x1`` is the outer-loop coordinate,
the one whose acceleration the outer loop linearizes (the method divides by ``g1``, so it
needs ``g1 != 0`` near the equilibrium), and ``x3`` the other; each is measured from the
equilibrium. For the new systems ``x1`` is the actuated coordinate (collocated); the paper
takes the Furuta pendulum's passive pendulum angle as ``x1`` (non-collocated), and the
pendubot's actuated shoulder.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cache

from .mechanical import MechanicalSystem

# sympy is imported inside the builders: a system read from its model card (.card) is made
# without it


@cache
def _coordinates() -> tuple:
    """The symbols ``q1, q2, dq1, dq2`` every builder uses."""
    import sympy as sp

    return sp.symbols("q1 q2 dq1 dq2", real=True)


def _symbols(names: str):
    import sympy as sp

    return sp.symbols(names, real=True)


def _values(defaults: dict, params: dict) -> dict:
    values = dict(defaults)
    values.update(params)
    return values


# -- the paper's systems ---------------------------------------------------------------


def pendubot(**params: float) -> MechanicalSystem:
    """Pendubot (46), Table I. Torque on joint 1; upright at ``q1 = pi/2, q2 = 0``.

    ``x1 = q1 - pi/2`` (actuated link), ``x3 = q2`` (passive link, relative angle).
    """
    import sympy as sp

    q1, q2, dq1, dq2 = _coordinates()

    t1, t2, t3, t4, t5, g = _symbols("theta1 theta2 theta3 theta4 theta5 g")
    D = [[t1 + t2 + 2 * t3 * sp.cos(q2), t2 + t3 * sp.cos(q2)], [t2 + t3 * sp.cos(q2), t2]]
    C = [[-t3 * sp.sin(q2) * dq2, -t3 * sp.sin(q2) * (dq1 + dq2)], [t3 * sp.sin(q2) * dq1, 0]]
    G = [t4 * g * sp.cos(q1) + t5 * g * sp.cos(q1 + q2), t5 * g * sp.cos(q1 + q2)]
    return MechanicalSystem(
        "pendubot",
        (q1, q2),
        (dq1, dq2),
        D,
        C,
        G,
        [1, 0],
        _values(
            dict(theta1=0.034, theta2=0.0125, theta3=0.01, theta4=0.215, theta5=0.073, g=9.81),
            params,
        ),
        equilibrium=(sp.pi / 2, 0.0),
        x1="q1",
        description="pendubot, torque on joint 1, upright (Table I)",
        units=dict(
            theta1="kg m^2",
            theta2="kg m^2",
            theta3="kg m^2",
            theta4="kg m",
            theta5="kg m",
            g="m/s^2",
        ),
        coordinate_names=("q1", "q2"),
        potential=t4 * g * sp.sin(q1) + t5 * g * sp.sin(q1 + q2),
        conventions=(
            "q1: link 1 from the horizontal, q2: link 2 relative to link 1, counter-clockwise "
            "positive; upright at q1 = pi/2, q2 = 0. Torque on joint 1 (B = (1, 0)). "
            "x1 = q1 - pi/2 (actuated, collocated), x3 = q2."
        ),
        source="paper Table I (lumped theta1..theta5)",
    )


def furuta(**params: float) -> MechanicalSystem:
    """Furuta pendulum (52), Table II. Torque on the arm; ``x1 = q1`` the pendulum angle
    from upright, ``x3 = q2`` the arm angle (docs/method.md section 4.2: the method needs
    ``g1 != 0``)."""
    import sympy as sp

    q1, q2, dq1, dq2 = _coordinates()

    t1, t2, t3, t4 = _symbols("theta1 theta2 theta3 theta4")
    s, c = sp.sin(q1), sp.cos(q1)
    D = [[t1, t2 * c], [t2 * c, t3 + t1 * s**2]]
    C = [[0, -t1 * s * c * dq2], [-t2 * s * dq1 + t1 * s * c * dq2, t1 * s * c * dq1]]
    G = [t4 * s, 0]
    return MechanicalSystem(
        "furuta",
        (q1, q2),
        (dq1, dq2),
        D,
        C,
        G,
        [0, 1],
        _values(dict(theta1=0.0065, theta2=0.0301, theta3=0.58, theta4=-0.2953), params),
        equilibrium=(0.0, 0.0),
        x1="q1",
        description="Furuta pendulum, torque on the arm, pendulum upright (Table II)",
        units=dict(theta1="kg m^2", theta2="kg m^2", theta3="kg m^2", theta4="N m"),
        coordinate_names=("pendulum", "arm"),
        potential=-t4 * c,
        conventions=(
            "q1: pendulum angle from the upright, q2: arm angle in the horizontal plane. "
            "Torque on the arm (B = (0, 1)). x1 = q1, the passive pendulum (the paper's "
            "choice, non-collocated: g1 = -theta2 cos x1 / det vanishes at x1 = +-pi/2), "
            "x3 = q2 the actuated arm."
        ),
        source="paper Table II (lumped theta1..theta4)",
    )


def quadrotor_stand(**params: float) -> MechanicalSystem:
    """Quadrotor stand (56) with yaw locked and ``u1 = u2 = u``, Table III.

    ``x1 = phi`` (roll), ``x3 = theta`` (pitch); ``r`` is the rotors' residual speed term
    (not given in the paper; default 0, as in hover).
    """
    import sympy as sp

    q1, q2, dq1, dq2 = _coordinates()

    Ixx, Iyy, Izz, Ir, r = _symbols("Ixx Iyy Izz Irotor r")
    D = [[Ixx, 0], [0, Iyy]]
    # phi'' Ixx = u + theta' r Irotor, theta'' Iyy = u - phi' r Irotor
    C = [[0, -r * Ir], [r * Ir, 0]]
    G = [0, 0]
    return MechanicalSystem(
        "quadrotor-stand",
        (q1, q2),
        (dq1, dq2),
        D,
        C,
        G,
        [1, 1],
        _values(dict(Ixx=0.0283, Iyy=0.0306, Izz=0.0439, Irotor=8.3e-5, r=0.0), params),
        equilibrium=(0.0, 0.0),
        x1="q1",
        description="quadrotor stand, yaw locked, same torque on roll and pitch (Table III)",
        units=dict(Ixx="kg m^2", Iyy="kg m^2", Izz="kg m^2", Irotor="kg m^2", r="rad/s"),
        coordinate_names=("phi", "theta"),
        potential=sp.Integer(0),
        conventions=(
            "q1 = phi (roll), q2 = theta (pitch), yaw locked; the same torque on both "
            "(B = (1, 1)). x1 = phi, x3 = theta."
        ),
        source="paper Table III",
    )


# -- systems from the Lagrangian ---------------------------------------------------------


def _lagrangian_system(name, bodies, g, actuated, extra_potential=0, **kw) -> MechanicalSystem:
    """A system whose ``D, C, G, B`` come from its bodies' Lagrangian."""
    import sympy as sp

    from .lagrangian import euler_lagrange, gravity_potential, kinetic_energy

    q1, q2, dq1, dq2 = _coordinates()

    T = kinetic_energy(bodies, (q1, q2), (dq1, dq2))
    V = sp.expand(gravity_potential(bodies, g) + extra_potential)
    D, C, G, B = euler_lagrange(T, V, (q1, q2), (dq1, dq2), actuated)
    return MechanicalSystem(name, (q1, q2), (dq1, dq2), D, C, G, B, potential=V, **kw)


def _upright_link(length, angle):
    """A point ``length`` along a link at ``angle`` from the upright, counter-clockwise."""
    import sympy as sp

    return (-length * sp.sin(angle), length * sp.cos(angle))


def acrobot(**params: float) -> MechanicalSystem:
    """Acrobot: two links, torque on the elbow only. Upright at ``q = (0, 0)``.

    ``q1`` the shoulder angle of link 1 from the upright, ``q2`` the elbow angle of link 2
    relative to link 1, counter-clockwise positive. ``x1 = q2`` (actuated elbow, collocated),
    ``x3 = q1``.
    """

    from .lagrangian import Body

    q1, q2, dq1, dq2 = _coordinates()

    m1, m2, l1, l2, lc1, lc2, I1, I2, g = _symbols("m1 m2 l1 l2 lc1 lc2 I1 I2 g")
    elbow = _upright_link(l1, q1)
    c2 = _upright_link(lc2, q1 + q2)
    bodies = [
        Body(m1, I1, _upright_link(lc1, q1), q1),
        Body(m2, I2, (elbow[0] + c2[0], elbow[1] + c2[1]), q1 + q2),
    ]
    return _lagrangian_system(
        "acrobot",
        bodies,
        g,
        actuated=q2,
        params=_values(
            dict(m1=1.0, m2=1.0, l1=1.0, l2=2.0, lc1=0.5, lc2=1.0, I1=0.083, I2=0.33, g=9.8),
            params,
        ),
        equilibrium=(0.0, 0.0),
        x1="q2",
        description="acrobot, torque on the elbow, upright (Spong 1995)",
        units=dict(
            m1="kg",
            m2="kg",
            l1="m",
            l2="m",
            lc1="m",
            lc2="m",
            I1="kg m^2",
            I2="kg m^2",
            g="m/s^2",
        ),
        coordinate_names=("shoulder", "elbow"),
        conventions=(
            "q1 = shoulder: link 1 from the upright; q2 = elbow: link 2 relative to link 1; "
            "counter-clockwise positive. lc1, lc2: joint to centre of mass; I1, I2 about the "
            "centres of mass; l2 only draws the link. Torque on the elbow (B = (0, 1)). "
            "x1 = q2 (actuated, collocated), x3 = q1."
        ),
        source=(
            "Spong, 'The swing up control problem for the Acrobot', IEEE Control Systems "
            "Magazine 15(1), 1995: the simulation values of its Table (no apparatus)"
        ),
    )


def cart_pole(**params: float) -> MechanicalSystem:
    """Cart-pole: a pole on a pivot on a cart, force on the cart. Upright at ``q = (0, 0)``.

    ``q1 = x`` the cart position [m], ``q2 = theta`` the pole angle from the upright, positive
    when the pole leans towards +x. ``x1 = x`` (actuated, collocated), ``x3 = theta``.
    """
    import sympy as sp

    from .lagrangian import Body

    q1, q2, dq1, dq2 = _coordinates()

    mc, mp, l, Ip, g = _symbols("mc mp l I g")
    bodies = [
        Body(mc, 0, (q1, 0), 0),
        Body(mp, Ip, (q1 + l * sp.sin(q2), l * sp.cos(q2)), -q2),
    ]
    return _lagrangian_system(
        "cart-pole",
        bodies,
        g,
        actuated=q1,
        params=_values(dict(mc=0.57, mp=0.230, l=0.3302, I=7.88e-3, g=9.81), params),
        equilibrium=(0.0, 0.0),
        x1="q1",
        description="cart-pole, force on the cart, pole upright (Quanser IP02)",
        units=dict(mc="kg", mp="kg", l="m", I="kg m^2", g="m/s^2"),
        coordinate_names=("x", "theta"),
        coordinate_units=("m", "rad"),
        revolute=(False, True),
        conventions=(
            "q1 = x: cart position [m]; q2 = theta: pole angle from the upright, positive "
            "when the pole leans towards +x. l: pivot to the pole's centre of mass; I: pole "
            "about its centre of mass. Force on the cart (B = (1, 0)). x1 = x (actuated, "
            "collocated), x3 = theta."
        ),
        source=(
            "Quanser IP02 with the long pendulum: IP01 and IP02 Single Inverted Pendulum "
            "User Manual (doc. 511 rev. 03) Table 6 (mp 0.230 kg, lp 0.3302 m, Ip 7.88e-3 "
            "kg m^2); cart 0.57 kg without its extra weight (IP02 User Manual)"
        ),
    )


def inertia_wheel(**params: float) -> MechanicalSystem:
    """Inertia-wheel (reaction-wheel) pendulum: torque between pendulum and wheel.

    ``q1`` the pendulum angle from the upright, ``q2`` the wheel angle relative to the
    pendulum, counter-clockwise positive. ``x1 = q2`` (actuated wheel), ``x3 = q1``.
    """
    from .lagrangian import Body

    q1, q2, dq1, dq2 = _coordinates()

    m1, m2, l1, lc1, I1, I2, g = _symbols("m1 m2 l1 lc1 I1 I2 g")
    bodies = [
        Body(m1, I1, _upright_link(lc1, q1), q1),
        Body(m2, I2, _upright_link(l1, q1), q1 + q2),
    ]
    return _lagrangian_system(
        "inertia-wheel",
        bodies,
        g,
        actuated=q2,
        params=_values(dict(m1=0.2, m2=0.3, l1=0.2, lc1=0.1, I1=6.7e-4, I2=5.4e-4, g=9.81), params),
        equilibrium=(0.0, 0.0),
        x1="q2",
        description="inertia-wheel pendulum, torque on the wheel, upright",
        units=dict(m1="kg", m2="kg", l1="m", lc1="m", I1="kg m^2", I2="kg m^2", g="m/s^2"),
        coordinate_names=("pendulum", "wheel"),
        conventions=(
            "q1 = pendulum: angle from the upright; q2 = wheel: angle relative to the "
            "pendulum; counter-clockwise positive. m1, lc1, I1: pendulum (I1 about its centre "
            "of mass); m2, I2: wheel (I2 about its axle, at l1 from the pivot). Motor torque "
            "on the wheel, reacting on the pendulum (B = (0, 1)). x1 = q2 (actuated, "
            "collocated), x3 = q1."
        ),
        source=(
            "illustrative values of a lab-size pendulum (no apparatus cited): a 0.2 m bar "
            "and a 0.3 kg, 0.06 m-radius wheel"
        ),
    )


def tora(**params: float) -> MechanicalSystem:
    """TORA: a cart on a spring with an eccentric rotor driven by a motor on the cart.

    ``q1 = xc`` the cart displacement [m] from the spring's rest, ``q2 = theta`` the rotor
    angle; horizontal plane (no gravity). ``x1 = theta`` (actuated, collocated),
    ``x3 = xc``.
    """
    import sympy as sp

    from .lagrangian import Body

    q1, q2, dq1, dq2 = _coordinates()

    M, m, e, Ir, k = _symbols("M m e I k")
    bodies = [
        Body(M, 0, (q1, 0), 0),
        # the proof mass: its centre at eccentricity e from the rotor's axis
        Body(m, Ir, (q1 + e * sp.sin(q2), e * sp.cos(q2)), -q2),
    ]
    return _lagrangian_system(
        "tora",
        bodies,
        0,
        actuated=q2,
        extra_potential=k * q1**2 / 2,
        params=_values(dict(M=1.3608, m=0.096, e=0.0592, I=2.175e-4, k=186.3), params),
        equilibrium=(0.0, 0.0),
        x1="q2",
        description="TORA, torque on the rotor, cart at rest (Bupp et al. 1998)",
        units=dict(M="kg", m="kg", e="m", I="kg m^2", k="N/m"),
        coordinate_names=("xc", "theta"),
        coordinate_units=("m", "rad"),
        revolute=(False, True),
        conventions=(
            "q1 = xc: cart displacement [m] from the spring's rest; q2 = theta: rotor angle, "
            "the proof mass at xc + e sin(theta); horizontal plane. M: cart, m: proof mass "
            "(I about its centre of mass), e: eccentricity, k: spring. Motor torque on the "
            "rotor (B = (0, 1)). x1 = theta (actuated, collocated), x3 = xc."
        ),
        source=(
            "Bupp, Bernstein & Coppola, 'A benchmark problem for nonlinear control design', "
            "Int. J. Robust Nonlinear Control 8, 1998: their experimental testbed"
        ),
    )


def crane(**params: float) -> MechanicalSystem:
    """Overhead crane: a trolley and a pendulous load, force on the trolley; the stable
    hanging equilibrium ``q = (0, 0)``.

    ``q1 = x`` the trolley position [m], ``q2 = phi`` the swing angle from hanging down,
    positive towards +x. ``x1 = x`` (actuated, collocated), ``x3 = phi``.
    """
    import sympy as sp

    from .lagrangian import Body

    q1, q2, dq1, dq2 = _coordinates()

    M, m, l, Ip, g = _symbols("M m l I g")
    bodies = [
        Body(M, 0, (q1, 0), 0),
        Body(m, Ip, (q1 + l * sp.sin(q2), -l * sp.cos(q2)), q2),
    ]
    return _lagrangian_system(
        "crane",
        bodies,
        g,
        actuated=q1,
        params=_values(dict(M=0.57, m=0.230, l=0.3302, I=7.88e-3, g=9.81), params),
        equilibrium=(0.0, 0.0),
        x1="q1",
        description="overhead crane, force on the trolley, load hanging (Quanser IP02 + SPG)",
        units=dict(M="kg", m="kg", l="m", I="kg m^2", g="m/s^2"),
        coordinate_names=("x", "phi"),
        coordinate_units=("m", "rad"),
        revolute=(False, True),
        conventions=(
            "q1 = x: trolley position [m]; q2 = phi: load swing angle from hanging down, "
            "positive towards +x. l: pivot to the load's centre of mass; I: load about its "
            "centre of mass (0 for a point load on a cable). Force on the trolley "
            "(B = (1, 0)). x1 = x (actuated, collocated), x3 = phi."
        ),
        source=(
            "Quanser IP02 cart with the long pendulum hanging (Single Pendulum Gantry): the "
            "IP02 cart-pole values"
        ),
    )


# -- physical parametrizations of the lumped systems -------------------------------------


@dataclass(frozen=True)
class Parametrization:
    """Physical parameters of a lumped model and the map onto its lumped ones.

    Attributes
    ----------
    units : mapping of str to str
        The physical parameters in order, with their units.
    defaults : mapping of str to float
        Those that may be left out (e.g. ``g``).
    to_lumped : callable
        ``to_lumped(**physical) -> dict`` of the lumped parameters.
    text : str
        What each parameter is (``hsmc systems`` prints it).
    """

    units: Mapping[str, str]
    defaults: Mapping[str, float]
    to_lumped: Callable
    text: str

    def lumped(self, **physical: float) -> dict:
        """The lumped parameters; a ValueError naming missing or unknown ones."""
        unknown = sorted(set(physical) - set(self.units))
        if unknown:
            raise ValueError(
                f"unknown physical parameter(s) {unknown}; accepted: {list(self.units)}"
            )
        values = {**self.defaults, **physical}
        missing = [k for k in self.units if k not in values]
        if missing:
            raise ValueError(
                f"physical parametrization needs all of {list(self.units)}; missing {missing}"
            )
        return self.to_lumped(**{k: float(values[k]) for k in self.units})


def pendubot_lumped(m1, m2, l1, lc1, lc2, I1, I2, g) -> dict:
    """Table I's ``theta1..theta5`` from the links' masses, lengths and inertias
    (Block & Spong, 'Mechanical design and control of the Pendubot', SAE 1995)."""
    return dict(
        theta1=m1 * lc1**2 + m2 * l1**2 + I1,
        theta2=m2 * lc2**2 + I2,
        theta3=m2 * l1 * lc2,
        theta4=m1 * lc1 + m2 * l1,
        theta5=m2 * lc2,
        g=g,
    )


def furuta_lumped(mp, lp, Jp, Lr, Jr, g) -> dict:
    """Table II's ``theta1..theta4`` from the pendulum and arm (a slender pendulum: its
    inertia about its own long axis neglected, as (52) does)."""
    return dict(
        theta1=Jp + mp * lp**2,
        theta2=mp * Lr * lp,
        theta3=Jr + mp * Lr**2,
        theta4=-mp * g * lp,
    )


#: System name -> its physical parametrization, for those built from lumped parameters.
PHYSICAL: dict[str, Parametrization] = {
    "pendubot": Parametrization(
        dict(
            m1="kg",
            m2="kg",
            l1="m",
            lc1="m",
            lc2="m",
            I1="kg m^2",
            I2="kg m^2",
            g="m/s^2",
        ),
        {"g": 9.81},
        pendubot_lumped,
        "m1, m2: link masses; l1: length of link 1; lc1, lc2: joint to each link's centre of "
        "mass; I1, I2: each link's inertia about its centre of mass. theta1 = m1 lc1^2 + "
        "m2 l1^2 + I1, theta2 = m2 lc2^2 + I2, theta3 = m2 l1 lc2, theta4 = m1 lc1 + m2 l1, "
        "theta5 = m2 lc2.",
    ),
    "furuta": Parametrization(
        dict(mp="kg", lp="m", Jp="kg m^2", Lr="m", Jr="kg m^2", g="m/s^2"),
        {"g": 9.81},
        furuta_lumped,
        "mp: pendulum mass; lp: pivot to the pendulum's centre of mass; Jp: pendulum "
        "inertia about its centre of mass (slender: none about its own axis); Lr: arm "
        "length, motor axis to pivot; Jr: arm inertia about the motor axis. theta1 = Jp + "
        "mp lp^2, theta2 = mp Lr lp, theta3 = Jr + mp Lr^2, theta4 = -mp g lp.",
    ),
}

"""hsmc and python-control, both ways.

- :func:`linearize`: a system's exact linearization (the Jacobian of the symbolic affine
  form, :meth:`hsmc.systems.MechanicalSystem.linearization`) as a ``control.StateSpace``; also
  ``MechanicalSystem.linearize``. hsmc's own LQR baseline takes its gain from
  python-control's ``lqr`` on this same linearization.
- :func:`plant_iosys`, :func:`controller_iosys`, :func:`closed_loop_iosys`: the plant and
  any hsmc controller as ``control.NonlinearIOSystem`` objects, continuous-time (the law
  evaluated at every solver call, smooth switching only) or sampled (``dt``: the plant
  advanced by held-input RK4 steps, the law's internal state by its own ``advance``), to
  interconnect and simulate with ``control.input_output_response``.

Signal names: the plant's input is ``u``, its outputs (the full state) ``x1..x4``; the
controller's inputs are ``x1..x4``, its output ``u``, its states ``x5, x6`` (x1d, x1d').
The pieces are the simulation kernel's (:func:`hsmc.sim.compose.build`): ``plant_rhs`` and
``rk4`` for the plant, ``control`` for the law.
"""

from __future__ import annotations

import numpy as np

from .control.hierarchical import advance_desired
from .sim import disturbance as disturbances
from .sim import kernel_cache
from .sim.compose import build
from .sim.simulate import SingularLaw, steps
from .systems import as_system

STATE_NAMES = ("x1", "x2", "x3", "x4")
INTERNAL_NAMES = ("x5", "x6")


def linearize(system, x=None, u: float = 0.0, *, p=None, name: str | None = None):
    """The linearization of ``system`` at state ``x`` and input ``u`` as a StateSpace.

    Parameters
    ----------
    system : MechanicalSystem or str
        Or a built-in system's name (:func:`hsmc.systems.as_system`).
    x : array_like, shape (4,), optional
        Operating state ``[x1, x2, x3, x4]`` [rad, rad/s, rad, rad/s]; default the
        equilibrium 0.
    u : float
        Operating input [input unit].
    p : ndarray, optional
        Parameter vector (default the system's).
    name : str, optional
        The StateSpace's name (default the system's).

    Returns
    -------
    control.StateSpace
        ``dx' = A dx + B du``, ``y = x`` (C = I, D = 0); states and outputs ``x1..x4``,
        input ``u``.
    """
    system = as_system(system)
    return system.linearize(x, u, p=p, name=name)


def plant_kernels(system, disturbance=None, jit: bool | None = None):
    """The simulation kernel's pieces for the plant alone (``plant_rhs``, ``rk4``,
    ``quantize``; no law): ``(kernels, Disturbance)``.

    ``jit`` defaults to compiled unless the disturbance is a Python callable.
    """
    system = as_system(system)
    dist = disturbances.make(disturbance)
    use_jit = dist.compilable if jit is None else bool(jit)
    if use_jit and not dist.compilable:
        raise ValueError("a Python-callable disturbance runs on the plain path only (jit=False)")
    return build(system.affine_kernel, _no_law, _no_advance, dist.kernel, use_jit), dist


def _sample(dt, n_sub):
    """``(h, n_sub)``: the RK4 step inside one sample of ``dt`` seconds."""
    n_sub = int(n_sub)
    if n_sub < 1:
        raise ValueError(f"n_sub must be a whole number >= 1, got {n_sub!r}")
    steps(dt, dt / n_sub, dt)  # the same checks and errors as simulate's step sizes
    return dt / n_sub, n_sub


def plant_iosys(
    system,
    *,
    disturbance=None,
    plant_params=None,
    dt: float | None = None,
    n_sub: int = 1,
    name: str = "plant",
    jit: bool | None = None,
):
    """The plant as a ``control.NonlinearIOSystem`` with input ``u`` and outputs ``x1..x4``.

    Parameters
    ----------
    system : MechanicalSystem or str
        Or a built-in system's name (:func:`hsmc.systems.as_system`).
    disturbance : str, callable or Disturbance, optional
        Added as in :func:`hsmc.sim.simulate` (:func:`hsmc.sim.disturbance.make`).
    plant_params : mapping, optional
        Parameters of the true plant that differ from the system's.
    dt : float, optional
        None: continuous time, ``x' = (x2, f1 + g1 u + d1, x4, f2 + g2 u + d2)``. A number:
        sampled, the state after ``n_sub`` RK4 steps of ``dt / n_sub`` with ``u`` held
        (the simulation kernel's step).
    n_sub : int
        RK4 steps per sample (sampled plant only).
    name : str
    jit : bool, optional
        Compiled kernels (default, unless the disturbance is a Python callable) or plain.
    """
    system = as_system(system)
    import control as ct

    k, dist = plant_kernels(system, disturbance, jit)
    p, dp = system.param_vector(plant_params), dist.dp
    common = dict(inputs=["u"], outputs=list(STATE_NAMES), states=list(STATE_NAMES), name=name)
    if dt is None:

        def rhs(t, x, u, params):
            return np.array(k.plant_rhs(t, x[0], x[1], x[2], x[3], u[0], p, dp))

        return ct.nlsys(rhs, lambda t, x, u, params: x, **common)

    h, n_sub = _sample(dt, n_sub)

    def update(t, x, u, params):
        x1, x2, x3, x4 = x[0], x[1], x[2], x[3]
        v = float(u[0])
        for q in range(n_sub):
            x1, x2, x3, x4 = k.rk4(t + q * h, x1, x2, x3, x4, v, v, v, h, p, dp)
        return np.array([x1, x2, x3, x4])

    return ct.nlsys(update, lambda t, x, u, params: x, dt=float(dt), **common)


def _no_law(t, x1, x2, x3, x4, x5, x6, f1, f2, g1, g2, gains):
    # the plant's kernels need no law; build() takes one
    return 0.0, 0.0, 0.0, 0.0, 0


def _no_advance(x5, x6, zeta, h):
    return x5, x6


def controller_iosys(controller, *, dt: float | None = None, name: str = "controller", jit=True):
    """An hsmc controller as a ``control.NonlinearIOSystem``: inputs ``x1..x4``, output
    ``u``, states ``x5, x6`` (the desired trajectory ``x1d, x1d'``).

    Parameters
    ----------
    controller : Controller
    dt : float, optional
        None: continuous time, ``x5' = x6, x6' = zeta`` (constant for a law without internal
        dynamics, e.g. ``lqr``) with the law evaluated at every call (smooth switching
        ``sat``/``tanh`` only: adaptive solvers stall on ``sgn``). A
        number: the sampled controller, ``(x5, x6)`` advanced by the law's ``advance`` over
        the hold ``dt`` (any law, the simulation kernel's update).
    name : str
    jit : bool
        The compiled law (the kernel's) or the plain one.

    Raises
    ------
    SingularLaw
        From the update or output function, where the law is undefined (the singular set):
        the simulation stops there with the state and the code.
    """
    import control as ct

    spec = controller.spec
    k = build(
        controller.model.affine_kernel, spec.law, spec.advance, disturbances.make(None).kernel, jit
    )
    p_model = controller.model.p
    gains = kernel_cache.kernel_gains(spec.law, spec.advance, controller.gains_vector)

    def law(t, z, y):
        u, zeta, _, _, code = k.control(t, y[0], y[1], y[2], y[3], z[0], z[1], p_model, gains)
        if code:
            raise SingularLaw(t, np.concatenate([y[:4], z]), code)
        return u, zeta

    common = dict(inputs=list(STATE_NAMES), outputs=["u"], states=list(INTERNAL_NAMES), name=name)
    output = lambda t, z, y, params: np.array([law(t, z, y)[0]])  # noqa: E731
    if dt is None:
        from .control.baselines.lqr import advance_hold

        if spec.advance not in (advance_desired, advance_hold):
            raise ValueError(
                f"controller {controller.name} has a discrete internal state; give dt=..."
            )
        if spec.uses_switch and not controller.switch.smooth:
            raise ValueError(
                f"a continuous-time {controller.name} with switch={controller.switch} cannot "
                "be integrated by adaptive solvers (they stall on sgn); use switch='sat:EPS' or "
                "'tanh:EPS', or the sampled controller (dt=...)"
            )
        if spec.advance is advance_hold:  # a law without internal dynamics: x5, x6 constant
            return ct.nlsys(lambda t, z, y, params: np.zeros(2), output, **common)
        return ct.nlsys(lambda t, z, y, params: np.array([z[1], law(t, z, y)[1]]), output, **common)
    h = float(dt)
    if not (np.isfinite(h) and h > 0):
        raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")

    def update(t, z, y, params):
        return np.array(spec.advance(z[0], z[1], law(t, z, y)[1], h))

    return ct.nlsys(update, output, dt=h, **common)


def closed_loop_iosys(
    system,
    controller,
    *,
    disturbance=None,
    plant_params=None,
    dt: float | None = None,
    n_sub: int = 1,
    name: str = "closed-loop",
):
    """Plant and controller interconnected (``control.interconnect``), no external input.

    States in the order ``[x1, x2, x3, x4, x5, x6]`` (plant, then controller): the initial
    state is :func:`hsmc.sim.augmented_x0`. Outputs ``x1..x4`` and ``u``. ``dt``: both
    sampled with that period (the plant by ``n_sub`` held-input RK4 steps), as the fixed-step
    loop of :func:`hsmc.sim.simulate` with ``dt = dt / n_sub``, ``control_period = dt``.
    """
    system = as_system(system)
    import control as ct

    plant = plant_iosys(
        system, disturbance=disturbance, plant_params=plant_params, dt=dt, n_sub=n_sub
    )
    ctrl = controller_iosys(controller, dt=dt)
    return ct.interconnect(
        [plant, ctrl],
        inplist=[],
        outlist=[*(f"plant.{s}" for s in STATE_NAMES), "controller.u"],
        outputs=[*STATE_NAMES, "u"],
        name=name,
    )

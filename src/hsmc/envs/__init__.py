"""Gymnasium environments, one per hsmc system, and hsmc controllers as policies.

>>> import gymnasium as gym
>>> import hsmc.envs                          # registers hsmc/Pendubot-v0, hsmc/Furuta-v0, ...
>>> env = gym.make("hsmc/Pendubot-v0", u_max=5.0, disturbance="paper-sin")
>>> obs, info = env.reset(seed=0)

``gym.make("hsmc.envs:hsmc/Pendubot-v0")`` imports this module itself. Every system of
:func:`hsmc.systems.names` gets an id, its name in CamelCase: ``quadrotor-stand`` ->
``hsmc/QuadrotorStand-v0``; :func:`register_all` adds those of systems defined later.
Reward, termination and the options: :mod:`hsmc.envs.env`.
"""

from __future__ import annotations

import gymnasium as gym

from .. import systems as _systems
from .env import DEFAULT_DT, DEFAULT_T_FINAL, TORQUE_LIMIT, HsmcEnv
from .policy import ControllerPolicy

NAMESPACE, VERSION = "hsmc", 0
#: ``t_final / dt`` of the defaults: the registered ids' TimeLimit (10,000 steps of 1 ms)
MAX_EPISODE_STEPS = round(DEFAULT_T_FINAL / DEFAULT_DT)


def env_id(system_name: str) -> str:
    """The Gymnasium id of a system: ``"quadrotor-stand"`` -> ``"hsmc/QuadrotorStand-v0"``."""
    camel = "".join(
        part[:1].upper() + part[1:] for part in system_name.replace("_", "-").split("-")
    )
    return f"{NAMESPACE}/{camel}-v{VERSION}"


def register_all() -> list[str]:
    """Register an environment for every system of :func:`hsmc.systems.names` that has none
    yet; returns the ids of all of them."""
    ids = []
    for name in _systems.names():
        eid = env_id(name)
        if eid not in gym.registry:
            gym.register(
                eid,
                entry_point="hsmc.envs.env:HsmcEnv",
                kwargs={"system": name},
                max_episode_steps=MAX_EPISODE_STEPS,
            )
        ids.append(eid)
    return ids


ENV_IDS = register_all()

__all__ = [
    "ENV_IDS",
    "MAX_EPISODE_STEPS",
    "TORQUE_LIMIT",
    "ControllerPolicy",
    "HsmcEnv",
    "env_id",
    "register_all",
]

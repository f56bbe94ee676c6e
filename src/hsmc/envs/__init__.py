"""Gymnasium environments, one per hsmc system, and hsmc controllers as policies.

>>> import gymnasium as gym
>>> import hsmc.envs                          # registers hsmc/Pendubot-v0, hsmc/Furuta-v0, ...
>>> env = gym.make("hsmc/Pendubot-v0", u_max=5.0, disturbance="paper-sin")
>>> obs, info = env.reset(seed=0)

``gym.make("hsmc.envs:hsmc/Pendubot-v0")`` imports this module itself. Every system of
:func:`hsmc.systems.names` gets an id, its name in CamelCase: ``quadrotor-stand`` ->
``hsmc/QuadrotorStand-v0``; :func:`register_all` adds those of systems defined later.
Each board preset of a system (:data:`BOARD_SYSTEMS`) gets an id too, the system's and the
board's names: ``hsmc/Pendubot-2048-v0`` is ``HsmcEnv("pendubot", board="pendubot-2048")``
(the observation what its encoders and estimator give, the action its driver's +-3 N m),
``hsmc/QuadrotorStand-StandImu-v0`` the stand with its IMU.
Reward, termination, the board and the options: :mod:`hsmc.envs.env`.
"""

from __future__ import annotations

import gymnasium as gym

from .. import systems as _systems
from ..sim import board as _boards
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


#: The system each shipped board preset belongs to (``ideal`` fits every system: no id).
BOARD_SYSTEMS = {"pendubot-2048": "pendubot", "stand-imu": "quadrotor-stand"}


def board_env_id(system_name: str, board_name: str) -> str:
    """The Gymnasium id of a system on a board preset: ``("pendubot", "pendubot-2048")`` ->
    ``"hsmc/Pendubot-2048-v0"`` (the board's name without the system's, in CamelCase)."""
    base = env_id(system_name)[len(NAMESPACE) + 1 : -len(f"-v{VERSION}")]
    rest = board_name.removeprefix(system_name).strip("-")
    camel = "".join(p[:1].upper() + p[1:] for p in rest.split("-"))
    return f"{NAMESPACE}/{base}-{camel}-v{VERSION}"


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
    for board_name, name in BOARD_SYSTEMS.items():
        if name not in _systems.names() or board_name not in _boards.presets():
            continue
        eid = board_env_id(name, board_name)
        if eid not in gym.registry:
            rate = _boards.load(board_name).rate_hz
            gym.register(
                eid,
                entry_point="hsmc.envs.env:HsmcEnv",
                kwargs={"system": name, "board": board_name},
                max_episode_steps=round(DEFAULT_T_FINAL * rate),
            )
        ids.append(eid)
    return ids


ENV_IDS = register_all()

__all__ = [
    "BOARD_SYSTEMS",
    "ENV_IDS",
    "MAX_EPISODE_STEPS",
    "TORQUE_LIMIT",
    "ControllerPolicy",
    "HsmcEnv",
    "board_env_id",
    "env_id",
    "register_all",
]

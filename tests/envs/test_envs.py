"""Gymnasium environments: the checker, seeded resets, reward, termination, the board, and an
hsmc controller as the policy reproducing ``hsmc simulate``."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hsmc.envs
from hsmc import control, sim, systems
from hsmc.envs import ControllerPolicy, HsmcEnv, env_id
from hsmc.sim.hardware import Imperfections

X0 = [0.4, 0.2, -0.55, 0.2]


def test_one_environment_per_system():
    assert hsmc.envs.register_all() == [env_id(n) for n in systems.names()]
    for eid in ("hsmc/Pendubot-v0", "hsmc/Furuta-v0", "hsmc/QuadrotorStand-v0"):
        assert eid in gym.registry
    assert env_id("cart-pole") == "hsmc/CartPole-v0"


def checked(env):
    """Run gymnasium's checker; return the warnings it gave."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    return [str(w.message) for w in caught]


@pytest.mark.parametrize("eid", hsmc.envs.ENV_IDS)
def test_check_env_passes(eid):
    env = gym.make(eid, t_final=0.05, u_max=5.0, disturbance="paper-sin")
    # the only advice: a normalized action space (the input has its physical unit)
    assert all("normalized" in w for w in checked(env)), checked(env)


def test_check_env_passes_unbounded_and_by_module_path():
    env = gym.make("hsmc.envs:hsmc/Pendubot-v0", t_final=0.05)
    assert np.isinf(env.action_space.high).all()
    assert all("action space" in w for w in checked(env))


def test_check_env_passes_with_the_board():
    imp = Imperfections(noise_std=1e-3, counts_per_rev=4096, velocity="difference", delay=2,
                        u_max=3.0, tau=0.01)  # fmt: skip
    check_env(HsmcEnv("pendubot", t_final=0.05, imperfections=imp), skip_render_check=True)


def run_policy(env, ctrl, x0, seed=0):
    policy = ControllerPolicy(ctrl, env)
    obs, info = env.reset(seed=seed, options={"x0": x0})
    policy.reset(info["x"])  # x1d(0) = x1(0), x1d'(0) = x2(0): simulate's default
    xs, us, rewards = [info["x"]], [], []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        assert policy.status.ok
        xs.append(info["x"])
        us.append(info["u"])
        rewards.append(reward)
        if terminated or truncated:
            return np.array(xs), np.array(us), np.array(rewards), info


@pytest.mark.parametrize(
    "system,name,dist,x0",
    [
        ("pendubot", "pfl-smc", None, X0),
        ("furuta", "smc-smc", "paper-sin", [0.6, 0.3, -0.9, 0.3]),
    ],
)
def test_rl_loop_with_hsmc_policy_matches_simulate(system, name, dist, x0):
    plant = systems.get(system)
    ctrl = control.get(name, plant, switch="sat:0.05")
    env = gym.make(env_id(system), dt=1e-3, control_period=2e-3, t_final=1.0, disturbance=dist)
    xs, us, rewards, info = run_policy(env, ctrl, x0)
    assert info["status"] == "finished" and len(us) == 500
    traj = sim.simulate(plant, ctrl, x0, t_final=1.0, dt=1e-3, control_period=2e-3,
                        disturbance=dist)  # fmt: skip
    np.testing.assert_allclose(xs, traj.x[:, :4], rtol=0, atol=1e-12)
    np.testing.assert_allclose(us, traj.u[:-1], rtol=0, atol=1e-10)
    # the documented reward, recomputed
    w, wu = np.array([1.0, 0.1, 1.0, 0.1]), 1e-3
    np.testing.assert_allclose(rewards, -((xs[1:] ** 2) @ w + wu * us**2) * 2e-3, rtol=1e-12)


def test_board_imperfections_match_simulates_board():
    """Noise (seeded by reset), encoder, differenced velocities, delay, actuator limit,
    torque noise and lag: the environment's pipeline equals the kernel's sample for sample."""
    plant = systems.get("quadrotor-stand")
    ctrl = control.get("pfl-smc", plant, switch="sat:0.05")
    x0 = control.paper_x0("quadrotor-stand")
    imp = Imperfections(noise_std=1e-4, counts_per_rev=4096, velocity="difference", delay=1,
                        u_max=0.08, tau=0.01, seed=7, torque_noise_std=2e-3)  # fmt: skip
    env = HsmcEnv(plant, dt=1e-3, control_period=5e-3, t_final=1.0, imperfections=imp)
    policy = ControllerPolicy(ctrl, env)
    obs, info = env.reset(seed=imp.seed, options={"x0": x0})
    policy.reset(info["x"])
    xs, us, saturated = [info["x"]], [], 0
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        xs.append(info["x"])
        us.append(info["u"])
        saturated += info["saturated"] or policy.status.saturated
        if terminated or truncated:
            break
    # the policy tells the law the board's limit (hsmc.runtime): the same as simulating the
    # law that knows it, whose anti-windup keeps it within the limit, so the actuator never
    # has to clip while the law's own saturation is reported
    told = control.get("pfl-smc", plant, switch="sat:0.05", u_max=imp.u_max, anti_windup=True)
    traj = sim.simulate(plant, told, x0, t_final=1.0, dt=1e-3, control_period=5e-3,
                        imperfections=imp)  # fmt: skip
    assert traj.status == "finished" and len(us) == 200
    assert saturated > 0 and traj.actuator[0] == 0
    np.testing.assert_allclose(np.array(xs), traj.x[:, :4], rtol=0, atol=1e-12)
    np.testing.assert_allclose(us, traj.u[:-1], rtol=0, atol=1e-12)


def test_seeded_resets():
    env = HsmcEnv("furuta", t_final=0.01, x0_range=(0.1, 0.2, 0.3, 0.4))
    a = env.reset(seed=3)[1]["x"]
    b = env.reset(seed=3)[1]["x"]
    c = env.reset(seed=4)[1]["x"]
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    xs = np.array([env.reset(seed=s)[1]["x"] for s in range(200)])
    assert np.all(np.abs(xs) <= [0.1, 0.2, 0.3, 0.4])
    assert np.all(np.abs(xs).max(axis=0) > 0.8 * np.array([0.1, 0.2, 0.3, 0.4]))


def test_termination_and_saturation():
    env = HsmcEnv("pendubot", t_final=5.0, state_bound=(1.0, 50.0, 1.0, 50.0), u_max=0.5)
    obs, _ = env.reset(seed=0, options={"x0": [0.3, 0.0, 0.0, 0.0]})
    for _ in range(5000):
        obs2, reward, terminated, truncated, info = env.step([10.0])
        assert info["saturated"] and info["u"] == 0.5 and info["u_command"] == 10.0
        if terminated:
            break
        obs = obs2
    assert terminated and not truncated and info["status"] == "diverged"
    assert reward == -100.0 and "state_bound" in info["reason"]
    assert np.array_equal(obs2, obs)  # the last observation inside the bounds
    assert np.max(np.abs(info["x"]) - [1.0, 50.0, 1.0, 50.0]) > 0
    with pytest.raises(RuntimeError, match="reset"):
        env.step([0.0])


def test_bad_input_is_refused():
    env = HsmcEnv("pendubot", t_final=0.01)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step([np.nan])
    with pytest.raises(ValueError, match="reset option"):
        env.reset(options={"x1": 0.0})
    with pytest.raises(ValueError, match="state_bound"):
        env.reset(options={"x0": [200.0, 0, 0, 0]})
    with pytest.raises(ValueError, match="u_max"):
        HsmcEnv("pendubot", u_max=1.0, imperfections=Imperfections(u_max=2.0))
    with pytest.raises(ValueError, match="whole multiple"):
        HsmcEnv("pendubot", dt=1e-3, control_period=1.5e-3)
    with pytest.raises(ValueError, match="unknown system"):
        HsmcEnv("segway")
    with pytest.raises(ValueError, match="control_period"):
        ControllerPolicy(control.get("pfl-smc", systems.get("pendubot")))

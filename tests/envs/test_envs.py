"""Gymnasium environments: the checker, seeded resets, reward, termination, the board, and an
hsmc controller as the policy reproducing ``hsmc simulate``."""

import dataclasses
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hsmc.envs
from hsmc import control, sim, systems
from hsmc.envs import ControllerPolicy, HsmcEnv, board_env_id, env_id
from hsmc.sim.board import load as load_board
from hsmc.sim.hardware import Imperfections

X0 = [0.4, 0.2, -0.55, 0.2]


def test_one_environment_per_system():
    boards = [board_env_id(n, b) for b, n in hsmc.envs.BOARD_SYSTEMS.items()]
    assert hsmc.envs.register_all() == [env_id(n) for n in systems.names()] + boards
    for eid in ("hsmc/Pendubot-v0", "hsmc/Furuta-v0", "hsmc/QuadrotorStand-v0"):
        assert eid in gym.registry
    assert env_id("cart-pole") == "hsmc/CartPole-v0"


def checked(env, skip_render_check=True):
    """Run gymnasium's checker; return the warnings it gave."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=skip_render_check)
    return [str(w.message) for w in caught]


@pytest.mark.parametrize("eid", hsmc.envs.ENV_IDS)
def test_check_env_passes_without_warnings(eid):
    """Normalized actions, both render modes (checked by the checker itself), the TimeLimit
    of the episode: no warning at all, every warning an error."""
    env = gym.make(eid, t_final=0.05, normalize_action=True, disturbance="paper-sin",
                   render_mode="rgb_array", max_episode_steps=50)  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float64)
    board = env.unwrapped.board  # a board's limit where it has one, else the stated one
    limit = getattr(board, "u_max", None) or hsmc.envs.TORQUE_LIMIT[env.unwrapped.system.name]
    assert env.unwrapped.u_max == limit and env.unwrapped.action_scale == limit
    # in the input's own unit the action is bounded by the stated limit; gymnasium's only
    # advice is then to normalize it (not given where the limit is <= 1)
    plain = gym.make(eid, t_final=0.05)
    assert plain.action_space.high[0] == limit
    advice = checked(plain)
    assert len(advice) == (limit > 1) and all("normalized" in w for w in advice), advice


def test_registered_time_limit_is_the_episode():
    env = gym.make("hsmc/Pendubot-v0")
    assert env.spec.max_episode_steps == 10_000 == env.unwrapped.n_samples
    assert isinstance(env, gym.wrappers.TimeLimit)
    # gym.make(max_episode_steps=...) cuts an episode through the TimeLimit convention
    env = gym.make("hsmc/Furuta-v0", t_final=1.0, max_episode_steps=7)
    env.reset(seed=1)
    for k in range(1, 8):
        _, _, terminated, truncated, info = env.step([0.0])
        assert not terminated and truncated == (k == 7)
    assert info["status"] == "running" and info["t"] == pytest.approx(7e-3)


def test_check_env_unbounded_and_by_module_path():
    env = gym.make("hsmc.envs:hsmc/Pendubot-v0", t_final=0.05, u_max=np.inf)
    assert np.isinf(env.action_space.high).all()
    assert all("action space" in w for w in checked(env))
    with pytest.raises(ValueError, match="finite u_max"):
        HsmcEnv("pendubot", u_max=np.inf, normalize_action=True)


def test_check_env_passes_with_the_board():
    imp = Imperfections(noise_std=1e-3, counts_per_rev=4096, velocity="difference", delay=2,
                        u_max=3.0, tau=0.01)  # fmt: skip
    env = HsmcEnv("pendubot", t_final=0.05, imperfections=imp, normalize_action=True)
    assert env.u_max == 3.0  # the board's limit
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)


def blue_box(frame):
    """Bounding box (rows, cols) of the main linkage's pixels (matplotlib's tab:blue)."""
    blue = np.all(np.abs(frame.astype(int) - [31, 119, 180]) < 30, axis=-1)
    rows, cols = np.nonzero(blue)
    return rows.max() - rows.min(), cols.max() - cols.min()


def test_rgb_array_frame_draws_the_linkage():
    env = HsmcEnv("pendubot", t_final=0.05, render_mode="rgb_array")
    env.reset(options={"x0": [0.0, 0.0, 0.0, 0.0]})
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (320, 320, 3)
    height, width = blue_box(frame)
    assert height > 100 and width < 20  # upright: both links vertical, 2 m tall
    env.reset(options={"x0": [-np.pi / 2, 0.0, 0.0, 0.0]})  # link 1 horizontal, link 2 on it
    height, width = blue_box(env.render())
    assert width > 100 and height < 20
    env.close()
    env.close()  # twice is allowed


def test_human_render_mode_and_vector_env_with_rendering():
    env = HsmcEnv("furuta", t_final=0.02, render_mode="human")
    env.reset(seed=0)
    assert env.render() is None
    env.close()
    make = lambda: gym.make("hsmc/CartPole-v0", t_final=0.01, render_mode="rgb_array",  # noqa: E731
                            normalize_action=True, max_episode_steps=10)  # fmt: skip
    vec = gym.vector.SyncVectorEnv([make, make])
    obs, _ = vec.reset(seed=[0, 1])
    assert obs.shape == (2, 4) and not np.array_equal(obs[0], obs[1])
    for _ in range(10):
        obs, rewards, terminated, truncated, _ = vec.step(np.array([[0.5], [-0.5]]))
    assert truncated.all() and not terminated.any()
    frames = vec.render()
    assert len(frames) == 2 and all(f.shape == (320, 320, 3) for f in frames)
    assert not np.array_equal(frames[0], frames[1])
    vec.close()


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


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"plant_params": {"theta1": -1}}, r"theta1=-1 \[kg m\^2\] must be > 0"),
        ({"plant_params": {"theta3": 0.05}}, "not positive definite"),
        ({"plant_params": {"mass": 1.0}}, "unknown parameter 'mass'"),
        ({"x0_range": 1e308}, "x0_range .* must not exceed state_bound"),
        ({"x0_range": "wide"}, "x0_range must be one or 4 finite numbers"),
        ({"u_max": -1.0}, r"u_max must be one number > 0 \[N m\]"),
        ({"u_max": 2 + 1j}, "u_max must be real numbers, got complex"),
        ({"input_weight": np.nan}, "input_weight must be one finite number"),
        ({"normalize_action": "yes"}, "normalize_action must be True or False"),
        ({"render_mode": "ansi"}, r"render_mode must be None or one of \['human', 'rgb_array'\]"),
    ],
)
def test_bad_options_are_refused_with_the_reason(kwargs, match):
    with pytest.raises(ValueError, match=match):
        HsmcEnv("pendubot", t_final=0.01, **kwargs)


def test_a_refused_call_changes_no_state():
    def run(env, refuse):
        env.reset(seed=5)
        out = []
        for k in range(20):
            if refuse:
                for bad in ([1 + 2j], ["1"], [np.inf], [1.0, 2.0], None):
                    with pytest.raises(ValueError, match="action"):
                        env.step(bad)
                for opts in ({"x0": [1e9, 0, 0, 0]}, {"x0": [1j, 0, 0, 0]}, {"x9": 1}):
                    with pytest.raises(ValueError):
                        env.reset(options=opts)
                with pytest.raises(ValueError, match="seed"):
                    env.reset(seed=-3)
            out.append(env.step([0.3 * np.sin(k)])[0])
        # the generator too: the next reset draws the same x0
        return np.array(out), env.reset()[1]["x"]

    imp = Imperfections(noise_std=1e-3, delay=1, seed=2)
    xs, nxt = run(HsmcEnv("furuta", t_final=0.1, imperfections=imp, u_max=5.0), refuse=False)
    ys, nyt = run(HsmcEnv("furuta", t_final=0.1, imperfections=imp, u_max=5.0), refuse=True)
    np.testing.assert_array_equal(xs, ys)
    np.testing.assert_array_equal(nxt, nyt)


def test_normalized_policy_matches_physical():
    plant = systems.get("pendubot")
    ctrl = control.get("pfl-smc", plant, switch="sat:0.05")
    phys = run_policy(HsmcEnv(plant, t_final=0.2), ctrl, X0)
    norm = run_policy(HsmcEnv(plant, t_final=0.2, normalize_action=True), ctrl, X0)
    np.testing.assert_allclose(phys[0], norm[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(phys[1], norm[1], rtol=0, atol=1e-12)


def board_run(system, board, x0, t_final):
    """The law told the board's limit, run through the board's environment and by
    ``simulate(..., board=...)``: ``(xs, us, observations, trajectory)``."""
    plant = systems.get(system)
    rec = load_board(board)
    ctrl = control.get("pfl-smc", plant, switch="sat:0.05", u_max=rec.u_max,
                       anti_windup=rec.u_max is not None)  # fmt: skip
    env = HsmcEnv(plant, board=board, t_final=t_final)
    policy = ControllerPolicy(ctrl, env)
    obs, info = env.reset(seed=rec.seed, options={"x0": x0})
    policy.reset(info["x"])
    xs, us, ys = [info["x"]], [], [obs]
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        xs.append(info["x"])
        us.append(info["u"])
        ys.append(obs)
        if terminated or truncated:
            break
    traj = sim.simulate(plant, ctrl, x0, t_final=t_final, dt=1e-3, board=board)
    return np.array(xs), np.array(us), np.array(ys), traj


def test_pendubot_board_matches_simulate_with_the_board():
    """pendubot-2048: encoder counts, the filtered difference, 1 kHz, +-3 N m in 255 PWM
    steps: the environment's states, inputs and observations are simulate's."""
    env = HsmcEnv("pendubot", board="pendubot-2048")
    assert env.control_period == 1e-3 and env.u_max == 3.0
    assert env.action_space.high.tolist() == [3.0]
    xs, us, ys, traj = board_run("pendubot", "pendubot-2048", [0.0, 0.3, 0.0, 0.0], 1.0)
    assert len(us) == 1000 and traj.status == "finished"
    np.testing.assert_allclose(xs, traj.x[:, :4], rtol=0, atol=1e-12)
    np.testing.assert_allclose(us, traj.u[:-1], rtol=0, atol=1e-12)
    # one period of delay: the observation is the estimate of the sample before
    np.testing.assert_allclose(ys[1:], traj.y[:-1], rtol=0, atol=1e-12)
    # what the board delivers: whole PWM steps of 3/255 N m; angles in whole counts
    np.testing.assert_allclose(us / (3.0 / 255), np.round(us / (3.0 / 255)), atol=1e-9)
    count = 2 * np.pi / 2048
    np.testing.assert_allclose(ys[:, 0] / count, np.round(ys[:, 0] / count), atol=1e-9)
    # rates from the filter, not from the plant
    assert np.max(np.abs(ys[:, 1] - xs[:, 1])) > 1e-3


@pytest.mark.parametrize("predictor", [False, True])
def test_imu_board_with_delay_and_predictor_matches_simulate(predictor):
    """stand-imu: the IMU's noise and gyro bias, 2 samples of delay, and (edited board) the
    predictor carrying the estimate over the delay: simulate's numbers; the observation is
    the estimate of two samples before (or its prediction)."""
    rec = dataclasses.replace(load_board("stand-imu"), predictor=predictor)
    x0 = control.paper_x0("quadrotor-stand")
    xs, us, ys, traj = board_run("quadrotor-stand", rec, x0, 0.5)
    assert len(us) == 500
    np.testing.assert_allclose(xs, traj.x[:, :4], rtol=0, atol=1e-12)
    np.testing.assert_allclose(us, traj.u[:-1], rtol=0, atol=1e-12)
    if not predictor:
        np.testing.assert_allclose(ys[2:], traj.y[:-2], rtol=0, atol=1e-12)
        # noise and the bias: the measured rate is off the true one by 3.5e-3 on average
        assert abs(np.mean(ys[2:, 1] - xs[:-2, 1]) - 3.5e-3) < 1e-3
    else:
        assert np.max(np.abs(ys[2:] - traj.y[:-2])) > 1e-6


@pytest.mark.parametrize(
    ("design", "t_final", "held"),
    [
        ({"switch": "sat:0.05"}, 3.0, False),  # the paper's design: 0.05 rad off at 3 s
        # Theorem 1 tuned for the board (tests/sim/test_board.py): held from about 3 s
        ({"switch": "sat:0.02", "k": 6.0, "eta": 0.2, "k1": 45.0, "k2": 20.0}, 5.0, True),
    ],
)
def test_board_env_reports_simulates_band(design, t_final, held):
    """``info["band"]`` of the pendubot-2048 environment: the band ``simulate(board=...)``
    reports (3 counts of 2048 per revolution, 9.2e-3 rad), the angles' distance to the
    upright at each step, and whether they are inside; over the run's last 2 s these give
    simulate's amplitude and its held/converged verdict."""
    plant = systems.get("pendubot")
    rec = load_board("pendubot-2048")
    ctrl = control.get("pfl-smc", plant, u_max=3.0, anti_windup=True, **design)
    x0 = [0.0, 0.3, 0.0, 0.0]
    env = HsmcEnv(plant, board="pendubot-2048", t_final=t_final)
    policy = ControllerPolicy(ctrl, env)
    obs, info = env.reset(seed=rec.seed, options={"x0": x0})
    policy.reset(info["x"])
    infos = [info]
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        infos.append(info)
        if terminated or truncated:
            break
    traj = sim.simulate(plant, ctrl, x0, t_final=t_final, dt=1e-3, board="pendubot-2048")
    want = traj.info["band"]
    band = 3 * 2 * np.pi / 2048  # closed form: 3 counts of the 2048-count encoder
    for i in infos:
        b = i["band"]
        assert (b["x1"], b["x3"], b["rule"]) == (want["x1"], want["x3"], want["rule"])
        assert b["x1"] == pytest.approx(band, rel=1e-15)
        # abs(x1), abs(x3) modulo 2 pi, by hand
        off = np.abs((i["x"][[0, 2]] + np.pi) % (2 * np.pi) - np.pi)
        np.testing.assert_allclose(b["amplitude"], off, rtol=0, atol=1e-15)
        assert b["inside"] == bool(off[0] <= band and off[1] <= band)
    assert not infos[0]["band"]["inside"] or max(abs(x0[0]), abs(x0[2])) <= band
    tail = [i["band"] for i in infos if i["t"] >= t_final - 2.0 - 1e-12]
    amp = np.max([b["amplitude"] for b in tail], axis=0)
    np.testing.assert_allclose(amp, want["amplitude"], rtol=0, atol=1e-12)
    assert all(b["inside"] for b in tail) == want["held"] == (traj.status == "converged") == held
    assert any(not i["band"]["inside"] for i in infos)  # the kick leaves it, then returns
    # without a board there is no band to report
    _, info = HsmcEnv(plant).reset(seed=0, options={"x0": x0})
    assert "band" not in info


def test_board_environment_ids_and_checker():
    assert board_env_id("pendubot", "pendubot-2048") == "hsmc/Pendubot-2048-v0"
    assert board_env_id("quadrotor-stand", "stand-imu") == "hsmc/QuadrotorStand-StandImu-v0"
    env = gym.make("hsmc/Pendubot-2048-v0", t_final=0.05, normalize_action=True)
    assert env.spec.max_episode_steps == 10_000 and env.unwrapped.board.name == "pendubot-2048"
    assert checked(env) == []
    env = gym.make("hsmc/QuadrotorStand-StandImu-v0", t_final=0.05)
    assert env.unwrapped.control_period == 1e-3
    assert checked(env) == []


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"board": "no-such-board"}, "neither a preset"),
        ({"board": "pendubot-2048", "control_period": 2e-3}, "neither imperfections nor"),
        ({"board": "pendubot-2048", "imperfections": Imperfections()}, "neither imperfections"),
        ({"board": "pendubot-2048", "u_max": 5.0}, "differs from the board's 3.0"),
    ],
)
def test_bad_board_options_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        HsmcEnv("pendubot", **kwargs)


@pytest.mark.parametrize("kind", ["difference", "levant", "kalman", "luenberger"])
def test_every_estimator_on_the_board_matches_simulate(kind):
    """pendubot-2048 with each other estimator (the observers driven by the input sent, PWM
    steps included): the environment's states and observations are simulate's."""
    from hsmc.sim.estimators import Estimator

    rec = dataclasses.replace(load_board("pendubot-2048"), estimator=Estimator(kind=kind))
    xs, us, ys, traj = board_run("pendubot", rec, [0.0, 0.3, 0.0, 0.0], 0.3)
    np.testing.assert_allclose(xs, traj.x[:, :4], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ys[1:], traj.y[:-1], rtol=0, atol=1e-12)  # one period late

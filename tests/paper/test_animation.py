"""The link drawing and the GIF of ``hsmc animate``."""

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from hsmc import control, sim, systems
from hsmc.cli import app
from hsmc.paper.animation import animate, link_points, shapes


def test_pendubot_links():
    up = link_points("pendubot", [0, 0, 0, 0])[0]
    np.testing.assert_allclose(up, [[0, 0], [0, 1], [0, 2]], atol=1e-12)
    # link 1 horizontal (q1 = 0), link 2 bent up by 90 deg relative to it
    bent = link_points("pendubot", [-np.pi / 2, 0, np.pi / 2, 0])[0]
    np.testing.assert_allclose(bent, [[0, 0], [1, 0], [1, 1]], atol=1e-12)


def test_furuta_links():
    pts = link_points("furuta", np.array([[0, 0, 0, 0], [np.pi / 2, 0, 0, 0]]))
    np.testing.assert_allclose(pts[0, 2] - pts[0, 1], [0, 1], atol=1e-12)  # upright
    arm = np.linalg.norm(pts[:, 1], axis=1)
    np.testing.assert_allclose(arm, arm[0])  # the arm does not move with the pendulum
    assert pts[1, 2, 1] - pts[1, 1, 1] == pytest.approx(0.3)  # fallen, seen obliquely


def test_gif_has_one_frame_per_step(tmp_path):
    plant = systems.get("pendubot")
    traj = sim.simulate(
        plant, control.get("pfl-smc", plant), [0.1, 0, -0.1, 0], t_final=0.4, dt=1e-3
    )
    path = animate(traj, tmp_path / "a.gif", fps=10)
    assert path.read_bytes()[:6] == b"GIF89a"
    with Image.open(path) as im:
        assert im.n_frames == 5  # t = 0, 0.1, ..., 0.4


def test_bad_input(tmp_path):
    plant = systems.get("pendubot")
    traj = sim.simulate(
        plant, control.get("pfl-smc", plant), [0.1, 0, -0.1, 0], t_final=0.1, dt=1e-3
    )
    with pytest.raises(ValueError, match="must end in .gif"):
        animate(traj, tmp_path / "a.mp4")
    with pytest.raises(ValueError, match="cannot draw system 'toy'"):
        shapes("toy", [0, 0, 0, 0])
    res = CliRunner().invoke(app, ["animate", "toy", "--out", str(tmp_path / "q.gif")])
    assert res.exit_code == 2 and "accepted: pendubot, furuta" in res.output


def test_cart_pole_and_crane_geometry():
    """The pole of twice l stands up from the cart at x1; the crane's load hangs l below."""
    x = np.array([[0.3, 0, 0.0, 0], [0.3, 0, np.pi / 2, 0]])
    pole = shapes("cart-pole", x, {"l": 0.5})[0]
    np.testing.assert_allclose(pole[0], [[0.3, 0], [0.3, 1.0]], atol=1e-12)
    np.testing.assert_allclose(pole[1, 1], [1.3, 0], atol=1e-12)  # leaning to +x
    load = shapes("crane", x, {"l": 0.5})[0]
    np.testing.assert_allclose(load[0, 1], [0.3, -0.5], atol=1e-12)


def test_acrobot_and_wheel_geometry():
    """Acrobot: shoulder x3 from the upright, elbow x1 relative; wheel spoke at x3 + x1."""
    links = shapes("acrobot", [[np.pi / 2, 0, 0, 0]], {"l1": 1.0, "l2": 2.0})[0][0]
    np.testing.assert_allclose(links, [[0, 0], [0, 1], [-2, 1]], atol=1e-12)
    arm, rim, spoke = shapes("inertia-wheel", [[np.pi, 0, 0, 0]], {"l1": 0.2, "I2": 0.5, "m2": 1})
    np.testing.assert_allclose(spoke[0], [[0, 0.2], [0, -0.8]], atol=1e-12)  # r = 1
    np.testing.assert_allclose(np.linalg.norm(rim[0] - [0, 0.2], axis=1), 1.0)


@pytest.mark.slow  # end to end for six systems (furuta's below stays in the quick pass)
@pytest.mark.parametrize("name", ["acrobot", "cart-pole", "inertia-wheel", "tora", "crane",
                                  "quadrotor-stand"])  # fmt: skip
def test_cli_animates_every_system(tmp_path, name):
    out = tmp_path / f"{name}.gif"
    res = CliRunner().invoke(
        app,
        ["animate", name, "--out", str(out), "--t-final", "0.2", "--dt", "0.001", "--fps", "10",
         "--controller", "pfl-smc", "--switch", "sat:0.05"],
    )  # fmt: skip
    assert res.exit_code in (0, 1), res.output
    with Image.open(out) as im:
        assert im.n_frames == 3


def test_cli_animate_furuta(tmp_path):
    out = tmp_path / "f.gif"
    res = CliRunner().invoke(
        app,
        ["animate", "furuta", "--out", str(out), "--t-final", "0.5", "--dt", "0.001", "--fps", "8"],
    )
    assert res.exit_code == 0, res.output
    with Image.open(out) as im:
        assert im.n_frames == 5

"""The link drawing and the GIF of ``hsmc animate``."""

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from hsmc import control, sim, systems
from hsmc.cli import app
from hsmc.paper.animation import animate, link_points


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
    with pytest.raises(ValueError, match="cannot draw system 'quadrotor-stand'"):
        link_points("quadrotor-stand", [0, 0, 0, 0])
    res = CliRunner().invoke(app, ["animate", "quadrotor-stand", "--out", str(tmp_path / "q.gif")])
    assert res.exit_code == 2 and "accepted: pendubot, furuta" in res.output


def test_cli_animate_furuta(tmp_path):
    out = tmp_path / "f.gif"
    res = CliRunner().invoke(
        app,
        ["animate", "furuta", "--out", str(out), "--t-final", "0.5", "--dt", "0.001", "--fps", "8"],
    )
    assert res.exit_code == 0, res.output
    with Image.open(out) as im:
        assert im.n_frames == 5

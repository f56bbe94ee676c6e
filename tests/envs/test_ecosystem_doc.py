"""The examples of docs/ecosystem.md run and print what the page says."""

import re
from pathlib import Path

import numpy as np

DOC = Path(__file__).parents[2] / "docs" / "ecosystem.md"


def blocks():
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)


def run(block):
    namespace: dict = {}
    exec(compile(block, str(DOC), "exec"), namespace)  # noqa: S102 (the repository's own page)
    return namespace


def test_runtime_example_stabilizes():
    ns = run(blocks()[0])
    assert abs(ns["x"]).max() < 1e-2


def test_gymnasium_example_matches_simulate():
    ns = run(blocks()[1])
    assert ns["gap"] < 1e-12
    assert ns["terminated"] is False and ns["truncated"] is True


def test_board_example_matches_simulate_with_the_board():
    ns = run(blocks()[2])
    assert ns["gap"] < 1e-12 and ns["traj"].status == "converged"
    counts = np.array(ns["seen"])[:, 0] / (2 * np.pi / 2048)
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)


def test_python_control_example_matches_simulate():
    ns = run(blocks()[3])
    assert np.max(np.abs(ns["resp"].states.T - ns["traj"].x)) < 1e-6
    assert np.all(ns["K"].shape == (1, 4))

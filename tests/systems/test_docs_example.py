"""The example of docs/systems.md runs and does what it says."""

import re
from pathlib import Path

import numpy as np

DOC = Path(__file__).parents[2] / "docs" / "systems.md"


def test_docs_example_defines_designs_and_stabilizes_a_new_system(capsys):
    block = re.search(r"```python\n(.*?)```", DOC.read_text(), re.S).group(1)
    namespace: dict = {}
    exec(compile(block, str(DOC), "exec"), namespace)
    traj, placed = namespace["traj"], namespace["design_"]
    assert traj.status == "converged"
    np.testing.assert_allclose(np.sort(placed.eigenvalues.real), [-9, -8, -7], atol=1e-9)
    # the affine form of a wheel pendulum: g1 = -1/J1, g2 = (J1 + J2)/(J1 J2)
    p = namespace["wheel_pendulum"].params
    assert namespace["g1"] == -1 / p["J1"]
    assert abs(namespace["g2"] - (p["J1"] + p["J2"]) / (p["J1"] * p["J2"])) < 1e-9

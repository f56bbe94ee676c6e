import matplotlib
import pytest

from hsmc.sim import kernel_cache

matplotlib.use("Agg")


@pytest.fixture(autouse=True)
def _as_a_library_process(monkeypatch):
    """Every test starts as a library process does: no ahead-of-time loop built where it is
    missing (a command run in the test's process sets ``BUILD_AOT`` for that test alone)."""
    monkeypatch.setattr(kernel_cache, "BUILD_AOT", False)

"""``hsmc reproduce`` gives the same verdicts from an empty kernel cache and a warm one (two
processes; a short selection, so slow only by the compilation)."""

import os
import subprocess
import sys

import pytest


@pytest.mark.slow
def test_same_verdicts_from_an_empty_cache_and_a_warm_one(tmp_path):
    env = dict(os.environ, HSMC_CACHE_DIR=str(tmp_path / "cache"))
    saved = []
    for name in ("empty", "warm"):
        out = tmp_path / name
        res = subprocess.run(
            [
                sys.executable,
                "-c",
                "from hsmc.cli import main; main()",
                "reproduce",
                "--out",
                str(out),
                "--only",
                "fig3-4",
                "--t-final",
                "2",
                "--no-progress",
            ],
            env=env,
            capture_output=True,
            text=True,
            timeout=900,
        )
        assert res.returncode == 0, res.stderr
        saved.append((out / "claims.json").read_bytes())
        assert "margin" in res.stdout
    assert any((tmp_path / "cache").iterdir())  # the first run filled the cache
    assert saved[0] == saved[1]

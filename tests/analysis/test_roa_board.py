"""The ROA under a board (``roa_sample(..., board=...)``): every case equals the single run
``simulate(..., board=...)`` of hsmc.sim, status, end and settling time case for case."""

import math

import numpy as np
import pytest

from hsmc import control, systems
from hsmc.analysis.roa import board_batch_kw, roa_grid, roa_sample
from hsmc.sim import simulate
from hsmc.sim.board import BoardRecord, load

PENDUBOT = systems.get("pendubot")
BOARD = load("pendubot-2048")
# the law told the board's limit with its anti-windup, as roa --board builds it
CTRL = control.get("pfl-smc", PENDUBOT, switch="sat:0.05", u_max=BOARD.u_max, anti_windup=True)
BOX = {"x1": (-0.1, 0.1), "x2": (-0.3, 0.3), "x3": (-0.1, 0.1)}
KW = dict(t_final=5.0, dt=1e-3)


@pytest.fixture(scope="module")
def sample():
    return roa_sample(PENDUBOT, CTRL, BOX, 8, seed=3, board=BOARD, **KW)


def test_sample_under_the_board_equals_simulate_case_for_case(sample):
    band = BOARD.band[0]
    assert band == pytest.approx(3 * 2 * math.pi / 2048)  # 3 counts of 2048
    for i, x0 in enumerate(sample["x0"]):
        # the batch's settling band is the board's: the single run is asked for the same
        traj = simulate(PENDUBOT, CTRL, x0, board=BOARD, settle_tol=band, **KW)
        assert (
            traj.status
            == ("finished", "converged", "diverged", "singular")[int(sample["status"][i])]
        ), (i, traj.reason)
        assert sample["t_end"][i] == pytest.approx(traj.t_event, abs=1e-12)
        st = traj.settling_time
        assert (st is None and np.isnan(sample["settling_time"][i])) or sample["settling_time"][
            i
        ] == pytest.approx(st, abs=1e-12)
    # a sample that tells the outcomes apart: held within the band, and not
    statuses = set(sample["status"].tolist())
    assert 1 in statuses and len(statuses) > 1, sample["counts"]


def test_sample_records_the_board(sample):
    info = sample["info"]
    assert info["board"] == "pendubot-2048" and info["band_x1"] == BOARD.band[0]
    assert info["law_u_max"] == 3.0 and info["law_anti_windup"] == 1
    assert sample["info"]["control_period"] == pytest.approx(1e-3)


def test_what_the_board_sets_is_refused():
    with pytest.raises(ValueError, match="give none of \\['control_period'\\]"):
        board_batch_kw("pendubot-2048", {"control_period": 2e-3})
    with pytest.raises(ValueError, match="shorter than the board's band window"):
        board_batch_kw("pendubot-2048", {"t_final": 1.5})
    uneven = BoardRecord(sensor="encoder", counts_per_rev=(2048, 1024))
    with pytest.raises(ValueError, match="different resolution bands"):
        roa_grid(PENDUBOT, CTRL, {"x1": (-0.1, 0.1, 2), "x3": (-0.1, 0.1, 2)}, board=uneven)


def test_map_under_the_board_equals_simulate_cell_for_cell():
    grid = {"x1": (-0.06, 0.06, 2), "x2": (-0.3, 0.3, 2)}
    ds = roa_grid(PENDUBOT, CTRL, grid, {"x3": 0.02, "x4": 0.0}, board=BOARD, **KW)
    names = ("finished", "converged", "diverged", "singular")
    for a in ds["x1"].values:
        for b in ds["x2"].values:
            traj = simulate(PENDUBOT, CTRL, [a, b, 0.02, 0.0], board=BOARD, **KW)
            cell = ds.sel(x1=a, x2=b)
            assert names[int(cell["status"])] == traj.status, (a, b, traj.reason)
            assert float(cell["t_end"]) == pytest.approx(traj.t_event, abs=1e-12)
    assert ds.attrs["board"] == "pendubot-2048" and ds.attrs["law_anti_windup"] == 1

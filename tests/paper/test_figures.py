"""The figures show what they claim: the time axis spans the data, legends sit inside the
figure at a readable size, overlapping runs stay visible, a dominating spike gets a rescaled
panel, and titles name the switching function a controller really uses."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from hsmc import control, systems  # noqa: E402
from hsmc.analysis.roa import plot_roa, roa_grid  # noqa: E402
from hsmc.paper import experiments, figures  # noqa: E402
from hsmc.paper.runner import run_experiment  # noqa: E402


@pytest.fixture(scope="module")
def baselines():
    return run_experiment(experiments.get("baselines").shortened(2.0))


@pytest.fixture(scope="module")
def fig34():
    return run_experiment(experiments.get("fig3-4").shortened(2.0))


def legend_inside(fig):
    fig.canvas.draw()
    (legend,) = fig.legends
    box, page = legend.get_window_extent(), fig.bbox
    assert page.x0 <= box.x0 and box.x1 <= page.x1 and page.y0 <= box.y0 and box.y1 <= page.y1
    assert all(t.get_fontsize() >= 8 for t in legend.get_texts())
    # just below the lowest axes, not far under them
    lowest = min(ax.get_tightbbox().y0 for ax in fig.axes)
    assert 0 <= lowest - box.y1 < 0.08 * page.height
    return [t.get_text() for t in legend.get_texts()]


def test_control_figure_spans_the_data_and_rescales_after_the_spike(baselines):
    fig = figures.control_figure(baselines, "baselines")
    t_end = max(r.traj.t[-1] for r in baselines.results)
    assert len(fig.axes) == 2  # the spike of Theorem 2 dwarfs the rest: a second panel
    top, zoom = fig.axes
    for ax in (top, zoom):
        assert ax.get_xlim() == pytest.approx((0.0, t_end))
    t_zoom = figures._after_spike(baselines)
    tail = max(np.abs(r.traj.u[r.traj.t >= t_zoom]).max() for r in baselines.results)
    peak = max(np.abs(r.traj.u).max() for r in baselines.results)
    lo, hi = zoom.get_ylim()
    assert hi - lo < 0.5 * (top.get_ylim()[1] - top.get_ylim()[0])
    assert -lo >= tail or hi >= tail  # the tail is inside its panel
    assert peak > figures.ZOOM_RATIO * tail
    labels = legend_inside(fig)
    switching = [t for t in labels if t.startswith("ref. [28]")]
    assert switching and "switch at 0 s" not in switching[0]
    assert "in its final phase from t = 0 (no switch)" in switching[0]


def test_states_figure_keeps_overlapping_runs_visible(fig34):
    fig = figures.states_figure(fig34, "fig3")
    t_end = max(r.traj.t[-1] for r in fig34.results)
    for ax in fig.axes:
        assert ax.get_xlim() == pytest.approx((0.0, t_end))
        styles = {(line.get_linestyle(), line.get_linewidth()) for line in ax.get_lines()}
        assert len(styles) == len(fig34.results)  # each run its own style
    legend_inside(fig)


def test_roa_titles_name_the_switch_used():
    plant = systems.get("pendubot")
    grid, fixed = {"x1": (-0.1, 0.1, 3), "x3": (-0.1, 0.1, 3)}, {"x2": 0.0, "x4": 0.0}
    lqr = control.get("lqr", plant)
    fig = plot_roa(roa_grid(plant, lqr, grid, fixed, t_final=0.2), plant, lqr)
    assert "(no switching function)" in fig.axes[0].get_title()
    assert "sgn" not in fig.axes[0].get_title()
    smc = control.get("pfl-smc", plant, switch="sat:0.05")
    fig = plot_roa(roa_grid(plant, smc, grid, fixed, t_final=0.2), plant, smc)
    assert "(sat:0.05)" in fig.axes[0].get_title()

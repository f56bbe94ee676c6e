"""The tuning page: Panel widgets for every field of :class:`~hsmc.app.fields.Fields`,
Bokeh plots of what :mod:`hsmc.app.results` computes, recomputed on every change.

One :class:`TuningPage` per browser session. A bad field shows the library's message next
to it and leaves the last good plots in place, marked stale; no callback lets an exception
reach the server (an unexpected one is shown at the top of the page, and cleared by the next
good run). The first view builds only what it shows: the ROA map's figure is made with the
first map.
"""

from __future__ import annotations

import html
import io
import threading
import time
import traceback
from dataclasses import replace
from functools import partial

import numpy as np
import panel as pn
from bokeh.core.properties import value as bokeh_value
from bokeh.models import ColumnDataSource, LinearColorMapper, Range1d
from bokeh.plotting import figure

from .. import control, systems
from ..analysis.roa import STATUS_COLORS
from ..sim import disturbance as disturbances
from ..sim.board import presets as board_presets
from ..sim.kernel import STATUS_NAMES
from . import export, fields, results, summaries

STATE_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728")
ERROR_STYLE = {"color": "#b00020", "font-size": "12px", "margin": "0 10px 6px 10px"}
TOOLS = "pan,wheel_zoom,box_zoom,reset,save"
STALE_STYLE = "color:#8d6e00"
#: The singular policies of ``--singular-policy``: ``stop`` and ``bound:DELTA``.
SINGULAR_KINDS = ("stop", "bound")
#: The board choice of "no board": the imperfection fields below run instead.
NO_BOARD = "none"
#: A computation that took longer than this [s] gets a "running" note with its estimate.
NOTE_AFTER_S = 1.0

#: The batch engine runs numba's threads: one map at a time across sessions.
_BATCH_LOCK = threading.Lock()


def _guarded(method):
    """A callback that never lets an exception reach the server: it is shown on the page."""

    def wrapped(self, *args):
        try:
            return method(self, *args)
        except Exception:
            self.crash.object = "<pre>" + html.escape(traceback.format_exc()) + "</pre>"

    return wrapped


def gain_unit(name: str, system) -> str | None:
    """The unit of a gain of the paper's laws on ``system`` (docs/method.md: ``e'' + k2 e' +
    k1 e = 0``; ``S = alpha s1 + s2``, ``s1 = c1 x3 + x4``, ``s2 = c2 x5 + x6``; ``S' = -k S -
    eta sgn(S)``; Theorem 2's ``s = c_outer e + e'``), None for one it does not name (LQR's
    weights...)."""
    u1, u3 = system.state_units[0], system.state_units[2]
    rates = {"c1", "c2", "k", "k2", "c_outer", "k_outer"}
    if name in rates:
        return "1/s"
    if name == "k1":
        return "1/s^2"
    if name == "alpha":
        return "-" if u1 == u3 else f"{u1}/{u3}"
    if name in ("eta", "eta_outer", "D1"):
        return f"{u1}/s^2"
    if name == "D2":
        return f"{u3}/s^2"
    return None


def _css(key: str) -> str:
    return key.replace(":", "-").replace("_", "-")


class TuningPage:
    """The widgets, plots and callbacks of one session; :attr:`layout` is what is served."""

    def __init__(self, start: fields.Fields | None = None):
        self.doc = pn.state.curdoc
        self.f = start or fields.defaults()
        self.setup = None
        self.result = None
        self.roa = None
        self.runs = 0
        self._quiet = False
        self._pending = False
        self.errors: dict[str, pn.pane.HTML] = {}
        self._make_widgets()
        self._make_plots()
        self._deferred = []
        self.layout = self._make_layout()
        self._gains_for(self.f.controller, self.f)
        self.refresh()
        if self.doc is None or self.doc.session_context is None:
            self._fill()
        else:  # the first view without what it does not need: the rest once it is shown
            pn.state.onload(partial(_guarded(TuningPage._fill), self))

    # ------------------------------------------------------------------ widgets
    def _error(self, key: str) -> pn.pane.HTML:
        pane = pn.pane.HTML("", styles=ERROR_STYLE, css_classes=["error", f"error-{_css(key)}"])
        self.errors[key] = pane
        return pane

    def _text(self, key: str, label: str, value: str, width: int = 150, **kw):
        """A text field of key ``key`` (its CSS class ``field-KEY``), refreshed on change."""
        w = pn.widgets.TextInput(
            label=label, value=str(value), width=width, css_classes=[f"field-{_css(key)}"], **kw
        )
        w.param.watch(self._changed, "value")
        return w

    def _make_widgets(self):
        f = self.f
        self.system = pn.widgets.Select(
            label="system", options=systems.names(), value=f.system, css_classes=["field-system"]
        )
        self.controller = pn.widgets.Select(
            label="controller",
            options=control.names(),
            value=f.controller,
            css_classes=["field-controller"],
        )
        self.system.param.watch(self._system_changed, "value")
        self.controller.param.watch(self._system_changed, "value")
        self.inner = pn.widgets.RadioButtonGroup(
            label="inner loop", options=list(fields.INNER_MODES), value=f.inner,
            css_classes=["field-inner"],
        )  # fmt: skip
        self.inner.param.watch(self._changed, "value")
        self.poles = [
            # no fixed bounds: a typed value reaches the library's check (a positive pole
            # gets (10)'s message beside the field instead of being dropped by the browser)
            pn.widgets.EditableFloatSlider(
                label=f"pole {i + 1} of A_nominal [1/s], (10): < 0",
                start=-30.0,
                end=-0.5,
                step=0.1,
                value=float(p),
                fixed_start=None,
                fixed_end=None,
                css_classes=[f"field-pole-{i + 1}"],
                sizing_mode="stretch_width",
            )
            for i, p in enumerate(f.poles)
        ]
        for w in self.poles:
            w.param.watch(self._changed, "value")
        self.symbols_note = pn.pane.HTML(
            "<small>"
            + "<br>".join(html.escape(summaries.SYMBOLS[k]) for k in ("(10)", "(26)", "(45)"))
            + "</small>", css_classes=["symbols"], sizing_mode="stretch_width",
        )  # fmt: skip
        self.gains_box = pn.Column(sizing_mode="stretch_width")
        self.gain_inputs: dict[str, pn.widgets.TextInput] = {}
        self.switch = pn.widgets.Select(
            label="switching function", options=list(fields.SWITCH_KINDS), value=f.switch,
            width=150, css_classes=["field-switch"],
        )  # fmt: skip
        self.switch.param.watch(self._changed, "value")
        self.eps = self._text(
            "eps", "boundary layer eps [of s]", f.eps,
            description="width of sat:EPS / tanh:EPS, in the sliding variable's units",
        )  # fmt: skip
        self.mu2 = self._text(
            "mu2", "mu2 [1/s^2] for (45)", f.mu2, description=summaries.SYMBOLS["mu2"]
        )
        self.disturbance = pn.widgets.Select(
            label="disturbance", options=list(disturbances.NAMED), value=f.disturbance,
            width=150, css_classes=["field-disturbance"],
        )  # fmt: skip
        self.disturbance.param.watch(self._disturbance_changed, "value")
        self.disturbance_params = self._text(
            "disturbance_params", "parameters k=v,k=v [rad/s^2, s]", f.disturbance_params,
            width=200, description="d1, d2 are accelerations added to x2', x4' (the paper's "
            "(4)) [rad/s^2]; times and widths in s, frequencies in rad/s",
        )  # fmt: skip
        self.x0 = [self._text(f"x0:{i}", f"x{i + 1}(0)", v, width=75) for i, v in enumerate(f.x0)]
        self.t_final = self._text("t_final", "horizon [s]", f.t_final, width=95)
        self.dt = self._text("dt", "RK4 step dt [s]", f.dt, width=95)
        self.control_period = self._text(
            "control_period", "control period [s]", f.control_period, width=95, placeholder="dt"
        )
        self.u_max = self._text("u_max", "torque limit u_max [N m]", f.u_max, placeholder="none")
        self.noise = self._text(
            "noise", "noise std [rad, rad/s] (1 or 4, x1..x4)", f.noise, width=240
        )
        self.counts_per_rev = self._text(
            "counts_per_rev", "encoder [counts/rev]", f.counts_per_rev, placeholder="exact"
        )
        self.velocity = pn.widgets.Select(
            label="velocity", options=list(fields.VELOCITY), value=f.velocity, width=150,
            css_classes=["field-velocity"],
        )  # fmt: skip
        self.velocity.param.watch(self._changed, "value")
        self.delay = self._text("delay", "delay [samples]", f.delay)
        self.tau = self._text("tau", "actuator lag tau [s]", f.tau)
        self.seed = self._text("seed", "noise seed [integer]", f.seed)
        self.torque_noise = self._text("torque_noise", "torque noise std [N m]", f.torque_noise)
        # a shipped board (hsmc simulate --board NAME): its pipeline, rate and limit
        self.board = pn.widgets.Select(
            label="board", options=[NO_BOARD, *board_presets()], value=f.board or NO_BOARD,
            width=150, css_classes=["field-board"],
        )  # fmt: skip
        self.board.param.watch(self._changed, "value")
        # on by default, as the CLI's --u-max: a limit given is a limit the law is told
        self.anti_windup = pn.widgets.Checkbox(
            label="anti-windup (the law is told the limit)", value=f.anti_windup,
            css_classes=["field-anti-windup"],
        )  # fmt: skip
        self.anti_windup.param.watch(self._changed, "value")
        # a choice list (the CLI's --singular-policy stop | bound:DELTA) and DELTA
        kind, _, delta = str(f.singular_policy).partition(":")
        self.singular_kind = pn.widgets.Select(
            label="singular policy", options=list(SINGULAR_KINDS),
            value=kind if kind in SINGULAR_KINDS else "stop", width=240,
            css_classes=["field-singular-policy"], description=(
                "stop: the paper's law, the run stops on the singular set; bound: zeta's "
                "divisor alpha g2/g1 + 1 kept at least DELTA away from 0"),
        )  # fmt: skip
        self.singular_kind.param.watch(self._changed, "value")
        self.singular_delta = self._text(
            "singular_delta", "DELTA [-] of bound", delta or "0.05", width=110,
            description="bound:DELTA keeps |alpha g2/g1 + 1| >= DELTA (dimensionless)",
        )  # fmt: skip
        self.roa_window = self._text("roa_window", "map half-width [rad]", "1.0", width=120)
        self.roa_n = self._text("roa_n", "points per side [count]", "41", width=120)
        self.roa_button = pn.widgets.Button(
            label="Compute the ROA map", color="primary", css_classes=["roa-button"]
        )
        self.roa_button.on_click(self._roa_clicked)
        self.progress = pn.indicators.Progress(
            value=0, max=100, visible=False, sizing_mode="stretch_width",
            css_classes=["roa-progress"],
        )  # fmt: skip
        self.roa_note = pn.pane.HTML("", css_classes=["roa-note"], sizing_mode="stretch_width")
        self.bench_quick = pn.widgets.Checkbox(
            label="quick protocol (fewer states and values)", value=True,
            css_classes=["field-bench-quick"],
        )  # fmt: skip
        self.bench_with = pn.widgets.MultiChoice(
            label="beside the design, with their defaults", options=[], value=[],
            css_classes=["field-bench-with"], width=300,
        )  # fmt: skip
        self.bench_seed = self._text("bench_seed", "benchmark seed [integer]", "0", width=120)
        self.bench_button = pn.widgets.Button(
            label="Run the benchmark", color="primary", css_classes=["bench-button"]
        )
        self.bench_button.on_click(self._bench_clicked)
        self.bench_progress = pn.indicators.Progress(
            value=0, max=100, visible=False, sizing_mode="stretch_width",
            css_classes=["bench-progress"],
        )  # fmt: skip
        self.bench_note = pn.pane.HTML("", css_classes=["bench-note"], sizing_mode="stretch_width")
        self.bench = None
        self.download_gains = pn.widgets.FileDownload(
            callback=self._gains_file, filename="gains.json", label="Export gains (JSON)",
            color="success", css_classes=["export-gains"], embed=False,
        )  # fmt: skip
        self.download_figures = pn.widgets.FileDownload(
            callback=self._figures_file, filename="hsmc-figures.png",
            label="Export figures (PNG)", css_classes=["export-figures"], embed=False,
        )  # fmt: skip
        self.download_roa = pn.widgets.FileDownload(
            callback=self._roa_file, filename="hsmc-roa.png", label="Export ROA map (PNG)",
            css_classes=["export-roa"], embed=False, disabled=True,
        )  # fmt: skip
        self.status = pn.pane.HTML("", css_classes=["status"], sizing_mode="stretch_width")
        self.checks = pn.pane.HTML("", css_classes=["checks"], sizing_mode="stretch_width")
        self.crash = pn.pane.HTML("", styles=ERROR_STYLE, css_classes=["crash"])

    def _with_error(self, widget, key):
        return pn.Column(widget, self._error(key), margin=0)

    def _later(self, *body, title: str):
        """A card whose body reaches the browser after the first view (:meth:`_fill`): the
        widgets exist (the page reads them), only their browser models wait."""
        card = pn.Card(title=title, sizing_mode="stretch_width", css_classes=["later"])
        self._deferred.append((card, list(body)))
        return card

    def _fill(self):
        """The cards of :meth:`_later`, filled once the first view is shown."""
        for card, body in self._deferred:
            card.objects = body
        self._deferred = []

    def _make_layout(self):
        side = pn.Column(
            pn.Card(
                self.system, self._error("system"), self.controller, self._error("controller"),
                title="System and controller", sizing_mode="stretch_width",
            ),
            pn.Card(
                self.inner, *self.poles, self._error("poles"), self.symbols_note, self.gains_box,
                self._with_error(self.mu2, "mu2"),
                title="Gains (inner loop: poles, or alpha, c1, c2)", sizing_mode="stretch_width",
            ),
            pn.Card(
                pn.Row(self.switch, self._with_error(self.eps, "eps")),
                pn.Row(self.disturbance, self._with_error(self.disturbance_params,
                                                          "disturbance_params")),
                title="Switching and disturbance", sizing_mode="stretch_width",
            ),
            pn.Card(
                pn.Row(*[self._with_error(w, f"x0:{i}") for i, w in enumerate(self.x0)]),
                pn.Row(self._with_error(self.t_final, "t_final"), self._with_error(self.dt, "dt"),
                       self._with_error(self.control_period, "control_period")),
                title="Initial state (x1..x4) and horizon", sizing_mode="stretch_width",
            ),
            self._later(
                self._with_error(self.board, "board"),
                pn.Row(self._with_error(self.u_max, "u_max"), self._with_error(self.tau, "tau")),
                self.anti_windup,
                pn.Row(self.singular_kind, self.singular_delta),
                self._error("singular_delta"),
                self._error("singular_policy"),
                self._with_error(self.noise, "noise"),
                pn.Row(self._with_error(self.counts_per_rev, "counts_per_rev"), self.velocity),
                pn.Row(self._with_error(self.delay, "delay"), self._with_error(self.seed, "seed")),
                self._with_error(self.torque_noise, "torque_noise"),
                self._error("velocity"),
                title="Torque limit and the board's imperfections",
            ),
            self._later(
                self.download_gains, self.download_figures, self.download_roa, title="Export",
            ),
            width=400,
        )  # fmt: skip
        roa = pn.Column(
            pn.Row(
                self._with_error(self.roa_window, "roa_window"),
                self._with_error(self.roa_n, "roa_n"),
                self.roa_button,
            ),
            self.progress,
            self.roa_note,
            self.roa_plot,
            sizing_mode="stretch_width",
        )
        main = pn.Column(
            pn.pane.HTML("<h2 style='margin:4px 0'>hsmc: tune a design</h2>"),
            self.crash,
            self.status,
            pn.pane.Bokeh(self.fig_states, sizing_mode="stretch_width"),
            pn.pane.Bokeh(self.fig_u, sizing_mode="stretch_width"),
            pn.Row(
                pn.Column(self.checks, width=470),
                pn.pane.Bokeh(self.fig_singular),
            ),
            self._later(roa, title="Region of attraction (on request)"),
            self._later(
                pn.Row(
                    self.bench_with,
                    self._with_error(self.bench_seed, "bench_seed"),
                    pn.Column(self.bench_quick, self.bench_button),
                ),
                self.bench_progress,
                self.bench_note,
                title="Benchmark scores (on request; docs/benchmark.md)",
            ),
            sizing_mode="stretch_width",
        )
        return pn.Row(side, main, sizing_mode="stretch_width")

    # ------------------------------------------------------------------ plots
    def _make_plots(self):
        self.src_traj = ColumnDataSource(
            {k: [] for k in ("t", "x1", "x2", "x3", "x4")}, name="trajectory"
        )
        self.src_u = ColumnDataSource({"t": [], "u": []}, name="control")
        self.fig_states = figure(
            height=230, sizing_mode="stretch_width", tools=TOOLS, title="states",
            x_axis_label="t [s]", y_axis_label="rad, rad/s",
        )  # fmt: skip
        labels = ("x1 [rad]", "x2 [rad/s]", "x3 [rad]", "x4 [rad/s]")
        for i, (lab, c) in enumerate(zip(labels, STATE_COLORS, strict=True)):
            self.fig_states.line("t", f"x{i + 1}", source=self.src_traj, color=c,
                                 legend_label=lab, line_width=1.5)  # fmt: skip
        self.fig_states.legend.location = "top_right"
        self.fig_states.legend.click_policy = "hide"
        self.fig_u = figure(
            height=170, sizing_mode="stretch_width", tools=TOOLS, title="control input u",
            x_axis_label="t [s]", y_axis_label="u", x_range=self.fig_states.x_range,
        )  # fmt: skip
        self.fig_u.line("t", "u", source=self.src_u, color="black", line_width=1)
        self.src_den = ColumnDataSource({"xs": [], "ys": []}, name="singular-den")
        self.src_g1 = ColumnDataSource({"xs": [], "ys": []}, name="singular-g1")
        self.src_path = ColumnDataSource({"x1": [], "x3": []}, name="path")
        self.src_x0 = ColumnDataSource({"x1": [], "x3": []})
        self.fig_singular = figure(
            width=420, height=400, tools=TOOLS, title="singular sets and the trajectory",
            x_axis_label="x1 [rad]", y_axis_label="x3 [rad]", match_aspect=True,
        )  # fmt: skip
        self._draw_overlay(self.fig_singular)
        self.src_roa = ColumnDataSource({"image": [], "x": [], "y": [], "dw": [], "dh": []},
                                        name="roa")  # fmt: skip
        # the ROA map's figure: made with the first map (the first view does not show it)
        self.fig_roa = None
        self.roa_plot = pn.Column(sizing_mode="stretch_width", css_classes=["roa-plot"])

    def _make_roa_figure(self):
        self.fig_roa = figure(
            width=520, height=460, tools=TOOLS, title="outcome from each (x1, x3)",
            x_axis_label="x1 [rad]", y_axis_label="x3 [rad]", match_aspect=True,
        )  # fmt: skip
        mapper = LinearColorMapper(palette=[STATUS_COLORS[i] for i in range(4)], low=-0.5, high=3.5)
        self.fig_roa.image("image", x="x", y="y", dw="dw", dh="dh", source=self.src_roa,
                           color_mapper=mapper)  # fmt: skip
        self._draw_overlay(self.fig_roa, path=False)
        self.fig_roa.legend.location = "bottom_left"
        if self.setup is not None:
            labels = self.setup.system.state_labels
            self.fig_roa.xaxis.axis_label, self.fig_roa.yaxis.axis_label = labels[0], labels[2]
        self.roa_plot.objects = [pn.pane.Bokeh(self.fig_roa)]

    def _draw_overlay(self, fig, path=True):
        fig.multi_line("xs", "ys", source=self.src_den, color="#d62728", line_width=2,
                       legend_label="alpha g2/g1 + 1 = 0")  # fmt: skip
        fig.multi_line("xs", "ys", source=self.src_g1, color="#9467bd", line_dash="dashed",
                       line_width=2, legend_label="g1 = 0")  # fmt: skip
        if path:
            fig.line("x1", "x3", source=self.src_path, color="#1f77b4", legend_label="trajectory")
        fig.scatter("x1", "x3", source=self.src_x0, marker="circle", size=9, color="white",
                    line_color="black", legend_label="x0")  # fmt: skip
        fig.scatter([0], [0], marker="cross", size=12, color="black")
        fig.legend.label_text_font_size = "9pt"

    # ------------------------------------------------------------------ state
    def fields_now(self) -> fields.Fields:
        """The page's :class:`Fields` as the widgets hold them now."""
        return replace(
            self.f,
            system=self.system.value,
            controller=self.controller.value,
            inner=self.inner.value,
            poles=tuple(float(w.value) for w in self.poles),
            gains={k: w.value for k, w in self.gain_inputs.items()},
            switch=self.switch.value,
            eps=self.eps.value,
            mu2=self.mu2.value,
            disturbance=self.disturbance.value,
            disturbance_params=self.disturbance_params.value,
            x0=tuple(w.value for w in self.x0),
            t_final=self.t_final.value,
            dt=self.dt.value,
            control_period=self.control_period.value,
            noise=self.noise.value,
            counts_per_rev=self.counts_per_rev.value,
            velocity=self.velocity.value,
            delay=self.delay.value,
            u_max=self.u_max.value,
            tau=self.tau.value,
            seed=self.seed.value,
            torque_noise=self.torque_noise.value,
            anti_windup=self.anti_windup.value,
            singular_policy=self._singular_policy(),
            board="" if self.board.value == NO_BOARD else self.board.value,
        )

    def _singular_policy(self) -> str:
        """The CLI's ``--singular-policy`` text of the two widgets."""
        kind = self.singular_kind.value
        return "stop" if kind == "stop" else f"bound:{str(self.singular_delta.value).strip()}"

    def _gains_for(self, controller: str, f: fields.Fields):
        """Rebuild the gain fields for ``controller`` from ``f.gains``."""
        spec = control.REGISTRY[controller]
        self.gain_inputs = {}
        system = systems.get(f.system)
        for name in spec.parameters:
            unit = gain_unit(name, system)
            label = name if unit is None else f"{name} [{unit}]"
            self.gain_inputs[name] = self._text(
                f"gain:{name}", label, f.gains.get(name, ""), width=110,
                description=f"gain {name} of {spec.title}" + (
                    "" if unit else " (a weight without a unit of its own; docs/method.md)"),
            )  # fmt: skip
        self.errors = {k: v for k, v in self.errors.items() if not k.startswith("gain:")}
        rows = [self._with_error(self.gain_inputs[n], f"gain:{n}") for n in spec.parameters]
        self.gains_box.objects = [pn.FlexBox(*rows)]
        has_inner = all(k in spec.parameters for k in fields.INNER_GAINS)
        self.inner.disabled = not has_inner
        for w in self.poles:
            w.visible = has_inner
        self.switch.disabled = self.eps.disabled = not spec.uses_switch
        others = [n for n in results.benchmark_controllers(f.system) if n != controller]
        self.bench_with.options = others
        self.bench_with.value = [n for n in ("lqr",) if n in others]
        self.singular_kind.disabled = self.singular_delta.disabled = not spec.limits
        self._inner_mode()
        self._limit_box()

    def _limit_box(self):
        """The anti-windup box greyed out where it has nothing to act on: a law without a
        limit of its own, or no limit given (neither u_max nor a board's); its value (on by
        default) is kept for when a limit is given."""
        spec = control.REGISTRY.get(self.controller.value)
        board = "" if self.board.value == NO_BOARD else self.board.value
        given = fields.limit_given(fields.Fields(u_max=self.u_max.value, board=board))
        self.anti_windup.disabled = not (spec is not None and spec.limits and given)

    def _inner_mode(self):
        by_poles = self.inner.value == "poles" and not self.inner.disabled
        for w in self.poles:
            w.disabled = not by_poles
        for k in fields.INNER_GAINS:
            if k in self.gain_inputs:
                self.gain_inputs[k].disabled = by_poles

    # ------------------------------------------------------------------ callbacks
    @_guarded
    def _changed(self, event=None):
        if not self._quiet:
            self._schedule()

    def _schedule(self):
        """Refresh on the document's next tick, with its lock: Panel runs some widget
        callbacks unlocked, and Bokeh models (the plots' data) change only under the lock.
        Changes that arrive meanwhile (a dragged slider) share one refresh."""
        if self.doc is None or self.doc.session_context is None:
            self.refresh()
        elif not self._pending:
            self._pending = True
            last = None if self.result is None else self.result.seconds
            if last is not None and last > NOTE_AFTER_S:
                # sent before the run starts: what it will take, from the last one
                self.status.object = (
                    f"<div data-run='{self.runs}' data-status='running'><b>running</b>: about "
                    f"{last:.1f} s (the last run's time)...</div>"
                )
            self.doc.add_next_tick_callback(self._tick)

    def _tick(self):
        self._pending = False
        _guarded(TuningPage.refresh)(self)

    @_guarded
    def _system_changed(self, event):
        if self._quiet:
            return
        f = fields.defaults(self.system.value, self.controller.value, self.fields_now())
        self._quiet = True
        try:
            self._gains_for(f.controller, f)
            for w, v in zip(self.x0, f.x0, strict=True):
                w.value = v
            self.switch.value = f.switch
            if self.inner.value == "poles" and not self.inner.disabled:
                try:  # poles this system cannot take: start from its own design instead
                    fields.place(systems.get(f.system), f.poles)
                except ValueError:
                    self.inner.value = "alpha, c1, c2"
        finally:
            self._quiet = False
        self.roa = None  # of another system or controller: cleared with the next refresh
        self.download_roa.disabled = True
        self._schedule()

    @_guarded
    def _disturbance_changed(self, event):
        spec = disturbances.NAMED[self.disturbance.value]
        self.disturbance_params.placeholder = ",".join(
            f"{k}={v:g}" for k, v in zip(spec.parameters, spec.defaults, strict=True)
        )
        self._changed()

    def refresh(self):
        """Rebuild the setup from the fields; on success re-run and redraw everything."""
        self._inner_mode()
        self._limit_box()
        for pane in self.errors.values():
            pane.object = ""
        try:
            setup = fields.build(self.fields_now())
        except fields.Invalid as bad:
            for key, message in bad.errors.items():
                pane = self.errors.get(key) or self.errors["controller"]
                pane.object = f"<span class='message'>{html.escape(message)}</span>"
            self._stale("fix the field marked in red")
            return
        start = time.perf_counter()
        try:
            traj = results.run(setup)
        except (ValueError, MemoryError) as e:  # a run the simulator refuses, with its reason
            why = str(e) if isinstance(e, ValueError) else f"the run needs more memory: {e}"
            self.errors["controller"].object = f"<span class='message'>{html.escape(why)}</span>"
            self._stale("the simulator refused this combination")
            return
        result = results.Result(traj, None, None, None, time.perf_counter() - start)
        self.setup, self.result = setup, result
        self.runs += 1
        self.crash.object = ""  # a good run: an earlier crash report is over
        self._fresh()
        self._show_placed(setup)
        self._draw(setup, result)
        # the checks and the singular curves follow in the next tick: the plot goes first
        run = self.runs
        if self.doc is None or self.doc.session_context is None:
            self._assess(run)
        else:
            self.doc.add_next_tick_callback(partial(_guarded(TuningPage._assess), self, run))

    def _stale(self, why: str):
        """Not run: the status says why and every plot is marked as the last valid design."""
        self.status.object = (
            f"<div data-run='{self.runs}' data-status='not run' data-stale='1'>"
            f"<b style='color:#b00020'>Not run: {html.escape(why)}.</b> "
            f"<span class='stale' style='{STALE_STYLE}'>The plots and checks are stale: they "
            "show the last valid design.</span></div>"
        )
        for fig, title in self._titles():
            fig.title.text = f"{title} (stale: the last valid design)"
            fig.title.text_color = "#8d6e00"
        self.checks.styles = {"opacity": "0.55"}

    def _fresh(self):
        for fig, title in self._titles():
            fig.title.text, fig.title.text_color = title, "#444444"
        self.checks.styles = {"opacity": "1"}

    def _titles(self):
        return (
            (self.fig_states, "states"),
            (self.fig_u, "control input u"),
            (self.fig_singular, "singular sets and the trajectory"),
        )

    def _assess(self, run):
        """The design checks and the singular-set view of run ``run`` (skipped when a newer
        run has come meanwhile)."""
        if run != self.runs:
            return
        setup, result = self.setup, self.result
        start = time.perf_counter()
        result.check, result.distance, result.min_den = results.assess(setup, result.trajectory)
        if setup.inner is not None:
            w = self._window(result.trajectory)
            lines = results.singular_lines(setup.system, setup.inner[0], w)
            self.src_den.data = dict(zip(("xs", "ys"), lines["den"], strict=True))
            self.src_g1.data = dict(zip(("xs", "ys"), lines["g1"], strict=True))
            self.fig_singular.x_range.update(start=-w, end=w)
            self.fig_singular.y_range.update(start=-w, end=w)
        else:
            self.src_den.data = {"xs": [], "ys": []}
            self.src_g1.data = {"xs": [], "ys": []}
        result.seconds += time.perf_counter() - start
        self.checks.object = summaries.checks_table(run, setup, result)

    def _show_placed(self, setup):
        if setup.placements:
            self._quiet = True
            try:
                for k in fields.INNER_GAINS:
                    self.gain_inputs[k].value = f"{setup.controller.gains[k]:.6g}"
            finally:
                self._quiet = False

    def _draw(self, setup, result):
        traj = result.trajectory
        t, cols = None, {}
        for i in range(4):
            t_i, y = results.envelope(traj.t, traj.x[:, i])
            t = t_i if t is None else t
            cols[f"x{i + 1}"] = y if len(y) == len(t) else np.interp(t, t_i, y)
        self.src_traj.data = {"t": t, **cols}
        tu, u = results.envelope(traj.t, traj.u)
        self.src_u.data = {"t": tu, "u": u}
        stride = max(1, len(traj.t) // results.PLOT_POINTS)
        self.src_path.data = {"x1": traj.x[::stride, 0], "x3": traj.x[::stride, 2]}
        self.src_x0.data = {"x1": [setup.x0[0]], "x3": [setup.x0[2]]}
        self._label(setup.system)
        if self.roa is None and len(self.src_roa.data["image"]):
            self._clear_roa()
        self.status.object = summaries.status_line(self.runs, setup, result)

    def _label(self, system):
        """The system's own names and units on the plots (Bokeh sends only what changed)."""
        labels = system.state_labels
        for item, text in zip(self.fig_states.legend.items, labels, strict=True):
            item.label = bokeh_value(text)
        self.fig_states.yaxis.axis_label = ", ".join(dict.fromkeys(system.state_units))
        self.fig_u.yaxis.axis_label = f"u [{system.input_unit}]"
        for fig in (self.fig_singular, self.fig_roa):
            if fig is not None:
                fig.xaxis.axis_label, fig.yaxis.axis_label = labels[0], labels[2]
        # the fields in the system's own units
        for i, (w, unit) in enumerate(zip(self.x0, system.state_units, strict=True)):
            w.name = f"x{i + 1}(0) [{unit}]"
        u = system.input_unit
        self.u_max.name = f"{'force' if u == 'N' else 'torque'} limit u_max [{u}]"
        self.torque_noise.name = f"input noise std [{u}]"

    def _window(self, traj) -> float:
        """Half-width of the (x1, x3) view [rad]: the trajectory and the ROA map in it."""
        try:
            w_roa = float(self.roa_window.value)
        except ValueError:
            w_roa = 1.0
        reach = float(np.abs(traj.x[:, [0, 2]]).max()) if np.all(np.isfinite(traj.x)) else 1.0
        return float(min(max(1.0, w_roa, 1.1 * reach), 3.2))

    # ------------------------------------------------------------------ ROA
    def _message(self, key, text):
        self.errors[key].object = f"<span class='message'>{html.escape(text)}</span>"

    def _background(self, button, progress, work, done, failed_key, note=None, what=""):
        """Run ``work(report)`` in a worker thread, one batch job at a time across sessions
        (numba's threads); ``report(fraction)`` moves ``progress`` and, past
        :data:`NOTE_AFTER_S`, writes ``what`` with the share done and an estimate of the time
        left into ``note``. What it returns comes back through the document's
        ``add_next_tick_callback``, the one thread-safe way into a Bokeh session (inline,
        without a server session)."""
        doc = self.doc
        inline = doc is None or doc.session_context is None
        button.disabled = True
        progress.value, progress.visible = 0, True
        began = time.perf_counter()

        def later(fn, *args):
            call = partial(_guarded(fn), self, *args)
            call() if inline else doc.add_next_tick_callback(call)

        def set_progress(page, fraction):
            progress.value = int(min(100, max(0, 100 * fraction)))
            elapsed = time.perf_counter() - began
            if note is not None and elapsed > NOTE_AFTER_S and 0 < fraction < 1:
                left = elapsed * (1 - fraction) / fraction
                note.object = (
                    f"<span class='eta'>{html.escape(what)}: {100 * fraction:.0f}% done in "
                    f"{elapsed:.1f} s, about {left:.0f} s left</span>"
                )

        def finish(page, outcome, seconds, error):
            button.disabled, progress.visible = False, False
            if error is None:
                done(outcome, seconds)
            elif error[0] == "value":
                self._message(failed_key(error[1]), error[1])
            else:
                self.crash.object = "<pre>" + html.escape(error[1]) + "</pre>"

        def run():
            start, outcome, error = time.perf_counter(), None, None
            try:
                with _BATCH_LOCK:
                    outcome = work(lambda fraction: later(set_progress, fraction))
            except ValueError as e:
                error = ("value", str(e))
            except Exception:
                error = ("crash", traceback.format_exc())
            later(finish, outcome, time.perf_counter() - start, error)

        if inline:
            run()
        else:
            threading.Thread(target=run, daemon=True, name="hsmc-app-batch").start()

    @_guarded
    def _roa_clicked(self, event=None):
        for key in ("roa_window", "roa_n"):
            self.errors[key].object = ""
        try:
            window = fields.number("map half-width", self.roa_window.value)
        except ValueError as e:
            return self._message("roa_window", str(e))
        try:
            n = fields.number("points per side", self.roa_n.value, integer=True)
        except ValueError as e:
            return self._message("roa_n", str(e))
        if self.setup is None:
            return
        setup = self.setup
        self.roa_note.object = f"running {n * n} cases on the batch engine (the first map " \
            "compiles it)..."  # fmt: skip
        self._background(
            self.roa_button,
            self.progress,
            lambda report: results.roa_map(setup, window, n, report),
            lambda ds, seconds: self._draw_roa(setup, ds, seconds),
            lambda text: "roa_n" if "points" in text else "roa_window",
            self.roa_note,
            f"ROA map, {n * n} cases",
        )

    @_guarded
    def _bench_clicked(self, event=None):
        self.errors["bench_seed"].object = ""
        try:
            seed = fields.number("seed", self.bench_seed.value, integer=True)
        except ValueError as e:
            return self._message("bench_seed", str(e))
        if self.setup is None:
            return
        setup, quick, others = self.setup, self.bench_quick.value, list(self.bench_with.value)
        self.bench_note.object = "running the benchmark on the batch engine..."
        self._background(
            self.bench_button,
            self.bench_progress,
            lambda report: results.benchmark(
                setup, others, quick=quick, seed=seed, progress=report
            ),  # fmt: skip
            lambda res, seconds: self._draw_bench(res, seconds, quick),
            lambda text: "bench_seed",
            self.bench_note,
            "benchmark",
        )

    def _draw_bench(self, res, seconds, quick):
        self.bench = res
        self.bench_note.object = summaries.benchmark_table(res, seconds, quick)

    def _clear_roa(self):
        self.src_roa.data = {"image": [], "x": [], "y": [], "dw": [], "dh": []}

    def _draw_roa(self, setup, ds, seconds):
        if self.fig_roa is None:
            self._make_roa_figure()
        self.roa = (setup, ds)
        status = ds["status"].values  # (x1, x3)
        x1, x3 = ds["x1"].values, ds["x3"].values
        h1, h3 = (x1[1] - x1[0]) / 2, (x3[1] - x3[0]) / 2
        self.src_roa.data = {
            "image": [status.T.astype(float)],
            "x": [x1[0] - h1],
            "y": [x3[0] - h3],
            "dw": [x1[-1] - x1[0] + 2 * h1],
            "dh": [x3[-1] - x3[0] + 2 * h3],
        }
        self.fig_roa.x_range = Range1d(x1[0] - h1, x1[-1] + h1)
        self.fig_roa.y_range = Range1d(x3[0] - h3, x3[-1] + h3)
        conv = float(np.mean(status == 1))
        self.roa_note.object = (
            f"<span class='roa-done'>{status.size} cases in {seconds:.2f} s: converged from "
            f"{100 * conv:.1f}% of the map (x2 = {setup.x0[1]:g}, x4 = {setup.x0[3]:g} rad/s)"
            + "</span><br>"
            + " ".join(
                f"<span style='background:{c};padding:0 8px;margin-left:6px'></span> {name}"
                for name, c in ((STATUS_NAMES[i], STATUS_COLORS[i]) for i in range(4))
            )
        )
        self.download_roa.disabled = False

    # ------------------------------------------------------------------ exports
    def _gains_file(self):
        if self.setup is None:
            return io.StringIO("")
        return io.StringIO(export.gains_json(self.setup.controller))

    def _figures_file(self):
        if self.setup is None:
            return io.BytesIO(b"")
        return io.BytesIO(export.figures_png(self.setup, self.result))

    def _roa_file(self):
        if self.roa is None:
            return io.BytesIO(b"")
        return io.BytesIO(export.roa_png(*self.roa))


def page() -> pn.viewable.Viewable:
    """A new session's page (what :func:`hsmc.app.server.serve` serves at ``/``)."""
    return TuningPage().layout

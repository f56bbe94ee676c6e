"""Run an experiment (:class:`~hsmc.paper.experiments.Experiment`) run by run."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .. import control, sim, systems
from .experiments import Experiment, Run


@dataclass
class RunResult:
    """A run of an experiment and its trajectory (``wall_s``: seconds it took here)."""

    run: Run
    traj: sim.Trajectory
    gains: dict
    disturbance: dict
    wall_s: float

    @property
    def switch_time(self) -> float | None:
        """For the switching baseline: the first sample in its second phase [s] (its ``S`` is
        the phase, 0 then 1); None for other controllers or if it never switched."""
        if self.run.controller != "switching":
            return None
        idx = np.flatnonzero(self.traj.S >= 0.5)
        return float(self.traj.t[idx[0]]) if idx.size else None

    def control_jump(self) -> tuple[float, float] | None:
        """``(|u(t_s) - u(t_s -)|, median |u(t_k+1) - u(t_k)|)`` at the switching time of the
        switching baseline: the jump and the typical sample-to-sample change of the same run."""
        ts = self.switch_time
        if ts is None:
            return None
        k = int(np.searchsorted(self.traj.t, ts))
        du = np.abs(np.diff(self.traj.u))
        return float(abs(self.traj.u[k] - self.traj.u[k - 1])), float(np.median(du))

    def summary(self) -> dict:
        out = self.traj.summary()
        out.update(
            label=self.run.label,
            gains=self.gains,
            disturbance=self.disturbance,
            switch=self.run.switch,
            wall_s=self.wall_s,
            switch_time=self.switch_time,
        )
        return out


@dataclass
class ExperimentResult:
    experiment: Experiment
    results: list

    def by_label(self, label: str) -> RunResult:
        for r in self.results:
            if r.run.label == label:
                return r
        raise KeyError(f"no run {label!r} in {self.experiment.key}")


def simulate_run(experiment: Experiment, run: Run) -> RunResult:
    """Simulate one run of ``experiment`` with the experiment's x0, horizon and steps."""
    plant = systems.get(experiment.system)
    ctrl = control.get(run.controller, plant, switch=run.switch, **run.gains)
    dist = sim.disturbance.parse(run.disturbance)
    start = time.perf_counter()
    traj = sim.simulate(
        plant,
        ctrl,
        list(experiment.x0),
        t_final=experiment.t_final,
        dt=experiment.dt,
        control_period=experiment.control_period,
        dx1d0=experiment.dx1d0,
        disturbance=dist,
    )
    return RunResult(run, traj, dict(ctrl.gains), dist.describe(), time.perf_counter() - start)


def warm_run(experiment: Experiment, run: Run) -> None:
    """``run`` of ``experiment`` over ten controller periods: what a worker process of
    :func:`hsmc.sim.kernel_cache.compile_ahead` runs to compile that run's kernel (this
    module imports no plotting, so the worker starts quickly)."""
    # a whole number of sample periods, as every horizon must be (the quadrotor stand's
    # 5 ms, not its 1 ms plant step)
    period = experiment.control_period or experiment.dt
    simulate_run(experiment.shortened(10 * period), run)


def run_experiment(experiment: Experiment, on_run=None) -> ExperimentResult:
    """All the runs of an experiment; ``on_run(run)`` is called after each (progress)."""
    results = []
    for run in experiment.runs:
        results.append(simulate_run(experiment, run))
        if on_run is not None:
            on_run(run)
    return ExperimentResult(experiment, results)


def turns_away(traj, tol: float = 1e-2) -> tuple[int, int] | None:
    """``(turns of x1, turns of x3)`` when the run ends at the upright a whole number of
    turns away from x = 0 (a link turned over and was caught there), else None."""
    x = traj.x[-1, :4]
    turns = np.round(x[[0, 2]] / (2 * np.pi))
    rest = x - np.array([turns[0], 0.0, turns[1], 0.0]) * 2 * np.pi
    if not np.any(turns) or np.max(np.abs(rest)) >= tol:
        return None
    return int(turns[0]), int(turns[1])

"""Where the method applies, for every built-in system: the table of docs/systems.md.

    python benchmarks/applicability.py                 # print the table (markdown)
    python benchmarks/applicability.py --write-docs    # and put it into docs/systems.md,
                                                       # with the ROA maps in docs/figures/

Per system: collocated or not, controllability, placement at {-7, -8, -9} and at
{-7, -8 +- 2j} (positive alpha, c1, c2), the singular sets of both divisors for the default
design, the default design and where it comes from (``hsmc.design.defaults``), and the
converged fraction of the same seeded sample of initial states (``analysis.roa.roa_sample``)
for Theorem 1 (``pfl-smc``, sat:0.05) at its default design and for LQR at its default
weights. The box, the sample and the horizon are stated in the output.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import time
from pathlib import Path

from hsmc import control, design, systems
from hsmc.analysis.roa import plot_roa, roa_grid, roa_sample

#: Every coordinate of x1..x4 uniform in [-HALF, HALF] of its own unit (m, rad, m/s, rad/s).
HALF = 0.2
N_SAMPLES = 200
SEED = 0
RUN = dict(t_final=10.0, dt=1e-3)
SWITCH = "sat:0.05"
#: ROA maps drawn into docs/figures: (system, controller, grid over x1, x3 in state units).
MAPS = (
    ("acrobot", "pfl-smc", {"x1": (-1.0, 1.0, 81), "x3": (-0.5, 0.5, 81)}),
    ("acrobot", "lqr", {"x1": (-1.0, 1.0, 81), "x3": (-0.5, 0.5, 81)}),
    ("cart-pole", "pfl-smc", {"x1": (-1.0, 1.0, 81), "x3": (-0.6, 0.6, 81)}),
    ("cart-pole", "lqr", {"x1": (-1.0, 1.0, 81), "x3": (-0.6, 0.6, 81)}),
)
ROOT = Path(__file__).resolve().parents[1]
START, END = "<!-- applicability:start -->", "<!-- applicability:end -->"


def _controller(name, system):
    return control.get(name, system, switch=SWITCH if name == "pfl-smc" else "sgn")


def fraction(system, name) -> str:
    """Converged fraction of the seeded box sample, or why there is none."""
    try:
        ctrl = _controller(name, system)
    except ValueError as e:
        return f"refused: {e}"
    box = {f"x{i}": (-HALF, HALF) for i in range(1, 5)}
    res = roa_sample(system, ctrl, box, N_SAMPLES, SEED, **RUN)
    lo, hi = res["wilson"]
    return f"{res['converged_fraction']:.3f} [{lo:.2f}, {hi:.2f}]"


def _singular(a) -> str:
    if a["singular"] is None:
        return "-"
    parts = [f"alpha g2/g1 + 1 = {a['divisor_at_equilibrium']:.3g} at the equilibrium"]
    for key, label in (("den", "alpha g2/g1 + 1 = 0"), ("g1", "g1 = 0")):
        d = a["singular"][key]["distance"]
        parts.append(f"{label}: " + (f"{d:.3f} away" if math.isfinite(d) else "none"))
    return "; ".join(parts)


def rows() -> list[dict]:
    out = []
    for name in systems.names():
        t0 = time.perf_counter()
        system = systems.get(name)
        a = design.applicability(system)
        d = a["default_design"]
        out.append(
            {
                "system": name,
                "x1 / x3": f"{a['x1']} / {a['x3']}",
                "collocated": "yes" if a["collocated"] else "no",
                "ctrb": f"{a['controllability_rank']}/4",
                "placement": " / ".join(
                    "yes" if a[k]["feasible"] else "no"
                    for k in ("placement_real", "placement_complex")
                ),
                "singular": _singular(a),
                "design": (
                    f"alpha {d['alpha']:.4g}, c1 {d['c1']:.4g}, c2 {d['c2']:.4g}: {d['source']}"
                    if d
                    else "none"
                )
                + ("" if a["hurwitz"] else " (A_nominal NOT Hurwitz)"),
                # the first clause of each reason (hsmc systems --applicability: in full)
                "applies": "yes"
                if a["applies"]
                else "no: " + "; ".join(r.split(":")[0] for r in a["reasons"]),
                "pfl-smc": fraction(system, "pfl-smc"),
                "lqr": fraction(system, "lqr"),
            }
        )
        print(f"{name}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return out


HEAD = (
    "| system | x1 / x3 | collocated | ctrb rank | placement {-7,-8,-9} / {-7,-8+-2j} "
    "| singular sets (distance from the equilibrium, (x1, x3) plane) | default design "
    "| method applies | Theorem 1 converged | LQR converged |\n"
    "|---|---|---|---|---|---|---|---|---|---|\n"
)


def markdown(table) -> str:
    lines = [
        f"Box: each of x1..x4 uniform in [-{HALF}, {HALF}] in its own unit (m, rad, m/s, "
        f"rad/s), {N_SAMPLES} states drawn with numpy default_rng({SEED}), the same for "
        f"both controllers; {RUN['t_final']:g} s horizon, RK4 dt = {RUN['dt']:g} s, converged "
        "as the batch engine says (at rest at the equilibrium or 2 pi k away in a revolute "
        f"coordinate). Theorem 1 with {SWITCH} switching at its default design; LQR at its "
        "default weights Q = diag(10, 1, 10, 1), R = 1 where the benchmark has not tuned "
        "them (tuned: pendubot, Furuta). Fractions with their 95% Wilson interval. "
        "Generated by `python benchmarks/applicability.py --write-docs`.",
        "",
        HEAD.rstrip("\n"),
    ]
    for r in table:
        lines.append(
            "| "
            + " | ".join(
                str(r[k]).replace("|", "/")
                for k in (
                    "system",
                    "x1 / x3",
                    "collocated",
                    "ctrb",
                    "placement",
                    "singular",
                    "design",
                    "applies",
                    "pfl-smc",
                    "lqr",
                )
            )
            + " |"
        )
    return "\n".join(lines) + "\n"


def draw_maps(folder: Path) -> list[str]:
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, ctrl_name, grid in MAPS:
        system = systems.get(name)
        ctrl = _controller(ctrl_name, system)
        ds = roa_grid(system, ctrl, grid, {"x2": 0.0, "x4": 0.0}, **RUN)
        path = folder / f"roa_{name}_{ctrl_name}.png"
        import matplotlib.pyplot as plt

        plt.close(plot_roa(ds, system, ctrl, path))
        conv = float((ds["status"] == 1).mean())
        written.append(f"{path.relative_to(ROOT)}: converged {conv:.3f} of the map")
    return written


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write-docs", action="store_true", help="update docs/systems.md")
    args = parser.parse_args(argv)
    text = markdown(rows())
    sys.stdout.write(text)
    if args.write_docs:
        maps = draw_maps(ROOT / "docs" / "figures")
        text += "\nROA maps (x2 = x4 = 0):\n\n" + "\n".join(f"- {m}" for m in maps) + "\n"
        doc = ROOT / "docs" / "systems.md"
        old = doc.read_text()
        if START not in old or END not in old:
            raise SystemExit(f"{doc} has no {START} ... {END} section to replace")
        new = re.sub(
            re.escape(START) + ".*?" + re.escape(END),
            lambda _: f"{START}\n{text}{END}",
            old,
            flags=re.S,
        )
        doc.write_text(new)
        print("\n".join(maps))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

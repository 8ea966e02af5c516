"""The validation report behind ``ddbsc validate``: run every study, write ``report.md``.

Usage::

    python -m validation.report [-o DIR] [--quick]

or ``ddbsc validate -o DIR``. The report and its PNG plots go to ``DIR`` (default
``results/validation``, which git ignores).
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from . import assembly_study, dynamics_study, experiments, gauss_study, physics_study
from .common import fmt

#: Study parameters of the full report and of the quick one (tests, smoke runs).
FULL = {
    "assembly": {},
    "gauss": {},
    "stencil": {},
    "rest": {},
    "inertia": {},
    "balance": {},
    "modes": {},
    "sag": {},
    "damping": {},
    "table1": {},
}
QUICK = {
    "assembly": {"nus": (21, 41, 81), "degrees": (3,)},
    "gauss": {
        "qs": (2, 3, 4, 5, 6),
        "check_degrees": (3,),
        "check_qs": (2, 4, 7),
    },
    "stencil": {"nus": (21, 41, 81)},
    "rest": {"n_steps": 5},
    "inertia": {"dts": (2e-3, 1e-3), "duration": 0.04, "implicit_dt": 2e-3},
    "balance": {"dts": (2e-3, 1e-3), "duration": 0.04},
    "modes": {"n_disks": (12,), "grids": (None, "fd")},
    "sag": {"nus": (41, 81)},
    "damping": {"dt": 2e-2, "duration": 4.5, "schemes": ("explicit",)},
    "table1": {"n_steps": 60},
}


@dataclass(frozen=True)
class Section:
    """One study of the report."""

    key: str
    title: str
    run: Callable
    intro: str


SECTIONS = (
    Section(
        "assembly",
        "1. Finite-difference assembly (the paper's scheme) against the exact-integrand reference",
        assembly_study.engine_vs_reference,
        "Relative errors of the engine's finite-difference M, D, K, distributed-force vector and "
        "potential energy (section 6.1 of the paper, asked for with `grid=(nu, nv)` or "
        "`Grid.knot_aligned`) against `fem_reference` (scikit-fem Gauss quadrature of the exact "
        "derivatives of J) over five refinements of two kinds of grid, the paper's uniform one "
        "and the knot-aligned one, with fitted orders, and the error at the FD default "
        "`ddbsc.assembly.finite_difference_grid` (the engine's default grid before the Gauss "
        "rule). The engine's default grid is now the Gauss rule of section 2.",
    ),
    Section(
        "gauss",
        "2. Gauss assembly (the default grid) against the exact-integrand reference",
        gauss_study.gauss_rules,
        "The engine's default grid, `ddbsc.assembly.default_grid(curve)` = "
        "`Grid.gauss(knots, per_span, nv)` with "
        + gauss_study.rule_text()
        + "; derivatives of J exact (second-order jets). The errors of the Gauss rules for "
        "q = 2 .. 7 points and of each curve's default, beside the FD default of section 1 on "
        "the same curve, the measured rate in q, and a check of the implementation against "
        "`fem_reference` with the same rule.",
    ),
    Section(
        "stencil",
        "3. The printed mixed-derivative stencil of eq. (21) (erratum 1)",
        assembly_study.misprinted_stencil,
        "",
    ),
    Section(
        "rest",
        "4. The sign of G^T M q0 in eq. (23) (erratum 2)",
        dynamics_study.rest_state_sign,
        "",
    ),
    Section(
        "inertia",
        "5. The inertia term (erratum 3) and the implicit scheme's dissipation",
        dynamics_study.inertia_energy,
        "",
    ),
    Section(
        "balance",
        "6. Energy balance of each integrator",
        dynamics_study.energy_balance,
        "",
    ),
    Section(
        "modes",
        "7. Vibration frequencies of a string, a beam and both",
        physics_study.mode_frequencies,
        "",
    ),
    Section("sag", "8. Static sag of a string", physics_study.string_sag, ""),
    Section("damping", "9. Modal damping", physics_study.modal_damping, ""),
    Section(
        "table1",
        "10. Table 1: Experiments 1 and 2",
        experiments.table1,
        "",
    ),
)


def run_studies(quick: bool = False, only: tuple[str, ...] | None = None) -> dict:
    """Run the studies; returns ``{key: (result, seconds)}``."""
    params = QUICK if quick else FULL
    out = {}
    for section in SECTIONS:
        if only is not None and section.key not in only:
            continue
        t0 = time.perf_counter()
        result = section.run(**params[section.key])
        out[section.key] = (result, time.perf_counter() - t0)
    return out


def _git_commit() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            cwd=Path(__file__).resolve().parent,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _gauss_verdict(g) -> str:
    """How much more accurate for K the Gauss default is than the FD default, per curve."""
    runs = sorted(g.runs.values(), key=lambda r: r.factor("K"))
    worse = [r.name for r in runs if r.factor("K") < 1]
    out = ""
    if worse:
        out += "Above the FD default's on the " + " and the ".join(worse) + ". "
    better = [r for r in runs if r.factor("K") >= 1]
    if better:
        out += (
            ("Smaller on every curve" if not worse else "Smaller on the others")
            + ", by a factor of "
            + ", ".join(f"{fmt(r.factor('K'))} ({r.name})" for r in better)
            + ". "
        )
    return out


def summary(results: dict) -> list[str]:
    """Bullet points with the key numbers of the studies that were run."""
    out = []
    if "assembly" in results:
        a = results["assembly"][0]
        u, al = a.uniform, a.aligned
        d = a.fd_default["errors"]
        out.append(
            "Finite-difference assembly on the paper's uniform grid: M, D and the force vector "
            "converge at order "
            f"{fmt(u.orders['M'])}, {fmt(u.orders['D'])}, {fmt(u.orders['f'])}; K at "
            f"{fmt(u.orders['K'])} overall and {fmt(u.tail_orders['K'])} on the last three grids. "
            "On the knot-aligned grid (the kind of `finite_difference_grid`): M, D, f at "
            f"{fmt(al.orders['M'])}, {fmt(al.orders['D'])}, {fmt(al.orders['f'])}; K at "
            f"{fmt(al.orders['K'])} overall and {fmt(al.tail_orders['K'])} on the last three. "
            f"At the FD default {a.fd_default['label']}: M {fmt(d['M'])}, K {fmt(d['K'])}, "
            f"f {fmt(d['f'])}, U {fmt(d['U'])}."
        )
        t3u, t3a = u.term_tail_orders.get(3, {}), al.term_tail_orders.get(3, {})
        t4u = u.term_tail_orders.get(4, {})
        if t3u and t3a:
            others = min(v for k, v in t3u.items() if k != "beta11")
            line = (
                "Cubic bending term beta11, order on the last three grids: "
                f"{fmt(t3u['beta11'])} on the uniform grid (every other term {fmt(others)} or "
                f"better), {fmt(t3a['beta11'])} on the knot-aligned grid. J_uu contains N_i''', "
                "which jumps at every knot of a cubic B-spline; the uniform grid's differences "
                "and trapezoid sum straddle the jump (an O(1) error on O(h) of the domain), the "
                "knot-aligned grid keeps the two sides of each knot apart."
            )
            if t4u:
                line += (
                    f" With degree 4 (N_i''' continuous) beta11 converges at {fmt(t4u['beta11'])} "
                    "on the uniform grid too."
                )
            out.append(line)
    if "gauss" in results:
        g = results["gauss"][0]
        parts = [
            f"{r.name} ({r.default_name}) {fmt(r.default['errors']['K'])} against "
            f"{fmt(r.fd['errors']['K'])}"
            for r in g.runs.values()
        ]
        out.append(
            "Gauss assembly at the default grid (`default_grid`: "
            + gauss_study.rule_text()
            + "): relative K error against the FD default's on the same curve: "
            + "; ".join(parts)
            + ". "
            + _gauss_verdict(g)
            + "Errors fall geometrically in the number of points, K by a factor of "
            + ", ".join(f"{fmt(r.rates['K'])} ({r.name})" for r in g.runs.values())
            + " per added point."
        )
        if g.check:
            out.append(
                "Implementation check: the engine's Gauss rule equals `fem_reference` with the "
                f"same rule to {fmt(g.check_max)} (relative, M, D, K, f, degrees "
                + ", ".join(k.split()[-1] for k in g.check if k.startswith("bent"))
                + " and the fat cubic)."
            )
    if "stencil" in results:
        s = results["stencil"][0]
        out.append(
            "Erratum 1: with the printed mixed stencil the relative error of K goes "
            + ", ".join(fmt(e) for e in s.full_k["paper"])
            + f" (fitted order {fmt(s.orders['paper'])}: it diverges); with the central stencil "
            + ", ".join(fmt(e) for e in s.full_k["central"])
            + "."
        )
    if "rest" in results:
        r = results["rest"][0]
        out.append(
            f"Erratum 2: a body at rest moves by at most {fmt(r.engine_max)} in every engine run; "
            "eq. (23) with the printed sign moves it by "
            f"{fmt(r.first_step('eq. (23) literal, printed'))} in the first step, with + G^T M q0 "
            f"by {fmt(r.first_step('eq. (23) literal, corrected'))}."
        )
    if "inertia" in results:
        i = results["inertia"][0]
        o = i.orders
        out.append(
            "Erratum 3: energy spread of the explicit scheme against dt, fitted order "
            f"{fmt(o[('paper', 'constant')])} / {fmt(o[('paper', 'free')])} with the paper's term "
            f"(constant / free radii) against {fmt(o[('consistent', 'constant')])} / "
            f"{fmt(o[('consistent', 'free')])} with the consistent one; at the smallest dt "
            f"{fmt(i.spread[('paper', 'constant')][-1])} / {fmt(i.spread[('paper', 'free')][-1])} "
            f"against {fmt(i.spread[('consistent', 'constant')][-1])} / "
            f"{fmt(i.spread[('consistent', 'free')][-1])}."
        )
        mono = [f"{r[0]}/{r[1]}: {fmt(r[2])}" for r in i.implicit]
        out.append(
            "Implicit scheme, largest step increase of T + U / E(0): " + "; ".join(mono) + "."
        )
    if "balance" in results:
        b = results["balance"][0]
        parts = [f"{r[0]}/{r[1]}/{r[2]} {fmt(r[-2])}" for r in b.rows]
        out.append(f"Energy balance drift at dt = {b.dts[-1]}: " + "; ".join(parts) + ".")
    if "modes" in results:
        m = results["modes"][0]
        out.append(
            "Frequencies of the first three transverse modes match the closed form to "
            f"{fmt(m.max_error_default)} (relative, worst case) at the default (Gauss) grid"
            + (
                f"; they differ from the exact-quadrature ones by at most "
                f"{fmt(m.assembly_errors['default'])} (FD default: "
                f"{fmt(m.assembly_errors.get('FD default'))}), so the error is the B-spline "
                "discretisation's."
                if "default" in m.assembly_errors
                else "."
            )
        )
    if "sag" in results:
        s = results["sag"][0]
        line = (
            f"String sag: {fmt(s.default_error)} relative error at the default (Gauss) grid, "
            f"{fmt(s.fd_error)} at the FD default, order {fmt(s.order)} under refinement of "
            "the paper's uniform grid"
        )
        if s.reference_error is not None:
            line += f", {fmt(s.reference_error)} with the exact-quadrature matrices"
        out.append(line + ".")
    if "damping" in results:
        d = results["damping"][0]
        out.append(
            f"Modal damping: zeta_1 measured {fmt(d.zeta('explicit'))} (explicit) against "
            f"gamma / (2 mu omega_1) = {fmt(d.zeta_exact)}."
        )
    if "table1" in results:
        t = results["table1"][0]
        free = t.runs["free"]
        out.append(
            "Table 1: with free radii (Experiment 1) the radii change by up to "
            f"{fmt(free.radius_change.max())} (relative) and the run stops at t = "
            f"{fmt(free.t[-1])} when a radius reaches zero; with ConstantRadii (Experiment 2) "
            f"the midpoint oscillates about the static deflection {fmt(t.static_deflection)} "
            f"(last value {fmt(t.runs['constant'].deflection[-1])})."
        )
    return ["- " + line for line in out]


def write_report(results: dict, outdir: Path, quick: bool, total: float) -> Path:
    """Render the studies' Markdown and plots into ``outdir/report.md``."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        "# ddbsc validation report",
        "",
        f"Generated {stamp} from commit {_git_commit()} "
        f"({'quick' if quick else 'full'} run, {total:.1f} s on {platform.machine()}, "
        f"Python {platform.python_version()}, numpy {np.__version__}).",
        "Produced by `ddbsc validate` / `python -m validation.report`; every number below is "
        "computed by the code in `validation/` at the time of the run. The errata and the "
        "analytic benchmarks are those of `shared/notes/math.md`. Unless a section names "
        "another grid, the engine runs on its default grid, `ddbsc.assembly.default_grid` "
        "(Gauss, " + gauss_study.rule_text() + "; exact derivatives of J); 'FD default' is "
        "`ddbsc.assembly.finite_difference_grid`, the paper's finite-difference scheme at the "
        "resolution that was the default before.",
        "",
        "## Summary",
        "",
        *summary(results),
        "",
        "| study | run time (s) |",
        "| --- | --- |",
        *[f"| {s.title} | {results[s.key][1]:.1f} |" for s in SECTIONS if s.key in results],
        "",
    ]
    for section in SECTIONS:
        if section.key not in results:
            continue
        result, _ = results[section.key]
        lines += [f"## {section.title}", ""]
        if section.intro:
            lines += [section.intro, ""]
        lines += [result.to_markdown(), ""]
        for path in result.plot(outdir):
            lines += [f"![{path.stem}]({path.name})", ""]
    report = outdir / "report.md"
    tmp = report.with_suffix(".md.tmp")
    tmp.write_text("\n".join(lines), encoding="utf-8")
    tmp.replace(report)
    return report


def main(outdir: str | Path = "results/validation", quick: bool = False) -> Path:
    """Run every validation study and write ``report.md`` and its plots into ``outdir``.

    Parameters
    ----------
    outdir : str or Path
        Output folder (created if missing).
    quick : bool
        Reduced studies (seconds instead of minutes); the numbers are coarser.

    Returns
    -------
    Path
        The written ``report.md``.
    """
    t0 = time.perf_counter()
    results = run_studies(quick)
    return write_report(results, Path(outdir), quick, time.perf_counter() - t0)


def _cli(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m validation.report", description=__doc__)
    parser.add_argument("-o", "--output", default="results/validation", metavar="DIR")
    parser.add_argument("--quick", action="store_true", help="reduced, fast studies")
    args = parser.parse_args(argv)
    path = main(args.output, quick=args.quick)
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(_cli())

"""Section "schemes": the second-order scheme (``scheme="alpha"``, generalized-alpha) beside the
paper's: the fitted order in dt of every scheme against the engine's own ODE integrated by
DOP853 (:func:`validation.references.reference_solution`); the energy spread without
dissipation; the stiff transient; the cost of an alpha step against the paper's implicit step
on the benchmark strands.

The reference solutions are cached for the process (the report's sections and the tests share
them).
"""

from __future__ import annotations

import functools
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ddbsc import (
    Gravity,
    Material,
    Simulation,
    SimulationError,
    modes,
    static_solve,
)
from ddbsc.bench import strands_simulation

from ..common import (
    TALLY,
    TRANSIENT_MATERIAL,
    failure_step,
    fit_order,
    fmt,
    lines,
    loglog,
    md_table,
    motion_error,
    release_curves,
    run_positions,
    transient_curve,
    transient_fine_run,
    transient_reference,
    transient_setup,
    transient_target,
)
from ..references import CONSTRAINTS, reference_solution

#: Material of the order study: no damping (as ``tests/dynamics/test_alpha.py``).
RELEASE_MATERIAL = Material(mu=1.0, gamma=0.0, alpha=1.0, beta=0.2)


#: Steps per period of the order study (dt = T / n).
DIVISIONS = (160, 320, 640)


#: Energy spreads below this are round-off (not fitted).
SPREAD_FLOOR = 1e-11


#: Gravity the releases hang under before they are let go (gravity then removed).
RELEASE_GRAVITY = (0.0, -0.5)


@functools.cache
def release(name: str):
    """``(start, T)``: the curve's force-free equilibrium hung under gravity (static_solve),
    to be released with gravity removed; T the first period of the force-free equilibrium."""
    curve = release_curves()[name]
    free = static_solve(curve, RELEASE_MATERIAL, constraints=CONSTRAINTS).curve
    start = static_solve(
        free, RELEASE_MATERIAL, constraints=CONSTRAINTS, forces=[Gravity(RELEASE_GRAVITY)]
    ).curve
    omega = modes(free, RELEASE_MATERIAL, constraints=CONSTRAINTS, count=1).frequencies[0]
    return start, 2 * np.pi / float(omega)


@functools.cache
def release_reference(name: str, rtol: float, finest: int = DIVISIONS[-1]) -> np.ndarray:
    """The reference of a release over half a period, sampled at dt = T / finest."""
    start, period = release(name)
    times = np.linspace(0.0, period / 2, finest // 2 + 1)
    return reference_solution(start, RELEASE_MATERIAL, times, rtol)


@functools.cache
def mode_release(name: str):
    """``(start, T)``: the force-free equilibrium displaced along its first mode by 0.15 at
    its largest coordinate, at rest (as ``tests/dynamics/test_alpha.py``); T its first period."""
    curve = release_curves()[name]
    free = static_solve(curve, RELEASE_MATERIAL, constraints=CONSTRAINTS).curve
    m = modes(free, RELEASE_MATERIAL, constraints=CONSTRAINTS, count=1)
    phi = m.shapes[:, 0]
    return free.with_p(free.p + 0.15 * phi / np.abs(phi).max()), 2 * np.pi / m.frequencies[0]


def energy_spreads(curves, divisions) -> dict:
    """alpha at rho_inf = 1 over one period of each mode release: the spread of T + U."""
    out = {}
    for c in curves:
        start, period = mode_release(c)
        spread = []
        for k in divisions:
            sim = Simulation(
                start, RELEASE_MATERIAL, constraints=CONSTRAINTS, scheme="alpha",
                rho_inf=1.0, dt=period / k,
            )  # fmt: skip
            energy = np.array([sim.state.energy] + [st.energy for st in sim.run(k)])
            spread.append(float(np.ptp(energy) / energy[0]))
        out[c] = spread
    return out


# -- 2. the second-order scheme ---------------------------------------------------------------
#: The schemes of the order study: label -> Simulation options.
SCHEMES = {
    "alpha, rho_inf = 1": {"scheme": "alpha", "rho_inf": 1.0},
    "alpha, rho_inf = 0.8": {"scheme": "alpha", "rho_inf": 0.8},
    "implicit (paper)": {"scheme": "implicit"},
    "explicit (paper)": {"scheme": "explicit"},
}


#: The settings of the stiff transient at dt = T / 160: label -> (options, deliberate),
#: ``deliberate`` for a run the monitor is expected (or allowed) to refuse.
TRANSIENT_RUNS = {
    "alpha, rho_inf = 1 (least dissipative)": ({"scheme": "alpha", "rho_inf": 1.0}, False),
    # More Newton iterations let a step in the whip converge to a solution that creates
    # energy; whether one does depends on round-off (refused under some BLAS kernels, not
    # others), so the monitor's refusal of this row is counted as deliberate.
    "alpha, rho_inf = 1, max_newton = 40": (
        {"scheme": "alpha", "rho_inf": 1.0, "max_newton": 40},
        True,
    ),
    "alpha, rho_inf = 0.8 (default)": ({"scheme": "alpha", "rho_inf": 0.8}, False),
    "alpha, rho_inf = 0": ({"scheme": "alpha", "rho_inf": 0.0}, False),
    "alpha, rho_inf = 1, tolerance = 1e-5": (
        {"scheme": "alpha", "rho_inf": 1.0, "tolerance": 1e-5},
        False,
    ),
    "implicit (paper)": ({"scheme": "implicit"}, False),
    "explicit (paper)": ({"scheme": "explicit"}, True),
}


LEAST_DISSIPATIVE = "alpha, rho_inf = 1 (least dissipative)"


@dataclass
class SchemeStudy:
    """Fitted orders against the reference, the energy spread, the stiff transient, cost.

    Attributes
    ----------
    divisions : tuple of int
        dt = T / n of the order study.
    errors : dict
        ``(curve, scheme) -> [relative error per dt]`` (inf where the run failed).
    newton : dict
        ``(curve, scheme) -> average Newton iterations per step at the finest dt``.
    failures : dict
        ``(curve, scheme, n) -> message`` of failed runs.
    spreads : dict
        ``curve -> [(max - min) / E(0) of T + U per dt]``, alpha with rho_inf = 1.
    reference_change : float or None
        Largest change of the release references between rtol 1e-10 and 1e-12, relative to
        the motion.
    transient : dict
        The stiff transient: ``omega_1``, ``omega_max`` (initial), ``peak`` (largest omega_max
        along the fine run) and ``peak_time``, ``rows`` (label, error, balance, Newton per
        step, failure), ``reference_change``, ``trace`` (t, omega_max) of the fine run.
    cost, cost_failures : list, dict
        See :func:`step_costs`.
    extended : dict
        ``curve -> (divisions, errors, omega_max / omega_1)``: alpha at rho_inf = 1 on
        finer steps, for the curves where its fitted order over ``divisions`` falls short
        of 1.8 (:func:`extended_orders`).
    mode_errors : dict
        ``(curve, scheme) -> [error per dt]`` of alpha on the first-mode releases
        (:func:`mode_orders`).
    rtol : float
        The references' DOP853 rtol.
    """

    divisions: tuple
    errors: dict
    newton: dict
    failures: dict
    spreads: dict
    reference_change: float | None
    transient: dict
    cost: list
    cost_failures: dict = field(default_factory=dict)
    energy_divisions: tuple = (80, 160, 320)
    curves: tuple = field(default=())
    extended: dict = field(default_factory=dict)
    mode_errors: dict = field(default_factory=dict)
    rtol: float = 1e-12

    def orders(self, scheme: str) -> dict:
        return {c: fit_order(1.0 / np.array(self.divisions), self.errors[(c, scheme)])
                for c in self.curves}  # fmt: skip

    def smallest_alpha_order(self) -> float:
        """Smallest fitted order of alpha on the gravity releases (a printed figure: the
        quartic's fastest mode is not resolved on these steps)."""
        return min(min(self.orders(s).values()) for s in SCHEMES if s.startswith("alpha"))

    def smallest_mode_order(self) -> float:
        """Smallest fitted order of alpha on the first-mode releases (nan if not run)."""
        h = 1.0 / np.array(self.divisions)
        fits = [fit_order(h, errs) for errs in self.mode_errors.values()]
        return min(fits) if fits else float("nan")

    def smallest_spread_order(self) -> float:
        h = 1.0 / np.array(self.energy_divisions)
        fits = [fit_order(h, s) for s in self.spreads.values() if max(s) > SPREAD_FLOOR]
        return min(fits) if fits else float("nan")

    def _adaptive_sentence(self) -> str:
        """What adaptive substeps do on the transient, where the report ran them."""
        row = next((r for r in self.transient["rows"] if "tolerance" in r[0]), None)
        if row is None:
            return ""
        return (
            f" At the same 80 steps of T/160, adaptive substeps ({row[0]}) bring the error to "
            f"{fmt(row[1])} of the motion in {row[5]} substeps: the fixed steps above do not "
            "resolve the whip."
        )

    def transient_error(self, label: str = LEAST_DISSIPATIVE) -> float:
        """Error / motion of the transient run ``label`` (nan if it was not run)."""
        return next((r[1] for r in self.transient["rows"] if r[0] == label), float("nan"))

    @property
    def cost_ratio(self) -> float:
        """Largest ratio of an alpha step to the benchmark's implicit step."""
        return max(r[4] for r in self.cost)

    def cost_sentence(self) -> str:
        """What alpha does on the benchmark scene itself, and what is timed."""
        if self.cost_failures:
            fails = "; ".join(
                f"{n} {'strand' if n == 1 else 'strands'}: {failure_step(m)}"
                for n, m in self.cost_failures.items()
            )
            head = (
                "On the benchmark scene itself (the paper's energy, measured from zero, "
                f"whose tension pulls a strand towards its root) alpha fails: {fails}. The "
                "true motion of that scene folds the strands within a few hundredths of a "
                "second (the paper's implicit scheme at dt = 0.002 is refused by the monitor "
                "there too; at 0.008 its damping hides it). "
            )
        else:
            head = "alpha runs the benchmark scene itself. "
        return head + (
            "Timed: the benchmark's implicit step (today's), and the implicit and alpha steps "
            'of the same strands with `rest="initial"` (the elastic energy measured from the '
            "drawn strands: they droop under gravity), where alpha runs."
        )

    def to_markdown(self) -> str:
        n = self.divisions
        rows = []
        for c in self.curves:
            for s in SCHEMES:
                if (c, s) not in self.errors:
                    continue
                errs = self.errors[(c, s)]
                rows.append([c, s, *errs, self.orders(s)[c], self.newton.get((c, s), "-")])
        failed = [f"{c}, {s}, T/{k}: {failure_step(m)}" for (c, s, k), m in self.failures.items()]
        ne = self.energy_divisions
        spread_rows = [
            [c, *s, fit_order(1.0 / np.array(ne), s) if max(s) > SPREAD_FLOOR else "round-off"]
            for c, s in self.spreads.items()
        ]
        tr = self.transient
        out = [
            "**Order in dt.** Three curves with fixed ends and constant radii, mu = 1, "
            "alpha = 1, beta = 0.2, no damping: a thin cubic (radius 0.05), the fat cubic of "
            "section 11 and a quartic, each hung under gravity (0, -0.5) from its force-free "
            "equilibrium (static_solve) and released at rest with gravity removed, over half "
            "the first period T of the force-free equilibrium. The error is "
            "max |p - p_ref| over the steps at the coarsest dt, relative to the motion "
            "max |p_ref - p_ref(0)|; the reference solves the engine's own ODE, "
            "G^T M G q'' = G^T (f - K p - D p' - I p') with p = G q + q0, by scipy's "
            "solve_ivp (DOP853, rtol 1e-12, atol 1e-13)"
            + (
                f"; it changes by {fmt(self.reference_change)} of the motion from rtol 1e-10."
                if self.reference_change is not None
                else "."
            ),
            "",
            md_table(
                [
                    "curve",
                    "scheme",
                    *[f"T/{k}" for k in n],
                    "fitted order",
                    f"Newton per step, T/{n[-1]}",
                ],
                rows,
            ),  # fmt: skip
            "",
        ]
        if failed:
            out += ["Runs that failed: " + "; ".join(failed) + ".", ""]
        for c, (ks, errs, ratio) in self.extended.items():
            h = 1.0 / np.array(ks)
            local = ", ".join(fmt(fit_order(h[i : i + 2], errs[i : i + 2]))
                              for i in range(len(ks) - 1))  # fmt: skip
            out += [
                f"**The {c} release on finer steps.** Its omega_max / omega_1 is {fmt(ratio)}: "
                f"at T/{n[0]} omega_max dt = {fmt(2 * np.pi * ratio / n[0])}: the fastest "
                "mode is not resolved there and the errors are not yet asymptotic on these "
                "steps, for either second-order scheme (see the explicit scheme's fitted "
                "order above). alpha at rho_inf = 1 on "
                + ", ".join(f"T/{k}" for k in ks)
                + f" (reference at T/{ks[-1]}): errors "
                + ", ".join(fmt(e) for e in errs)
                + f"; order between successive steps {local}, fitted {fmt(fit_order(h, errs))}.",
                "",
            ]
        if self.mode_errors:
            h = 1.0 / np.array(n)
            mode_rows = [[c, sc, *errs, fit_order(h, errs)]
                         for (c, sc), errs in self.mode_errors.items()]  # fmt: skip
            fits = [row[-1] for row in mode_rows]
            out += [
                "**Smooth releases.** The same curves released at rest from their force-free "
                "equilibrium displaced along the first mode by 0.15 at its largest coordinate "
                "(as `tests/dynamics/test_alpha.py`, which asserts order 1.8): the faster modes "
                "start nearly still. alpha's errors over the same steps, against a reference "
                f"of the same kind (DOP853, rtol {self.rtol:g}), fit orders {fmt(min(fits))} "
                f"to {fmt(max(fits))}:",
                "",
                md_table(["curve", "scheme", *[f"T/{k}" for k in n], "fitted order"], mode_rows),
                "",
            ]
        out += [
            "'Newton per step' counts the iterations beyond the first solve of each step "
            "(`Simulation.newton_iterations` / steps). The paper's implicit scheme is first "
            "order (one linear solve per step, no Newton).",
            "",
            "**Energy without dissipation.** alpha with rho_inf = 1, no damping, no load, on "
            "the same curves released from their force-free equilibrium displaced along the "
            "first mode by 0.15 at its largest coordinate (the gravity releases above move so "
            "little that alpha conserves their energy to round-off): the spread (max - min) / "
            f"E(0) of T + U over one period (spreads below {SPREAD_FLOOR:g} are round-off: not "
            "fitted).",
            "",
            md_table(["curve", *[f"T/{k}" for k in ne], "fitted order"], spread_rows),
            "",
            "**The stiff transient.** 10 cubic disks on [0, 3], y = 0.5 sin(pi x / 3), r = "
            "0.05, ends fixed, radii constant, mu = 1, alpha = 1, beta = 0.01, no damping, "
            "released at rest far from equilibrium (its force-free equilibrium is straight). "
            f"At the start omega_1 = {fmt(tr['omega_1'])} (T = {fmt(2 * np.pi / tr['omega_1'])}"
            f") and omega_max = {fmt(tr['omega_max'])}; along the fine explicit run (dt = "
            f"1/(16 omega_max(0)), sampled every {tr['every']} steps) omega_max of K stays "
            f"near the start's value except at t = {fmt(tr['peak_time'])}, where one end "
            f"whips through and it reaches {fmt(tr['peak'])}, {fmt(tr['peak'] / tr['omega_max'])}"
            " times the initial value, for a few hundredths of a second. Errors over half "
            "a period at dt = T/160 against "
            + (
                f"the reference (DOP853 rtol {tr['rtol']:g}"
                if tr["rtol"] is not None
                else "the fine explicit run (a quick run: no DOP853 reference"
            )
            + (
                f", which changes by {fmt(tr['reference_change'])} of the motion from rtol "
                f"{tr['check_rtol']:g}"
                if tr["reference_change"] is not None
                else ""
            )
            + "); 'balance' is max |E + dissipated - work - E(0)| / E(0).",
            "",
            md_table(
                [
                    "run at T/160",
                    "error / motion",
                    "balance",
                    "Newton per step",
                    "substeps",
                    "failure",
                ],
                [[r[0], r[1], r[2], r[3], r[5], failure_step(r[4])] for r in tr["rows"]],
            ),  # fmt: skip
            "",
            "The claim (at most 3 % of the motion at the output step T/160) is on the "
            "adaptive-substep run; the fixed-step rows are figures, since no fixed step of "
            "T/160 resolves the whip. 'substeps' counts the pieces of "
            "steps taken in parts (adaptive substeps with a tolerance, or a step Newton could "
            "not solve, in halves); 0: every step whole."
            + self._adaptive_sentence()
            + (
                f" The fine explicit run itself is {fmt(tr['fine_error'])} of the motion from "
                "the reference."
                if tr["rtol"] is not None
                else ""
            ),
            "",
            "**Cost per step** on the benchmark strands (`ddbsc.bench.strands_simulation`: "
            "8 cubic disks per strand, clamped at the root, gravity, dt = 0.008, one batch). "
            + self.cost_sentence()
            + " The timings are the fastest of interleaved blocks after 20 warm-up steps (2 "
            "shared cores: the fastest block is the one the machine's other load moved least; "
            "the blocks interleave so that every run sees the same load), with alpha's "
            "average Newton iterations per step over the timed steps "
            "(its default rho_inf = 0.8).",
            "",
            md_table(
                [
                    "strands",
                    "implicit ms/step",
                    "implicit, rest ms/step",
                    "alpha, rest ms/step",
                    "alpha / implicit",
                    "alpha / implicit, rest",
                    "alpha Newton per step",
                ],
                self.cost,
            ),  # fmt: skip
        ]
        return "\n".join(out)

    def plot(self, outdir: Path) -> list[Path]:
        dts = list(1.0 / np.array(self.divisions))
        series = {f"{c}, {s}": (dts, self.errors[(c, s)]) for (c, s) in self.errors}
        out = [
            loglog(
                Path(outdir) / "schemes_order.png",
                series,
                "dt / T",
                "error / motion",
                "Releases: error against a DOP853 reference",
                slopes=(1, 2),
            )
        ]
        t, w = self.transient["trace"]
        out.append(
            lines(
                Path(outdir) / "transient_omega_max.png",
                {"omega_max of K along the fine explicit run": (t, w)},
                "t",
                "omega_max",
                "Stiff transient: the fastest frequency during the motion",
                logy=True,
            )
        )
        return out


def extended_orders(curves, rtol: float, divisions=(640, 1280, 2560)) -> dict:
    """alpha at rho_inf = 1 on finer steps: ``curve -> (divisions, errors, omega_max /
    omega_1)``, errors as :func:`order_runs` measures them (reference at the finest)."""
    out = {}
    for c in curves:
        start, _ = release(c)
        ref = release_reference(c, rtol, divisions[-1])
        errs = [release_run(c, "alpha, rho_inf = 1", k, ref, divisions[-1])[0] for k in divisions]
        freqs = modes(start, RELEASE_MATERIAL, constraints=CONSTRAINTS).frequencies
        out[c] = (tuple(divisions), errs, float(freqs[-1] / freqs[0]))
    return out


def release_run(curve: str, scheme: str, k: int, ref: np.ndarray, finest: int):
    """The release of ``curve`` by ``scheme`` at dt = T / k over half a period: ``(error,
    simulation, failure message or None)``, the error against ``ref`` (sampled at T /
    finest) as :func:`motion_error` measures it."""
    start, period = release(curve)
    sim = Simulation(start, RELEASE_MATERIAL, constraints=CONSTRAINTS, dt=period / k,
                     **SCHEMES[scheme])  # fmt: skip
    ps, failure = [sim.state.p], None
    try:
        for state in sim.run(k // 2):
            ps.append(state.p)
    except SimulationError as exc:
        failure = str(exc)
    return motion_error(np.array(ps), ref[:: finest // k]), sim, failure


@functools.cache
def mode_reference(name: str, rtol: float, finest: int = DIVISIONS[-1]) -> np.ndarray:
    """The reference of a first-mode release (:func:`mode_release`) over half a period."""
    start, period = mode_release(name)
    times = np.linspace(0.0, period / 2, finest // 2 + 1)
    return reference_solution(start, RELEASE_MATERIAL, times, rtol)


def mode_orders(curves, divisions, rtol) -> dict:
    """alpha (rho_inf = 1 and 0.8) on the first-mode releases: ``(curve, scheme) -> [error
    per dt]``, errors as :func:`order_runs` measures them."""
    out = {}
    finest = divisions[-1]
    for c in curves:
        start, period = mode_release(c)
        ref = mode_reference(c, rtol, finest)
        for s in (k for k in SCHEMES if k.startswith("alpha")):
            errs = []
            for k in divisions:
                sim = Simulation(start, RELEASE_MATERIAL, constraints=CONSTRAINTS,
                                 dt=period / k, **SCHEMES[s])  # fmt: skip
                ps, failure, _ = run_positions(sim, k // 2)
                errs.append(motion_error(ps, ref[:: finest // k]))
            out[(c, s)] = errs
    return out


def order_runs(curves, schemes, divisions, rtol):
    """Errors, Newton iterations, failures and energy spreads of the order study."""
    errors, newton, failures = {}, {}, {}
    finest = divisions[-1]
    for c in curves:
        ref = release_reference(c, rtol, finest)
        for s in schemes:
            errs = []
            for k in divisions:
                error, sim, failure = release_run(c, s, k, ref, finest)
                if failure is not None:
                    failures[(c, s, k)] = failure
                errs.append(error)
                if k == finest and s.startswith("alpha"):
                    newton[(c, s)] = sim.newton_iterations / max(sim.state.step, 1)
            errors[(c, s)] = errs
    return errors, newton, failures


def transient_runs(rtol, check_rtol: float | None, runs: Sequence[str], every: int):
    """The stiff transient at dt = T / 160 (see :class:`SchemeStudy`)."""
    omega_1, omega_max, period = transient_setup()
    ref = transient_target(rtol, every)
    change = None
    if check_rtol is not None:
        other = transient_reference(check_rtol)
        change = float(np.abs(other - ref).max() / np.abs(ref - ref[0]).max())
    rows = []
    for label in runs:
        options, deliberate = TRANSIENT_RUNS[label]
        sim = Simulation(
            transient_curve(),
            TRANSIENT_MATERIAL,
            constraints=CONSTRAINTS,
            dt=period / 160,
            **options,
        )
        with TALLY.deliberate(deliberate):
            ps, failure, balance = run_positions(sim, 80)
        steps = max(sim.state.step, 1)
        newton = sim.newton_iterations / steps if options["scheme"] == "alpha" else "-"
        rows.append([label, motion_error(ps, ref), balance, newton, failure, sim.substeps])
    fine, (ts, ws), *_ = transient_fine_run(every)
    peak = int(np.argmax(ws))
    return {
        "omega_1": omega_1,
        "omega_max": omega_max,
        "peak": float(ws[peak]),
        "peak_time": float(ts[peak]),
        "every": every,
        "trace": (ts, ws),
        "rows": rows,
        "rtol": rtol,
        "check_rtol": check_rtol,
        "reference_change": change,
        "fine_error": motion_error(fine, ref),
    }


#: The runs of the cost table: label -> (scheme, options) for ``strands_simulation``.
COST_RUNS = {
    "implicit": ("implicit", {}),
    "implicit, rest": ("implicit", {"rest": "initial"}),
    "alpha, rest": ("alpha", {"rest": "initial"}),
}


def step_costs(strands: Sequence[int], repeats: int, block_s: float, warmup: int = 20):
    """Per-step cost of alpha against the paper's implicit step on the benchmark strands.

    Returns ``(rows, failures)``: rows ``[strands, implicit ms, implicit with rest ms,
    alpha with rest ms, alpha / implicit, alpha / implicit with rest, alpha Newton per step]``
    (the fastest of interleaved blocks), failures ``strands -> message`` of alpha on the
    benchmark scene itself (the paper's energy, no rest shape)."""
    rows, failures = [], {}
    for n in strands:
        plain = strands_simulation(n, "alpha")
        try:
            for _ in range(warmup):
                plain.step()
        except SimulationError as exc:
            failures[n] = str(exc)
        sims = {k: strands_simulation(n, s, **o) for k, (s, o) in COST_RUNS.items()}
        for sim in sims.values():
            for _ in range(warmup):
                sim.step()
        once = {}
        for k, sim in sims.items():
            t0 = time.perf_counter()
            sim.step()
            once[k] = time.perf_counter() - t0
        steps = {k: max(2, round(block_s / max(once[k], 1e-6))) for k in sims}
        times = {k: [] for k in sims}
        alpha = sims["alpha, rest"]
        newton_before, alpha_steps = alpha.newton_iterations, 0
        for _ in range(repeats):  # interleaved: the same load on every run
            for k, sim in sims.items():
                t0 = time.perf_counter()
                for _ in range(steps[k]):
                    sim.step()
                times[k].append((time.perf_counter() - t0) / steps[k])
            alpha_steps += steps["alpha, rest"]
        ms = {k: 1e3 * min(v) for k, v in times.items()}
        iterations = (alpha.newton_iterations - newton_before) / alpha_steps
        a = ms["alpha, rest"]
        rows.append(
            [n, ms["implicit"], ms["implicit, rest"], a, a / ms["implicit"],
             a / ms["implicit, rest"], iterations]
        )  # fmt: skip
    return rows, failures


def scheme_study(
    curves: Sequence[str] = ("thin", "fat", "quartic"),
    schemes: Sequence[str] = tuple(SCHEMES),
    divisions: Sequence[int] = DIVISIONS,
    energy_divisions: Sequence[int] = (80, 160, 320),
    energy_curves: Sequence[str] = ("thin", "fat", "quartic"),
    rtol: float = 1e-12,
    check_rtol: float | None = 1e-10,
    transient_rtol: float = 1e-12,
    transient_check_rtol: float | None = 1e-10,
    transient: Sequence[str] = tuple(TRANSIENT_RUNS),
    every: int = 1,
    strands: Sequence[int] = (1, 10, 100),
    repeats: int = 7,
    block_s: float = 0.4,
) -> SchemeStudy:
    """The second-order scheme against the reference; see :class:`SchemeStudy`.

    Returns
    -------
    SchemeStudy
    """
    divisions = tuple(int(k) for k in divisions)
    errors, newton, failures = order_runs(curves, schemes, divisions, rtol)
    energy_divisions = tuple(int(k) for k in energy_divisions)
    spreads = energy_spreads(energy_curves, energy_divisions)
    costs = step_costs(strands, repeats, block_s)
    change = None
    if check_rtol is not None:
        change = max(
            float(
                np.abs(
                    release_reference(c, check_rtol, divisions[-1])
                    - release_reference(c, rtol, divisions[-1])
                ).max()
                / np.abs(
                    release_reference(c, rtol, divisions[-1])
                    - release_reference(c, rtol, divisions[-1])[0]
                ).max()
            )  # fmt: skip
            for c in curves
        )
    alpha = "alpha, rho_inf = 1"
    short = [
        c
        for c in curves
        if (c, alpha) in errors and fit_order(1.0 / np.array(divisions), errors[(c, alpha)]) < 1.8
    ]
    return SchemeStudy(
        extended=extended_orders(short, rtol) if short else {},
        divisions=divisions,
        errors=errors,
        newton=newton,
        failures=failures,
        spreads=spreads,
        energy_divisions=energy_divisions,
        reference_change=change,
        transient=transient_runs(transient_rtol, transient_check_rtol, transient, every),
        cost=costs[0],
        cost_failures=costs[1],
        curves=tuple(curves),
        mode_errors=mode_orders(curves, divisions, rtol),
        rtol=rtol,
    )

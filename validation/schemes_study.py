"""Studies of the exact tangent stiffness, the second-order scheme
(``scheme="alpha"``, generalized-alpha) and the run monitor.

- :func:`tangent_study`: the frequencies of :func:`ddbsc.modes` (linearised with the exact
  tangent) against the frequency the engine's own simulation oscillates at, started on a
  mode with a tiny amplitude; Newton's iterations in :func:`ddbsc.static_solve`.
- :func:`scheme_study`: the fitted order in dt of every scheme against a reference solution
  of the engine's own ODE (:func:`reference_solution`: ``scipy.integrate.solve_ivp``,
  DOP853); the energy spread without dissipation; the stiff transient; the cost of an
  alpha step against the paper's implicit step on the benchmark strands.
- :func:`monitor_study`: the run monitor on the stiff transient (explicit blow-ups refused,
  correct runs untouched), and a tally of the monitor's verdicts over every other study of
  the report (:data:`TALLY`, filled by :func:`validation.report.run_studies`).

The reference solutions and the fine runs of the stiff transient are cached for the
process (the report's sections and the tests share them).
"""

from __future__ import annotations

import functools
import time
from collections.abc import Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from ddbsc import (
    ConstantRadii,
    DiskBSpline,
    FixEnds,
    Gravity,
    Material,
    Simulation,
    SimulationError,
    modes,
    static_solve,
)
from ddbsc.assembly import Assembly, AssemblyPlan, default_grid
from ddbsc.bench import strands_simulation
from ddbsc.dynamics.constraints import reduce
from ddbsc.dynamics.monitor import Watch

from .common import fit_order, fmt, lines, loglog, md_table, semilogy

CONSTRAINTS = (FixEnds(), ConstantRadii())

#: Material of the tangent study (as ``tests/assembly/test_tangent.py``).
TANGENT_MATERIAL = Material(mu=1.0, alpha=1.0, beta=(0.3, 0.2, 0.1))
#: Material of the order study: no damping (as ``tests/dynamics/test_alpha.py``).
RELEASE_MATERIAL = Material(mu=1.0, gamma=0.0, alpha=1.0, beta=0.2)
#: Material of the stiff transient (as ``tests/dynamics/test_monitor.py``).
TRANSIENT_MATERIAL = Material(mu=1.0, gamma=0.0, alpha=1.0, beta=0.01)

#: A fat cubic (max |r'|/|c'| about 0.6): fixed ends, constant radii.
FAT_DISKS = [[0, 0, 0.3], [1, 0.3, 0.6], [2, -0.2, 1.0], [3, 0.3, 0.6], [4, 0.0, 0.3]]

#: Steps per period of the order study (dt = T / n).
DIVISIONS = (160, 320, 640)
#: Energy spreads below this are round-off (not fitted).
ROUND_OFF = 1e-11
#: Gravity the releases hang under before they are let go (gravity then removed).
RELEASE_GRAVITY = (0.0, -0.5)


def fat_curve(radius_scale: float = 1.0) -> DiskBSpline:
    """The fat cubic, radii scaled by ``radius_scale`` (0.15: a thin one)."""
    disks = np.array(FAT_DISKS, dtype=float)
    disks[:, 2] *= radius_scale
    return DiskBSpline(disks)


def release_curves() -> dict[str, DiskBSpline]:
    """The thin, fat and quartic curves of the order study (as ``tests/dynamics/test_alpha.py``)."""
    x6, x7 = np.linspace(0, 3, 6), np.linspace(0, 3, 7)
    return {
        "thin": DiskBSpline(np.c_[x6, 0.05 * np.sin(x6), np.full(6, 0.05)]),
        "fat": fat_curve(),
        "quartic": DiskBSpline(np.c_[x7, 0.1 * np.sin(x7), 0.08 + 0.02 * np.cos(x7)], 4),
    }


def transient_curve() -> DiskBSpline:
    """The stiff transient: 10 cubic disks on [0, 3], y = 0.5 sin(pi x / 3), r = 0.05."""
    x = np.linspace(0.0, 3.0, 10)
    return DiskBSpline(np.c_[x, 0.5 * np.sin(np.pi * x / 3.0), np.full(10, 0.05)])


def max_slope_ratio(curve: DiskBSpline, samples: int = 4001) -> float:
    """``max |r'(u)| / |c'(u)|`` over ``samples`` points of the domain."""
    u = np.linspace(*curve.domain, samples)
    dc, dr = curve.skeleton(u, 1), curve.radius(u, 1)
    return float(np.max(np.abs(dr) / np.hypot(dc[:, 0], dc[:, 1])))


# -- the reference: the engine's own ODE by solve_ivp -------------------------------------------
def reference_solution(curve, material, times, rtol: float = 1e-12, constraints=CONSTRAINTS):
    """Positions (len(times), 3N) of eq. (19) released at rest from ``curve``, by
    ``solve_ivp`` (DOP853, ``atol = rtol / 10``) on ``G^T M G q'' = G^T (f - K p - D p' - I p')``
    with ``p = G q + q0`` (no load): an integrator that shares only the right-hand side (the
    assembly's M, D, K and inertia term) with the schemes."""
    red, plan = (
        reduce(tuple(constraints), curve),
        AssemblyPlan(curve, material, default_grid(curve, material=material)),
    )

    def rhs(t, y):
        q, qdot = np.split(y, 2)
        p, v = red.expand(q), red.expand_velocity(qdot)
        asm = Assembly(plan, p)
        force = -(asm.K @ p) - asm.D @ v - asm.inertia(v)
        mass = red.reduce_matrix(asm.M).toarray()
        return np.concatenate([qdot, np.linalg.solve(mass, red.reduce_vector(force))])

    y0 = np.concatenate([red.project(curve.p), np.zeros(red.free)])
    times = np.asarray(times, dtype=float)
    sol = solve_ivp(rhs, (0.0, times[-1]), y0, "DOP853", times, rtol=rtol, atol=0.1 * rtol)
    if not sol.success:  # pragma: no cover - the reference itself failed
        raise RuntimeError(f"reference solution failed: {sol.message}")
    return np.array([red.expand(q) for q in np.split(sol.y, 2)[0].T])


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


@functools.cache
def transient_setup():
    """``(omega_1, omega_max, T)`` of the stiff transient's initial shape (modes)."""
    m = modes(transient_curve(), TRANSIENT_MATERIAL, constraints=CONSTRAINTS)
    omega = m.frequencies
    return float(omega[0]), float(omega[-1]), 2 * np.pi / float(omega[0])


@functools.cache
def transient_reference(rtol: float) -> np.ndarray:
    """The stiff transient's reference over half a period, sampled at dt = T / 160."""
    period = transient_setup()[2]
    times = np.linspace(0.0, period / 2, 81)
    return reference_solution(transient_curve(), TRANSIENT_MATERIAL, times, rtol)


def run_positions(sim: Simulation, n_steps: int, every: int = 1):
    """``(positions, failure, balance)``: the initial state and every ``every``-th state of
    ``n_steps`` steps (positions, shape (k, 3N)), the error message of a failed step or None,
    and the largest ``|E + dissipated - work - E(0)| / E(0)`` over the run."""
    ps, e0, worst = [sim.state.p], sim.state.energy, 0.0
    failure = None
    try:
        for s in sim.run(n_steps):
            worst = max(worst, abs(s.energy + s.dissipated - s.work - e0) / e0)
            if s.step % every == 0:
                ps.append(s.p)
    except SimulationError as exc:
        failure = str(exc)
    return np.array(ps), failure, worst


def relative_error(ps: np.ndarray, ref: np.ndarray) -> float:
    """``max |p - p_ref| / max |p_ref - p_ref(0)|`` over the samples both have (inf if the
    run stopped before the end)."""
    if len(ps) < len(ref):
        return float("inf")
    motion = np.abs(ref - ref[0]).max()
    return float(np.abs(ps - ref).max() / motion)


def failure_step(message: str | None) -> str:
    """``"step 45 (t = 0.537): Newton's method ..."`` from a SimulationError message."""
    if not message:
        return "-"
    text = message.replace("simulation failed at ", "")
    head, _, rest = text.partition(": ")
    return f"{head}: {rest.split(';')[0]}"


def _or_dash(x: float):
    """``x``, or "-" where it is not a number (too few values above round-off to fit)."""
    return "-" if isinstance(x, float) and np.isnan(x) else x


# -- 1. the tangent -----------------------------------------------------------------------------
def simulated_frequency(curve, material, phi, omega, per_period: int, periods: int) -> float:
    """The angular frequency the engine's explicit scheme oscillates at, started at rest on
    ``curve + 1e-6 phi / max|phi|`` (no damping): a line through the zero crossings of the
    modal coordinate ``phi^T M (p - p0)`` (linear interpolation between steps)."""
    dt = 2 * np.pi / omega / per_period
    start = curve.with_p(curve.p + 1e-6 * phi / np.abs(phi).max())
    sim = Simulation(
        start, material, constraints=CONSTRAINTS, scheme="explicit", dt=dt, monitor=True
    )
    mass = Assembly(
        AssemblyPlan(curve, material, default_grid(curve, material=material)), curve.p
    ).M
    states = list(sim.run(per_period * periods))
    q = np.array([phi @ (mass @ (s.p - curve.p)) for s in states])
    t = np.array([s.time for s in states])
    i = np.flatnonzero(np.sign(q[:-1]) != np.sign(q[1:]))
    zeros = t[i] - q[i] * (t[i + 1] - t[i]) / (q[i + 1] - q[i])
    half = np.polyfit(np.arange(zeros.size), zeros, 1)[0]
    return float(np.pi / half)


@dataclass
class TangentStudy:
    """Frequencies of ``modes`` against the simulation's; Newton in ``static_solve``.

    Attributes
    ----------
    rows : list
        ``[curve, mode, omega (tangent), omega (K held), omega simulated, |tangent - sim| /
        sim, |K held - sim| / sim]``.
    ratios : dict
        ``max |r'|/|c'|`` of each curve at its equilibrium.
    per_period, periods : int
        Steps per period and periods of the simulations.
    newton : dict
        ``label -> (iterations, relative residual history)`` of static_solve runs.
    """

    rows: list
    ratios: dict
    per_period: int
    periods: int
    newton: dict

    @property
    def max_error(self) -> float:
        return max(r[5] for r in self.rows)

    def held_error(self, curve: str) -> float:
        return max(r[6] for r in self.rows if r[0] == curve)

    def convergence_order(self, label: str) -> float:
        """Smallest ``log(e_{k+1}/e_k) / log(e_k/e_{k-1})`` over the residuals above 1e-13
        (2 for quadratic convergence)."""
        h = [e for e in self.newton[label][1] if e > 1e-13]
        orders = [np.log(h[k + 1] / h[k]) / np.log(h[k] / h[k - 1]) for k in range(1, len(h) - 1)]
        return float(min(orders)) if orders else float("nan")

    def to_markdown(self) -> str:
        ratio = ", ".join(f"{k} {fmt(v)}" for k, v in self.ratios.items())
        newton_rows = [
            [label, it, " ".join(f"{e:.1e}" for e in h), _or_dash(self.convergence_order(label))]
            for label, (it, h) in self.newton.items()
        ]
        return "\n".join(
            [
                "A fat cubic (5 disks, radii 0.3 to 1.0) and a thin copy (radii "
                "times 0.15), ends fixed, radii constant, mu = 1, alpha = 1, beta = (0.3, 0.2, "
                f"0.1), each at its force-free equilibrium (static_solve); max |r'|/|c'| there: "
                f"{ratio}. `modes` linearises with the exact tangent d(K(p) p)/dp; 'K held' is "
                "`modes(..., tangent=False)`, the engine's modes before the tangent. The "
                "simulated frequency: the explicit scheme started at rest on the mode shape "
                f"with amplitude 1e-6, dt = T/{self.per_period} of that mode, {self.periods} "
                "periods, a line through the zero crossings of the modal coordinate "
                "phi^T M (p - p0) (the scheme's own frequency error at this dt is "
                f"(omega dt)^2/24 = {fmt((2 * np.pi / self.per_period) ** 2 / 24)}).",
                "",
                md_table(
                    [
                        "curve",
                        "mode",
                        "omega, modes",
                        "omega, K held",
                        "omega, simulated",
                        "modes vs simulated",
                        "K held vs simulated",
                    ],
                    self.rows,
                ),
                "",
                "Newton's method in static_solve from the drawn shapes (ends fixed, radii "
                "constant): iterations and the relative residual |G^T (K(p) p - f)| after each; "
                "'order' is the smallest log(e_k+1/e_k)/log(e_k/e_k-1) over the residuals "
                "above round-off (2: quadratic).",
                "",
                md_table(["solve", "iterations", "residual per iteration", "order"], newton_rows),
            ]
        )

    def plot(self, outdir: Path) -> list[Path]:
        series = {
            label: (np.arange(1, len(h) + 1), np.array(h)) for label, (_, h) in self.newton.items()
        }
        return [
            semilogy(
                Path(outdir) / "tangent_newton.png",
                series,
                "Newton iteration",
                "relative residual",
                "static_solve: Newton on the exact tangent",
            )
        ]


def tangent_study(
    curves: Sequence[str] = ("thin", "fat"),
    n_modes: int = 3,
    per_period: int = 400,
    periods: int = 5,
) -> TangentStudy:
    """Frequencies of ``modes`` against the simulated ones; static_solve's iterations.

    Returns
    -------
    TangentStudy
    """
    scales = {"thin": 0.15, "fat": 1.0}
    material = TANGENT_MATERIAL
    rows, ratios, newton = [], {}, {}
    for name in curves:
        drawn = fat_curve(scales[name])
        eq = static_solve(drawn, material, constraints=CONSTRAINTS)
        newton[f"{name}, force-free"] = (eq.iterations, eq.history)
        loaded = static_solve(drawn, material, constraints=CONSTRAINTS, forces=[Gravity([0, -0.5])])
        newton[f"{name}, gravity (0, -0.5)"] = (loaded.iterations, loaded.history)
        curve = eq.curve
        ratios[name] = max_slope_ratio(curve)
        m = modes(curve, material, constraints=CONSTRAINTS, count=n_modes)
        held = modes(curve, material, constraints=CONSTRAINTS, count=n_modes, tangent=False)
        for k in range(n_modes):
            omega = float(m.frequencies[k])
            sim = simulated_frequency(curve, material, m.shapes[:, k], omega, per_period, periods)
            old = float(held.frequencies[k])
            rows.append(
                [name, k + 1, omega, old, sim, abs(omega - sim) / sim, abs(old - sim) / sim]
            )
    return TangentStudy(rows, ratios, int(per_period), int(periods), newton)


# -- 2. the second-order scheme ---------------------------------------------------------------
#: The schemes of the order study: label -> Simulation options.
SCHEMES = {
    "alpha, rho_inf = 1": {"scheme": "alpha", "rho_inf": 1.0},
    "alpha, rho_inf = 0.8": {"scheme": "alpha", "rho_inf": 0.8},
    "implicit (paper)": {"scheme": "implicit"},
    "explicit (paper)": {"scheme": "explicit"},
}

#: The settings of the stiff transient at dt = T / 160: label -> (options, deliberate),
#: ``deliberate`` for a run expected to be refused by the monitor.
TRANSIENT_RUNS = {
    "alpha, rho_inf = 1 (least dissipative)": ({"scheme": "alpha", "rho_inf": 1.0}, False),
    "alpha, rho_inf = 1, max_newton = 40": (
        {"scheme": "alpha", "rho_inf": 1.0, "max_newton": 40},
        False,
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
        fits = [fit_order(h, s) for s in self.spreads.values() if max(s) > ROUND_OFF]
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
            [c, *s, fit_order(1.0 / np.array(ne), s) if max(s) > ROUND_OFF else "round-off"]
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
            f"E(0) of T + U over one period (spreads below {ROUND_OFF:g} are round-off: not "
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
    finest) as :func:`relative_error` measures it."""
    start, period = release(curve)
    sim = Simulation(start, RELEASE_MATERIAL, constraints=CONSTRAINTS, dt=period / k,
                     **SCHEMES[scheme])  # fmt: skip
    ps, failure = [sim.state.p], None
    try:
        for state in sim.run(k // 2):
            ps.append(state.p)
    except SimulationError as exc:
        failure = str(exc)
    return relative_error(np.array(ps), ref[:: finest // k]), sim, failure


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
                errs.append(relative_error(ps, ref[:: finest // k]))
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


@functools.cache
def transient_fine_run(every: int = 2):
    """The stiff transient by the explicit scheme at dt = 1/(16 omega_max(0)), to T/2:
    ``(positions at the T/160 samples, omega_max trace (t, w), balance, steps, dt)``.

    omega_max is that of K (what bounds the explicit step), every ``every`` steps."""
    omega_1, omega_max, period = transient_setup()
    n_half = 80 * int(np.ceil(period / 160 * omega_max * 16))  # a multiple of the samples
    dt = period / 2 / n_half
    sim = Simulation(
        transient_curve(), TRANSIENT_MATERIAL, constraints=CONSTRAINTS, scheme="explicit", dt=dt
    )
    stride = n_half // 80
    ps, e0, worst = [sim.state.p], sim.state.energy, 0.0
    ts, ws = [], []
    for s in sim.run(n_half):
        worst = max(worst, abs(s.energy + s.dissipated - s.work - e0) / e0)
        if s.step % stride == 0:
            ps.append(s.p)
        if s.step % every == 0:
            m = modes(s.curve, TRANSIENT_MATERIAL, constraints=CONSTRAINTS, tangent=False)
            ts.append(s.time)
            ws.append(float(m.frequencies[-1]))
    return np.array(ps), (np.array(ts), np.array(ws)), worst, n_half, dt, sim.state.p.copy()


def transient_target(rtol: float | None, every: int) -> np.ndarray:
    """What the transient's runs are measured against: the DOP853 reference at ``rtol``, or
    for ``rtol=None`` (quick runs) the fine explicit run."""
    if rtol is None:
        return transient_fine_run(every)[0]
    return transient_reference(rtol)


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
        rows.append([label, relative_error(ps, ref), balance, newton, failure, sim.substeps])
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
        "fine_error": relative_error(fine, ref),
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


# -- 3. the monitor -----------------------------------------------------------------------------
class MonitorTally:
    """The monitor's verdicts over the report: every check of every run, per study.

    :meth:`section` counts, while a study runs, the checks the monitor makes
    (``Watch.problem``) and the steps it refuses; refusals inside :meth:`deliberate` (runs
    made to be refused) are counted apart.
    """

    def __init__(self):
        self.reset()

    def reset(self) -> None:
        """Forget every count (a new report run)."""
        self.counts: dict[str, list] = {}
        self.refusals: list[tuple[str, str]] = []
        self._key = None
        self._deliberate = False

    @contextmanager
    def section(self, key: str):
        original = Watch.problem
        tally = self

        def problem(watch, state):
            out = original(watch, state)
            counts = tally.counts.setdefault(tally._key, [0, 0, 0])
            counts[0] += 1
            if out is not None:
                counts[2 if tally._deliberate else 1] += 1
                if not tally._deliberate:
                    tally.refusals.append((tally._key, out))
            return out

        self._key = key
        self.counts.setdefault(key, [0, 0, 0])
        Watch.problem = problem
        try:
            yield
        finally:
            Watch.problem = original
            self._key = None

    @contextmanager
    def deliberate(self, flag: bool = True):
        old, self._deliberate = self._deliberate, bool(flag) or self._deliberate
        try:
            yield
        finally:
            self._deliberate = old

    def others(self, key: str) -> tuple[int, int]:
        """``(checks, refusals)`` of the studies other than ``key``."""
        rows = [v for k, v in self.counts.items() if k != key]
        return sum(r[0] for r in rows), sum(r[1] for r in rows)


#: The tally :func:`validation.report.run_studies` fills.
TALLY = MonitorTally()


@dataclass
class MonitorStudy:
    """The monitor on the stiff transient, and its verdicts over the whole report.

    Attributes
    ----------
    omega_max : float
        The transient's initial omega_max (modes).
    blowups : list
        ``[omega_max dt, refused at step, state kept, message, unmonitored balance / E(0),
        unmonitored max |p - p0| / extent, unmonitored steps]``.
    correct : list
        ``[run, dt, steps, refused, identical to the unmonitored run, error / motion,
        balance]``.
    tally : dict
        ``study -> [checks, refusals, deliberate refusals]`` of this report run (empty when
        the study runs outside the report).
    refusals : list
        ``(study, message)`` of refusals outside deliberate runs.
    """

    omega_max: float
    blowups: list
    correct: list
    tally: dict
    refusals: list
    rtol: float | None = 1e-12

    def blowup_step(self, factor: float) -> float:
        row = next(r for r in self.blowups if r[0] == factor)
        return float(row[1]) if row[2] else float("inf")

    def untouched(self, label: str) -> float:
        """Largest difference from the unmonitored run (inf if refused, nan if not run)."""
        row = next((r for r in self.correct if r[0] == label), None)
        if row is None:
            return float("nan")
        return float("inf") if row[3] else float(row[4])

    def refused_for_energy(self, label: str) -> float:
        """1 if the monitor refused run ``label`` for energy created in a step, else 0 (nan
        if not run)."""
        row = next((r for r in self.correct if r[0] == label), None)
        if row is None:
            return float("nan")
        return float(bool(row[3]) and "energy" in row[3])

    @property
    def other_checks(self) -> int:
        return sum(v[0] for k, v in self.tally.items() if k != "monitor")

    @property
    def other_refusals(self) -> int | None:
        if not self.other_checks:
            return None
        return sum(v[1] for k, v in self.tally.items() if k != "monitor")

    def t640_sentence(self) -> str:
        """What the monitor does with the explicit run at T/640."""
        row = next((r for r in self.correct if r[0] == "explicit, T/640"), None)
        if row is None:
            return ""
        if not row[3]:
            return "The explicit run at T/640 passes the monitor."
        return (
            f"The explicit run at T/640 is refused at {row[3].split(':')[0]}, in the whip of "
            f"the end where omega_max peaks: without the monitor it ends "
            f"{fmt(row[5])} of the motion from the reference with a balance error of "
            f"{fmt(row[6])} E(0) (the fine run: {fmt(self.correct[0][6])}). That is the "
            "monitor's documented per-step tolerance at work (5 % of the energy in play "
            "created in one step; `ddbsc.dynamics.monitor`), not a blow-up: the correct run "
            "is, on this measure, the fine run of the first row."
        )

    def to_markdown(self) -> str:
        blow = [
            [r[0], f"step {r[1]}" if r[1] else "no", r[2], r[3], r[4], r[5], r[6]]
            for r in self.blowups
        ]
        correct = [
            [r[0], r[1], r[2], "refused: " + r[3] if r[3] else "no", r[4], r[5], r[6]]
            for r in self.correct
        ]
        out = [
            "The stiff transient of section 12 (omega_max = "
            f"{fmt(self.omega_max)} at the start), with the monitor at its defaults "
            "(`ddbsc.dynamics.monitor.Monitor`: balance 0.2, per step 0.05, growth 1e4). "
            "**Explicit steps beyond the stability limit**, refused by the monitor; then the "
            "same run with `monitor=False` to T/2 (or until the engine stops it):",
            "",
            md_table(
                [
                    "omega_max dt",
                    "refused",
                    "last good state kept",
                    "message",
                    "unmonitored: balance / E(0)",
                    "max |p - p0| / extent",
                    "steps",
                ],
                blow,
            ),  # fmt: skip
            "",
            "**Correct runs**, with the monitor and without: refused?, the largest difference "
            "between the two runs' positions (0: untouched, bit for bit), the unmonitored "
            "run's error against "
            + (
                "the DOP853 reference of section 12"
                if self.rtol is not None
                else "the fine explicit run (a quick run: no DOP853 reference)"
            )
            + " and its balance max |E + dissipated - work - E(0)| / E(0), over half a "
            "period:",
            "",
            md_table(
                [
                    "run",
                    "dt",
                    "steps",
                    "refused",
                    "max |monitored - unmonitored|",
                    "error / motion",
                    "balance",
                ],
                correct,
            ),  # fmt: skip
            "",
            self.t640_sentence(),
            "",
        ]
        if self.tally:
            rows = [[k, *v] for k, v in self.tally.items()]
            out += [
                "**Every run of this report** is made with the monitor on at its defaults "
                "(no study turns it off, except the unmonitored comparisons above). The "
                "monitor's checks (one per step) and refusals per study in this run; "
                "'deliberate' are the runs made to be refused (the explicit steps beyond the "
                "stability limit here and at T/160 in section 12):",
                "",
                md_table(["study", "steps checked", "refused", "deliberate"], rows),
            ]
            others = [(k, m) for k, m in self.refusals if k != "monitor"]
            if others:
                out += ["", "Refused in the other studies: " + "; ".join(
                    f"{k}: {m}" for k, m in others[:5]) + "."]  # fmt: skip
        else:
            out += ["(The tally of the other studies is made only when the report runs them.)"]
        return "\n".join(out)

    def plot(self, outdir: Path) -> list[Path]:
        return []


def monitor_study(
    factors: Sequence[float] = (2.7, 5.0),
    rtol: float = 1e-12,
    alpha_t640: bool = True,
    every: int = 1,
) -> MonitorStudy:
    """The monitor on the stiff transient; see :class:`MonitorStudy`.

    Returns
    -------
    MonitorStudy
    """
    omega_1, omega_max, period = transient_setup()
    curve, extent = transient_curve(), 3.0

    def simulation(**kw):
        return Simulation(curve, TRANSIENT_MATERIAL, constraints=CONSTRAINTS, **kw)

    blowups = []
    for factor in factors:
        dt = factor / omega_max
        sim = simulation(scheme="explicit", dt=dt)
        before = sim.state
        step, message = 0, "not refused"
        with TALLY.deliberate():
            try:
                sim.step()
            except SimulationError as exc:
                step, message = exc.step, str(exc).split(": ", 1)[-1]
        kept = sim.state is before and np.array_equal(sim.state.p, curve.p)
        free = simulation(scheme="explicit", dt=dt, monitor=False)
        n = int(np.ceil(period / 2 / dt))
        e0, worst, grown, steps = free.state.energy, 0.0, 0.0, 0
        try:
            for s in free.run(n):
                worst = max(worst, abs(s.energy + s.dissipated - s.work - e0) / e0)
                grown = max(grown, float(np.abs(s.p - curve.p).max()) / extent)
                steps = s.step
        except SimulationError as exc:
            steps = f"{steps} (then: {failure_step(str(exc)).split(': ', 1)[-1]})"
        blowups.append([factor, step, kept, message, worst, grown, steps])

    ref = transient_target(rtol, every)
    fine, _, balance, n_half, dt, last = transient_fine_run(every)
    free = simulation(scheme="explicit", dt=dt, monitor=False)
    qs, _, free_worst = run_positions(free, n_half, n_half // 80)
    same = len(qs) == len(fine)
    diff = max(float(np.abs(qs - fine).max()), float(np.abs(free.state.p - last).max()))
    correct = [
        [
            "explicit, dt = 1/(16 omega_max(0))",
            dt,
            n_half,
            "",
            diff if same else float("inf"),
            relative_error(qs, ref),
            free_worst,
        ]
    ]
    cases = []
    cases.append(("explicit, T/640", {"scheme": "explicit"}, period / 640, 320))
    if alpha_t640:
        for rho in (1.0, 0.8):
            cases.append(
                (
                    f"alpha, rho_inf = {rho:g}, T/640",
                    {"scheme": "alpha", "rho_inf": rho},
                    period / 640,
                    320,
                )
            )
    for label, options, h, n in cases:
        stride = n // 80
        watched = simulation(dt=h, **options)
        ps, failure, worst = run_positions(watched, n, stride)
        free = simulation(dt=h, monitor=False, **options)
        qs, free_failure, free_worst = run_positions(free, n, stride)
        if failure:
            diff = float("inf")
            refused = failure_step(failure)
        else:
            diff = float(np.abs(ps - qs).max()) if len(ps) == len(qs) else float("inf")
            refused = ""
        correct.append([label, h, n, refused, diff, relative_error(qs, ref), free_worst])
    tally = {k: list(v) for k, v in TALLY.counts.items()}
    return MonitorStudy(omega_max, blowups, correct, tally, list(TALLY.refusals), rtol)


__all__ = [
    "TALLY",
    "MonitorStudy",
    "SchemeStudy",
    "TangentStudy",
    "monitor_study",
    "reference_solution",
    "scheme_study",
    "tangent_study",
]

"""Studies of the time integration: the rest state under eq. (23) (``docs/math.md``,
"Erratum 2"), the inertia term ("Erratum 3"), the implicit scheme's dissipation and the energy
balance of each scheme."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddbsc import ConstantRadii, FixEnds, Gravity, Material, Simulation, SimulationError
from ddbsc.assembly import Assembly, AssemblyPlan, default_grid
from ddbsc.dynamics.constraints import reduce
from ddbsc.dynamics.integrators import solve
from ddbsc.geometry.validity import StateCheck

from .common import bent_curve, fit_order, fmt, lines, loglog, md_table

#: Material of the energy studies: the test curve vibrates, nothing is stiff.
ENERGY_MATERIAL = Material(mu=1.0, gamma=0.0, alpha=1.0, beta=0.1)


def initial_velocity(n_disks: int) -> np.ndarray:
    """Transverse initial velocity ``y_i' = sin(i)`` of the energy studies, shape (3N,)."""
    v = np.zeros(3 * n_disks)
    v[1::3] = np.sin(np.arange(n_disks))
    return v


def radii_constraints(radii: str) -> list:
    """``FixEnds()`` plus ``ConstantRadii()`` for ``radii == "constant"``."""
    if radii not in ("constant", "free"):
        raise ValueError(f"radii must be 'constant' or 'free', got {radii!r}")
    return [FixEnds()] + ([ConstantRadii()] if radii == "constant" else [])


# -- erratum 2: the rest state under eq. (23) ----------------------------------------------------
def paper_eq23_run(curve, material: Material, constraints, dt: float, n_steps: int, sign: float):
    """Eq. (23) stepped literally, with ``sign * G^T M q0`` (printed: ``sign = -1``).

    Matrices at ``t + dt`` are taken as their values at ``t`` (the paper's simpler choice),
    no force; the last term is ``G^T int mu J^T s(t - dt)`` (``L = J G``).

    Returns
    -------
    ps : ndarray, shape (k + 1, 3N)
        Full coordinates ``p = G q + q0`` at every step, starting at rest (``q- = q``);
        ``k = n_steps`` unless the run failed.
    failure : str or None
        Why the run stopped early (a radius <= 0, the envelope lost, non-finite values).
    """
    red = reduce(tuple(constraints), curve)
    plan = AssemblyPlan(curve, material, default_grid(curve, material=material))
    validity = StateCheck(curve.knots, curve.degree)
    G, q0 = red.G, red.q0
    p = red.expand(red.project(curve.p))
    p_prev = p.copy()
    out = [p]
    for _ in range(int(n_steps)):
        asm = Assembly(plan, p)
        mq, dq, kq = (red.reduce_matrix(x) for x in (asm.M, asm.D, asm.K))
        q, q_prev = red.project(p), red.project(p_prev)
        gq = -(G.T @ (asm.K @ q0))
        last = G.T @ asm.mass_projection(plan.region_points(p_prev))
        a = 4.0 * mq + (2.0 * dt) * dq + (4.0 * dt**2) * kq
        b = 4.0 * dt**2 * gq + 8.0 * (mq @ q) - (3.0 * (mq @ q_prev) - 2.0 * dt * (dq @ q_prev))
        b += sign * (G.T @ (asm.M @ q0)) - last
        p_prev, p = p, red.expand(solve(a, b))
        out.append(p)
        failure = validity.problem(p)
        if failure:
            return np.array(out), f"step {len(out) - 1}: {failure}"
    return np.array(out), None


@dataclass
class RestStateStudy:
    """Largest displacement of a body put at rest, after ``n_steps`` steps.

    Attributes
    ----------
    n_steps : int
    dt : float
    rows : list of (label, first-step displacement, displacement after n_steps)
    """

    n_steps: int
    dt: float
    rows: list

    @property
    def engine_max(self) -> float:
        """Largest displacement over all engine runs."""
        return max(r[2] for r in self.rows if r[0].startswith("engine"))

    def first_step(self, label_start: str) -> float:
        """First-step displacement of the first row whose label starts with ``label_start``."""
        return next(r[1] for r in self.rows if r[0].startswith(label_start))

    def to_markdown(self) -> str:
        return "\n".join(
            [
                "A body at rest (`q- = q`), mu = 1, gamma = alpha = beta = 0, no force, "
                f"dt = {self.dt}; the largest coordinate change max |p_n - p_0| (curve size ~5). "
                "The literal rows step eq. (23) as printed, with the sign of G^T M q0 as given; "
                "the engine derives the reduced step from p = G q + q0.",
                "",
                md_table(["run", "after 1 step", f"after {self.n_steps} steps"], self.rows),
                "",
                "With the printed sign the rest state is pushed by -2 (4 M_q)^-1 G^T M q0 in the "
                "very first step, a jump of the size of the curve that here already makes a "
                "radius negative; with + G^T M q0, as in eq. (25), and in every engine run "
                "(both schemes, both inertia forms, with and without constraints) it stays at "
                "rest to round-off.",
            ]
        )

    def plot(self, outdir: Path) -> list[Path]:
        return []


def rest_state_sign(n_steps: int = 20, dt: float = 0.008) -> RestStateStudy:
    """The rest-state test of erratum 2 with the engine and with eq. (23) as printed.

    Returns
    -------
    RestStateStudy
    """
    curve = bent_curve()
    material = Material(mu=1.0)
    rows = []
    p0 = curve.p
    for cons_name, cons in (
        ("no constraint", []),
        ("FixEnds", [FixEnds()]),
        ("FixEnds + ConstantRadii", [FixEnds(), ConstantRadii()]),
    ):
        for scheme in ("implicit", "explicit"):
            for inertia in ("consistent", "paper"):
                sim = Simulation(
                    curve, material, constraints=cons, scheme=scheme, dt=dt, inertia=inertia
                )
                ps = [s.p for s in sim.run(n_steps)]
                rows.append(
                    [
                        f"engine {scheme}, inertia={inertia}, {cons_name}",
                        np.abs(ps[0] - p0).max(),
                        np.abs(ps[-1] - p0).max(),
                    ]
                )
    for sign, label in ((-1.0, "printed - G^T M q0"), (1.0, "corrected + G^T M q0")):
        ps, failure = paper_eq23_run(curve, material, [FixEnds()], dt, n_steps, sign)
        last = np.abs(ps[-1] - p0).max()
        rows.append(
            [
                f"eq. (23) literal, {label}, FixEnds",
                np.abs(ps[1] - p0).max(),
                last if failure is None else f"{fmt(last)}, then stopped at {failure}",
            ]
        )
    return RestStateStudy(n_steps=int(n_steps), dt=float(dt), rows=rows)


# -- erratum 3: the inertia term -------------------------------------------------------------
def energy_history(
    scheme: str,
    inertia: str,
    radii: str,
    dt: float,
    duration: float,
    material: Material = ENERGY_MATERIAL,
    forces: Sequence = (),
) -> dict:
    """Run the test curve from the initial velocity and record the energy bookkeeping.

    Returns
    -------
    dict
        ``"t", "T", "U", "dissipated", "work"`` arrays (including the initial state), and
        ``"failure"`` (the error message, or None).
    """
    curve = bent_curve()
    sim = Simulation(
        curve,
        material,
        constraints=radii_constraints(radii),
        forces=forces,
        scheme=scheme,
        dt=dt,
        inertia=inertia,
        velocity=initial_velocity(curve.n_disks),
    )
    states = [sim.state]
    failure = None
    try:
        for s in sim.run(round(duration / dt)):
            states.append(s)
    except SimulationError as exc:
        failure = str(exc)
    return {
        "t": np.array([s.time for s in states]),
        "T": np.array([s.kinetic for s in states]),
        "U": np.array([s.potential for s in states]),
        "dissipated": np.array([s.dissipated for s in states]),
        "work": np.array([s.work for s in states]),
        "failure": failure,
    }


@dataclass
class InertiaStudy:
    """Spread of ``T + U`` (gamma = 0, no force, explicit scheme) against dt.

    Attributes
    ----------
    dts : list of float
    duration : float
    spread : dict of (inertia, radii) to list of float
        ``(max - min) / E(0)`` of ``T + U`` over the run, one per dt.
    orders : dict of (inertia, radii) to float
    implicit : list of (inertia, radii, largest relative step increase, relative loss)
        The implicit scheme at ``implicit_dt`` over the same duration.
    implicit_dt : float
    """

    dts: list
    duration: float
    spread: dict
    orders: dict
    implicit: list
    implicit_dt: float

    def to_markdown(self) -> str:
        keys = list(self.spread)
        head = ["dt"] + [f"{i}, {r} radii" for i, r in keys]
        rows = [[dt] + [self.spread[k][j] for k in keys] for j, dt in enumerate(self.dts)]
        rows.append(["fitted order"] + [self.orders[k] for k in keys])
        rows.append(
            ["fitted order (last 3)"]
            + [fit_order(self.dts[-3:], self.spread[k][-3:]) for k in keys]
        )
        return "\n".join(
            [
                "Test curve (6 cubic disks), mu = 1, alpha = 1, beta = 0.1, gamma = 0, no force, "
                "ends fixed, transverse initial velocity; explicit scheme (24)/(25). Relative "
                f"spread (max - min) / E(0) of T + U over {self.duration} s. `paper` is the "
                "literal - int mu J^T s(t - dt) term, `consistent` the engine's default I p'.",
                "",
                md_table(head, rows),
                "",
                "The literal term stands for only half of I p' in the explicit scheme, so the "
                "scheme converges to another equation, which does not conserve T + U: its "
                "spread stalls at a nonzero limit as dt -> 0 (its fitted order is the slope of "
                "a curve flattening out), while with the consistent term it falls at second "
                "order.",
                "",
                f"Implicit scheme (22)/(23), same runs at dt = {self.implicit_dt}: the largest "
                "increase of T + U from one step to the next (relative to E(0); <= 0 means "
                "monotone dissipation) and the total relative loss.",
                "",
                md_table(
                    ["inertia", "radii", "largest step increase", "relative loss"], self.implicit
                ),
                "",
                self.monotone_sentence(),
            ]
        )

    def monotone_sentence(self) -> str:
        """Which implicit runs dissipated monotonically."""
        mono = [f"{i}/{r}" for i, r, inc, _ in self.implicit if inc <= 0]
        not_mono = [f"{i}/{r}" for i, r, inc, _ in self.implicit if inc > 0]
        out = "Monotone dissipation: " + (", ".join(mono) or "none") + "."
        if not_mono:
            out += (
                " Not monotone (T + U rose in some step): " + ", ".join(not_mono) + ". The "
                "consistent scheme is dissipative by construction; the literal term is not a "
                "consistent force, so nothing guarantees it."
            )
        return out

    def plot(self, outdir: Path) -> list[Path]:
        return [
            loglog(
                Path(outdir) / "inertia_energy.png",
                {f"{i}, {r} radii": (self.dts, s) for (i, r), s in self.spread.items()},
                "dt",
                "spread of T + U / E(0)",
                "Explicit scheme, gamma = 0: energy error against dt",
                slopes=(2,),
            )
        ]


def inertia_energy(
    dts: Sequence[float] = (2e-3, 1e-3, 5e-4, 2.5e-4, 1.25e-4),
    duration: float = 0.15,
    implicit_dt: float = 1e-3,
) -> InertiaStudy:
    """Energy conservation of the explicit scheme with the paper's and the consistent inertia.

    Returns
    -------
    InertiaStudy
    """
    spread, orders, implicit = {}, {}, []
    for inertia in ("paper", "consistent"):
        for radii in ("constant", "free"):
            vals = []
            for dt in dts:
                h = energy_history("explicit", inertia, radii, dt, duration)
                e = h["T"] + h["U"]
                vals.append(np.ptp(e) / e[0] if h["failure"] is None else np.nan)
            spread[(inertia, radii)] = vals
            orders[(inertia, radii)] = fit_order(dts, vals)
            h = energy_history("implicit", inertia, radii, implicit_dt, duration)
            e = h["T"] + h["U"]
            implicit.append([inertia, radii, np.diff(e).max() / e[0], (e[0] - e[-1]) / e[0]])
    return InertiaStudy(
        dts=list(dts),
        duration=duration,
        spread=spread,
        orders=orders,
        implicit=implicit,
        implicit_dt=implicit_dt,
    )


# -- energy balance ---------------------------------------------------------------------------
@dataclass
class EnergyBalanceStudy:
    """Drift of ``T + U + dissipated - work`` for each integrator, damped and loaded.

    Attributes
    ----------
    dts : list of float
    duration : float
    rows : list
        ``[scheme, inertia, radii, drift at dts[0], drift at dts[1], observed order]``;
        drift is ``max |B(t) - B(0)|`` over the run relative to the largest energy term.
    histories : dict
        ``(scheme, inertia, radii) -> (t, B(t) - B(0))`` at the finest dt, for the plot.
    """

    dts: list
    duration: float
    rows: list
    histories: dict

    def to_markdown(self) -> str:
        head = ["scheme", "inertia", "radii"] + [f"drift, dt = {dt}" for dt in self.dts]
        return "\n".join(
            [
                "Test curve, mu = 1, gamma = 0.5, alpha = 1, beta = 0.1, gravity-like load "
                f"g = (0, -2), ends fixed, transverse initial velocity, {self.duration} s. "
                "Balance B = T + U + dissipated - work (the engine's State bookkeeping); drift = "
                "max |B(t) - B(0)| / max(E(0), max T, max |work|, max dissipated).",
                "",
                md_table(head + ["observed order"], self.rows),
                "",
                "The implicit scheme is first order and dissipative: its numerical dissipation is "
                "not part of `dissipated`, so its drift is O(dt) by design; the consistent "
                "explicit scheme balances to O(dt^2); with the paper's inertia term the balance "
                "does not converge (section 5).",
            ]
        )

    def plot(self, outdir: Path) -> list[Path]:
        return [
            lines(
                Path(outdir) / "energy_balance.png",
                {f"{s}, {i}, {r}": h for (s, i, r), h in self.histories.items()},
                "t",
                "B(t) - B(0)",
                f"Energy balance at dt = {self.dts[-1]}",
            )
        ]


def energy_balance(dts: Sequence[float] = (1e-3, 5e-4), duration: float = 0.2):
    """Energy balance of each integrator with damping and a force.

    Returns
    -------
    EnergyBalanceStudy
    """
    material = Material(mu=1.0, gamma=0.5, alpha=1.0, beta=0.1)
    forces = [Gravity([0.0, -2.0])]
    rows, histories = [], {}
    for scheme in ("explicit", "implicit"):
        for inertia in ("consistent", "paper"):
            for radii in ("constant", "free"):
                drifts = []
                for dt in dts:
                    h = energy_history(scheme, inertia, radii, dt, duration, material, forces)
                    b = h["T"] + h["U"] + h["dissipated"] - h["work"]
                    scale = max(b[0], h["T"].max(), np.abs(h["work"]).max(), h["dissipated"].max())
                    drifts.append(np.abs(b - b[0]).max() / scale)
                histories[(scheme, inertia, radii)] = (h["t"], b - b[0])
                rows.append([scheme, inertia, radii] + drifts + [fit_order(dts, drifts)])
    return EnergyBalanceStudy(dts=list(dts), duration=duration, rows=rows, histories=histories)

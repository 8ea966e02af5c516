"""Section "table1": Table 1 of the paper, Experiments 1 (free radii) and 2 (constant radii).

The paper does not give the curve of Figure 2; :data:`TABLE1_DISKS` is a horizontal
7-disk cubic stroke in pixel-like units. The load ``f = [0, -1e5, 0]`` of Table 1 is read as
the distributed force ``Distributed([0, -1e5])`` per unit parameter area (the paper calls it a
"uniform distributed force" and Figure 2 a "gravity-like force"; with uniform ``mu = 30`` it is
the same as ``Gravity([0, -1e5 / 30])``). A distributed force on the region is a 2-vector, so
the third entry can only be a generalized force on a radius (``docs/math.md``, "Erratum 4"); it
is 0, so under that reading it adds nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddbsc import (
    ConstantRadii,
    DiskBSpline,
    Distributed,
    FixEnds,
    Material,
    Simulation,
    SimulationError,
    static_solve,
)
from ddbsc.assembly import default_grid

from ..common import fmt, grid_label, lines, md_table

#: Control disks of the Table 1 runs: x from 0 to 600, y = 0, radii 20-40.
TABLE1_DISKS = np.column_stack(
    [np.linspace(0.0, 600.0, 7), np.zeros(7), [20.0, 30.0, 40.0, 40.0, 40.0, 30.0, 20.0]]
)


#: Table 1: mu, gamma, alpha, beta.
TABLE1_MATERIAL = Material(mu=30.0, gamma=10.0, alpha=40.0, beta=10.0)


TABLE1_DT = 0.008


TABLE1_LOAD = (0.0, -1e5)


def table1_curve() -> DiskBSpline:
    """The curve of the Table 1 runs (:data:`TABLE1_DISKS`, cubic, clamped uniform knots)."""
    return DiskBSpline(TABLE1_DISKS, degree=3)


@dataclass
class Run:
    """One experiment's history.

    Attributes
    ----------
    name : str
    t : ndarray
    deflection : ndarray
        ``y(0.5, t) - y(0.5, 0)`` of the skeleton.
    radius_change : ndarray
        ``max_i |r_i(t) - r_i(0)| / r_i(0)``.
    radii : ndarray, shape (len(t), N)
        The control radii ``r_i(t)``.
    failure : str or None
        The engine's message if the run stopped early.
    """

    name: str
    t: np.ndarray
    deflection: np.ndarray
    radius_change: np.ndarray
    radii: np.ndarray
    failure: str | None

    def time_to(self, level: float) -> float | None:
        """First time the relative radius change reaches ``level`` (None if never)."""
        i = np.flatnonzero(self.radius_change >= level)
        return float(self.t[i[0]]) if i.size else None


@dataclass
class Table1Study:
    """Experiments 1 and 2 of Table 1.

    Attributes
    ----------
    runs : dict of str to Run
        ``"free"`` (Experiment 1) and ``"constant"`` (Experiment 2).
    static_deflection : float
        Midpoint deflection of the constant-radii equilibrium (``static_solve``).
    n_steps : int
        Steps asked for.
    scheme : str
    """

    runs: dict
    static_deflection: float
    n_steps: int
    scheme: str

    def to_markdown(self) -> str:
        rows = []
        for key, label in (("free", "1: free radii"), ("constant", "2: ConstantRadii")):
            r = self.runs[key]
            rows.append(
                [
                    label,
                    f"{r.t[-1]:.3f}",
                    len(r.t) - 1,
                    r.radius_change.max(),
                    r.time_to(0.1),
                    r.time_to(0.5),
                    r.deflection.min(),
                    r.deflection[-1],
                    "completed" if r.failure is None else r.failure,
                ]
            )
        head = [
            "experiment",
            "t reached",
            "steps",
            "max_i |r_i - r_i(0)| / r_i(0)",
            "t at 10 % radius change",
            "t at 50 %",
            "lowest midpoint deflection",
            "final deflection",
            "end of run",
        ]
        return "\n".join(
            [
                "mu = 30, gamma = 10, alpha = 40, beta = 10, dt = 0.008, both end disks' positions "
                f"fixed, {self.scheme} scheme (consistent inertia), default grid "
                f"({grid_label(default_grid(table1_curve()))}); curve: 7 cubic "
                "disks from (0, 0) to (600, 0), radii 20, 30, 40, 40, 40, 30, 20 (the paper does "
                "not give its curve). Load: Table 1's f = [0, -1e5, 0] is read as the distributed "
                "force `Distributed([0, -1e5])` per unit parameter area: the text calls it a "
                "'uniform distributed force' and Figure 2 a 'gravity-like force' (with uniform "
                "mu = 30 it equals `Gravity([0, -1e5 / 30])`); a distributed force on the region "
                "is a 2-vector, so the third entry can only be a generalized force on a radius, "
                "and it is 0. "
                f"{self.n_steps} steps asked for.",
                "",
                md_table(head, [[fmt(x) if x is not None else "never" for x in r] for r in rows]),
                "",
                "Free radii change under tension: the alpha22 energy, alpha22 r^2 per unit "
                "length for a constant radius, is smallest at r = 0, and a uniform load normal "
                "to the skeleton does not hold the width (its generalized force on r_i is "
                "zero). The radii also redistribute at once (the end radii grow, the middle "
                "ones shrink: the 10 % level is passed in the first steps). Experiment 1 "
                "therefore stops when the first radius reaches zero, at the time in the table; "
                "the engine detects it and reports the step. With ConstantRadii the curve sags "
                "and oscillates about the static equilibrium, "
                f"whose midpoint deflection (`static_solve`) is {fmt(self.static_deflection)}.",
            ]
        )

    def plot(self, outdir: Path) -> list[Path]:
        outdir = Path(outdir)
        runs = {f"{k} radii": r for k, r in self.runs.items()}
        return [
            lines(
                outdir / "table1_deflection.png",
                {k: (r.t, r.deflection) for k, r in runs.items()}
                | {
                    "static, constant radii": (
                        self.runs["constant"].t[[0, -1]],
                        [self.static_deflection] * 2,
                    )
                },
                "t",
                "midpoint deflection y(0.5, t) - y(0.5, 0)",
                "Table 1, Experiments 1 and 2: midpoint deflection",
            ),
            lines(
                outdir / "table1_radii.png",
                {k: (r.t, r.radius_change) for k, r in runs.items()},
                "t",
                "max_i |r_i(t) - r_i(0)| / r_i(0)",
                "Table 1: relative change of the control radii",
            ),
            lines(
                outdir / "table1_free_radii.png",
                {
                    f"r_{i}": (self.runs["free"].t, self.runs["free"].radii[:, i])
                    for i in range(self.runs["free"].radii.shape[1])
                },
                "t",
                "control radius r_i(t)",
                "Experiment 1 (free radii): r_i(t) until the run stops (r_i = r_6-i)",
            ),
        ]


def run_experiment(radii: str, n_steps: int, scheme: str = "implicit") -> Run:
    """Experiment 1 (``radii="free"``) or 2 (``"constant"``) for ``n_steps`` steps.

    Stops early, keeping the history, when the engine raises :class:`SimulationError`.
    """
    curve = table1_curve()
    cons = [FixEnds()] + ([ConstantRadii()] if radii == "constant" else [])
    sim = Simulation(
        curve,
        TABLE1_MATERIAL,
        constraints=cons,
        forces=[Distributed(list(TABLE1_LOAD))],
        scheme=scheme,
        dt=TABLE1_DT,
    )
    first, ders = curve.basis(np.array(0.5), 0)
    idx = 3 * (int(first) + np.arange(curve.degree + 1)) + 1
    w = ders[0]
    r0 = curve.p[2::3]
    y0 = float(w @ curve.p[idx])
    t, defl, dr, history = [0.0], [0.0], [0.0], [r0]
    failure = None
    try:
        for s in sim.run(n_steps):
            t.append(s.time)
            defl.append(float(w @ s.p[idx]) - y0)
            dr.append(float(np.max(np.abs(s.p[2::3] - r0) / r0)))
            history.append(s.p[2::3])
    except SimulationError as exc:
        failure = str(exc)
    name = "Experiment 1 (free radii)" if radii == "free" else "Experiment 2 (constant radii)"
    return Run(name, np.array(t), np.array(defl), np.array(dr), np.array(history), failure)


def table1(n_steps: int = 1000, scheme: str = "implicit") -> Table1Study:
    """Run Experiments 1 and 2 of Table 1.

    Returns
    -------
    Table1Study
    """
    curve = table1_curve()
    eq = static_solve(
        curve,
        TABLE1_MATERIAL,
        constraints=[FixEnds(), ConstantRadii()],
        forces=[Distributed(list(TABLE1_LOAD))],
    )
    static = float(eq.curve.skeleton(0.5)[1] - curve.skeleton(0.5)[1])
    runs = {r: run_experiment(r, n_steps, scheme) for r in ("free", "constant")}
    return Table1Study(runs=runs, static_deflection=static, n_steps=int(n_steps), scheme=scheme)

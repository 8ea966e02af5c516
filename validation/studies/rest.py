"""Section "rest": the sign of ``G^T M q0`` in eq. (23) (``docs/math.md``, "Erratum 2"): a body
put at rest, stepped by every engine scheme and by eq. (23) as printed and corrected.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddbsc import ConstantRadii, FixEnds, Material, Simulation
from ddbsc.assembly import Assembly, AssemblyPlan, default_grid
from ddbsc.dynamics.constraints import reduce
from ddbsc.dynamics.integrators import solve
from ddbsc.geometry.validity import StateCheck

from ..common import bent_curve, fmt, md_table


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

"""Section "rest_elastica": the same cantilever under a dead tip load ``P L^2 / EI = 1, 3, 10``
by :func:`ddbsc.static_solve`, against the elastica ``EI theta'' + P cos(theta) = 0``
(:func:`validation.references.elastica_reference`, ``scipy.integrate.solve_bvp``);
convergence in the number of disks.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ddbsc import (
    DiskBSpline,
    Material,
    PointForce,
    SimulationError,
    static_solve,
)

from ..common import (
    _figure,
    _labels,
    _save,
    clamp,
    fit_order,
    fmt,
    loglog,
    md_table,
    straight_strand,
)
from ..references import elastica_reference


def engine_equilibrium(rest: DiskBSpline, material: Material, forces) -> tuple[DiskBSpline, int]:
    """The clamped rod's equilibrium under ``forces`` by :func:`ddbsc.static_solve`, from
    the straight rod itself (``rest="initial"``, default tolerance and iterations).

    Newton from the straight rod would stretch it far out of shape under these loads;
    ``static_solve`` then raises the load in steps of its own choosing (its docstring).

    Returns
    -------
    curve : DiskBSpline
        The equilibrium.
    iterations : int
        Newton iterations of ``static_solve``, every one of its load steps included.
    """
    eq = static_solve(rest, material, constraints=clamp(), forces=forces, rest="initial")
    return eq.curve, eq.iterations


def direct_attempt(rest: DiskBSpline, material: Material, forces) -> str:
    """``static_solve`` from the straight rod itself (rest="initial", default iterations):
    ``"converged in k iterations (t s)"`` or the engine's error."""
    t0 = time.perf_counter()
    try:
        _, iterations = engine_equilibrium(rest, material, forces)
    except SimulationError as err:
        return f"fails ({time.perf_counter() - t0:.1f} s): {str(err).split(';')[0]}"
    return f"converged in {iterations} iterations ({time.perf_counter() - t0:.1f} s)"


@dataclass
class ElasticaStudy:
    """Large deflection of the clamped rod under a dead tip load against the elastica.

    Attributes
    ----------
    loads : list of float
        ``P L^2 / EI``.
    disks : list of int
    errors : dict of float to list of float
        Per load, ``|tip - tip_elastica| / L`` per disk count.
    tips : dict of float to (float, float)
        The elastica's tip ``(x, y) / L`` per load, and its tip angle in degrees in
        ``angles``.
    angles : dict of float to float
    orders : dict of float to float
        Fitted slope of ``log error`` against ``log disks`` per load.
    iterations : dict of (float, int) to int
        static_solve's Newton iterations from the straight rod.
    direct : dict of float to str
        static_solve from the straight rod, at ``direct_disks`` disks (empty if not run).
    report_disks : int
        The disk count of the claim.
    shapes : dict of float to (ndarray, ndarray)
        The engine's skeleton (shape (201, 2)) at the most disks, and the elastica's
        (shape (m, 2)), per load.
    ea, radius : float
    """

    loads: list
    disks: list
    errors: dict
    tips: dict
    angles: dict
    orders: dict
    iterations: dict
    direct: dict
    report_disks: int
    direct_disks: int
    ea: float
    radius: float
    shapes: dict = field(default_factory=dict)

    def error_at(self, disks: int | None = None) -> float:
        """Largest tip error over the loads at ``disks`` (default :attr:`report_disks`)."""
        i = self.disks.index(self.report_disks if disks is None else disks)
        return float(max(e[i] for e in self.errors.values()))

    def to_markdown(self) -> str:
        head = ["P L^2 / EI", "elastica tip (x, y) / L", "tip angle (deg)"]
        head += [f"{n} disks" for n in self.disks] + ["fitted slope"]
        rows = [
            [
                fmt(a),
                f"({self.tips[a][0]:.6f}, {self.tips[a][1]:.6f})",
                self.angles[a],
                *self.errors[a],
                self.orders[a],
            ]
            for a in self.loads
        ]
        lines = [
            f"The clamped rod of section 1 (Greville disks, radius {fmt(self.radius)}, "
            f"EA L^2 / EI = {fmt(self.ea)}: nearly inextensible) under a dead vertical tip "
            "load P (`PointForce(1, 0, [0, -P])`), solved by the engine's `static_solve` with "
            "the straight rod as rest shape. Reference: the inextensible elastica "
            "EI theta'' + P cos(theta) = 0, theta(0) = 0, theta'(L) = 0, with x' = cos(theta), "
            "y' = -sin(theta), solved here by `scipy.integrate.solve_bvp` (tol 1e-10). "
            "Tip position error |tip - tip_elastica| / L:",
            "",
            md_table(head, rows),
            "",
            f"At {self.report_disks} disks the largest error is {fmt(self.error_at())}. The "
            "fitted slope is that of log error against log disks over all the disk counts. "
            "Where the error stops falling it has reached the rod's extensibility "
            f"(axial strain about P / EA, at most {fmt(max(self.loads) / self.ea)} here), "
            "which the inextensible elastica leaves out.",
            "",
            "How the engine gets there: `static_solve` from the straight rod with "
            '`rest="initial"` (`engine_equilibrium`). Its first Newton step would stretch the '
            "rod far out of shape under these loads (at P L^2 / EI = 10 the linear step "
            "makes an edge of the control polygon five times as long), so it raises the load in "
            "steps of its own: each step's tangent predictor may stretch no edge by more than "
            "a quarter, its corrector must contract, and the tangent carries the stretch "
            "term's axial force linearised along the last step (a mixed Newton step: the "
            "axial force of a trial shape that has turned is a spurious stretch); it "
            "converges in "
            f"{min(self.iterations.values())} to {max(self.iterations.values())} Newton "
            "iterations in all, over every disk count and load.",
        ]
        if self.direct:
            lines += [
                "",
                f"`static_solve` from the straight rod itself, {self.direct_disks} disks:",
                "",
                md_table(["P L^2 / EI", "result"], [[fmt(a), t] for a, t in self.direct.items()]),
            ]
        return "\n".join(lines)

    def plot(self, outdir: Path) -> list[Path]:
        outdir = Path(outdir)
        conv = loglog(
            outdir / "rest_elastica_convergence.png",
            {
                f"P L^2/EI = {fmt(a)} (slope {self.orders[a]:.2f})": (self.disks, self.errors[a])
                for a in self.loads
            },
            "disks",
            "|tip - tip_elastica| / L",
            "Elastica: tip error against the number of disks",
        )
        paths = [conv]
        if self.shapes:
            fig, ax = _figure()
            for a in self.loads:
                engine, ref = self.shapes[a]
                ax.plot(ref[:, 0], ref[:, 1], "k-", lw=2.5, alpha=0.35)
                ax.plot(engine[:, 0], engine[:, 1], "--", label=f"engine, P L^2/EI = {fmt(a)}")
            ax.plot([], [], "k-", lw=2.5, alpha=0.35, label="elastica (solve_bvp)")
            ax.set_aspect("equal")
            _labels(ax, "x / L", "y / L", f"Elastica shapes, {max(self.disks)} disks")
            paths.append(_save(fig, ax, outdir / "rest_elastica_shapes.png"))
        return paths


def elastica(
    loads: Sequence[float] = (1.0, 3.0, 10.0),
    disks: Sequence[int] = (6, 8, 12, 16, 24, 32, 48),
    report_disks: int = 16,
    ea: float = 1e6,
    radius: float = 0.005,
    direct_disks: int | None = 16,
) -> ElasticaStudy:
    """Tip position under ``P L^2 / EI = loads`` against the elastica, per disk count.

    Parameters
    ----------
    ea : float
        ``EA L^2 / EI`` (``L = EI = 1``).
    direct_disks : int or None
        Also run ``static_solve`` from the straight rod at this disk count (None: skip; a
        failing attempt costs seconds).

    Returns
    -------
    ElasticaStudy
    """
    disks = sorted(int(n) for n in disks)
    if report_disks not in disks:
        raise ValueError(f"report_disks {report_disks} is not among disks {disks}")
    refs = {a: elastica_reference(a) for a in loads}
    errors = {a: [] for a in loads}
    iterations, shapes, direct = {}, {}, {}
    for n in disks:
        strand = straight_strand(n, 1.0, radius)
        mat = Material.rod(strand, mass=1.0, stretching=ea, bending=1.0)
        for a in loads:
            forces = [PointForce(1.0, 0.0, [0.0, -a])]
            curve, its = engine_equilibrium(strand, mat, forces)
            iterations[(a, n)] = its
            tip = curve.skeleton(1.0)
            ref = refs[a].y
            errors[a].append(float(np.hypot(tip[0] - ref[2, -1], tip[1] - ref[3, -1])))
            if n == disks[-1]:
                shapes[a] = (curve.skeleton(np.linspace(0, 1, 201)), ref[2:].T.copy())
            if direct_disks == n:
                direct[a] = direct_attempt(strand, mat, forces)
    return ElasticaStudy(
        loads=list(loads),
        disks=disks,
        errors=errors,
        tips={a: (float(r.y[2, -1]), float(r.y[3, -1])) for a, r in refs.items()},
        angles={a: float(np.degrees(r.y[0, -1])) for a, r in refs.items()},
        orders={a: fit_order(disks, errors[a]) for a in loads},
        iterations=iterations,
        direct=direct,
        report_disks=report_disks,
        direct_disks=direct_disks or 0,
        ea=ea,
        radius=radius,
        shapes=shapes,
    )

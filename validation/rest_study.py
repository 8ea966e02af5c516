"""Rest shapes against mechanics nobody here wrote (issue 13, "How well").

A straight clamped strand with ``rest="initial"`` and :meth:`ddbsc.Material.rod` densities
is a rod of given ``rho A``, ``EA`` and ``EI``. Three studies hold it to:

- :func:`euler_bernoulli`: small tip load and own weight against ``P L^3 / (3 EI)`` and
  ``q L^4 / (8 EI)``, the first three bending frequencies (picked by mode shape: axial modes
  lie between them) against ``(1.8751, 4.6941, 7.8548)^2 sqrt(EI / (rho A L^4))``; Greville
  disks and, for contrast, evenly spaced ones;
- :func:`elastica`: large deflection under a dead tip load ``P L^2 / EI = 1, 3, 10`` against
  the elastica ``EI theta'' + P cos(theta) = 0`` solved here by ``scipy.integrate.solve_bvp``;
  convergence in the number of disks;
- :func:`pyelastica_comparison`: the rod released from horizontal under gravity beside
  PyElastica's Cosserat rod (:func:`ddbsc.bench.pyelastica_cantilevers`), tip trajectory and
  settled shape, both against the gravity elastica.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.integrate import solve_bvp

from ddbsc import (
    ConstantRadii,
    DiskBSpline,
    FixDisks,
    Gravity,
    Material,
    PointForce,
    Simulation,
    SimulationError,
    modes,
    static_solve,
)
from ddbsc.geometry.bspline import clamped_uniform_knots

from .common import _figure, _labels, _save, fit_order, fmt, loglog, md_table

#: The cantilever constants of Euler-Bernoulli: beta_n L for n = 1, 2, 3.
BETA_L = np.array([1.8751, 4.6941, 7.8548])


def greville(n: int, degree: int = 3) -> np.ndarray:
    """Greville abscissae of the clamped uniform knots of ``n`` disks, shape (n,).

    Control points there reproduce the linear parameterisation ``c(u) = (L u, 0)`` exactly
    (unit-speed in u up to the factor L).
    """
    t = clamped_uniform_knots(n, degree)
    return np.array([t[i + 1 : i + degree + 1].mean() for i in range(n)])


def straight_strand(
    n: int, length: float = 1.0, radius: float = 0.005, spacing: str = "greville"
) -> DiskBSpline:
    """A straight cubic strand along +x from the origin, ``n`` disks of one radius.

    Parameters
    ----------
    spacing : {"greville", "even"}
        Disks at the Greville abscissae (uniform parameterisation) or evenly spaced
        (the parameter speed drops near the ends).
    """
    if spacing not in ("greville", "even"):
        raise ValueError(f"spacing must be 'greville' or 'even', got {spacing!r}")
    u = greville(n) if spacing == "greville" else np.linspace(0.0, 1.0, n)
    return DiskBSpline(np.c_[length * u, np.zeros(n), np.full(n, radius)])


def clamp() -> list:
    """Root clamped (position and direction: disks 0 and 1) and constant radii."""
    return [FixDisks([0, 1]), ConstantRadii()]


# -- 1. Euler-Bernoulli ------------------------------------------------------------------------
@dataclass
class EulerBernoulliStudy:
    """Small deflections and frequencies of a clamped rod against Euler-Bernoulli.

    Attributes
    ----------
    rows : list
        ``[spacing, disks, tip-load error, own-weight error, freq. error 1..3, mode indices]``
        (relative errors, signed).
    length, ei, ea, rho_a, radius, load : float
        The rod; ``load`` is ``P L^2 / EI`` of the tip load and ``q L^3 / EI`` of the weight.
    """

    rows: list
    length: float
    ei: float
    ea: float
    rho_a: float
    radius: float
    load: float

    def _select(self, spacing: str) -> list:
        return [r for r in self.rows if r[0] == spacing]

    def static_error(self, spacing: str = "greville", disks: int | None = None) -> float:
        """Largest |relative error| of tip deflection (tip load, own weight) at ``disks``
        (default: the fewest of the refinement)."""
        rows = self._select(spacing)
        row = rows[0] if disks is None else next(r for r in rows if r[1] == disks)
        return float(max(abs(row[2]), abs(row[3])))

    def frequency_error(self, spacing: str = "greville", disks: int | None = None) -> float:
        """Largest |relative error| of the three bending frequencies at ``disks`` (default:
        the most disks of the refinement)."""
        rows = self._select(spacing)
        row = rows[-1] if disks is None else next(r for r in rows if r[1] == disks)
        return float(np.abs(row[4:7]).max())

    def to_markdown(self) -> str:
        head = ["disks", "spacing", "tip load", "own weight", "omega_1", "omega_2", "omega_3"]
        head.append("bending modes among the lowest")
        rows = [[r[1], r[0], *r[2:7], ", ".join(str(i + 1) for i in r[7])] for r in self.rows]
        even = self._select("even")
        gre = self._select("greville")
        lines = [
            f"Straight cubic strand, length {fmt(self.length)}, radius {fmt(self.radius)}, "
            f"`Material.rod(mass={fmt(self.rho_a)}, stretching={fmt(self.ea)}, "
            f'bending={fmt(self.ei)})`, `rest="initial"`, clamped (`FixDisks([0, 1])`, '
            "`ConstantRadii()`). Signed relative errors of the tip deflection under a tip "
            f"load P (P L^2 / EI = {fmt(self.load)}) against P L^3 / (3 EI) and under its own "
            f"weight q (q L^3 / EI = {fmt(self.load)}, `Gravity`) against q L^4 / (8 EI) "
            "(`static_solve`), and of the first three bending frequencies (`modes`) against "
            "(1.8751, 4.6941, 7.8548)^2 sqrt(EI / (rho A L^4)). Bending modes are picked by "
            "their shape (more transverse than axial motion); with this EA the first axial "
            "mode lies between the second and third bending ones (the last column lists "
            "which of the lowest modes are bending).",
            "",
            md_table(head, rows),
            "",
        ]
        shared = sorted({r[1] for r in gre} & {r[1] for r in even})
        if shared:  # the comparison at the fewest disks both spacings ran
            n = shared[0]
            lines += [
                "With disks at the Greville abscissae the parameterisation is uniform and the "
                "static deflections are those of Euler-Bernoulli to round-off (a cubic "
                "B-spline holds the tip-load solution exactly, and the Galerkin solution of the "
                "weight is exact at the tip); the frequencies converge to a floor of about "
                f"{fmt(abs(gre[-1][4]))} (mode 1) to {fmt(abs(gre[-1][6]))} (mode 3): the "
                "size of the rotary inertia of the width (the region's mass sits at v r off the "
                "skeleton, a radius of gyration r / sqrt(3), which Euler-Bernoulli leaves out) "
                "and of the constants' five digits. **Evenly spaced disks converge "
                f"slowly**: at {n} disks the static error is {fmt(self.static_error('even', n))} "
                f"and the frequency error {fmt(self.frequency_error('even', n))}, against "
                f"{fmt(self.static_error('greville', n))} and "
                f"{fmt(self.frequency_error('greville', n))} with Greville disks"
                + (
                    f"; the even rows' fitted order is {fmt(self.even_order())}"
                    if np.isfinite(self.even_order())
                    else ""
                )
                + ": the parameter speed drops near the ends, and the rest shape's densities "
                "follow it, but the basis resolves the rod poorly there. Draw straight rods with "
                "Greville disks.",
            ]
        return "\n".join(lines)

    def even_order(self) -> float:
        """Fitted order of the even rows' static error against 1 / disks."""
        even = self._select("even")
        if len(even) < 3:
            return float("nan")
        return fit_order([1.0 / r[1] for r in even], [max(abs(r[2]), abs(r[3])) for r in even])

    def plot(self, outdir: Path) -> list[Path]:
        series = {}
        for spacing in ("greville", "even"):
            rows = self._select(spacing)
            if rows:
                n = [r[1] for r in rows]
                series[f"{spacing}: static deflection"] = (
                    n,
                    [max(abs(r[2]), abs(r[3])) for r in rows],
                )
                series[f"{spacing}: frequencies 1-3"] = (n, [np.abs(r[4:7]).max() for r in rows])
        return [
            loglog(
                Path(outdir) / "rest_euler_bernoulli.png",
                series,
                "disks",
                "largest |relative error|",
                "Clamped rod against Euler-Bernoulli: Greville and even disks",
            )
        ]


def _bending_modes(m, n: int, count: int = 3) -> np.ndarray:
    """Indices of the first ``count`` modes whose y motion exceeds their x motion."""
    shapes = m.shapes.reshape(n, 3, -1)
    transverse = (shapes[:, 1] ** 2).sum(axis=0)
    axial = (shapes[:, 0] ** 2).sum(axis=0)
    return np.flatnonzero(transverse > axial)[:count]


def euler_bernoulli(
    disks: Sequence[int] = (6, 8, 12, 16, 24, 32),
    even_disks: Sequence[int] = (8, 16, 32),
    length: float = 1.0,
    ei: float = 2.0,
    ea: float = 1e3,
    rho_a: float = 0.5,
    radius: float = 0.005,
    load: float = 1e-5,
) -> EulerBernoulliStudy:
    """Tip load, own weight and frequencies of a clamped rod (Greville and even disks).

    Parameters
    ----------
    disks, even_disks : sequence of int
        Disk counts of the Greville rows and of the evenly spaced rows.
    load : float
        ``P L^2 / EI`` of the tip load and ``q L^3 / EI`` of the weight (small: linear).

    Returns
    -------
    EulerBernoulliStudy
    """
    p = load * ei / length**2
    q = load * ei / length**3
    exact = BETA_L**2 * np.sqrt(ei / (rho_a * length**4))
    rows = []
    for spacing, counts in (("greville", disks), ("even", even_disks)):
        for n in counts:
            strand = straight_strand(n, length, radius, spacing)
            mat = Material.rod(strand, mass=rho_a, stretching=ea, bending=ei)
            tip = static_solve(
                strand,
                mat,
                constraints=clamp(),
                forces=[PointForce(1.0, 0.0, [0, -p])],
                rest="initial",
            ).curve.skeleton(1.0)
            sag = static_solve(
                strand,
                mat,
                constraints=clamp(),
                forces=[Gravity([0, -q / rho_a])],
                rest="initial",
            ).curve.skeleton(1.0)
            m = modes(strand, mat, constraints=clamp(), rest="initial")
            bend = _bending_modes(m, n)
            freq = np.full(3, np.nan)
            freq[: bend.size] = m.frequencies[bend]
            rows.append(
                [
                    spacing,
                    n,
                    -tip[1] / (p * length**3 / (3 * ei)) - 1.0,
                    -sag[1] / (q * length**4 / (8 * ei)) - 1.0,
                    *(freq / exact - 1.0),
                    [int(i) for i in bend],
                ]
            )
    return EulerBernoulliStudy(rows, length, ei, ea, rho_a, radius, load)


# -- 2. the elastica -------------------------------------------------------------------------
def elastica_reference(
    load: float, length: float = 1.0, distributed: bool = False, tol: float = 1e-10
):
    """The inextensible elastica of a cantilever under a dead vertical load, by solve_bvp.

    ``theta`` is the tangent's angle below +x, ``x' = cos(theta)``, ``y' = -sin(theta)``:
    under a tip load P, ``EI theta'' + P cos(theta) = 0``; under a distributed load q (own
    weight), ``EI theta'' + q (L - s) cos(theta) = 0``; ``theta(0) = 0``, ``theta'(L) = 0``,
    ``x(0) = y(0) = 0``. ``load`` is ``P L^2 / EI`` or ``q L^3 / EI``; the load is raised in
    five steps, each solution the next one's guess.

    Returns
    -------
    scipy.integrate._bvp.BVPResult
        ``sol.x`` the arc lengths, ``sol.y`` shape (4, m): theta, theta', x, y.
    """

    def bc(ya, yb):
        return np.array([ya[0], yb[1], ya[2], ya[3]])

    s = np.linspace(0.0, length, 201)
    guess = np.zeros((4, s.size))
    guess[2] = s
    sol = None
    for a in np.linspace(0.0, load, 6)[1:]:

        def rhs(s, y, a=a):
            weight = (length - s) / length if distributed else 1.0
            return np.vstack(
                [y[1], -a / length**2 * weight * np.cos(y[0]), np.cos(y[0]), -np.sin(y[0])]
            )

        sol = solve_bvp(rhs, bc, s, guess, tol=tol, max_nodes=200_000)
        if not sol.success:  # pragma: no cover - the elastica is smooth
            raise RuntimeError(f"solve_bvp failed at load {a}: {sol.message}")
        s, guess = sol.x, sol.y
    return sol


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


# -- 3. against PyElastica -------------------------------------------------------------------
#: The rod of the PyElastica comparison: SI units, a steel-like thin rod of aspect 100
#: (q L^3 / EI = 1.962 under gravity).
PE_ROD = {"length": 1.0, "radius": 0.01, "density": 1000.0, "youngs_modulus": 2e8}
GRAVITY = 9.81


def rod_constants(rod: dict = PE_ROD) -> dict:
    """``rho_a, ea, ei`` of a solid round rod ``{length, radius, density, youngs_modulus}``."""
    r = rod["radius"]
    area, second = np.pi * r**2, np.pi * r**4 / 4.0
    return {
        "rho_a": rod["density"] * area,
        "ea": rod["youngs_modulus"] * area,
        "ei": rod["youngs_modulus"] * second,
    }


@dataclass
class PyElasticaStudy:
    """The rod released from horizontal under gravity: ddbsc beside PyElastica.

    Attributes
    ----------
    version : str or None
        PyElastica's version; None if it is not installed (nothing else is then set).
    rows : list
        ``[code, discretisation, max trajectory difference / L (against the finest
        PyElastica), settled-tip error against the elastica / L, wall s]``.
    trajectories : dict of str to ndarray
        Per run label, shape (k, 3): t, tip x, tip y over ``duration``.
    settled : dict of str to ndarray
        Per run label, the settled centreline, shape (m, 2); ``"elastica"`` the reference.
    settled_errors : dict of str to float
        Settled-tip error against the gravity elastica / L per run label.
    trajectory_difference : float
        Largest |tip_ddbsc - tip_PyElastica| / L over ``duration``, against the run of the
        most elements.
    settled_difference : float
        |settled tip ddbsc - settled tip PyElastica (most elements)| / L.
    """

    version: str | None
    rows: list = field(default_factory=list)
    trajectories: dict = field(default_factory=dict)
    settled: dict = field(default_factory=dict)
    settled_errors: dict = field(default_factory=dict)
    trajectory_difference: float | None = None
    settled_difference: float | None = None
    pe_order: float | None = None
    ddbsc_label: str = ""
    params: dict = field(default_factory=dict)

    def to_markdown(self) -> str:
        if self.version is None:
            return 'PyElastica is not installed (`pip install "ddbsc[bench]"`): not run.'
        p = self.params
        lines = [
            f"A rod of length {fmt(p['length'])} m, radius {fmt(p['radius'])} m, density "
            f"{fmt(p['density'])} kg/m^3, E = {fmt(p['youngs_modulus'])} Pa (rho A = "
            f"{fmt(p['rho_a'])}, EA = {fmt(p['ea'])}, EI = {fmt(p['ei'])}; q L^3 / EI = "
            f"{fmt(p['rho_a'] * GRAVITY / p['ei'])}), clamped at x = 0, released at rest from "
            f"horizontal under gravity 9.81. ddbsc: {p['ddbsc']}. PyElastica "
            f"{self.version}: `CosseratRod.straight_rod`, `OneEndFixedBC` (node 0 and the first "
            f"director), `GravityForces`, `PositionVerlet` at dt = {fmt(p['pe_dt'])} "
            "(`ddbsc.bench.pyelastica_cantilevers`). Both damp the velocity at the same rate: "
            f"PyElastica's `AnalyticalLinearDamper(uniform_damping_constant=c)`, ddbsc's "
            f"`damping = c rho A`; c = {fmt(p['damping'])} s^-1 for the trajectory over "
            f"{fmt(p['duration'])} s, c = {fmt(p['settle_damping'])} s^-1 (near critical) for "
            f"{fmt(p['settle'])} s for the settled shape, which is compared with the gravity "
            "elastica EI theta'' + q (L - s) cos(theta) = 0 (`solve_bvp`).",
            "",
            md_table(
                [
                    "code",
                    "discretisation",
                    "trajectory diff. / L",
                    "settled tip error / L",
                    "wall (s)",
                ],
                self.rows,
            ),
            "",
            f"The tip trajectories of ddbsc and of PyElastica at its finest grid differ by at "
            f"most {fmt(self.trajectory_difference)} L over {fmt(p['duration'])} s, the settled "
            f"tips by {fmt(self.settled_difference)} L. ddbsc's settled tip is "
            f"{fmt(self.settled_errors[self.ddbsc_label])} L from the elastica. Most of the "
            "difference is PyElastica's: its clamp fixes the director of the whole first "
            "element, and its bending couples live at the element junctions, so its rod bends "
            "as if clamped about half an element further out; its settled tip moves toward "
            "the elastica at first order in the element length",
        ]
        if self.pe_order is not None:
            lines[-1] += f" (fitted order {fmt(self.pe_order)})"
        lines[-1] += (
            ". Its shear and rotary inertia matter at (r / L)^2 = "
            f"{fmt((p['radius'] / p['length']) ** 2)} only. The trajectory difference follows "
            "from the same stiffer clamp: PyElastica's rod swings a little less far and a "
            "little faster."
        )
        return "\n".join(lines)

    def plot(self, outdir: Path) -> list[Path]:
        if self.version is None:
            return []
        outdir = Path(outdir)
        fig, ax = _figure()
        for label, tr in self.trajectories.items():
            style = "-" if label.startswith("ddbsc") else "--"
            ax.plot(tr[:, 0], tr[:, 2], style, label=f"{label}: tip y")
        _labels(ax, "t (s)", "tip y (m)", "Released from horizontal: tip trajectory")
        first = _save(fig, ax, outdir / "rest_pyelastica_trajectory.png")
        fig, ax = _figure()
        for label, xy in self.settled.items():
            if label == "elastica":
                ax.plot(xy[:, 0], xy[:, 1], "k-", lw=3, alpha=0.3, label="elastica (solve_bvp)")
            else:
                ax.plot(xy[:, 0], xy[:, 1], "-" if label.startswith("ddbsc") else "--", label=label)
        ax.set_aspect("equal")
        _labels(ax, "x (m)", "y (m)", "Settled shape under gravity")
        second = _save(fig, ax, outdir / "rest_pyelastica_settled.png")
        return [first, second]


def _pyelastica_run(elements: int, dt: float, damping: float, duration: float, every: float):
    """Tip history (t, x, y) and final centreline of a PyElastica run, and its wall time."""
    from ddbsc.bench import pyelastica_cantilevers

    t0 = time.perf_counter()
    system, rods, stepper, dt = pyelastica_cantilevers(
        1,
        elements=elements,
        length=PE_ROD["length"],
        radius=PE_ROD["radius"],
        density=PE_ROD["density"],
        youngs_modulus=PE_ROD["youngs_modulus"],
        gravity=(0.0, -GRAVITY),
        dt=dt,
        damping={"uniform_damping_constant": damping},
    )
    rod, t = rods[0], 0.0
    stride = max(1, round(every / dt))
    history = [(0.0, *rod.position_collection[:2, -1])]
    for k in range(1, round(duration / dt) + 1):
        t = stepper.step(system, t, dt)
        if k % stride == 0:
            history.append((t, *rod.position_collection[:2, -1]))
    return np.array(history), rod.position_collection[:2].T.copy(), time.perf_counter() - t0


def _ddbsc_run(n: int, dt: float, damping: float, duration: float, every: float):
    """The same with ddbsc (alpha scheme, Greville disks, rest="initial")."""
    t0 = time.perf_counter()
    c = rod_constants()
    strand = straight_strand(n, PE_ROD["length"], PE_ROD["radius"])
    mat = Material.rod(
        strand, mass=c["rho_a"], stretching=c["ea"], bending=c["ei"], damping=damping * c["rho_a"]
    )
    sim = Simulation(
        strand,
        mat,
        constraints=clamp(),
        forces=[Gravity([0.0, -GRAVITY])],
        scheme="alpha",
        rho_inf=0.9,
        dt=dt,
        rest="initial",
    )
    stride = max(1, round(every / dt))
    history = [(0.0, *strand.skeleton(1.0))]
    state = sim.state
    for state in sim.run(round(duration / dt)):
        if state.step % stride == 0:
            history.append((state.time, *state.curve.skeleton(1.0)))
    shape = state.curve.skeleton(np.linspace(0.0, 1.0, 101))
    return np.array(history), shape, time.perf_counter() - t0


def pyelastica_comparison(
    elements: Sequence[int] = (25, 50, 100),
    disks: int = 16,
    duration: float = 1.0,
    settle: float = 1.5,
    damping: float = 2.0,
    settle_damping: float = 16.0,
    pe_dt: float = 1e-5,
    ddbsc_dt: float = 1e-3,
    every: float = 0.01,
) -> PyElasticaStudy:
    """The rod of :data:`PE_ROD` released from horizontal: ddbsc beside PyElastica.

    Parameters
    ----------
    elements : sequence of int
        PyElastica's element counts (the last, the finest, is the comparison's).
    disks : int
        ddbsc's Greville disks.
    duration, damping : float
        The trajectory run: simulated seconds and the velocity damping rate (1/s).
    settle, settle_damping : float
        The settling run (near-critical damping) for the settled shape.
    pe_dt, ddbsc_dt : float
        Time steps (PyElastica's explicit step is bound by the rod's radius: its shear and
        rotation modes need dt below about 3e-5 s here).

    Returns
    -------
    PyElasticaStudy
        ``version=None`` if PyElastica is not installed.
    """
    try:
        import elastica  # noqa: F401
    except ImportError:
        return PyElasticaStudy(version=None)
    from ddbsc.bench import pyelastica_version

    c = rod_constants()
    ref = elastica_reference(
        c["rho_a"] * GRAVITY * PE_ROD["length"] ** 3 / c["ei"], PE_ROD["length"], distributed=True
    )
    ref_tip = ref.y[2:, -1] * 1.0
    out = PyElasticaStudy(version=pyelastica_version())
    out.settled["elastica"] = ref.y[2:].T.copy()
    runs = []
    label = f"ddbsc {disks} disks"
    hist, _, wall = _ddbsc_run(disks, ddbsc_dt, damping, duration, every)
    _, shape, wall2 = _ddbsc_run(disks, ddbsc_dt, settle_damping, settle, every)
    out.ddbsc_label = label
    runs.append(
        (
            label,
            f"{disks} Greville disks, alpha rho_inf 0.9, dt {fmt(ddbsc_dt)}",
            hist,
            shape,
            wall + wall2,
        )
    )
    out.params["ddbsc"] = (
        f'{disks} cubic Greville disks, `Material.rod`, `rest="initial"`, `FixDisks([0, 1])`, '
        f"`ConstantRadii()`, generalized-alpha (rho_inf 0.9) at dt = {fmt(ddbsc_dt)}"
    )
    for m in elements:
        hist, shape, wall = _pyelastica_run(m, pe_dt, damping, duration, every)
        _, shape, wall2 = _pyelastica_run(m, pe_dt, settle_damping, settle, every)
        runs.append(
            (
                f"PyElastica {m} elements",
                f"{m} elements, dt {fmt(pe_dt)}",
                hist,
                shape,
                wall + wall2,
            )
        )
    finest = runs[-1][2]
    pe_errors = []
    for name, disc, hist, shape, wall in runs:
        k = min(len(hist), len(finest))
        diff = float(np.hypot(*(hist[:k, 1:] - finest[:k, 1:]).T).max()) / PE_ROD["length"]
        err = float(np.hypot(*(shape[-1] - ref_tip))) / PE_ROD["length"]
        out.trajectories[name] = hist
        out.settled[name] = shape
        out.settled_errors[name] = err
        out.rows.append([name, disc, diff if name != runs[-1][0] else None, err, wall])
        if name.startswith("PyElastica"):
            pe_errors.append(err)
    out.trajectory_difference = out.rows[0][2]
    out.settled_difference = float(np.hypot(*(runs[0][3][-1] - runs[-1][3][-1])))
    if len(elements) >= 2:
        out.pe_order = -fit_order(list(elements), pe_errors)
    out.params |= {
        **PE_ROD,
        **c,
        "pe_dt": pe_dt,
        "damping": damping,
        "settle_damping": settle_damping,
        "duration": duration,
        "settle": settle,
    }
    return out


__all__ = [
    "EulerBernoulliStudy",
    "ElasticaStudy",
    "PyElasticaStudy",
    "elastica",
    "elastica_reference",
    "engine_equilibrium",
    "euler_bernoulli",
    "pyelastica_comparison",
]

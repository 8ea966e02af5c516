"""Textbook physics a thin straight D-DBSC must reproduce (``docs/math.md``, "Analytic
benchmarks"): string and beam frequencies, the string's sag parabola, modal damping."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.linalg as sla

from ddbsc import (
    ConstantRadii,
    Distributed,
    FixDisks,
    FixEnds,
    Material,
    Simulation,
    modes,
    reduce,
    static_solve,
)
from ddbsc.assembly import default_grid, finite_difference_grid
from ddbsc.dynamics.integrators import solve

from .common import (
    fem_reference_module,
    fit_order,
    fmt,
    grid_label,
    lines,
    loglog,
    md_table,
    straight_curve,
)

#: Materials of the frequency study: (label, material).
MODE_CASES = (
    ("string (mu = alpha = 1, beta = 0)", Material(mu=1.0, alpha=1.0)),
    ("beam (mu = beta = 1, alpha = 0)", Material(mu=1.0, beta=1.0)),
    ("both (Table 1: mu = 30, alpha = 40, beta = 10)", Material(mu=30.0, alpha=40.0, beta=10.0)),
)


def exact_frequencies(material: Material, count: int = 3) -> np.ndarray:
    """``omega_n = sqrt((alpha (n pi)^2 + beta (n pi)^4) / mu)``, n = 1..count."""
    k = np.arange(1, count + 1) * np.pi
    a, b, mu = material.alpha11, material.beta11, material.mu
    return np.sqrt((a * k**2 + b * k**4) / mu)


def transverse_constraints(n_disks: int) -> list:
    """Pinned ends, constant radii and every x held: the transverse problem alone.

    On a thin straight curve the x and y motions decouple and have the same frequencies
    (every frequency appears twice); holding x removes the longitudinal copies without
    changing the transverse ones.
    """
    return [FixEnds(), ConstantRadii(), FixDisks(list(range(n_disks)), coords="x")]


def _reference_frequencies(curve, material, count: int) -> np.ndarray | None:
    fem_reference = fem_reference_module()
    if fem_reference is None:  # pragma: no cover - depends on the checkout
        return None
    a = fem_reference.assemble(curve, material)
    red = reduce(transverse_constraints(curve.n_disks), curve)
    kq, mq = red.reduce_matrix(a.K).toarray(), red.reduce_matrix(a.M).toarray()
    lam = sla.eigh(kq, mq, eigvals_only=True, subset_by_index=(0, count - 1))
    return np.sqrt(np.clip(lam, 0.0, None))


@dataclass
class ModeStudy:
    """Lowest transverse frequencies against the closed form.

    Attributes
    ----------
    rows : list
        ``[case, n_disks, grid label, omega_1..3, rel. error 1..3]``.
    max_error_default : float
        Largest relative error against the closed form at the engine's default grid (the
        Gauss rule of :func:`ddbsc.assembly.default_grid`).
    assembly_errors : dict of str to float
        Per engine grid (its row label without the disk count), the largest relative
        difference of its frequencies from the :mod:`fem_reference` ones on the same curve:
        the assembly's share of the error (empty without :mod:`fem_reference`).
    """

    rows: list
    max_error_default: float
    assembly_errors: dict = field(default_factory=dict)

    def to_markdown(self) -> str:
        head = ["case", "disks", "assembly", "omega_1", "omega_2", "omega_3"]
        head += ["rel. err 1", "rel. err 2", "rel. err 3"]
        return "\n".join(
            [
                "Thin straight cubic curve c(u) = (u, 0), u in [0, 1], radii 1e-4, pinned ends "
                "(FixEnds), ConstantRadii, x held (transverse problem only; see "
                "`transverse_constraints`). Closed form omega_n^2 = (alpha (n pi)^2 + "
                "beta (n pi)^4) / mu. `fem_reference` rows use the exact-quadrature matrices: "
                "their error is the B-spline (cubic Galerkin) discretisation alone. The engine "
                "rows add the assembly's error: at the default grid (Gauss, `default_grid`), at "
                "the FD default (`finite_difference_grid`, the paper's scheme, knot-aligned) and "
                "on a fine uniform FD grid (`grid=(nu, nv)`, the paper's section 6.1).",
                "",
                md_table(head, self.rows),
                "",
                *self._assembly_lines(),
            ]
        )

    def _assembly_lines(self) -> list[str]:
        if not self.assembly_errors:
            return []
        rows = [[k, v] for k, v in self.assembly_errors.items()]
        return [
            "The assembly's share: largest relative difference of the engine's three "
            "frequencies from the fem_reference ones, over the three materials and both disk "
            "counts:",
            "",
            md_table(["engine grid", "max abs(omega / omega_fem_reference - 1)"], rows),
        ]

    def plot(self, outdir: Path) -> list[Path]:
        return []


def mode_frequencies(
    n_disks: Sequence[int] = (12, 24),
    grids: Sequence = (None, "fd", (321, 21)),
    use_fem: bool = True,
    count: int = 3,
) -> ModeStudy:
    """Transverse frequencies of string, beam and both (engine and reference matrices).

    Parameters
    ----------
    grids : sequence of (nu, nv) or None
        Engine grids; None is :func:`ddbsc.assembly.default_grid` (the Gauss rule), ``"fd"``
        :func:`ddbsc.assembly.finite_difference_grid`.

    Returns
    -------
    ModeStudy
    """
    rows, worst, shares = [], 0.0, {}
    for label, material in MODE_CASES:
        exact = exact_frequencies(material, count)
        rows.append([label, "exact", "closed form", *exact, "", "", ""])
        for n in n_disks:
            curve = straight_curve(n)
            ref = _reference_frequencies(curve, material, count) if use_fem else None
            for grid in grids:
                g = _engine_grid(curve, grid)
                m = modes(curve, material, constraints=transverse_constraints(n), grid=g, count=3)
                err = m.frequencies / exact - 1.0
                kind = {None: " (default)", "fd": " (FD default)"}.get(grid, "")
                rows.append([label, n, f"engine {grid_label(g)}{kind}", *m.frequencies, *err])
                if grid is None:
                    worst = max(worst, float(np.abs(err).max()))
                if ref is not None:
                    key = {None: "default", "fd": "FD default"}.get(grid, grid_label(g))
                    diff = float(np.abs(m.frequencies / ref - 1.0).max())
                    shares[key] = max(shares.get(key, 0.0), diff)
            if ref is not None:
                rows.append([label, n, "fem_reference", *ref, *(ref / exact - 1.0)])
    return ModeStudy(rows=rows, max_error_default=worst, assembly_errors=shares)


def _engine_grid(curve, grid):
    """None: the default grid; ``"fd"``: the FD default; else the grid itself."""
    if grid is None:
        return default_grid(curve)
    if isinstance(grid, str):
        if grid != "fd":
            raise ValueError(f"grid must be None, 'fd' or a grid, got {grid!r}")
        return finite_difference_grid(curve)
    return grid


# -- the string's sag ------------------------------------------------------------------------
@dataclass
class SagStudy:
    """Static sag of a string under a uniform transverse load against the parabola.

    Attributes
    ----------
    grids : list of (nu, nv)
        The paper's uniform finite-difference grids (``grid=(nu, nv)``) of the refinement.
    errors : list of float
        ``max |y(u) - w(u)| / max |w|`` over 201 parameters.
    order : float
        Fitted order of ``errors`` against ``du``.
    reference_error : float or None
        The same with the exact-quadrature matrices and force of :mod:`fem_reference`.
    default_grid : str
        Label of :func:`ddbsc.assembly.default_grid`, the Gauss rule (see :func:`grid_label`).
    default_error : float
    fd_grid : str
        Label of :func:`ddbsc.assembly.finite_difference_grid` (the FD default).
    fd_error : float
    thin_radius : float
        The radius of the check of the error floor.
    thin_error : float
        The default grid's error on the same curve with radius ``thin_radius``.
    radius : float
    q, alpha : float
    """

    grids: list
    errors: list
    order: float
    reference_error: float | None
    default_grid: str
    default_error: float
    fd_grid: str
    fd_error: float
    thin_radius: float
    thin_error: float
    radius: float
    q: float
    alpha: float

    def to_markdown(self) -> str:
        rows = [[grid_label(g), e] for g, e in zip(self.grids, self.errors, strict=True)]
        rows.append(["fitted order (uniform FD grids)", self.order])
        rows.append([f"FD default {self.fd_grid}", self.fd_error])
        rows.append([f"**default {self.default_grid}**", self.default_error])
        if self.reference_error is not None:
            rows.append(["fem_reference matrices and force", self.reference_error])
        thin = f"default {self.default_grid}, radius {fmt(self.thin_radius)}"
        rows.append([thin, self.thin_error])
        return "\n".join(
            [
                f"String (beta = 0, alpha = {self.alpha}), 12 thin cubic disks (radius "
                f"{fmt(self.radius)}), pinned ends, ConstantRadii, uniform load "
                f"f = (0, -{self.q}) per unit parameter area (`Distributed`), solved with "
                "`static_solve`. Closed form w(u) = -q u (1 - u) / (2 alpha), which a cubic "
                "B-spline represents exactly. The uniform rows are the paper's finite-difference "
                "grid (`grid=(nu, nv)`), refined; the FD default is `finite_difference_grid`; "
                "the default is the Gauss rule (`default_grid`). Relative max error of y(u):",
                "",
                md_table(["assembly", "max |y - w| / max |w|"], rows),
                "",
                "The FD grids' error is the finite-difference assembly's. The Gauss default and "
                "the exact-quadrature matrices sit at a floor that is not the assembly's: the "
                "closed form is that of a string of zero width, and the last row (radius "
                f"{fmt(self.thin_radius)} instead of {fmt(self.radius)}) shows the floor "
                f"scaling by {fmt(self.default_error / self.thin_error)} for a factor "
                f"{fmt(self.radius / self.thin_radius)} in the radius, as r^2.",
            ]
        )

    def plot(self, outdir: Path) -> list[Path]:
        h = [1.0 / (nu - 1) for nu, _ in self.grids]
        return [
            loglog(
                Path(outdir) / "string_sag.png",
                {"engine": (h, self.errors)},
                "h = du",
                "max |y - w| / max |w|",
                "String sag against the parabola, the paper's uniform FD grid",
                slopes=(2,),
            )
        ]


def _sag_error(curve, y_of_u, q, alpha) -> float:
    u = np.linspace(*curve.domain, 201)
    w = -q * u * (1.0 - u) / (2.0 * alpha)
    return float(np.abs(y_of_u(u) - w).max() / np.abs(w).max())


def string_sag(
    nus: Sequence[int] = (41, 81, 161, 321),
    nv: int = 21,
    q: float = 1.0,
    alpha: float = 1.0,
    use_fem: bool = True,
    radius: float = 1e-4,
) -> SagStudy:
    """Static sag of a thin string under a uniform load, against ``q u (1 - u) / (2 alpha)``.

    Returns
    -------
    SagStudy
    """
    curve = straight_curve(12, radius=radius)
    material = Material(mu=1.0, alpha=alpha)
    cons = [FixEnds(), ConstantRadii()]
    load = [Distributed([0.0, -q])]

    def engine_error(grid, c=curve) -> float:
        eq = static_solve(c, material, constraints=cons, forces=load, grid=grid)
        return _sag_error(c, lambda u: eq.curve.skeleton(u)[:, 1], q, alpha)

    grids = [(int(nu), int(nv)) for nu in nus]
    errors = [engine_error(g) for g in grids]
    ref_err = None
    fem_reference = fem_reference_module(use_fem)
    if fem_reference is not None:
        # Thin straight string: K and f do not depend on p, one linear solve is exact.
        a = fem_reference.assemble(curve, material)
        f = fem_reference.distributed_force(curve, np.array([0.0, -q]))
        red = reduce(cons, curve)
        p = red.expand(solve(red.reduce_matrix(a.K), red.reduce_vector(f - a.K @ red.q0)))
        sol = curve.with_p(p)
        ref_err = _sag_error(curve, lambda u: sol.skeleton(u)[:, 1], q, alpha)
    g, fd = default_grid(curve), finite_difference_grid(curve)
    thin = straight_curve(12, radius=0.1 * radius)
    return SagStudy(
        grids=grids,
        errors=errors,
        order=fit_order([1.0 / (nu - 1) for nu, _ in grids], errors),
        reference_error=ref_err,
        default_grid=grid_label(g),
        default_error=engine_error(g),
        fd_grid=grid_label(fd),
        fd_error=engine_error(fd),
        thin_radius=0.1 * radius,
        thin_error=engine_error(default_grid(thin), thin),
        radius=radius,
        q=q,
        alpha=alpha,
    )


# -- modal damping ---------------------------------------------------------------------------
@dataclass
class DampingStudy:
    """Damping ratio of the first string mode measured from a simulated free decay.

    Attributes
    ----------
    gamma, mu, omega_exact : float
    zeta_exact : float
        ``gamma / (2 mu omega_1)`` with the closed-form ``omega_1``.
    rows : list
        ``[scheme, dt, measured omega_d, measured decay rate, measured zeta, rel. error]``.
    histories : dict
        ``scheme -> (t, y(0.5, t))``.
    grid : str
        Label of the engine's grid (the default, :func:`ddbsc.assembly.default_grid`).
    """

    gamma: float
    mu: float
    omega_exact: float
    zeta_exact: float
    rows: list
    histories: dict
    grid: str = ""

    def zeta(self, scheme: str) -> float:
        """Measured damping ratio of ``scheme``."""
        return next(r[4] for r in self.rows if r[0] == scheme)

    def to_markdown(self) -> str:
        return "\n".join(
            [
                f"String (mu = {self.mu}, alpha = 1, gamma = {self.gamma}), 12 thin cubic disks, "
                f"pinned ends, ConstantRadii, default grid ({self.grid}), released from rest in "
                "its first mode shape (amplitude 0.01). The decay rate and damped frequency "
                "come from the peaks of y(0.5, t) (parabolic interpolation, log-linear fit); "
                "zeta = sigma / sqrt(omega_d^2 + sigma^2). Expected "
                f"zeta_1 = gamma / (2 mu omega_1) = {fmt(self.zeta_exact)} (omega_1 = pi).",
                "",
                md_table(
                    ["scheme", "dt", "omega_d", "sigma", "zeta", "rel. error of zeta"], self.rows
                ),
                "",
                "The explicit (central-difference) scheme adds no numerical damping; the implicit "
                "first-order scheme does, which shows up as extra damping.",
            ]
        )

    def plot(self, outdir: Path) -> list[Path]:
        return [
            lines(
                Path(outdir) / "modal_damping.png",
                {s: h for s, h in self.histories.items()},
                "t",
                "y(0.5, t)",
                "Free decay of the first string mode",
            )
        ]


def _peaks(t: np.ndarray, y: np.ndarray):
    """Interpolated local maxima ``(t_k, y_k)`` of a sampled signal."""
    i = np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:])) + 1
    a, b, c = y[i - 1], y[i], y[i + 1]
    off = 0.5 * (a - c) / (a - 2.0 * b + c)
    dt = t[1] - t[0]
    return t[i] + off * dt, b - 0.25 * (a - c) * off


def modal_damping(
    gamma: float = 0.2,
    dt: float = 1e-2,
    duration: float = 6.5,
    schemes: Sequence[str] = ("explicit", "implicit"),
) -> DampingStudy:
    """Measure the first mode's damping ratio from a free decay.

    Returns
    -------
    DampingStudy
    """
    n = 12
    curve = straight_curve(n)
    material = Material(mu=1.0, alpha=1.0, gamma=gamma)
    shape = modes(curve, material, constraints=transverse_constraints(n), count=1).shapes[:, 0]
    shape = shape / shape[1::3][np.argmax(np.abs(shape[1::3]))]  # +1 at the largest y
    start = curve.with_p(curve.p + 0.01 * shape)
    first, ders = curve.basis(np.array(0.5), 0)
    idx = 3 * (int(first) + np.arange(curve.degree + 1)) + 1
    weights = ders[0]
    omega = float(exact_frequencies(material, 1)[0])
    zeta_exact = gamma / (2.0 * material.mu * omega)
    rows, histories = [], {}
    for scheme in schemes:
        sim = Simulation(
            start, material, constraints=[FixEnds(), ConstantRadii()], scheme=scheme, dt=dt
        )
        ts, ys = [0.0], [float(weights @ start.p[idx])]
        for s in sim.run(round(duration / dt)):
            ts.append(s.time)
            ys.append(float(weights @ s.p[idx]))
        t, y = np.array(ts), np.array(ys)
        tp, yp = _peaks(t, y)
        sigma = -np.polyfit(tp, np.log(yp), 1)[0]
        omega_d = 2.0 * np.pi / np.mean(np.diff(tp))
        zeta = sigma / np.hypot(omega_d, sigma)
        rows.append([scheme, dt, omega_d, sigma, zeta, zeta / zeta_exact - 1.0])
        histories[scheme] = (t, y)
    return DampingStudy(
        gamma=gamma,
        mu=1.0,
        omega_exact=omega,
        zeta_exact=zeta_exact,
        rows=rows,
        histories=histories,
        grid=grid_label(default_grid(curve)),
    )

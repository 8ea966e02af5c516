"""Studies of the finite-difference assembly: engine against the quadrature reference, and
the paper's misprinted mixed-derivative stencil (``shared/notes/math.md``, erratum 1)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ddbsc import DiskBSpline, Material, assemble
from ddbsc.assembly import default_grid, difference_matrix

from .common import bent_curve, fit_order, fmt, full_material, loglog, md_table, relative_error

#: u-nodes of the refinement ladder; ``nv = (nu - 1) // 4 + 1`` so both spacings halve.
NU_LADDER = (21, 41, 81, 161, 321)
#: Grid of the stand-in reference when :mod:`fem_reference` is not importable.
FALLBACK_GRID = (641, 161)

TERMS = ("alpha11", "alpha22", "beta11", "beta12", "beta22")


def ladder(nus: Sequence[int]) -> list[tuple[int, int]]:
    """Grids ``(nu, nv)`` with ``nv - 1 = (nu - 1) / 4`` (at least 5 nodes)."""
    return [(int(nu), max(5, (int(nu) - 1) // 4 + 1)) for nu in nus]


def term_material(name: str) -> Material:
    """A material with the single stiffness density ``name`` equal to 1."""
    alpha = tuple(1.0 if name == n else 0.0 for n in TERMS[:2])
    beta = tuple(1.0 if name == n else 0.0 for n in TERMS[2:])
    return Material(mu=0.0, alpha=alpha, beta=beta)


def force_field(u, v, t=0.0):
    """The non-uniform test load ``f(u, v)`` of the force-vector comparison, shape (..., 2)."""
    u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
    return np.stack([np.cos(2.0 * u) + 0.3 * v, -1.0 + 0.5 * np.sin(3.0 * u) * v], axis=-1)


class Reference:
    """The target of the comparison: :mod:`fem_reference` at its defaults, or a fine engine grid.

    Attributes
    ----------
    name : str
        Human-readable description of the reference used.
    exact : bool
        True when :mod:`fem_reference` (exact-integrand quadrature) is used.
    """

    def __init__(self, use_fem: bool = True):
        self.fem = None
        if use_fem:
            try:
                import fem_reference
            except ImportError:  # pragma: no cover - depends on the checkout
                fem_reference = None
            self.fem = fem_reference
        self.exact = self.fem is not None
        if self.exact:
            self.name = (
                f"fem_reference (scikit-fem Gauss order {self.fem.DEFAULT_ORDER}, "
                f"refine {self.fem.DEFAULT_REFINE}, exact derivatives of J)"
            )
        else:
            self.name = (
                f"engine on the fine grid {FALLBACK_GRID} (fem_reference not used or not "
                "importable)"
            )

    def matrices(self, curve: DiskBSpline, material: Material) -> dict:
        """``{"M", "D", "K"}`` of the reference."""
        if self.exact:
            a = self.fem.assemble(curve, material)
        else:
            a = assemble(curve, material, grid=FALLBACK_GRID)
        return {"M": a.M, "D": a.D, "K": a.K}

    def force(self, curve: DiskBSpline) -> np.ndarray:
        if self.exact:
            return self.fem.distributed_force(curve, lambda u, v: force_field(u, v))
        return assemble(curve, Material(), grid=FALLBACK_GRID).distributed_force(force_field)

    def energy(self, curve: DiskBSpline, material: Material) -> float:
        if self.exact:
            return float(self.fem.energy(curve, material))
        return assemble(curve, material, grid=FALLBACK_GRID).potential_energy()

    def self_error(self, curve: DiskBSpline, material: Material) -> dict[str, float]:
        """Reference at its defaults against (order + 4, refine + 1): its own accuracy."""
        if not self.exact:
            return {}
        return self.fem.convergence(curve, material)


# -- engine against the reference ---------------------------------------------------------------
@dataclass
class AssemblyConvergence:
    """Relative errors of the engine's assembly against the reference over grid refinements.

    Attributes
    ----------
    grids : list of (nu, nv)
    h : list of float
        ``du`` relative to the domain length, ``1 / (nu - 1)``.
    errors : dict of str to list of float
        Keys ``"M", "D", "K", "f", "U"``: relative Frobenius error (matrices), 2-norm error
        (force vector) and relative error of the energy, one per grid.
    orders : dict of str to float
        Fitted slopes of ``log err`` against ``log h`` over all grids.
    tail_orders : dict of str to float
        The same over the last three grids (the asymptotic rate).
    term_errors, term_orders, term_tail_orders : dict
        The same per stiffness term (single-density materials), for each curve degree
        studied: ``term_errors[degree][term]``.
    default : dict
        ``{"grid": (nu, nv), "errors": {key: err}}`` at ``default_grid(curve)``.
    reference : str
    reference_self : dict of str to float
        The reference's own change under refinement (``fem_reference.convergence``).
    seconds : list of float
        Wall time of one engine ``assemble`` per grid, best of five (machine-dependent).
    """

    grids: list
    h: list
    errors: dict
    orders: dict
    tail_orders: dict
    term_errors: dict
    term_orders: dict
    term_tail_orders: dict
    default: dict
    reference: str
    reference_self: dict = field(default_factory=dict)
    seconds: list = field(default_factory=list)

    def to_markdown(self) -> str:
        keys = list(self.errors)
        ms = [1e3 * s for s in self.seconds] or [""] * len(self.grids)
        rows = [
            [f"{nu} x {nv}", h] + [self.errors[k][i] for k in keys] + [ms[i]]
            for i, ((nu, nv), h) in enumerate(zip(self.grids, self.h, strict=True))
        ]
        rows.append(["fitted order (all grids)", ""] + [self.orders[k] for k in keys] + [""])
        rows.append(["fitted order (last 3)", ""] + [self.tail_orders[k] for k in keys] + [""])
        g = self.default["grid"]
        rows.append(
            [f"**default grid {g[0]} x {g[1]}**", 1 / (g[0] - 1)]
            + [self.default["errors"][k] for k in keys]
            + [""]
        )
        out = [
            f"Reference: {self.reference}.",
            "",
            "Curve: 6 cubic disks (bent skeleton, radii 0.3-0.5), all seven densities distinct "
            "and nonzero. Errors are relative: Frobenius for M, D, K, 2-norm for the force "
            "vector of a non-uniform load f(u, v), absolute value for U = 1/2 p^T K p against the "
            "reference's U integrated directly from the derivatives of s.",
            "",
            md_table(["grid nu x nv", "h = du"] + keys + ["assemble (ms)"], rows),
        ]
        if self.reference_self:
            out += [
                "",
                "The reference's own change when its Gauss order goes +4 and its mesh is refined "
                "once more: "
                + ", ".join(f"{k} {fmt(v)}" for k, v in self.reference_self.items())
                + ".",
            ]
        d, e = self.default["errors"], self.errors
        i = next((j for j, g in enumerate(self.grids) if g == tuple(self.default["grid"])), None)
        out += [
            "",
            f"Default grid: {g[0]} x {g[1]} nodes (`default_grid`: at least "
            "`NODES_PER_SPAN` = 8 u-intervals per knot span, 81 at minimum, 21 across v) gives "
            f"M, D to {fmt(d['M'])}, K to {fmt(d['K'])} and the force vector to {fmt(d['f'])} "
            "(relative), well below 1 %"
            + (
                f"; the next grid ({self.grids[i + 1][0]} x {self.grids[i + 1][1]}) costs "
                f"{fmt(self.seconds[i + 1] / self.seconds[i])} times as much per assembly (and "
                "the assembly runs every time step) for errors "
                f"{fmt(e['M'][i] / e['M'][i + 1])} (M) and {fmt(e['K'][i] / e['K'][i + 1])} (K) "
                "times smaller"
                if i is not None and i + 1 < len(self.grids) and self.seconds
                else ""
            )
            + ". U's error follows K's; on the coarse grids the errors of the five terms partly "
            "cancel in U, so its fitted order is not meaningful there.",
        ]
        out += ["", "Per stiffness term (a material with only that density equal to 1):", ""]
        for degree, errs in self.term_errors.items():
            rows = [
                [t] + list(e) + [self.term_orders[degree][t], self.term_tail_orders[degree][t]]
                for t, e in errs.items()
            ]
            head = ["degree " + str(degree)] + [f"{nu}" for nu, _ in self.grids]
            out += [md_table(head + ["order", "order (last 3)"], rows), ""]
        return "\n".join(out)

    def plot(self, outdir: Path) -> list[Path]:
        outdir = Path(outdir)
        paths = [
            loglog(
                outdir / "assembly_convergence.png",
                {k: (self.h, e) for k, e in self.errors.items()},
                "h = du (relative)",
                "relative error vs reference",
                "Engine assembly against the quadrature reference",
                slopes=(1, 2),
            )
        ]
        for degree, errs in self.term_errors.items():
            paths.append(
                loglog(
                    outdir / f"assembly_terms_degree{degree}.png",
                    {t: (self.h, e) for t, e in errs.items()},
                    "h = du (relative)",
                    "relative error of the K term",
                    f"Stiffness terms, degree {degree}",
                    slopes=(1, 2),
                )
            )
        return paths


def _orders(h, errs: dict) -> tuple[dict, dict]:
    tail = slice(-3, None)
    return (
        {k: fit_order(h, e) for k, e in errs.items()},
        {k: fit_order(h[tail], e[tail]) for k, e in errs.items()},
    )


def engine_vs_reference(
    nus: Sequence[int] = NU_LADDER,
    degrees: Sequence[int] = (3, 4),
    use_fem: bool = True,
) -> AssemblyConvergence:
    """Relative errors of M, D, K, a distributed force and U against the reference.

    Parameters
    ----------
    nus : sequence of int
        u-nodes of the grids (see :func:`ladder`).
    degrees : sequence of int
        Curve degrees of the per-term study (the full-material study uses degree 3).
    use_fem : bool
        Use :mod:`fem_reference` if importable; otherwise a fine engine grid.

    Returns
    -------
    AssemblyConvergence
    """
    ref = Reference(use_fem)
    curve, material = bent_curve(3), full_material()
    grids = ladder(nus)
    h = [1.0 / (nu - 1) for nu, _ in grids]
    target = ref.matrices(curve, material)
    f_ref = ref.force(curve)
    u_ref = ref.energy(curve, material)

    def errors_at(grid) -> dict[str, float]:
        seconds = np.inf
        for _ in range(5):  # best of five: the machine may be busy
            t0 = time.perf_counter()
            a = assemble(curve, material, grid=grid)
            seconds = min(seconds, time.perf_counter() - t0)
        out = {k: relative_error(getattr(a, k), target[k]) for k in ("M", "D", "K")}
        out["f"] = relative_error(a.distributed_force(force_field), f_ref)
        out["U"] = abs(a.potential_energy() - u_ref) / abs(u_ref)
        return out, seconds

    per_grid, seconds = zip(*[errors_at(g) for g in grids], strict=True)
    errors = {k: [e[k] for e in per_grid] for k in per_grid[0]}
    orders, tail = _orders(h, errors)

    term_errors, term_orders, term_tail = {}, {}, {}
    for degree in degrees:
        c = bent_curve(degree)
        errs = {}
        for t in TERMS:
            m = term_material(t)
            kref = ref.matrices(c, m)["K"]
            errs[t] = [relative_error(assemble(c, m, grid=g).K, kref) for g in grids]
        term_errors[degree] = errs
        term_orders[degree], term_tail[degree] = _orders(h, errs)

    g = default_grid(curve)
    return AssemblyConvergence(
        grids=grids,
        h=h,
        errors=errors,
        orders=orders,
        tail_orders=tail,
        term_errors=term_errors,
        term_orders=term_orders,
        term_tail_orders=term_tail,
        default={"grid": g, "errors": errors_at(g)[0]},
        seconds=list(seconds),
        reference=ref.name,
        reference_self=ref.self_error(curve, material),
    )


# -- the misprinted mixed stencil ----------------------------------------------------------------
def jacobian_on_grid(curve: DiskBSpline, grid: tuple[int, int]):
    """Dense J at the nodes of a uniform grid.

    Returns
    -------
    J : ndarray, shape (nu, nv, 2, 3N)
    du, dv : float
    weights : ndarray, shape (nu, nv)
        Trapezoid weights, as in the engine.
    """
    nu, nv = grid
    u = np.linspace(*curve.domain, nu)
    v = np.linspace(-1.0, 1.0, nv)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    du, dv = u[1] - u[0], v[1] - v[0]
    wu, wv = np.full(nu, du), np.full(nv, dv)
    wu[[0, -1]] *= 0.5
    wv[[0, -1]] *= 0.5
    return curve.jacobian(uu, vv), du, dv, np.outer(wu, wv)


def mixed_derivative(jac: np.ndarray, du: float, dv: float, stencil: str = "central"):
    """``J_uv`` at every node, shape like ``jac`` (nu, nv, 2, m).

    Boundary nodes (first/last row or column) use the engine's tensor product of
    second-order one-sided first differences in both cases; interior nodes use

    - ``"central"``: ``(J(u+,v+) - J(u+,v-) - J(u-,v+) + J(u-,v-)) / (4 du dv)``;
    - ``"paper"``: eq. (21) as printed,
      ``(J(u+du,v+dv) - J(u-du,v) - J(u,v+dv) + J(u,v-dv)) / (4 du dv)``.
    """
    nu, nv = jac.shape[:2]
    d_u, d_v = difference_matrix(nu, du, 1), difference_matrix(nv, dv, 1)
    out = np.tensordot(d_u, jac, axes=(1, 0))  # difference along u
    out = np.moveaxis(np.tensordot(d_v, out, axes=(1, 1)), 0, 1)  # then along v
    if stencil == "paper":
        out[1:-1, 1:-1] = (jac[2:, 2:] - jac[:-2, 1:-1] - jac[1:-1, 2:] + jac[1:-1, :-2]) / (
            4.0 * du * dv
        )
    elif stencil != "central":
        raise ValueError(f"stencil must be 'central' or 'paper', got {stencil!r}")
    return out


def beta12_term(curve: DiskBSpline, grid, beta12: float = 1.0, stencil: str = "central"):
    """Dense ``sum_nodes w beta12 J_uv^T J_uv`` with the chosen stencil, shape (3N, 3N)."""
    jac, du, dv, w = jacobian_on_grid(curve, grid)
    juv = mixed_derivative(jac, du, dv, stencil)
    x = (juv * np.sqrt(beta12 * w)[:, :, None, None]).reshape(-1, juv.shape[-1])
    return x.T @ x


@dataclass
class StencilStudy:
    """The paper's mixed stencil against the correct one, both against the reference.

    Attributes
    ----------
    grids, h : as in :class:`AssemblyConvergence`
    term : dict of str to list of float
        Relative error of the beta12 term alone, keys ``"central"``, ``"paper"``.
    full_k : dict of str to list of float
        Relative error of the whole K (test material) with that beta12 term.
    orders : dict of str to float
        Fitted slopes of the full-K errors (negative: divergence).
    engine_check : float
        Largest relative difference between the dense central beta12 term and the
        engine's (same stencil, independent code path).
    reference : str
    """

    grids: list
    h: list
    term: dict
    full_k: dict
    orders: dict
    engine_check: float
    reference: str

    def to_markdown(self) -> str:
        rows = [
            [
                f"{nu} x {nv}",
                self.full_k["paper"][i],
                self.full_k["central"][i],
                self.term["paper"][i],
                self.term["central"][i],
            ]
            for i, (nu, nv) in enumerate(self.grids)
        ]
        rows.append(
            [
                "fitted order",
                self.orders["paper"],
                self.orders["central"],
                fit_order(self.h, self.term["paper"]),
                fit_order(self.h, self.term["central"]),
            ]
        )
        return "\n".join(
            [
                "The beta12 term assembled densely from `curve.jacobian` at the grid nodes "
                "with the stencil of eq. (21) as printed, and with the central one (both use "
                "the engine's one-sided differences on the boundary rows/columns and trapezoid "
                "weights); "
                f"reference: {self.reference}. Same curve and material as above.",
                "",
                md_table(
                    [
                        "grid",
                        "K, printed stencil",
                        "K, central stencil",
                        "beta12 term, printed",
                        "beta12 term, central",
                    ],
                    rows,
                ),
                "",
                "Check: the dense central beta12 term equals the engine's to "
                f"{fmt(self.engine_check)} (relative).",
                "math.md erratum 1 measured 0.03, 0.12, 0.54, 2.3, 9.5 (printed) against "
                "0.034, 0.0089, 0.0023, 0.0006, 0.00017 (central) on the same grids; the printed "
                "stencil approximates (2 du J_u - dv J_v) / (4 du dv), not J_uv, and diverges as "
                "the grid is refined.",
            ]
        )

    def plot(self, outdir: Path) -> list[Path]:
        return [
            loglog(
                Path(outdir) / "mixed_stencil.png",
                {
                    "K, printed stencil (eq. 21)": (self.h, self.full_k["paper"]),
                    "K, central stencil": (self.h, self.full_k["central"]),
                },
                "h = du (relative)",
                "relative error of K",
                "Mixed derivative: printed vs central stencil",
                slopes=(-2, 2),
            )
        ]


def misprinted_stencil(nus: Sequence[int] = NU_LADDER, use_fem: bool = True) -> StencilStudy:
    """Assemble K with the printed and the central mixed stencil; errors against the reference.

    Returns
    -------
    StencilStudy
    """
    ref = Reference(use_fem)
    curve, material = bent_curve(3), full_material()
    grids = ladder(nus)
    h = [1.0 / (nu - 1) for nu, _ in grids]
    k_ref = ref.matrices(curve, material)["K"]
    t_ref = ref.matrices(curve, term_material("beta12"))["K"]
    b12 = float(material.beta12)
    term = {"central": [], "paper": []}
    full = {"central": [], "paper": []}
    check = 0.0
    for g in grids:
        k_engine = assemble(curve, material, grid=g).K.toarray()
        central = beta12_term(curve, g, 1.0, "central")
        paper = beta12_term(curve, g, 1.0, "paper")
        engine_term = assemble(curve, term_material("beta12"), grid=g).K.toarray()
        check = max(check, relative_error(central, engine_term))
        for name, t in (("central", central), ("paper", paper)):
            term[name].append(relative_error(t, t_ref))
            full[name].append(relative_error(k_engine - b12 * engine_term + b12 * t, k_ref))
    return StencilStudy(
        grids=grids,
        h=h,
        term=term,
        full_k=full,
        orders={k: fit_order(h, v) for k, v in full.items()},
        engine_check=check,
        reference=ref.name,
    )

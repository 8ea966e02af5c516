"""Studies of the finite-difference assembly (the paper's scheme, section 6.1): the engine's
finite-difference grids against the quadrature reference, and the paper's misprinted
mixed-derivative stencil (``docs/math.md``, "Erratum 1").

The engine's default grid is the Gauss rule of :func:`ddbsc.assembly.default_grid`, studied in
:mod:`validation.gauss_study`; here the finite-difference grids are asked for explicitly
(``grid=(nu, nv)``, :meth:`Grid.knot_aligned`, :func:`finite_difference_grid`)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ddbsc import DiskBSpline, Material, assemble
from ddbsc.assembly import (
    DEFAULT_NV,
    MIN_INTERVALS,
    NODES_PER_SPAN,
    Grid,
    difference_matrix,
    finite_difference_grid,
)

from .common import (
    bent_curve,
    fem_reference_module,
    fit_order,
    fmt,
    full_material,
    grid_label,
    loglog,
    md_table,
    relative_error,
)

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
        self.fem = fem_reference_module(use_fem)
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
#: The two kinds of finite-difference grid of the study: the paper's (``grid=(nu, nv)``) and
#: the knot-aligned kind of :func:`finite_difference_grid`.
KINDS = ("uniform", "knot-aligned")


def n_spans(curve: DiskBSpline) -> int:
    """Number of nonempty knot spans of ``curve``."""
    return int(np.unique(curve.knots).size - 1)


def per_span_ladder(curve: DiskBSpline, nus: Sequence[int]) -> list[int]:
    """u-intervals per knot span giving about ``nu`` nodes: ``round((nu - 1) / spans)``.

    For the 3-span test curve and :data:`NU_LADDER`: 7, 13, 27, 53, 107 (24 ... 324 nodes).
    """
    return [max(4, round((int(nu) - 1) / n_spans(curve))) for nu in nus]


def study_grids(curve: DiskBSpline, nus: Sequence[int], kind: str) -> list[Grid]:
    """The refinement ladder of one ``kind`` (see :data:`KINDS`), nv as in :func:`ladder`."""
    pairs = ladder(nus)
    if kind == "uniform":
        return [Grid.uniform(curve.domain, nu, nv) for nu, nv in pairs]
    if kind == "knot-aligned":
        return [
            Grid.knot_aligned(curve.knots, m, nv)
            for m, (_, nv) in zip(per_span_ladder(curve, nus), pairs, strict=True)
        ]
    raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")


def relative_du(curve: DiskBSpline, grid: Grid) -> float:
    """``du`` of ``grid`` relative to the length of the curve's domain."""
    a, b = curve.domain
    return grid.du / (b - a)


def _per_span(grid: Grid) -> int:
    return grid.runs[0][1] - grid.runs[0][0] - 1


def short_label(grid: Grid) -> str:
    """Column header of the per-term tables: ``"81"`` or ``"84 (27/span)"``."""
    nu = grid.shape[0]
    return str(nu) if grid.spans is None else f"{nu} ({_per_span(grid)}/span)"


def long_label(grid: Grid) -> str:
    """Row label of the full-material tables: ``"81 x 21 uniform"``, ``"84 x 21 ... (27/span)"``."""
    label = grid_label(grid)
    return label if grid.spans is None else f"{label} ({_per_span(grid)}/span)"


@dataclass
class Ladder:
    """The engine against the reference on one kind of grid, refined step by step.

    Attributes
    ----------
    kind : str
        ``"uniform"`` or ``"knot-aligned"``.
    grids : list of (nu, nv)
        Grid shapes of the full-material study (degree 3).
    labels : list of str
        Their labels (:func:`long_label`).
    h : list of float
        ``du`` relative to the domain length.
    errors : dict of str to list of float
        Keys ``"M", "D", "K", "f", "U"``: relative Frobenius error (matrices), 2-norm error
        (force vector) and relative error of the energy, one per grid.
    orders : dict of str to float
        Fitted slopes of ``log err`` against ``log h`` over all grids.
    tail_orders : dict of str to float
        The same over the last three grids (the asymptotic rate).
    seconds : list of float
        Wall time of one engine ``assemble`` per grid, best of five (machine-dependent).
    term_heads : dict of int to list of str
        Per curve degree, the column headers (grids) of the per-term study; the knot-aligned
        grids depend on the degree's number of spans.
    term_h : dict of int to list of float
    term_errors, term_orders, term_tail_orders : dict
        The same as ``errors``, ``orders``, ``tail_orders`` per stiffness term
        (single-density materials), for each curve degree: ``term_errors[degree][term]``.
    """

    kind: str
    grids: list
    labels: list
    h: list
    errors: dict
    orders: dict
    tail_orders: dict
    seconds: list = field(default_factory=list)
    term_heads: dict = field(default_factory=dict)
    term_h: dict = field(default_factory=dict)
    term_errors: dict = field(default_factory=dict)
    term_orders: dict = field(default_factory=dict)
    term_tail_orders: dict = field(default_factory=dict)

    def index_of(self, shape) -> int | None:
        """Position of the grid of this shape in the ladder, or None."""
        return next((i for i, g in enumerate(self.grids) if g == tuple(shape)), None)

    def table(self, default: dict | None = None) -> str:
        """Markdown table of the full-material errors.

        ``default`` (the FD default of :class:`AssemblyConvergence`) marks its row when the
        FD default is on this ladder, and adds a row for it otherwise.
        """
        keys = list(self.errors)
        ms = [1e3 * s for s in self.seconds] or [""] * len(self.grids)
        at = None if default is None else self.index_of(default["grid"])
        rows = [
            [f"**{label} (FD default)**" if i == at else label, h]
            + [self.errors[k][i] for k in keys]
            + [ms[i]]
            for i, (label, h) in enumerate(zip(self.labels, self.h, strict=True))
        ]
        rows.append(["fitted order (all grids)", ""] + [self.orders[k] for k in keys] + [""])
        rows.append(["fitted order (last 3)", ""] + [self.tail_orders[k] for k in keys] + [""])
        if default is not None and at is None:
            rows.append(
                [f"**FD default {default['label']}**", default["h"]]
                + [default["errors"][k] for k in keys]
                + [""]
            )
        return md_table(["grid nu x nv", "h = du"] + keys + ["assemble (ms)"], rows)

    def term_table(self, degree: int) -> str:
        """Markdown table of the per-term errors of one curve degree."""
        errs = self.term_errors[degree]
        rows = [
            [t] + list(e) + [self.term_orders[degree][t], self.term_tail_orders[degree][t]]
            for t, e in errs.items()
        ]
        head = [f"degree {degree}, {self.kind}"] + list(self.term_heads[degree])
        return md_table(head + ["order", "order (last 3)"], rows)


def _where_below(a: Ladder, ea: Sequence[float], eu: Sequence[float]) -> str:
    """Where the knot-aligned errors ``ea`` are below the uniform ``eu`` (same positions)."""
    wins = [i for i in range(len(ea)) if ea[i] < eu[i]]
    if not wins:
        return "on none of these grids"
    if wins == list(range(wins[0], len(ea))):
        return f"from the {a.labels[wins[0]]} grid on" if wins[0] else "on every grid"
    return "on the grids " + ", ".join(a.labels[i] for i in wins)


@dataclass
class AssemblyConvergence:
    """Relative errors of the engine's finite-difference assembly against the reference over
    grid refinements, on the paper's uniform grid and on the knot-aligned grid of
    :func:`finite_difference_grid`.

    Attributes
    ----------
    ladders : dict of str to Ladder
        Keys :data:`KINDS`.
    fd_default : dict
        ``{"grid": (nu, nv), "label": str, "h": float, "per_span": int, "errors": {key: err}}``
        at ``finite_difference_grid(curve)`` (the FD default; the engine's default grid is
        the Gauss rule, :mod:`validation.gauss_study`).
    reference : str
    reference_self : dict of str to float
        The reference's own change under refinement (``fem_reference.convergence``).
    spans : int
        Knot spans of the degree-3 test curve.
    """

    ladders: dict
    fd_default: dict
    reference: str
    reference_self: dict = field(default_factory=dict)
    spans: int = 3

    @property
    def uniform(self) -> Ladder:
        return self.ladders["uniform"]

    @property
    def aligned(self) -> Ladder:
        return self.ladders["knot-aligned"]

    def _default_sentence(self) -> str:
        a, d = self.aligned, self.fd_default
        i = a.index_of(d["grid"])
        e = a.errors
        nxt = ""
        if i is not None and i + 1 < len(a.grids) and a.seconds:
            nxt = (
                f" The next grid ({a.grids[i + 1][0]} x {a.grids[i + 1][1]}) costs "
                f"{fmt(a.seconds[i + 1] / a.seconds[i])} times as much per assembly (and the "
                "assembly runs every time step) for errors "
                f"{fmt(e['M'][i] / e['M'][i + 1])} (M) and {fmt(e['K'][i] / e['K'][i + 1])} (K) "
                "times smaller."
            )
        where = "the row marked in the table" if i is not None else "its own row"
        return (
            f"The FD default, {d['label']}, is `finite_difference_grid`: the paper's scheme on "
            f"a knot-aligned grid with max(`NODES_PER_SPAN` = {NODES_PER_SPAN}, "
            f"ceil(`MIN_INTERVALS` = {MIN_INTERVALS} / spans)) u-intervals per knot span "
            f"({d['per_span']} for these {self.spans} spans) and `DEFAULT_NV` = {DEFAULT_NV} "
            f"nodes across v ({where}). Section 2 compares the Gauss default with it.{nxt} "
            "U's error follows K's (on the coarse uniform grids the errors of the five terms "
            "partly cancel in U, so its fitted order there is not meaningful)."
        )

    def _comparison(self) -> str:
        u, a = self.uniform, self.aligned
        out = ""
        t_u, t_a = u.term_tail_orders.get(3), a.term_tail_orders.get(3)
        if t_u and t_a:
            others = min(v for k, v in t_u.items() if k != "beta11")
            if t_u["beta11"] < 1.5 <= others and min(t_a.values()) >= 1.5:
                out += (
                    "In the per-term tables below, the cubic beta11 term is the only one that "
                    "converges at first order on the uniform grid, and it holds K there to first "
                    "order; on the knot-aligned grid every term is second order. The reason, "
                    'J_uu jumping at the knots of a cubic, is in `docs/math.md`, "Why the '
                    'knot-aligned grid is second order".'
                )
            else:
                out += (
                    "Cubic beta11 term, order on the last three grids: "
                    f"{fmt(t_u['beta11'])} uniform (other terms {fmt(others)} or better), "
                    f"{fmt(t_a['beta11'])} knot-aligned (every term {fmt(min(t_a.values()))} or "
                    "better)."
                )
            deg4 = [lad.term_tail_orders.get(4, {}).get("beta11") for lad in (u, a)]
            if None not in deg4 and min(deg4) >= 1.5:
                out += " With degree 4 (N_i''' continuous) beta11 is second order on both grids."
        where_k = _where_below(a, a.errors["K"], u.errors["K"])
        out += (" " if out else "") + "At about the same node count, the knot-aligned K error "
        out += "is below the uniform one "
        if t_u and t_a:
            be_u, be_a = u.term_errors[3]["beta11"], a.term_errors[3]["beta11"]
            where_b = _where_below(a, be_a, be_u)
            if where_b == where_k:
                out += f"{where_k}, and so is the cubic beta11 error alone"
            else:
                out += f"{where_k} (the cubic beta11 error {where_b})"
        else:
            out += where_k
        if where_k.startswith("from"):
            out += (
                ": on the coarser grids the uniform grid is ahead (its one-sided stencils sit at "
                "the two domain ends only, the knot-aligned grid's at every knot), but only the "
                "knot-aligned grid guarantees second order"
            )
        return out + "."

    def to_markdown(self) -> str:
        u, a = self.uniform, self.aligned
        out = [
            f"Reference: {self.reference}.",
            "",
            "Curve: 6 cubic disks (bent skeleton, radii 0.3-0.5, "
            f"{self.spans} knot spans), all seven densities distinct and nonzero. Errors are "
            "relative: Frobenius for M, D, K, 2-norm for the force vector of a non-uniform load "
            "f(u, v), absolute value for U = 1/2 p^T K p against the reference's U integrated "
            "directly from the derivatives of s. Both ladders use the same nv, nv - 1 = "
            "(nu - 1) / 4 of the uniform ladder, so both spacings halve.",
            "",
            "**Uniform grid** (section 6.1 as printed; `grid=(nu, nv)` = `Grid.uniform`): nu "
            "nodes over the whole domain.",
            "",
            u.table(),
            "",
            "**Knot-aligned grid** (`Grid.knot_aligned(knots, m, nv)`, the kind "
            "`finite_difference_grid` returns): m uniform u-intervals in each knot span, each "
            "interior knot present twice "
            "(once per side's polynomial piece), m = round((nu - 1) / spans) for about the node "
            "counts of the uniform ladder.",
            "",
            a.table(self.fd_default),
        ]
        if self.reference_self:
            out += [
                "",
                "The reference's own change when its Gauss order goes +4 and its mesh is refined "
                "once more: "
                + ", ".join(f"{k} {fmt(v)}" for k, v in self.reference_self.items())
                + ".",
            ]
        out += ["", self._default_sentence(), "", self._comparison()]
        if u.term_errors:
            out += ["", "Per stiffness term (a material with only that density equal to 1):", ""]
            for degree in u.term_errors:
                out += [u.term_table(degree), "", a.term_table(degree), ""]
        return "\n".join(out)

    def plot(self, outdir: Path) -> list[Path]:
        outdir = Path(outdir)
        paths = []
        for lad, suffix in ((self.uniform, ""), (self.aligned, "_aligned")):
            paths.append(
                loglog(
                    outdir / f"assembly_convergence{suffix}.png",
                    {k: (lad.h, e) for k, e in lad.errors.items()},
                    "h = du (relative)",
                    "relative error vs reference",
                    f"Engine assembly against the quadrature reference, {lad.kind} grid",
                    slopes=(1, 2),
                )
            )
            for degree, errs in lad.term_errors.items():
                paths.append(
                    loglog(
                        outdir / f"assembly_terms_degree{degree}{suffix}.png",
                        {t: (lad.term_h[degree], e) for t, e in errs.items()},
                        "h = du (relative)",
                        "relative error of the K term",
                        f"Stiffness terms, degree {degree}, {lad.kind} grid",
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
    """Relative errors of the finite-difference M, D, K, a distributed force and U against the
    reference.

    Both kinds of finite-difference grid (:data:`KINDS`) are refined: the uniform one with
    ``nus`` nodes along u, the knot-aligned one with :func:`per_span_ladder` intervals per
    span (about as many nodes); nv as in :func:`ladder`.

    Parameters
    ----------
    nus : sequence of int
        u-nodes of the uniform grids (see :func:`ladder`).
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

    # The reference of each (degree, term) serves both ladders.
    term_refs = {
        degree: {t: ref.matrices(bent_curve(degree), term_material(t))["K"] for t in TERMS}
        for degree in degrees
    }
    ladders = {}
    for kind in KINDS:
        grids = study_grids(curve, nus, kind)
        h = [relative_du(curve, g) for g in grids]
        per_grid, seconds = zip(*[errors_at(g) for g in grids], strict=True)
        errors = {k: [e[k] for e in per_grid] for k in per_grid[0]}
        orders, tail = _orders(h, errors)
        lad = Ladder(
            kind=kind,
            grids=[g.shape for g in grids],
            labels=[long_label(g) for g in grids],
            h=h,
            errors=errors,
            orders=orders,
            tail_orders=tail,
            seconds=list(seconds),
        )
        for degree in degrees:
            c = bent_curve(degree)
            c_grids = study_grids(c, nus, kind)
            errs = {
                t: [
                    relative_error(assemble(c, term_material(t), grid=g).K, term_refs[degree][t])
                    for g in c_grids
                ]
                for t in TERMS
            }
            lad.term_heads[degree] = [short_label(g) for g in c_grids]
            lad.term_h[degree] = [relative_du(c, g) for g in c_grids]
            lad.term_errors[degree] = errs
            lad.term_orders[degree], lad.term_tail_orders[degree] = _orders(
                lad.term_h[degree], errs
            )
        ladders[kind] = lad

    g = finite_difference_grid(curve)
    return AssemblyConvergence(
        ladders=ladders,
        fd_default={
            "grid": g.shape,
            "label": grid_label(g),
            "h": relative_du(curve, g),
            "per_span": _per_span(g),
            "errors": errors_at(g)[0],
        },
        reference=ref.name,
        reference_self=ref.self_error(curve, material),
        spans=n_spans(curve),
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
                "",
                "The printed stencil approximates (2 du J_u - dv J_v) / (4 du dv) + J_uv / 4, "
                "not J_uv: its beta12 term grows like h^-2. With the central stencil the beta12 "
                "term converges at second order; the whole K converges more slowly only "
                "because, on this uniform grid, its cubic beta11 term is first order (section "
                "1).",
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

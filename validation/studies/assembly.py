"""Section "assembly": the finite-difference assembly (the paper's scheme, section 6.1)
against the exact-integrand reference.

The engine's finite-difference grids (``grid=(nu, nv)``, :meth:`Grid.knot_aligned`,
:func:`finite_difference_grid`) over refinement ladders of the uniform and the knot-aligned
grid, against :class:`validation.references.Reference`, with fitted orders per matrix and per
stiffness term. The engine's default grid, the Gauss rule of
:func:`ddbsc.assembly.default_grid`, is :mod:`validation.studies.gauss`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ddbsc import DiskBSpline, assemble
from ddbsc.assembly import (
    DEFAULT_NV,
    MIN_INTERVALS,
    NODES_PER_SPAN,
    Grid,
    finite_difference_grid,
)

from ..common import (
    NU_LADDER,
    TERMS,
    bent_curve,
    fit_order,
    fmt,
    full_material,
    grid_label,
    ladder,
    loglog,
    md_table,
    n_spans,
    relative_error,
    term_material,
)
from ..references import Reference, force_field

# -- engine against the reference ---------------------------------------------------------------
#: The two kinds of finite-difference grid of the study: the paper's (``grid=(nu, nv)``) and
#: the knot-aligned kind of :func:`finite_difference_grid`.
KINDS = ("uniform", "knot-aligned")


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
        the Gauss rule, :mod:`validation.studies.gauss`).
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

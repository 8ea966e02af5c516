"""The paper's finite differences against quadrature on any curve (``ddbsc compare``).

The studies of :mod:`validation.studies.assembly` and :mod:`validation.studies.gauss` measure the
engine's integrations on the report's own curves; this module does the same for a curve and
a material that a user gives (the curves of a scene), with the same functions, so that on one
of the report's curves it gives the report's numbers:

- errors of M, D, K, the force vector of the test load
  :func:`validation.references.force_field` (f) and U = 1/2 p^T K p against the fine
  :mod:`fem_reference` assembly of :class:`validation.studies.gauss.FineReference` (the
  reference of the Gauss study), by :func:`validation.studies.gauss.engine_errors`, on the
  paper's uniform grid, the knot-aligned grid (``finite_difference_grid``, the FD default)
  and the Gauss default (``default_grid``), with the cost of one assembly (best of five,
  :func:`validation.studies.gauss.best_time`);
- the fitted order over a refinement ladder of each finite-difference kind
  (:func:`validation.studies.assembly.study_grids`, :func:`validation.common.fit_order`) and
  the geometric rate of the Gauss rules ``q = nv = 2 .. 7``
  (:func:`validation.studies.gauss.geometric_rate`);
- where in (u, v) the finite-difference integrand is wrong: the pointwise error of the
  stiffness energy density ``1/2 sum_t rho_t |D_t s|^2`` (D_t s by the engine's stencils
  against the exact derivatives of s), drawn on the region.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ddbsc import DiskBSpline, Material, assemble
from ddbsc.assembly import (
    DEFAULT_NV,
    Grid,
    default_grid,
    difference_matrix,
    finite_difference_grid,
)
from ddbsc.scenes.gridspec import describe

from .common import NU_LADDER, fit_order, fmt, grid_label, md_table, n_spans
from .references import sampled_envelope_ratio
from .studies.assembly import KINDS, relative_du, study_grids
from .studies.gauss import (
    QS,
    REFERENCE_REFINE,
    FineReference,
    best_time,
    engine_errors,
    geometric_rate,
)

#: Matrices, vectors and the energy compared.
KEYS = ("M", "D", "K", "f", "U")

#: Stiffness terms: density name and the derivative of s (index in ``curve.derivatives``).
_TERMS = (("alpha11", 1), ("alpha22", 2), ("beta11", 3), ("beta12", 4), ("beta22", 5))


def paper_grid(curve: DiskBSpline) -> Grid:
    """The paper's uniform grid at the node count of the FD default: ``Grid.uniform`` with
    as many nodes along u as ``finite_difference_grid(curve)`` and ``DEFAULT_NV`` across."""
    return Grid.uniform(curve.domain, finite_difference_grid(curve).shape[0], DEFAULT_NV)


def ladder_nus(curve: DiskBSpline, levels: int = 4) -> list[int]:
    """u-nodes of the refinement ladders: :data:`NU_LADDER` for a curve of a few spans (the
    assembly study's), else ``4, 8, 16, ... `` intervals per span."""
    spans = n_spans(curve)
    if spans <= 10:
        return list(NU_LADDER[:levels])
    return [spans * 4 * 2**k + 1 for k in range(levels)]


def energy_density(curve: DiskBSpline, material: Material, grid: Grid) -> dict[str, np.ndarray]:
    """The stiffness energy density at the nodes of a finite-difference grid, two ways.

    Returns
    -------
    dict
        ``"fd"`` and ``"exact"``: ``1/2 sum_t rho_t |D_t s|^2`` at the nodes, shape
        (nu, nv), with ``D_t s`` by the engine's difference stencils of ``grid`` (per run
        along u) and exactly (``curve.derivatives``; at a knot, the node of a run's end takes
        the piece on its side); ``"points"``: ``s`` at the nodes, shape (nu, nv, 2).
    """
    u, v = grid.u, grid.v
    uu, vv = np.meshgrid(u, v, indexing="ij")
    s = curve.evaluate(uu, vv)
    du_s = np.empty_like(s)
    duu_s = np.empty_like(s)
    for start, stop in grid.runs:
        n, h = stop - start, u[start + 1] - u[start]
        du_s[start:stop] = np.tensordot(difference_matrix(n, h, 1), s[start:stop], axes=(1, 0))
        duu_s[start:stop] = np.tensordot(difference_matrix(n, h, 2), s[start:stop], axes=(1, 0))
    dv = v[1] - v[0]
    d1v, d2v = difference_matrix(v.size, dv, 1), difference_matrix(v.size, dv, 2)
    dv_s = np.moveaxis(np.tensordot(d1v, s, axes=(1, 1)), 0, 1)
    dvv_s = np.moveaxis(np.tensordot(d2v, s, axes=(1, 1)), 0, 1)
    duv_s = np.moveaxis(np.tensordot(d1v, du_s, axes=(1, 1)), 0, 1)
    fd = {1: du_s, 2: dv_s, 3: duu_s, 4: duv_s, 5: dvv_s}
    ue = u.copy()
    lo, hi = curve.domain
    for _, stop in grid.runs[:-1]:  # a run's last node sits on a knot: the left piece
        ue[stop - 1] -= 1e-9 * (hi - lo)
    exact = curve.derivatives(*np.meshgrid(ue, v, indexing="ij"))
    out = {"fd": np.zeros(uu.shape), "exact": np.zeros(uu.shape), "points": s}
    for name, k in _TERMS:
        rho = np.broadcast_to(material.density(name, uu, vv), uu.shape)
        out["fd"] += 0.5 * rho * np.sum(fd[k] ** 2, axis=-1)
        out["exact"] += 0.5 * rho * np.sum(exact[..., k, :] ** 2, axis=-1)
    return out


@dataclass
class GridResult:
    """One grid of a comparison: its description, errors and cost."""

    name: str
    label: str
    grid: dict
    errors: dict
    seconds: float | None = None


@dataclass
class CurveComparison:
    """The engine's integrations of one curve against the fine reference.

    Attributes
    ----------
    name : str
    n_disks, degree, spans : int
    envelope : float
        ``max |r'| / |c'|`` (:func:`validation.references.sampled_envelope_ratio`).
    reference : str
    grids : list of GridResult
        The paper's uniform grid, the knot-aligned FD default, the Gauss default (and the
        scene's own grid when it is none of these).
    ladders : dict
        Per kind (``"uniform"``, ``"knot-aligned"``): ``{"labels", "h", "errors", "orders",
        "tail_orders"}``; ``"gauss"``: ``{"qs", "errors", "rates"}``.
    frames : list of dict
        ``{"step", "time", "errors": {grid name: {key: error}}}`` along a run, if asked for.
    error_map : dict
        For the uniform and the knot-aligned grid: ``{"points", "error", "density_max",
        "where"}`` (the pointwise density error and the (u, v) of its largest value).
    """

    name: str
    n_disks: int
    degree: int
    spans: int
    envelope: float
    reference: str
    grids: list
    ladders: dict = field(default_factory=dict)
    frames: list = field(default_factory=list)
    error_map: dict = field(default_factory=dict)

    def table(self) -> str:
        rows = [
            [g.label, g.grid["rule"], g.grid["points"]]
            + [g.errors[k] for k in KEYS]
            + ["" if g.seconds is None else 1e3 * g.seconds]
            for g in self.grids
        ]
        head = ["grid", "rule", "points"] + [f"{k} error" for k in KEYS] + ["assemble (ms)"]
        return md_table(head, rows)

    def ladder_table(self) -> str:
        rows = []
        for kind in KINDS:
            lad = self.ladders.get(kind)
            if lad is None:
                continue
            rows.append([f"{kind}: order (all)"] + [lad["orders"][k] for k in KEYS])
            rows.append([f"{kind}: order (last 3)"] + [lad["tail_orders"][k] for k in KEYS])
        gauss = self.ladders.get("gauss")
        if gauss is not None:
            rows.append(
                ["Gauss q = nv: factor per point"] + [gauss["rates"].get(k, "") for k in KEYS]
            )
        return md_table(["ladder"] + list(KEYS), rows)

    def to_markdown(self, picture: str | None = None) -> str:
        out = [
            f"## {self.name}",
            "",
            f"{self.n_disks} disks, degree {self.degree}, {self.spans} knot spans, max "
            f"abs(r') / abs(c') = {fmt(self.envelope)}. Reference: {self.reference}.",
            "",
            self.table(),
            "",
        ]
        if self.ladders:
            out += ["Refinement ladders:", ""]
            for kind in KINDS:
                lad = self.ladders.get(kind)
                if lad is not None:
                    rows = [
                        [label, h] + [lad["errors"][k][i] for k in KEYS]
                        for i, (label, h) in enumerate(zip(lad["labels"], lad["h"], strict=True))
                    ]
                    out += [md_table([f"{kind} grid", "h = du"] + list(KEYS), rows), ""]
            gauss = self.ladders.get("gauss")
            if gauss is not None:
                rows = [
                    [q] + [gauss["errors"][k][i] for k in ("M", "D", "K", "f")]
                    for i, q in enumerate(gauss["qs"])
                ]
                out += [md_table(["Gauss q = nv", "M", "D", "K", "f"], rows), ""]
            out += [self.ladder_table(), ""]
        for kind, m in self.error_map.items():
            u, v = m["where"]
            out.append(
                f"{kind} grid: the largest error of the energy density is "
                f"{fmt(m['error'].max())} (relative to its largest value {fmt(m['density_max'])}: "
                f"{fmt(m['error'].max() / m['density_max'])}) at u = {fmt(u)}, v = {fmt(v)}."
            )
        if picture:
            out += ["", f"![where the finite-difference integrand is wrong]({picture})"]
        if self.frames:
            names = list(self.frames[0]["errors"])
            rows = [
                [f["step"], f["time"]] + [f["errors"][n]["K"] for n in names] for f in self.frames
            ]
            out += [
                "",
                "Along the run (K error against the reference at each frame's shape):",
                "",
                md_table(["step", "t"] + [f"K, {n}" for n in names], rows),
            ]
        return "\n".join(out) + "\n"

    def to_json(self) -> dict:
        """Plain numbers (no arrays), for ``compare.json``."""
        return {
            "name": self.name,
            "n_disks": self.n_disks,
            "degree": self.degree,
            "spans": self.spans,
            "envelope": self.envelope,
            "reference": self.reference,
            "grids": [
                {
                    "name": g.name,
                    "label": g.label,
                    "grid": g.grid,
                    "errors": g.errors,
                    "seconds": g.seconds,
                }
                for g in self.grids
            ],
            "ladders": self.ladders,
            "frames": self.frames,
            "error_map": {
                kind: {
                    "max": float(m["error"].max()),
                    "density_max": m["density_max"],
                    "where": list(m["where"]),
                }
                for kind, m in self.error_map.items()
            },
        }

    def plot(self, path: Path) -> Path | None:
        """The region coloured by the pointwise error of the energy density, one panel per
        finite-difference grid (log scale)."""
        if not self.error_map:
            return None
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.colors import LogNorm

        maps = list(self.error_map.items())
        pts = np.concatenate([m["points"].reshape(-1, 2) for _, m in maps])
        (x0, y0), (x1, y1) = pts.min(axis=0), pts.max(axis=0)
        aspect = max((y1 - y0) / max(x1 - x0, 1e-300), 0.15)
        fig, axes = plt.subplots(
            len(maps), 1, figsize=(8.0, min(3.0, 1.0 + 6.0 * aspect) * len(maps) + 0.4),
            squeeze=False,
        )  # fmt: skip
        positive = np.concatenate([m["error"][m["error"] > 0] for _, m in maps])
        if positive.size == 0:
            positive = np.array([1e-300, 1.0])
        norm = LogNorm(vmin=max(positive.min(), positive.max() * 1e-8), vmax=positive.max())
        for ax, (kind, m) in zip(axes[:, 0], maps, strict=True):
            x, y = m["points"][..., 0], m["points"][..., 1]
            image = ax.pcolormesh(
                x, y, np.maximum(m["error"], norm.vmin), norm=norm, shading="gouraud",
                cmap="magma",
            )  # fmt: skip
            ax.plot(x[:, 0], y[:, 0], "k-", lw=0.5)
            ax.plot(x[:, -1], y[:, -1], "k-", lw=0.5)
            ax.set_aspect("equal")
            ax.set_title(f"{self.name}: {kind} grid {m['label']}", fontsize=9)
            ax.tick_params(labelsize=7)
            fig.colorbar(image, ax=ax, label="|energy density error|", shrink=0.8)
        fig.tight_layout()
        path = Path(path)
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return path


def _errors(curve, material, grid, target, u_ref) -> dict:
    out = engine_errors(curve, material, grid, target)
    u = assemble(curve, material, grid=grid).potential_energy()
    out["U"] = abs(u - u_ref) / abs(u_ref) if u_ref != 0 else abs(u)
    return out


def _reference(ref: FineReference, curve, material) -> tuple[dict, float]:
    target = ref.assemble(curve, material)
    if ref.exact:
        u_ref = float(ref.fem.energy(curve, material, refine=REFERENCE_REFINE))
    else:
        u_ref = assemble(curve, material, grid=Grid.gauss(curve.knots, 24, 24)).potential_energy()
    return target, u_ref


def compare_curve(
    curve: DiskBSpline,
    material: Material,
    name: str = "curve",
    *,
    extra_grid: Grid | None = None,
    ladders: bool = True,
    qs: Sequence[int] = QS,
    timing: bool = True,
    use_fem: bool = True,
) -> CurveComparison:
    """Compare the engine's integrations of ``curve`` with the fine reference.

    Parameters
    ----------
    curve : DiskBSpline
    material : Material
    name : str
        What the report calls it.
    extra_grid : Grid, optional
        Also this grid (a scene's own ``simulation.grid``), unless it is one of the three.
    ladders : bool
        Also the refinement ladders and the Gauss rules ``q = nv`` in ``qs``.
    timing : bool
        Time one assembly per grid (best of five).
    use_fem : bool
        Use :mod:`fem_reference` (otherwise a fine engine rule: a self-check only).

    Returns
    -------
    CurveComparison
    """
    ref = FineReference(use_fem)
    target, u_ref = _reference(ref, curve, material)
    named = [
        ("uniform", "paper's uniform grid", paper_grid(curve)),
        ("knot-aligned", "knot-aligned grid (FD default)", finite_difference_grid(curve)),
        ("gauss", "Gauss default", default_grid(curve)),
    ]
    if extra_grid is not None and all(describe(extra_grid) != describe(g) for _, _, g in named):
        named.append(("scene", "the scene's grid", extra_grid))
    results = [
        GridResult(
            key,
            f"{label}, {grid_label(grid)}",
            describe(grid),
            _errors(curve, material, grid, target, u_ref),
            best_time(curve, material, grid) if timing else None,
        )
        for key, label, grid in named
    ]
    out = CurveComparison(
        name=name,
        n_disks=curve.n_disks,
        degree=curve.degree,
        spans=n_spans(curve),
        envelope=sampled_envelope_ratio(curve),
        reference=ref.name,
        grids=results,
    )
    if ladders:
        nus = ladder_nus(curve)
        tail = slice(-3, None)
        for kind in KINDS:
            grids = study_grids(curve, nus, kind)
            h = [relative_du(curve, g) for g in grids]
            per = [_errors(curve, material, g, target, u_ref) for g in grids]
            errors = {k: [e[k] for e in per] for k in KEYS}
            out.ladders[kind] = {
                "labels": [grid_label(g) for g in grids],
                "h": h,
                "errors": errors,
                "orders": {k: fit_order(h, e) for k, e in errors.items()},
                "tail_orders": {k: fit_order(h[tail], e[tail]) for k, e in errors.items()},
            }
        per = [engine_errors(curve, material, Grid.gauss(curve.knots, q, q), target) for q in qs]
        errors = {k: [e[k] for e in per] for k in ("M", "D", "K", "f")}
        out.ladders["gauss"] = {
            "qs": list(qs),
            "errors": errors,
            "rates": {k: geometric_rate(qs, e) for k, e in errors.items()},
        }
    for key, _, grid in named[:2]:
        dens = energy_density(curve, material, grid)
        error = np.abs(dens["fd"] - dens["exact"])
        i, j = np.unravel_index(np.argmax(error), error.shape)
        out.error_map[key] = {
            "points": dens["points"],
            "error": error,
            "density_max": float(np.abs(dens["exact"]).max()),
            "where": (float(grid.u[i]), float(grid.v[j])),
            "label": grid_label(grid),
        }
    return out


def frame_errors(curve: DiskBSpline, material: Material, use_fem: bool = True) -> dict:
    """M, D, K, f, U errors of the three grids at one shape (no ladders, no timing)."""
    ref = FineReference(use_fem)
    target, u_ref = _reference(ref, curve, material)
    grids = {
        "uniform": paper_grid(curve),
        "knot-aligned": finite_difference_grid(curve),
        "gauss": default_grid(curve),
    }
    return {k: _errors(curve, material, g, target, u_ref) for k, g in grids.items()}


def write_report(comparisons: list, outdir: Path, title: str, notes: Sequence[str] = ()) -> Path:
    """Write ``compare.md``, ``compare.json`` and one picture per curve into ``outdir``."""
    import json
    import re

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    parts = [
        f"# {title}: finite differences against quadrature",
        "",
        "Errors are relative, against the fine quadrature reference: Frobenius for M, D, K; "
        "2-norm for f, the generalized force of the non-uniform test load "
        "f(u, v) = (cos 2u + 0.3 v, -1 + 0.5 v sin 3u); absolute value for U = 1/2 p^T K p "
        "against U integrated directly from the derivatives of s. A zero matrix (a density "
        "that is 0) has the error 0. 'points' counts where J and its derivatives are "
        "evaluated. Fitted orders are slopes of log(error) against log(du); the Gauss rate is "
        "the factor the error falls by per added point per span. The pictures colour the "
        "region by the pointwise error of the stiffness energy density "
        "1/2 sum rho_t abs(D_t s)^2, finite-difference stencils against exact derivatives.",
        "",
        *notes,
    ]
    for c in comparisons:
        slug = re.sub(r"[^A-Za-z0-9_.-]", "_", c.name)
        picture = c.plot(outdir / f"error_map_{slug}.png")
        parts.append(c.to_markdown(picture.name if picture else None))
    path = outdir / "compare.md"
    path.write_text("\n".join(parts))

    def plain(x):
        if isinstance(x, np.floating | np.integer):
            return x.item()
        if isinstance(x, tuple):
            return list(x)
        raise TypeError(type(x).__name__)

    (outdir / "compare.json").write_text(
        json.dumps(
            {"title": title, "curves": [c.to_json() for c in comparisons]}, default=plain, indent=1
        )  # fmt: skip
    )
    return path

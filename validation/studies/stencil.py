"""Section "stencil": the mixed-derivative stencil of eq. (21) as printed against the central
one ddbsc uses (``docs/math.md``, "Erratum 1"), on a dense assembly of the beta12 term.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddbsc import DiskBSpline, assemble
from ddbsc.assembly import (
    difference_matrix,
)

from ..common import (
    NU_LADDER,
    bent_curve,
    fit_order,
    fmt,
    full_material,
    ladder,
    loglog,
    md_table,
    relative_error,
    term_material,
)
from ..references import Reference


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

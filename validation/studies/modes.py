"""Section "modes": the lowest transverse frequencies of a thin straight curve (string, beam and
both), from the engine's K and M and from fem_reference's, against the closed form
(``docs/math.md``, "String and beam frequencies").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.linalg as sla

from ddbsc import (
    Material,
    modes,
    reduce,
)
from ddbsc.assembly import default_grid, finite_difference_grid

from ..common import (
    grid_label,
    md_table,
    straight_curve,
    transverse_constraints,
)
from ..references import exact_frequencies, fem_reference_module

#: Materials of the frequency study: (label, material).
MODE_CASES = (
    ("string (mu = alpha = 1, beta = 0)", Material(mu=1.0, alpha=1.0)),
    ("beam (mu = beta = 1, alpha = 0)", Material(mu=1.0, beta=1.0)),
    ("both (Table 1: mu = 30, alpha = 40, beta = 10)", Material(mu=30.0, alpha=40.0, beta=10.0)),
)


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

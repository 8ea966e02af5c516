"""Section "sag": the static sag of a thin string under a uniform load against the parabola
(``docs/math.md``, "Sag of a string").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddbsc import (
    ConstantRadii,
    Distributed,
    FixEnds,
    Material,
    reduce,
    static_solve,
)
from ddbsc.assembly import default_grid, finite_difference_grid
from ddbsc.dynamics.integrators import solve

from ..common import fit_order, fmt, grid_label, loglog, md_table, straight_curve
from ..references import fem_reference_module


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
